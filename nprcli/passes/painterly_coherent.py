"""The painterly pass's coherent painter: strokes anchored to the surface (after Meier
1996, "Painterly rendering for animation"), entirely on the GPU (docs/painterly.md,
"Coherent mode").

Per mesh (cached): seeded particles on the surface, one set per brush layer
(:mod:`nprcli.painterly.particles`).  Per frame, with no per-stroke work on the CPU:
the reference style is rendered into a texture and given premultiplied mip levels;
a transform-feedback pass (``particles_setup.glsl``) projects every particle,
keeps the visible ones and traces each one's stroke in the reference (colour,
direction, length) -- a geometry shader drops the rest, so the GPU writes only the
strokes of this frame; the canvas gets an underpainting and then every stroke as an
instanced ribbon (``particle_strokes.glsl``), in the particles' fixed order, each
clipped to its own surface.  Consecutive frames of a turn differ by the motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..config import size_scale
from ..core.frame import Frame, draw_fullscreen, set_uniforms
from ..painterly.particles import ParticleSet, mesh_particles

#: the stroke record the setup pass writes (13 vec4 per stroke)
_VARYINGS = ("s_p0", "s_p1", "s_p2", "s_p3", "s_p4", "s_p5", "s_p6", "s_p7", "s_p8",
             "s_color", "s_misc", "s_geo", "s_nrm")
_RECORD_BYTES = len(_VARYINGS) * 16
#: most control points a stroke has (8 steps each way from its particle)
MAX_POINTS = 17
MAX_LAYERS = 4
_SAMPLES = 2          # ribbon samples per spline segment (SAMPLES in particle_strokes.glsl)


@dataclass
class CoherentSettings:
    """The painterly parameters the coherent painter reads (sizes in size pixels)."""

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
    flat_gradient: float
    max_turn: float          # degrees per step
    edge_stop: float
    edge_angle: float        # degrees
    bleed: float             # size pixels
    density: float
    underpaint: float


def px_per_unit(camera) -> float:
    """Output pixels per model unit at the model's centre for ``camera``."""
    d, half = camera._fit()
    if camera.orthographic:
        return camera.height / (2.0 * half)
    return camera.height / (2.0 * d * math.tan(math.radians(camera.fov) / 2.0))


class _GPU:
    """The coherent painter's GL objects, one set per engine (``Engine.shared``), so
    pipelines made and dropped in a batch do not each hold their own: the particles of
    the last set bound, the stroke records (grown, never shrunk), the reference's mip
    texture, the primitives query, and vertex arrays by (program, buffer)."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        self.particles: ParticleSet | None = None
        self.particle_vbo = None
        self.records = None
        self.records_bytes = 0
        self.ref_tex = None
        self.ref_fbo = None
        self.query = None
        self.vaos: dict = {}

    def bind(self, particles: ParticleSet) -> None:
        """Upload ``particles`` (if not the last set) and make room for their records."""
        if particles is self.particles:
            return
        ctx = self.ctx
        need = max(1, len(particles)) * _RECORD_BYTES
        if self.records is None or need > self.records_bytes:
            self._drop_vaos(self.records)
            if self.records is not None:
                self.records.release()
            self.records_bytes = need
            self.records = ctx.buffer(reserve=need)
        self._drop_vaos(self.particle_vbo)
        if self.particle_vbo is not None:
            self.particle_vbo.release()
        self.particle_vbo = ctx.buffer(particles.data.astype("f4").tobytes())
        self.particles = particles

    def _drop_vaos(self, buffer) -> None:
        if buffer is None:
            return
        for key in [k for k in self.vaos if k[1] == buffer.glo]:
            self.vaos.pop(key).release()

    def setup_vao(self, program):
        key = (program.glo, self.particle_vbo.glo)
        if key not in self.vaos:
            self.vaos[key] = self.ctx.vertex_array(program, [(self.particle_vbo, "3f 3f 1f 1f", "in_pos", "in_nrm",
                                                              "in_layer", "in_rand")])
        return self.vaos[key]

    def stroke_vao(self, program):
        key = (program.glo, self.records.glo)
        if key not in self.vaos:
            fmt = " ".join(["4f"] * len(_VARYINGS)) + "/i"
            self.vaos[key] = self.ctx.vertex_array(program, [(self.records, fmt, *_VARYINGS)])
        return self.vaos[key]

    def reference_texture(self, size):
        """A half-float RGBA texture of ``size`` with a mip chain, and its framebuffer."""
        import moderngl

        if self.ref_tex is None or self.ref_tex.size != tuple(size):
            if self.ref_tex is not None:
                self.ref_fbo.release()
                self.ref_tex.release()
            self.ref_tex = self.ctx.texture(tuple(size), 4, dtype="f2")
            self.ref_tex.build_mipmaps()
            self.ref_tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            self.ref_tex.repeat_x = self.ref_tex.repeat_y = False
            self.ref_fbo = self.ctx.framebuffer(color_attachments=[self.ref_tex])
        return self.ref_tex, self.ref_fbo

    def primitives_query(self):
        if self.query is None:
            self.query = self.ctx.query(primitives=True)
        return self.query


class CoherentPainter:
    """Paints a frame from surface particles (see the module docs)."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        eng = ctx.engine
        self.setup = eng.program(ctx.shader_path("particles_setup.glsl"), dict(ctx.defines), varyings=_VARYINGS)
        self.stroke_prog = ctx.program(ctx.shader_path("particle_strokes.glsl"))
        self.premultiply = ctx.program(ctx.shader_path("premultiply.glsl"))
        self.underpaint = ctx.program(ctx.shader_path("underpaint.glsl"))
        self.upsample = ctx.program(ctx.shader_path("upsample.glsl"))
        self.clipmap = ctx.program(ctx.shader_path("clipmap.glsl"))
        self.gpu = eng.shared("painterly.coherent", lambda: _GPU(eng.ctx))
        self.strokes_drawn = 0      # the last frame's stroke count (tests, benchmarks)

    @property
    def records(self):
        """The buffer holding the last frame's strokes (13 vec4 each, in paint order)."""
        return self.gpu.records

    # -- a frame --------------------------------------------------------------------
    def paint(self, frame: Frame, reference, settings: CoherentSettings, out, paper, transparent: bool,
              seed: int):
        """Paint ``frame`` into ``out`` (a target of ``frame.size``, straight alpha) from
        ``reference`` (the reference style's ``out`` texture, straight alpha); returns
        ``out``."""
        import moderngl

        eng = self.ctx.engine
        ctx = eng.ctx
        cfg = self.ctx.config
        scale = size_scale(cfg.render, frame.camera.height)
        out_px = scale                                      # output pixels per size pixel
        radii = sorted((float(r) for r in settings.radii), reverse=True)[:MAX_LAYERS]
        ppu = px_per_unit(frame.camera) / scale              # size pixels per model unit
        particles = mesh_particles(frame.mesh, ppu, radii, settings.f_grid, settings.density, seed,
                                   settings.min_length, settings.max_length)
        gpu = self.gpu
        gpu.bind(particles)

        # the reference, premultiplied, with mip levels
        ref_size = reference.size
        ref_tex, ref_fbo = gpu.reference_texture(ref_size)
        draw_fullscreen(eng, self.premultiply, ref_fbo, ref_size, {}, {"u_src": reference})
        ref_tex.build_mipmaps()

        # the canvas: the output size (strokes antialias themselves), premultiplied
        size = frame.out_size
        factor = int(round(frame.size[1] / size[1]))         # internal pixels per canvas pixel
        gscale = float(factor)                               # G-buffer pixels per canvas pixel
        ref_px = size[1] / ref_size[1]                       # canvas pixels per reference texel
        r_px = [max(r * out_px, 0.5) for r in radii]
        lods = [math.log2(max(settings.f_sigma * r / ref_px / 0.4, 1.0)) for r in r_px]
        pad = MAX_LAYERS - len(radii)
        gnormal = frame.targets["gbuffer.normal"]
        if factor != 1:              # the surface at the canvas size, for the clip tests
            clip = self.ctx.target("painterly.clip", size, "rgba16f")
            draw_fullscreen(eng, self.clipmap, eng.fbo((clip,)), size, {"u_factor": factor},
                            {"gbuffer_normal": gnormal})
            gnormal, gscale = clip, 1.0
        cos_edge = math.cos(math.radians(min(max(settings.edge_angle, 0.0), 180.0)))
        half_max = min(8, math.ceil(settings.max_length / 2))
        fsize = (float(size[0]), float(size[1]))
        values = {
            **frame.uniforms,
            "u_size": fsize, "u_gscale": float(gscale),
            "u_radius": r_px + [1.0] * pad, "u_lod": lods + [0.0] * pad,
            "u_ref_px": float(ref_px), "u_threshold": float(settings.threshold), "u_stop": float(settings.edge_stop),
            "u_fc": float(settings.f_curvature), "u_max_turn": math.radians(max(settings.max_turn, 0.0)),
            "u_flat": float(settings.flat_gradient), "u_eps": 1.0e-3,
            "u_min_half": min(half_max, math.ceil(settings.min_length / 2)), "u_max_half": half_max,
            "u_opacity": float(settings.opacity), "u_jitter_hsv": tuple(settings.jitter_hsv),
            "u_jitter_rgb": tuple(settings.jitter_rgb), "u_cos_edge": cos_edge,
            # a stroke the underpainting already shows changes no pixel: not drawn
            "u_skip_flat": 1 if settings.underpaint >= 1.0 else 0,
        }
        ref_tex.use(0)
        gnormal.use(1)
        set_uniforms(self.setup, {**values, "u_ref": 0, "gbuffer_normal": 1})
        query = gpu.primitives_query()
        with query:
            gpu.setup_vao(self.setup).transform(gpu.records, mode=moderngl.POINTS, vertices=len(particles))
        count = int(query.primitives)
        self.strokes_drawn = count

        # underpainting, then the strokes in paint order
        canvas = self.ctx.target("painterly.canvas", size, "rgba8")
        paper_rgba = (*paper[:3], 0.0 if transparent else 1.0)
        draw_fullscreen(eng, self.underpaint, eng.fbo((canvas,)), size,
                        {"u_size": fsize, "u_gscale": float(gscale), "u_lod": lods[0],
                         "u_underpaint": float(settings.underpaint), "u_paper": paper_rgba},
                        {"gbuffer_normal": gnormal, "u_ref": ref_tex})
        if count:
            # the depth buffer of this size (the reference's, done with) holds the strokes' order
            fbo = eng.fbo((canvas,), eng.depth_target(size))
            self._clear_depth(fbo)
            fbo.viewport = (0, 0, *size)
            gnormal.use(0)
            ref_tex.use(1)
            set_uniforms(self.stroke_prog, {"u_size": fsize, "u_gscale": float(gscale), "u_count": float(count),
                                            "u_cos_edge": cos_edge, "gbuffer_normal": 0, "u_ref": 1,
                                            "u_bleed": float(settings.bleed * out_px)})
            ctx.enable(moderngl.BLEND | moderngl.DEPTH_TEST)
            ctx.depth_func = ">"
            ctx.blend_func = (moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)
            try:
                verts = 2 * ((MAX_POINTS + 1) * _SAMPLES + 1 + 2) if settings.max_length > 0 else 6
                gpu.stroke_vao(self.stroke_prog).render(moderngl.TRIANGLE_STRIP, vertices=verts, instances=count)
            finally:
                ctx.depth_func = "<"
                ctx.blend_func = moderngl.DEFAULT_BLENDING
                ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)
        # to the supersampled output, straight alpha
        draw_fullscreen(eng, self.upsample, eng.fbo((out,)), frame.size, {"u_factor": factor},
                        {"canvas": canvas})
        return out

    def _clear_depth(self, fbo) -> None:
        """Clear the depth attachment only (the colour holds the underpainting)."""
        import moderngl

        ctx = self.ctx.engine.ctx
        ctx.enable(moderngl.DEPTH_TEST)
        fbo.depth_mask = True
        fbo.color_mask = (False, False, False, False)
        fbo.use()
        fbo.clear(depth=0.0)
        fbo.color_mask = (True, True, True, True)
        fbo.use()                     # moderngl applies the masks when a framebuffer is bound
        ctx.disable(moderngl.DEPTH_TEST)


def settings_from(params: dict) -> CoherentSettings:
    """The coherent painter's settings from the pass's resolved parameters."""
    p = params
    return CoherentSettings(
        radii=tuple(p["radii"]), threshold=float(p["threshold"]), f_sigma=float(p["f_sigma"]),
        f_grid=float(p["f_grid"]), f_curvature=float(p["f_curvature"]), min_length=int(p["min_length"]),
        max_length=int(p["max_length"]), opacity=float(p["opacity"]),
        jitter_hsv=(float(p["jitter_hue"]), float(p["jitter_saturation"]), float(p["jitter_value"])),
        jitter_rgb=(float(p["jitter_r"]), float(p["jitter_g"]), float(p["jitter_b"])),
        flat_gradient=float(p["flat_gradient"]), max_turn=float(p["max_turn"]), edge_stop=float(p["edge_stop"]),
        edge_angle=float(p["edge_angle"]), bleed=float(p["bleed"]), density=float(p["density"]),
        underpaint=float(p["underpaint"]),
    )


__all__ = ["CoherentPainter", "CoherentSettings", "settings_from", "px_per_unit", "MAX_POINTS"]
