"""One headless OpenGL context per process, created on first use.

The backend is chosen at call time -- never at import time -- from the explicit
argument, else ``$NPR_BACKEND``, else ``auto``:

* ``auto`` on Linux tries EGL first (headless, no display, a GPU chosen by index),
  then the platform's context (GLX, which needs a display); on macOS and Windows,
  which have no EGL, it takes the platform's context (CGL, WGL) through glcontext.
  A named EGL device keeps ``auto`` on EGL: no other context can honour it.
* ``egl`` is EGL only; ``default`` is the platform's context only.

macOS stops at OpenGL 4.1: the context is asked for 4.3 first and for 3.3 where the
driver has less, and the image-space passes then run as fragment shaders (no compute).
The EGL device (a GPU index on a multi-GPU machine) comes from the argument or
``$NPR_EGL_DEVICE``.  :func:`context_choice` says which backend was taken and why
(``npr doctor`` prints it).

Re-creating contexts in a loop leaks on several drivers, so the context is cached
and reused for every frame, mesh and style in the process.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass

from ..errors import BackendError

BACKENDS = ("auto", "egl", "default")
DEFAULT_BACKEND = "auto"
MIN_GL = 330
#: the version asked for first (compute shaders); MIN_GL where the driver has less
COMPUTE_GL = 430

_CONTEXT = None
_CONTEXT_KEY: tuple | None = None
_CHOICE: dict | None = None

#: the platform's own context, as glcontext names it there
_PLATFORM_CONTEXT = {"linux": "GLX", "darwin": "CGL", "win32": "WGL"}
_PLATFORM_NAME = {"linux": "Linux", "darwin": "macOS", "win32": "Windows"}

_LINUX_HINT = (
    "install the EGL loader and Mesa drivers, e.g. `apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri` "
    "on Debian/Ubuntu, `dnf install mesa-libEGL mesa-dri-drivers` on Fedora (on an NVIDIA machine the "
    "driver's libEGL_nvidia)"
)
_INSTALL_HINT = {
    "linux": _LINUX_HINT,
    "darwin": "macOS's OpenGL 4.1 comes with the system; reinstall the wheels that reach it: "
              "`pip install --force-reinstall moderngl glcontext`",
    "win32": "install the graphics driver of the GPU's vendor (a VM's or remote desktop's basic display "
             "adapter has no OpenGL 3.3), or Mesa's software opengl32.dll (mesa-dist-win) beside python.exe",
}


def host_platform() -> str:
    """``linux``, ``darwin``, ``win32`` or another ``sys.platform`` (a test may fake it)."""
    plat = sys.platform
    return "linux" if plat.startswith("linux") else plat


def platform_context(plat: str | None = None) -> str:
    """The name of the platform's own OpenGL context (GLX, CGL, WGL)."""
    return _PLATFORM_CONTEXT.get(plat or host_platform(), "the platform's context")


def install_hint(plat: str | None = None) -> str:
    plat = plat or host_platform()
    return _INSTALL_HINT.get(plat, "install an OpenGL 3.3 driver and the glcontext wheel for this platform")


def resolve_backend(backend: str | None) -> str:
    name = (backend or os.environ.get("NPR_BACKEND") or DEFAULT_BACKEND).strip().lower()
    if name not in BACKENDS:
        raise BackendError(
            f"unknown backend {name!r}",
            "--backend / NPR_BACKEND",
            f"use one of: {', '.join(BACKENDS)}",
        )
    return name


def may_use_egl(backend: str | None, plat: str | None = None) -> bool:
    """Whether the backend tries EGL (and so EGL devices, GPUs by index) on this platform."""
    name = resolve_backend(backend)
    return name == "egl" or (name == "auto" and (plat or host_platform()) == "linux")


def candidates(name: str, plat: str | None = None, device: int | None = None) -> list[tuple[str, str]]:
    """The backends ``name`` tries on platform ``plat``, in order, each with why."""
    plat = plat or host_platform()
    native = platform_context(plat)
    if name == "egl":
        return [("egl", "EGL, as asked")]
    if name == "default":
        return [("default", f"{native}, the platform's context, as asked")]
    if plat == "linux":
        first = ("egl", "auto on Linux: EGL first (headless, GPUs by index)")
        if device is not None:
            return [first]
        return [first, ("default", f"auto on Linux: EGL failed, so {native} (needs a display)")]
    where = _PLATFORM_NAME.get(plat, plat)
    return [("default", f"auto on {where}: no EGL there, so {native} through glcontext")]


def context_choice() -> dict | None:
    """How the current context was chosen: ``asked`` (the backend name), ``backend``
    (the one that made it), ``context`` (EGL, GLX, CGL, WGL), ``platform``, ``why``
    and ``failed`` (what was tried before it and why it failed); None before the first."""
    return dict(_CHOICE) if _CHOICE is not None else None


def resolve_device(device: int | None) -> int | None:
    if device is not None:
        return int(device)
    env = os.environ.get("NPR_EGL_DEVICE")
    if env in (None, ""):
        return None
    try:
        return int(env)
    except ValueError:
        raise BackendError(f"NPR_EGL_DEVICE={env!r} is not a device index", "the environment",
                           "set it to 0, 1, ... (see `npr doctor`)") from None


def _create(backend: str, device: int | None):
    import moderngl

    kwargs = {}
    if backend == "egl":
        kwargs["backend"] = "egl"
        if device is not None:
            kwargs["device_index"] = device
    try:       # 4.3 where the driver has it: image-space passes can then run as compute shaders
        return moderngl.create_context(standalone=True, require=COMPUTE_GL, **kwargs)
    except Exception:   # macOS (4.1), older drivers: the fragment path
        return moderngl.create_context(standalone=True, require=MIN_GL, **kwargs)


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def get_context(backend: str | None = None, device: int | None = None):
    """Return the process-wide moderngl context, creating it the first time."""
    global _CONTEXT, _CONTEXT_KEY, _CHOICE
    name = resolve_backend(backend)
    dev = resolve_device(device)
    key = (name, dev)
    if _CONTEXT is not None:
        if _CONTEXT_KEY == key or (backend is None and device is None):
            return _CONTEXT
        release_context()
    plat = host_platform()
    errors = []
    for candidate, why in candidates(name, plat, dev):
        try:
            ctx = _create(candidate, dev)
        except Exception as exc:  # glcontext raises bare Exceptions with driver text
            errors.append(f"{candidate}: {_one_line(exc)}")
            continue
        _CONTEXT, _CONTEXT_KEY = ctx, key
        _CHOICE = {"asked": name, "backend": candidate, "platform": plat,
                   "context": "EGL" if candidate == "egl" else platform_context(plat),
                   "why": why, "failed": list(errors)}
        return ctx
    detail = "; ".join(errors)
    if dev is not None and "device" in detail:
        raise BackendError(f"EGL device {dev} cannot be used ({detail})", "--devices / NPR_EGL_DEVICE",
                           "list the devices with `npr doctor`")
    hint = install_hint(plat)
    if name != "auto":
        hint += "; or try --backend auto"
    raise BackendError(f"no OpenGL {MIN_GL // 100}.{MIN_GL // 10 % 10} context could be created ({detail})",
                       f"backend {name!r}", hint)


def release_context() -> None:
    global _CONTEXT, _CONTEXT_KEY, _CHOICE
    if _CONTEXT is not None:
        try:
            _CONTEXT.release()
        except Exception:
            pass
    _CONTEXT, _CONTEXT_KEY, _CHOICE = None, None, None


@dataclass
class GLInfo:
    vendor: str
    renderer: str
    version: str
    glsl: str
    max_samples: int
    max_texture_size: int
    max_draw_buffers: int
    software: bool

    def as_dict(self) -> dict:
        return dict(self.__dict__)


_SOFTWARE_MARKERS = ("llvmpipe", "softpipe", "swrast", "software", "lavapipe", "swiftshader")


def gl_info(ctx=None) -> GLInfo:
    ctx = ctx or get_context()
    info = ctx.info
    renderer = info.get("GL_RENDERER", "?")
    return GLInfo(
        vendor=info.get("GL_VENDOR", "?"),
        renderer=renderer,
        version=info.get("GL_VERSION", "?"),
        glsl=str(info.get("GL_SHADING_LANGUAGE_VERSION") or getattr(ctx, "version_code", "?")),
        max_samples=int(ctx.max_samples),
        max_texture_size=int(info.get("GL_MAX_TEXTURE_SIZE", 0)),
        max_draw_buffers=int(info.get("GL_MAX_DRAW_BUFFERS", 0)),
        software=any(m in renderer.lower() for m in _SOFTWARE_MARKERS),
    )


def gl_function(name: str, restype=None, argtypes: tuple = ()):
    """A GL entry point moderngl does not wrap (``glFlush``, the fence syncs), as a ctypes
    function of ``argtypes`` returning ``restype``, or None: looked up through
    ``eglGetProcAddress``, else in libGL (macOS: the OpenGL framework)."""
    import ctypes

    from .devices import proc_address

    try:
        addr = proc_address(name)
    except BackendError:
        addr = None
    if not addr:
        for lib in ("libOpenGL.so.0", "libGL.so.1", "/System/Library/Frameworks/OpenGL.framework/OpenGL"):
            try:
                addr = ctypes.cast(getattr(ctypes.CDLL(lib), name), ctypes.c_void_p).value
                break
            except (OSError, AttributeError):
                continue
    return ctypes.CFUNCTYPE(restype, *argtypes)(addr) if addr else None
