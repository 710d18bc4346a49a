"""npr: batch non-photorealistic rendering of 3D meshes.

    import nprcli
    img = nprcli.render("bunny.obj", style="hatching", size=(512, 512))
    r = nprcli.Renderer("bunny.obj", style="toon")      # load once, render many views
"""

from ._version import __version__
from .errors import NprError


def __getattr__(name):
    # lazy: importing the package must not import moderngl/trimesh (fast CLI start)
    if name in ("Renderer", "render", "resolve_config"):
        from . import renderer

        return getattr(renderer, name)
    raise AttributeError(name)


__all__ = ["Renderer", "render", "NprError", "__version__"]
