"""EGL device enumeration (EGL_EXT_device_enumeration), for spreading workers over GPUs.

Read through ctypes from libEGL, so it needs no extra package.  Each device has
an index (what glcontext's ``device_index`` and ``--devices`` take), the DRM node
where the driver reports one, and whether it is a software device (Mesa's
``EGL_MESA_device_software``).
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass

from ..errors import BackendError

EGL_EXTENSIONS = 0x3055
EGL_DRM_DEVICE_FILE_EXT = 0x3233
EGL_RENDERER_EXT = 0x335F


@dataclass
class EGLDevice:
    index: int
    name: str
    software: bool
    extensions: str

    def as_dict(self) -> dict:
        return {"index": self.index, "name": self.name, "software": self.software}


def _lib():
    for name in ("libEGL.so.1", "libEGL.so"):
        try:
            return ctypes.CDLL(name)
        except OSError:
            continue
    raise BackendError("libEGL not found", "EGL device enumeration",
                       "install libegl1 (and the Mesa or NVIDIA EGL driver)")


def proc_address(name: str, lib=None) -> int | None:
    """``eglGetProcAddress(name)``: the address of an EGL or GL entry point, or None
    (raises ``BackendError`` when there is no libEGL)."""
    lib = lib or _lib()
    lib.eglGetProcAddress.restype = ctypes.c_void_p
    lib.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    return lib.eglGetProcAddress(name.encode()) or None


@functools.lru_cache(maxsize=1)
def egl_devices() -> tuple[EGLDevice, ...]:
    """The EGL devices, enumerated once per process (a batch asks before it plans, to
    start its workers, and again when it runs them)."""
    lib = _lib()
    addr = proc_address("eglQueryDevicesEXT", lib)
    if not addr:
        return ()
    query = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p),
                             ctypes.POINTER(ctypes.c_int))(addr)
    n = ctypes.c_int(0)
    if not query(0, None, ctypes.byref(n)) or n.value <= 0:
        return ()
    arr = (ctypes.c_void_p * n.value)()
    query(n.value, arr, ctypes.byref(n))
    qaddr = proc_address("eglQueryDeviceStringEXT", lib)
    qstr = ctypes.CFUNCTYPE(ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int)(qaddr) if qaddr else None
    out = []
    for i in range(n.value):
        ext = ""
        name = ""
        if qstr is not None:
            e = qstr(arr[i], EGL_EXTENSIONS)
            ext = e.decode(errors="replace") if e else ""
            if "EGL_EXT_device_drm" in ext:
                d = qstr(arr[i], EGL_DRM_DEVICE_FILE_EXT)
                name = d.decode(errors="replace") if d else ""
        software = "EGL_MESA_device_software" in ext
        if not name:
            name = "software rasteriser (Mesa)" if software else f"EGL device {i}"
        out.append(EGLDevice(i, name, software, ext))
    return tuple(out)


def parse_devices(spec: str | None,
                  available: tuple[EGLDevice, ...] | list[EGLDevice] | None = None) -> list[int | None]:
    """``--devices`` value -> device indices.

    ``None``/``""`` -> [None] (the default device); ``all`` -> every hardware
    device (or the default one if there is none); ``0,2`` -> those indices,
    each checked against the enumeration.
    """
    if spec is None or spec.strip() == "":
        return [None]
    devs = egl_devices() if available is None else available
    spec = spec.strip().lower()
    if spec == "all":
        hw = [d.index for d in devs if not d.software]
        return hw or [None]
    out = []
    for part in spec.split(","):
        part = part.strip()
        try:
            idx = int(part)
        except ValueError:
            raise BackendError(f"--devices {spec!r} is not 'all' or a list of indices", "--devices",
                               "write e.g. --devices all or --devices 0,1") from None
        if not any(d.index == idx for d in devs):
            have = ", ".join(f"{d.index} ({d.name})" for d in devs) or "none"
            raise BackendError(f"EGL device {idx} does not exist", "--devices",
                               f"available devices: {have}; see `npr doctor`")
        out.append(idx)
    return out
