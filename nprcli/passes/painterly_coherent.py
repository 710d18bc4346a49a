"""The painterly pass's GPU side (docs/painterly.md): the maps a frame is painted from,
the canvas strokes are drawn on, and the anchored painter -- strokes grown from
particles fixed on the surface (after Meier 1996, "Painterly rendering for animation").

Per frame, on the GPU and with no per-stroke work on the CPU:

1. :class:`PaintMaps`: the G-buffer at the canvas (output) size -- the clip map (view
   normal and depth), the ids, the shape map (blurred normals, for the curvature) --
   then the reference (the built-in one, or another style's rendering) and the field
   the strokes follow, both premultiplied with mip levels (a normalised convolution at
   every blur);
2. :class:`CoherentPainter`: a transform-feedback pass (``particles_setup.glsl``)
   projects every particle, keeps the visible ones and grows each one's stroke --
   a geometry shader drops the rest, so the GPU writes only this frame's strokes;
3. :class:`Canvas`: an underpainting, every stroke as an instanced ribbon with its
   brush (``particle_strokes.glsl``, shared with the planner), each clipped to its own
   surface and writing its paint's height beside its colour; the relief lit on the way
   to the output (``relief.glsl``).

Consecutive frames of a turn differ by the motion.

Long module: the three stages share one frame's maps (their sizes, mip biases and scales)
and the stroke record's layout, which the planner's records also follow; split, each
part would reach into the others' private layout.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..config import size_scale
from ..core.frame import Frame, draw_fullscreen, set_uniforms
from ..painterly.brush import brush_texture
from ..painterly.particles import ParticleSet, mesh_particles, quantised_density

#: the stroke record (11 vec4 per stroke): 17 control points and the anchor, colour,
#: (radius, control points, random, length in pixels)
_VARYINGS = ("s_p0", "s_p1", "s_p2", "s_p3", "s_p4", "s_p5", "s_p6", "s_p7", "s_p8", "s_color", "s_misc")
RECORD_FLOATS = len(_VARYINGS) * 4
_RECORD_BYTES = RECORD_FLOATS * 4
#: most control points a stroke has (16 steps of one radius: the paper's longest)
MAX_POINTS = 17
MAX_LAYERS = 4
_SAMPLES = 2          # ribbon samples per spline segment (SAMPLES in particle_strokes.glsl)
#: the fraction of a layer's particles that make strokes on a closed surface seen whole
#: (half of it faces the viewer, and strokes fade out as their surface turns away): a
#: mesh much of whose surface is hidden (an engine's inner parts) gets more particles,
#: up to MAX_BOOST times, so as many strokes show on what is seen
VISIBLE = 0.35
MAX_BOOST = 4.0
#: the built-in reference's name (``params.reference``)
PAINT_REFERENCE = "paint"


@dataclass
class CoherentSettings:
    """The painterly parameters the GPU side reads (sizes in size pixels)."""

    radii: tuple
    threshold: float
    f_sigma: float
    f_grid: float
    f_curvature: float
    min_length: int
    max_length: int
    opacity: float
    jitter_hsv: tuple
    jitter_rgb: tuple
    max_turn: float          # degrees per step
    edge_stop: float
    edge_angle: float        # degrees
    bleed: float             # size pixels
    density: float
    underpaint: float
    direction: str
    fill: float
    warmth: float
    crevice: float
    highlight: float
    bristles: float
    dry: float
    relief: float
    divide: float = 0.0


def px_per_unit(camera) -> float:
    """Output pixels per model unit at the model's centre for ``camera``."""
    d, half = camera._fit()
    if camera.orthographic:
        return camera.height / (2.0 * half)
    return camera.height / (2.0 * d * math.tan(math.radians(camera.fov) / 2.0))


def _mip_target(eng, tex):
    """``tex`` (an engine target) with trilinear filtering; its mip chain is allocated by
    the first ``build_mipmaps`` after level 0 is drawn (not before: on llvmpipe a build
    of the empty chain cost as much as the real one, on the first frame)."""
    import moderngl

    if getattr(tex, "_npr_mips", False) is False:
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = False
        tex._npr_mips = True
    return tex


def field_light(camera, config) -> np.ndarray:
    """The light whose isophotes the strokes follow, in this frame's view space: the key
    light placed as it is at azimuth 0 (or, with ``light.space = "world"``, where it is),
    fixed on the model, so the field is the same on the surface in every view."""
    light = np.asarray(config.light["direction"], np.float64)
    light = light / max(np.linalg.norm(light), 1e-9)
    view = camera.view_matrix()[:3, :3]
    if config.light["space"] == "world":
        world = light
    else:
        front = dataclasses.replace(camera, azimuth=0.0)
        world = front.view_matrix()[:3, :3].T @ light
    return view @ world


class PaintMaps:
    """The per-frame maps at the canvas size (see the module docs); one per painterly pass."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        eng = ctx.engine
        self.surface = ctx.program(ctx.shader_path("surface.glsl"))
        self.reference = ctx.program(ctx.shader_path("reference.glsl"))
        self.reference_nested = None
        self.surface_shape = None
        self.one_id = bool(ctx.defines.get("ONE_ID", 0))
        self.eng = eng

    def needs(self) -> set[str]:
        out = {"gbuffer.normal", "gbuffer.albedo", "gbuffer.light"}
        if not self.one_id:
            out.add("gbuffer.ids")
        return out

    def make(self, frame: Frame, settings: CoherentSettings, nested=None, half: bool = False) -> dict:
        """Render the maps of ``frame``; ``nested``: the reference style's ``out`` (canvas
        size, straight alpha) or None for the built-in reference; ``half``: the reference
        and the field at half the canvas size per axis (the coherent painter reads them
        only blurred, at mip levels of 1 and more: ``ref_bias`` levels fewer there).
        Returns the textures and the frame's scales."""
        import moderngl

        ctx, eng = self.ctx, self.eng
        size = frame.out_size
        factor = max(1, int(round(frame.size[1] / size[1])))
        shape = _mip_target(eng, ctx.target("painterly.shape", size, "rgba16f"))
        shape.filter = (moderngl.LINEAR_MIPMAP_NEAREST, moderngl.LINEAR)    # read at whole levels
        tex = {"gbuffer_normal": frame.targets["gbuffer.normal"]}
        if not self.one_id:
            tex["gbuffer_ids"] = frame.targets["gbuffer.ids"]
        if factor == 1:              # the G-buffer is at the canvas size: read it as it is
            if self.surface_shape is None:
                self.surface_shape = ctx.program(ctx.shader_path("surface.glsl"), {"SHAPE_ONLY": 1})
            clip = frame.targets["gbuffer.normal"]
            ids = None if self.one_id else frame.targets["gbuffer.ids"]
            draw_fullscreen(eng, self.surface_shape, eng.fbo((shape,)), size, {"u_factor": 1}, tex)
        else:
            clip = ctx.target("painterly.clip", size, "rgba16f")
            ids = None if self.one_id else ctx.target("painterly.ids", size, "rg32f")
            outs = (clip, shape) if ids is None else (clip, shape, ids)
            draw_fullscreen(eng, self.surface, eng.fbo(outs), size, {"u_factor": factor}, tex)
        shape.build_mipmaps()
        cam = frame.camera
        scale = size_scale(self.ctx.config.render, cam.height)
        proj = cam.projection_matrix()
        ppu = float(proj[1, 1]) * size[1] / 2.0
        step = 2 if half and nested is None else 1
        ref_size = (-(-size[0] // step), -(-size[1] // step))
        ref = _mip_target(eng, ctx.target("painterly.ref", ref_size, "rgba16f"))
        field = _mip_target(eng, ctx.target("painterly.field", ref_size, "rgba16f"))
        program = self.reference
        textures = {"gbuffer_albedo": frame.targets["gbuffer.albedo"], "gbuffer_light": frame.targets["gbuffer.light"],
                    "u_clip": clip, "u_shape": shape}
        if nested is not None:
            if self.reference_nested is None:
                self.reference_nested = ctx.program(ctx.shader_path("reference.glsl"), {"NESTED": 1})
            program = self.reference_nested
            textures["u_nested"] = nested
        # the curvature at about 4 and 16 pixels of a 1024-px image (whole mip levels)
        lods = tuple(float(max(0, round(math.log2(max(s * scale, 1.0))))) for s in (4.0, 16.0))
        uniforms = {**frame.uniforms, "u_factor": factor, "u_step": step,
                    "u_field_light": tuple(float(x) for x in field_light(cam, self.ctx.config)),
                    "u_fill": settings.fill, "u_warmth": settings.warmth, "u_crevice": settings.crevice,
                    "u_highlight": settings.highlight, "u_crevice_lod": lods, "u_ppu": ppu}
        fbo = eng.fbo((ref, field))
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)          # the shader discards off the object
        draw_fullscreen(eng, program, fbo, ref_size, uniforms, textures)
        ref.build_mipmaps()
        field.build_mipmaps()
        view = cam.view_matrix()[:3, :3]
        to_model = (cam.view_matrix() @ cam.model_matrix())[:3, :3].T      # view -> model (rotations)

        def unit(v):
            v = np.asarray(v, np.float64)
            return tuple(float(x) for x in v / max(float(np.linalg.norm(v)), 1e-12))
        light_view = field_light(cam, self.ctx.config)
        return {"light_model": unit(to_model @ light_view),
                "up_model": unit(to_model @ (view @ np.array([0.0, 1.0, 0.0]))),
                "side_model": unit(to_model @ (view @ np.array([0.70710678, 0.0, 0.70710678]))),
                "ref_bias": float(math.log2(step)),
                "clip": clip, "ids": ids, "ref": ref, "field": field, "size": size, "factor": factor,
                "scale": scale, "ppu": ppu, "ppu_ref": px_per_unit(cam),
                "up": tuple(float(x) for x in view @ np.array([0.0, 1.0, 0.0])),
                "side": tuple(float(x) for x in view @ np.array([0.70710678, 0.0, 0.70710678]))}

    def reference_image(self, maps: dict) -> np.ndarray:
        """The reference (level 0) as straight-alpha float32 RGBA (H, W, 4), top row first."""
        w, h = maps["ref"].size
        a = np.frombuffer(maps["ref"].read(), np.float16).astype(np.float32).reshape(h, w, 4)[::-1]
        if maps.get("ref_bias", 0.0) > 0.0:             # a half-size reference, to the canvas size
            cw, ch = maps["size"]
            a = np.repeat(np.repeat(a, 2, axis=0), 2, axis=1)[:ch, :cw]
        out = np.zeros_like(a)
        ok = a[..., 3] > 1e-3
        out[ok, :3] = np.clip(a[ok, :3] / a[ok, 3:4], 0.0, 1.0)
        out[..., 3] = np.clip(a[..., 3], 0.0, 1.0)
        return out


class _GPU:
    """The GL objects of the painterly pass shared per engine (``Engine.shared``), so
    pipelines made and dropped in a batch do not each hold their own: the particles of
    the last set bound, the stroke records (grown, never shrunk), the primitives query,
    and vertex arrays by (program, buffer)."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        self.particles: ParticleSet | None = None
        self.particle_vbo = None
        self.records = None
        self.records_bytes = 0
        self.query = None
        self.vaos: dict = {}

    def reserve(self, count: int) -> None:
        """Room for ``count`` stroke records."""
        need = max(1, int(count)) * _RECORD_BYTES
        if self.records is None or need > self.records_bytes:
            self._drop_vaos(self.records)
            if self.records is not None:
                self.records.release()
            self.records_bytes = need
            self.records = self.ctx.buffer(reserve=need)

    def bind(self, particles: ParticleSet) -> None:
        """Upload ``particles`` (if not the last set) and make room for their records."""
        if particles is self.particles:
            return
        self.reserve(len(particles))
        self._drop_vaos(self.particle_vbo)
        if self.particle_vbo is not None:
            self.particle_vbo.release()
        self.particle_vbo = self.ctx.buffer(particles.data.astype("f4").tobytes())
        self.particles = particles

    def _drop_vaos(self, buffer) -> None:
        if buffer is None:
            return
        for key in [k for k in self.vaos if k[1] == buffer.glo]:
            self.vaos.pop(key).release()

    def setup_vao(self, program):
        key = (program.glo, self.particle_vbo.glo)
        if key not in self.vaos:
            self.vaos[key] = self.ctx.vertex_array(program, [(self.particle_vbo, "3f 3f 1f 1f 3f 3f 3f", "in_pos",
                                                              "in_nrm", "in_layer", "in_rand", "in_gx", "in_gy",
                                                              "in_gz")])
        return self.vaos[key]

    def stroke_vao(self, program):
        key = (program.glo, self.records.glo)
        if key not in self.vaos:
            fmt = " ".join(["4f"] * len(_VARYINGS)) + "/i"
            self.vaos[key] = self.ctx.vertex_array(program, [(self.records, fmt, *_VARYINGS)])
        return self.vaos[key]

    def primitives_query(self):
        if self.query is None:
            self.query = self.ctx.query(primitives=True)
        return self.query


class Canvas:
    """The canvas strokes are painted on (output size: premultiplied colour over nothing,
    and the paint's height), the stroke program both painters draw with, and the last
    step: the strokes over the underpainting or the paper, their relief lit."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        eng = ctx.engine
        self.stroke_prog = ctx.program(ctx.shader_path(ctx.spec.shader or "particle_strokes.glsl"))
        self.relief = ctx.program(ctx.shader_path("relief.glsl"))
        self.upsample = None
        self.underpaint = None
        self.brush = eng.texture(("painterly-brush", 0), lambda: brush_texture(0))
        self.gpu = eng.shared("painterly.coherent", lambda: _GPU(eng.ctx))

    def clear(self, maps: dict, name: str = "painterly.canvas"):
        """A fresh canvas, nothing painted; returns its (colour, height) targets."""
        eng = self.ctx.engine
        colour = self.ctx.target(name, maps["size"], "rgba8")
        height = self.ctx.target(name + ".height", maps["size"], "r16f")
        fbo = eng.fbo((colour, height))
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        return colour, height

    def draw(self, maps: dict, settings: CoherentSettings, canvas, count: int, max_points: int,
             ortho: bool, clip: bool = True) -> None:
        """Draw the first ``count`` records of the shared buffer onto ``canvas`` (colour,
        height), in order, each with the brush and clipped to its surface."""
        import moderngl

        if count <= 0:
            return
        eng = self.ctx.engine
        ctx = eng.ctx
        size = maps["size"]
        fbo = eng.fbo(tuple(canvas), eng.depth_target(size))
        fbo.use()
        fbo.viewport = (0, 0, *size)
        self._clear_depth(fbo)
        maps["clip"].use(0)
        (maps["ids"] or maps["clip"]).use(1)
        self.brush.use(2)
        maps["ref"].use(3)
        cos_edge = math.cos(math.radians(min(max(settings.edge_angle, 0.0), 180.0)))
        set_uniforms(self.stroke_prog, {
            "u_ortho": 1.0 if ortho else 0.0, "u_size": (float(size[0]), float(size[1])), "u_count": float(count),
            "u_cos_edge": cos_edge, "u_clip": 0, "u_ids": 1, "u_brush": 2, "u_ref": 3, "u_ppu": float(maps["ppu"]),
            "u_bleed": float(settings.bleed * maps["scale"]), "u_bristles": float(settings.bristles),
            "u_dry": float(settings.dry), "u_clip_on": 1.0 if clip else 0.0,
            "u_ref_bias": float(maps.get("ref_bias", 0.0))})
        ctx.enable(moderngl.BLEND | moderngl.DEPTH_TEST)
        ctx.depth_func = ">"
        ctx.blend_func = (moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)
        try:
            verts = 2 * ((max_points + 1) * _SAMPLES + 1 + 2) if max_points > 1 else 6
            self.gpu.stroke_vao(self.stroke_prog).render(moderngl.TRIANGLE_STRIP, vertices=verts, instances=count)
        finally:
            ctx.depth_func = "<"
            ctx.blend_func = moderngl.DEFAULT_BLENDING
            ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)

    def finish(self, frame: Frame, maps: dict, settings: CoherentSettings, canvas, out, paper, transparent: bool,
               underpaint: bool = True):
        """The canvas over the underpainting (or the paper), its relief lit, to ``out`` (a
        target of ``frame.size``, straight alpha)."""
        eng = self.ctx.engine
        colour, height = canvas
        _, _, lods = layer_lods(settings, maps)
        # heights are relative to the brush: slopes scale with the brush's size in pixels
        relief = float(settings.relief) * 0.8 * maps["scale"]
        textures = {"canvas": colour, "u_height": height, "u_clip": maps["clip"], "u_ref": maps["ref"]}
        if maps["ids"] is not None:
            textures["u_ids"] = maps["ids"]
        cos_edge = math.cos(math.radians(min(max(settings.edge_angle, 0.0), 180.0)))
        factor = int(maps["factor"])
        # painted at the canvas size (the strokes' own resolution), then copied to the
        # output's blocks: the per-pixel work is not repeated factor**2 times
        painted = out if factor == 1 else self.ctx.target("painterly.painted", maps["size"], "rgba8")
        common = {**frame.uniforms, "u_lod": lods[0], "u_cos_edge": cos_edge, "u_ppu": float(maps["ppu"]),
                  "u_ref_bias": float(maps.get("ref_bias", 0.0))}
        w, h = maps["size"]
        under = self.ctx.target("painterly.under", ((w + 1) // 2, (h + 1) // 2), "rgba8")
        if underpaint:
            if self.underpaint is None:
                self.underpaint = self.ctx.program(self.ctx.shader_path("relief.glsl"), {"UNDERPAINT": 1})
            fbo = eng.fbo((under,))
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 0.0)      # the shader discards where it gathers nothing
            draw_fullscreen(eng, self.underpaint, fbo, under.size, common,
                            {k: v for k, v in textures.items() if k != "u_height"})
        textures["u_under"] = under
        # the paper as the shader writes it where there is neither paint nor
        # underpainting (it discards there)
        fbo = eng.fbo((painted,))
        fbo.use()
        fbo.clear(*(tuple(min(max(float(c), 0.0), 1.0) for c in paper[:3]) + (1.0,) if not transparent
                    else (0.0, 0.0, 0.0, 0.0)))
        draw_fullscreen(eng, self.relief, fbo, maps["size"],
                        {**frame.uniforms, "u_relief": relief, "u_gloss": 0.18 * min(float(settings.relief), 1.0),
                         "u_lod": lods[0], "u_underpaint": float(settings.underpaint) if underpaint else -1.0,
                         "u_paper": (*paper[:3], 0.0 if transparent else 1.0), "u_cos_edge": cos_edge,
                         "u_ppu": float(maps["ppu"]), "u_ref_bias": float(maps.get("ref_bias", 0.0))}, textures)
        if factor > 1:
            if self.upsample is None:
                self.upsample = self.ctx.program(self.ctx.shader_path("relief.glsl"), {"UPSAMPLE": 1})
            draw_fullscreen(eng, self.upsample, eng.fbo((out,)), frame.size, {"u_factor": factor},
                            {"u_painted": painted})
        return out

    def _clear_depth(self, fbo) -> None:
        """Clear the depth attachment only (the colour may hold paint already)."""
        import moderngl

        ctx = self.ctx.engine.ctx
        ctx.enable(moderngl.DEPTH_TEST)
        fbo.depth_mask = True
        fbo.color_mask = tuple((False, False, False, False) for _ in fbo.color_attachments)
        fbo.use()
        fbo.clear(depth=0.0)
        fbo.color_mask = tuple((True, True, True, True) for _ in fbo.color_attachments)
        fbo.use()                     # moderngl applies the masks when a framebuffer is bound
        ctx.disable(moderngl.DEPTH_TEST)


def layer_lods(settings: CoherentSettings, maps: dict):
    """Brush radii (canvas pixels) and their colour blur (mip levels), largest first."""
    radii = sorted((float(r) for r in settings.radii), reverse=True)[:MAX_LAYERS]
    r_px = [max(r * maps["scale"], 0.5) for r in radii]
    lods = [math.log2(max(settings.f_sigma * r / 0.4, 1.0)) for r in r_px]
    return radii, r_px, lods


class CoherentPainter:
    """Paints a frame from surface particles (see the module docs)."""

    def __init__(self, ctx, canvas: Canvas) -> None:
        self.ctx = ctx
        eng = ctx.engine
        self.setup = eng.program(ctx.shader_path("particles_setup.glsl"), dict(ctx.defines), varyings=_VARYINGS)
        self.canvas = canvas
        self.gpu = canvas.gpu
        self.strokes_drawn = 0      # the last frame's stroke count (tests, benchmarks)
        self.boost = 1.0            # the last frame's particle boost (see VISIBLE)

    @property
    def records(self):
        """The buffer holding the last frame's strokes (11 vec4 each, in paint order)."""
        return self.gpu.records

    def paint(self, frame: Frame, maps: dict, settings: CoherentSettings, out, paper, transparent: bool,
              seed: int):
        """Paint ``frame`` into ``out`` (a target of ``frame.size``, straight alpha) from
        ``maps`` (:meth:`PaintMaps.make`); returns ``out``."""
        import moderngl

        radii, r_px, lods = layer_lods(settings, maps)
        ppu = px_per_unit(frame.camera) / maps["scale"]      # size pixels per model unit
        args = (tuple(radii), settings.f_grid, settings.density, seed, settings.min_length, settings.max_length)
        particles = mesh_particles(frame.mesh, ppu, *args)
        gpu = self.gpu
        size = maps["size"]
        pad = MAX_LAYERS - len(radii)
        cos_edge = math.cos(math.radians(min(max(settings.edge_angle, 0.0), 180.0)))
        max_steps = min(MAX_POINTS - 1, int(settings.max_length))
        values = {
            **frame.uniforms,
            "u_size": (float(size[0]), float(size[1])),
            "u_radius": r_px + [1.0] * pad, "u_lod": lods + [0.0] * pad,
            "u_threshold": float(settings.threshold), "u_stop": float(settings.edge_stop),
            "u_fc": float(settings.f_curvature), "u_max_turn": math.radians(max(settings.max_turn, 0.0)),
            "u_min_steps": min(max_steps, int(settings.min_length)), "u_max_steps": max_steps,
            "u_opacity": float(settings.opacity), "u_jitter_hsv": tuple(settings.jitter_hsv),
            "u_jitter_rgb": tuple(settings.jitter_rgb), "u_cos_edge": cos_edge, "u_divide": float(settings.divide),
            "u_direction": 0 if settings.direction == "surface" else 1,
            "u_up_view": maps["up"], "u_side_view": maps["side"],
            "u_light_model": maps["light_model"], "u_up_model": maps["up_model"], "u_side_model": maps["side_model"],
            "u_ppu": float(maps["ppu"]), "u_ppu_ref": float(maps["ppu_ref"]),
            "u_ref_bias": float(maps.get("ref_bias", 0.0)),
        }
        set_uniforms(self.setup, {**values, "u_ref": 0, "u_field": 1, "u_clip": 2, "u_ids": 3})

        def grow(ps) -> int:
            """The strokes of particle set ``ps`` in this frame, into the records; their count."""
            gpu.bind(ps)
            maps["ref"].use(0)
            maps["field"].use(1)
            maps["clip"].use(2)
            (maps["ids"] or maps["clip"]).use(3)
            query = gpu.primitives_query()
            with query:
                gpu.setup_vao(self.setup).transform(gpu.records, mode=moderngl.POINTS, vertices=len(ps))
            return int(query.primitives)

        def boost() -> float:
            """How many times more particles the mesh needs so that as many strokes show
            as on a closed, mostly visible surface (see VISIBLE): measured on the first
            frame of a framing, then fixed, so the frames of a turn keep their set."""
            n = grow(particles)
            if n == 0 or particles.layer_counts[0] <= 0:
                return 1.0
            rec = np.frombuffer(gpu.records.read(n * _RECORD_BYTES), np.float32).reshape(n, RECORD_FLOATS)
            first = float(np.count_nonzero(np.isclose(rec[:, 40], r_px[0]))) / particles.layer_counts[0]
            if first >= 0.7 * VISIBLE:
                return 1.0
            b = min(MAX_BOOST, VISIBLE / max(first, 1e-3))
            return float(2.0 ** (round(2.0 * math.log2(b)) / 2.0))

        b = frame.mesh.derived(("painterly-visible", quantised_density(ppu), *args), boost)
        if b > 1.0:
            particles = mesh_particles(frame.mesh, ppu, radii, settings.f_grid, settings.density * b, seed,
                                       settings.min_length, settings.max_length)
        count = grow(particles)
        self.strokes_drawn = count
        self.boost = b
        canvas = self.canvas.clear(maps)
        self.canvas.draw(maps, settings, canvas, count, max_steps + 1, frame.camera.orthographic)
        return self.canvas.finish(frame, maps, settings, canvas, out, paper, transparent)


def settings_from(params: dict) -> CoherentSettings:
    """The GPU side's settings from the pass's resolved parameters."""
    p = params
    return CoherentSettings(
        radii=tuple(p["radii"]), threshold=float(p["threshold"]), f_sigma=float(p["f_sigma"]),
        f_grid=float(p["f_grid"]), f_curvature=float(p["f_curvature"]), min_length=int(p["min_length"]),
        max_length=int(p["max_length"]), opacity=float(p["opacity"]),
        jitter_hsv=(float(p["jitter_hue"]), float(p["jitter_saturation"]), float(p["jitter_value"])),
        jitter_rgb=(float(p["jitter_r"]), float(p["jitter_g"]), float(p["jitter_b"])),
        max_turn=float(p["max_turn"]), edge_stop=float(p["edge_stop"]),
        edge_angle=float(p["edge_angle"]), bleed=float(p["bleed"]), density=float(p["density"]),
        underpaint=float(p["underpaint"]), direction=str(p["direction"]), fill=float(p["fill"]),
        warmth=float(p["warmth"]), crevice=float(p["crevice"]), highlight=float(p["highlight"]),
        bristles=float(p["bristles"]), dry=float(p["dry"]), relief=float(p["relief"]),
        divide=float(p.get("divide", 0.0)),
    )


__all__ = ["Canvas", "CoherentPainter", "CoherentSettings", "PaintMaps", "settings_from", "px_per_unit",
           "MAX_POINTS", "PAINT_REFERENCE", "RECORD_FLOATS"]
