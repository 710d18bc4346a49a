"""One headless OpenGL context per process, created on first use.

The backend is chosen at call time -- never at import time -- from the explicit
argument, else ``$NPR_BACKEND``, else ``egl``.  ``auto`` tries EGL, then the
platform default (GLX/WGL/CGL through glcontext).  The EGL device (a GPU index on
a multi-GPU machine) comes from the argument or ``$NPR_EGL_DEVICE``.

Re-creating contexts in a loop leaks on several drivers, so the context is cached
and reused for every frame, mesh and style in the process.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from ..errors import BackendError

BACKENDS = ("egl", "auto", "default")
MIN_GL = 330
#: the version asked for first (compute shaders); MIN_GL where the driver has less
COMPUTE_GL = 430

_CONTEXT = None
_CONTEXT_KEY: tuple | None = None

_INSTALL_HINT = (
    "install the EGL loader and Mesa drivers, e.g. `apt-get install libegl1 libgl1-mesa-dri "
    "libgles2` on Debian/Ubuntu (on an NVIDIA machine the driver's libEGL_nvidia), or try "
    "--backend auto"
)


def resolve_backend(backend: str | None) -> str:
    name = (backend or os.environ.get("NPR_BACKEND") or "egl").strip().lower()
    if name not in BACKENDS:
        raise BackendError(
            f"unknown backend {name!r}",
            "--backend / NPR_BACKEND",
            f"use one of: {', '.join(BACKENDS[:2])}",
        )
    return name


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
    except Exception:
        return moderngl.create_context(standalone=True, require=MIN_GL, **kwargs)


def get_context(backend: str | None = None, device: int | None = None):
    """Return the process-wide moderngl context, creating it the first time."""
    global _CONTEXT, _CONTEXT_KEY
    name = resolve_backend(backend)
    dev = resolve_device(device)
    key = (name, dev)
    if _CONTEXT is not None:
        if _CONTEXT_KEY == key or (backend is None and device is None):
            return _CONTEXT
        release_context()
    errors = []
    order = ["egl", "default"] if name == "auto" else [name]
    for candidate in order:
        try:
            ctx = _create(candidate, dev)
        except Exception as exc:  # glcontext raises bare Exceptions with driver text
            errors.append(f"{candidate}: {str(exc).strip() or type(exc).__name__}")
            continue
        _CONTEXT, _CONTEXT_KEY = ctx, key
        return ctx
    detail = "; ".join(errors)
    if dev is not None and "device" in detail:
        raise BackendError(f"EGL device {dev} cannot be used ({detail})", "--devices / NPR_EGL_DEVICE",
                           "list the devices with `npr doctor`")
    raise BackendError(f"no OpenGL {MIN_GL // 100}.{MIN_GL // 10 % 10} context could be created ({detail})",
                       f"backend {name!r}", _INSTALL_HINT)


def release_context() -> None:
    global _CONTEXT, _CONTEXT_KEY
    if _CONTEXT is not None:
        try:
            _CONTEXT.release()
        except Exception:
            pass
    _CONTEXT, _CONTEXT_KEY = None, None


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
    ``eglGetProcAddress``, else in libGL."""
    import ctypes

    from .devices import proc_address

    try:
        addr = proc_address(name)
    except BackendError:
        addr = None
    if not addr:
        for lib in ("libOpenGL.so.0", "libGL.so.1"):
            try:
                addr = ctypes.cast(getattr(ctypes.CDLL(lib), name), ctypes.c_void_p).value
                break
            except (OSError, AttributeError):
                continue
    return ctypes.CFUNCTYPE(restype, *argtypes)(addr) if addr else None
