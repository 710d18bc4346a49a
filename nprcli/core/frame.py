"""What a pass sees while a frame renders, and the helpers every pass draws with."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..camera import Camera
from ..config import size_scale
from ..config import unit as unit_vector
from ..errors import StyleError
from .targets import TARGET_FORMATS

#: (components, dtype) of a render target -> its GLSL image format (the same names)
IMAGE_FORMATS = {spec: name for name, spec in TARGET_FORMATS.items()}


@dataclass
class Frame:
    """One frame in flight.

    ``size`` is the internal (supersampled) size, ``ssaa`` internal pixels per output
    pixel, ``px`` internal pixels per pixel of a size setting (``ssaa`` times
    :func:`nprcli.config.size_scale`: a 2-px line is ``2 * px`` internal pixels wide),
    ``uniforms`` the common uniforms of ``styles/_include/common.glsl``,
    ``targets`` the named textures written so far (``gbuffer.*`` after the geometry pass,
    then each pass's output), ``mesh`` the :class:`~nprcli.mesh.MeshData` and
    ``mesh_gpu`` its buffers.  ``overlay_ok`` / ``overlay``: see the fields.
    """

    camera: Camera
    size: tuple[int, int]
    ssaa: int
    uniforms: dict[str, Any]
    mesh: Any
    mesh_gpu: Any
    index: int = 0
    px: float = 1.0
    targets: dict[str, Any] = field(default_factory=dict)
    #: set by the pipeline while the pass runs whose ``out`` goes straight to this
    #: pipeline's final resolve: it may then leave a premultiplied ``overlay`` (internal
    #: size) for the resolve to composite over ``out`` instead of compositing it in a
    #: full-screen pass of its own
    overlay_ok: bool = False
    overlay: Any = None
    #: None, or (``--layers``) what the passes leave for the frame's layers: the lines
    #: passes put ``"lines"``: [(type codes, rgba8 texture of their masks, one a channel)],
    #: the texture None for types the frame draws no segment of (their masks are blank)
    layers: dict | None = None

    def width_px(self, size: float, minimum: float = 1.0) -> float:
        """A size setting in internal pixels, at least ``minimum`` output pixels (so small
        images keep visible lines)."""
        return max(size * self.px, minimum * self.ssaa) if size > 0 else 0.0

    @property
    def out_size(self) -> tuple[int, int]:
        return (self.camera.width, self.camera.height)


def set_uniforms(program, values: Mapping[str, Any]) -> None:
    """Set each uniform of ``values`` that ``program`` declares (others are skipped)."""
    for name, value in values.items():
        u = program.get(name, None)
        if u is None or not hasattr(u, "value"):
            continue
        try:
            if getattr(u, "array_length", 1) > 1 and isinstance(value, (list, tuple)):
                n = u.array_length
                flat = list(value)[:n]
                if u.dimension == 1:
                    flat = [float(x) for x in flat] + [0.0] * (n - len(flat))
                    u.value = tuple(flat)
                else:
                    u.value = tuple(tuple(x) for x in flat)
            else:
                u.value = value
        except Exception as exc:  # a type mismatch between style.toml and GLSL
            raise StyleError(f"cannot set uniform {name} to {value!r} ({exc})", "style shader",
                             "make the parameter's type match the GLSL declaration") from None


def draw_fullscreen(engine, program, fbo, size: tuple[int, int], uniforms: Mapping[str, Any] = (),
                    textures: Mapping[str, Any] = ()) -> None:
    """Draw the full-screen triangle with ``program`` into ``fbo`` (viewport ``size``):
    ``textures`` ({sampler uniform: texture}) are bound to units 0, 1, ... in order and
    ``uniforms`` set; depth testing is off."""
    import moderngl

    values = dict(uniforms)
    textures = dict(textures)
    for unit, (uname, tex) in enumerate(textures.items()):
        tex.use(unit)
        values[uname] = unit
    twin = _compute_twin(engine, program, fbo, textures)
    fbo.use()
    if twin is not None:       # the same pass as a compute shader: see Engine.compute_twin
        from ..gl.program import COMPUTE_GROUP

        values["npr_size"] = tuple(int(v) for v in size)
        set_uniforms(twin, values)
        fbo.color_attachments[0].bind_to_image(0, read=False, write=True)
        gx, gy = COMPUTE_GROUP
        twin.run(-(-int(size[0]) // gx), -(-int(size[1]) // gy))
        engine.ctx.memory_barrier()
        return
    set_uniforms(program, values)
    fbo.viewport = (0, 0, *size)
    engine.ctx.disable(moderngl.DEPTH_TEST)
    engine.fullscreen_vao(program).render(vertices=3)


def _compute_twin(engine, program, fbo, textures: Mapping[str, Any]):
    """The compute twin of ``program`` for drawing into ``fbo`` (one colour target, no
    depth), or None: also where a texture it samples has mipmaps or distinct minifying and
    magnifying filters (a fragment's implicit level of detail could pick another filter)."""
    import moderngl

    if not engine.compute_passes or len(fbo.color_attachments) != 1 or fbo.depth_attachment is not None:
        return None
    mipmapped = (moderngl.NEAREST_MIPMAP_NEAREST, moderngl.LINEAR_MIPMAP_NEAREST, moderngl.NEAREST_MIPMAP_LINEAR,
                 moderngl.LINEAR_MIPMAP_LINEAR)
    for tex in textures.values():
        lo, hi = getattr(tex, "filter", (0, 0))
        if lo in mipmapped or lo != hi:
            return None
    target = fbo.color_attachments[0]
    fmt = IMAGE_FORMATS.get((getattr(target, "components", 0), getattr(target, "dtype", "")))
    return engine.compute_twin(program, fmt) if fmt else None


def matrix_uniform(m: np.ndarray) -> tuple:
    """A 4x4 numpy matrix as a column-major GLSL ``mat4`` value."""
    return tuple(np.asarray(m, dtype="f4").T.reshape(-1))


def frame_px(config, camera: Camera, ssaa: int) -> float:
    """Internal pixels per pixel of a size setting (see :class:`Frame`)."""
    return ssaa * size_scale(config.render, camera.height)


def frame_uniforms(config, camera: Camera, size: tuple[int, int], ssaa: int, frame_index: int) -> dict:
    """The common uniforms (``styles/_include/common.glsl``) of one frame."""
    light = np.asarray(unit_vector(config.light["direction"]), dtype=np.float64)
    view = camera.view_matrix()
    if config.light["space"] == "world":
        light = view[:3, :3] @ light
    proj = camera.projection_matrix()
    bg = config.render["background"]
    bg = (0.0, 0.0, 0.0, 0.0) if bg == "transparent" else tuple(bg)
    return {
        "u_resolution": (float(size[0]), float(size[1])),
        "u_pixel_scale": float(frame_px(config, camera, ssaa)),
        "u_ssaa": float(ssaa),
        "u_light_dir": tuple(float(x) for x in light),
        "u_light_intensity": float(config.light["intensity"]),
        "u_ambient": float(config.light["ambient"]),
        "u_background": bg,
        "u_seed": int(config.render["seed"]),
        "u_frame": int(frame_index),
        "u_turn": 1 if camera.fit == "turn" else 0,
        "u_ortho": 1.0 if camera.orthographic else 0.0,
        "u_model": matrix_uniform(camera.model_matrix()),
        "u_view": matrix_uniform(view),
        "u_proj": matrix_uniform(proj),
        "u_inv_proj": matrix_uniform(np.linalg.inv(proj)),
    }


class VertexStream:
    """A static float32 vertex buffer of per-vertex records and its vertex arrays, one per
    program: an extra stream a pass kind draws (kept by ``MeshGPU.extra``).  ``layout`` is
    moderngl's buffer format followed by the attribute names, e.g. ``("3f 2f",
    "in_position", "in_phase")``."""

    def __init__(self, ctx, data: np.ndarray, layout: tuple[str, ...]) -> None:
        self.ctx = ctx
        self.count = len(data)
        self.layout = layout
        self.buffer = ctx.buffer(np.ascontiguousarray(data, np.float32).tobytes())
        self.vaos: dict[int, Any] = {}

    def vao(self, program):
        v = self.vaos.get(program.glo)
        if v is None:
            v = self.vaos[program.glo] = self.ctx.vertex_array(program, [(self.buffer, *self.layout)])
        return v

    def release(self) -> None:
        for v in self.vaos.values():
            v.release()
        self.buffer.release()
