"""The ``painterly`` pass kind: Hertzmann 1998 over a rendered reference image, with
strokes anchored to the surface for sequences (docs/painterly.md).

Per frame the reference style (``toon`` by default, its outline off) is rendered with
the same camera by a nested pipeline.  Two painters:

* *coherent* (:mod:`.painterly_coherent`, the default for the frames of a turn):
  surface particles projected and traced on the GPU, so consecutive frames differ by
  the motion only;
* *planner* (single views): :func:`nprcli.painterly.plan_strokes` plans the layers on
  the CPU, largest brush first, and between layers the canvas is painted on the GPU at
  output size and read back, so the next layer's error test sees the paint; then every
  stroke is painted again at the supersampled size into ``out``.  Strokes become
  ribbons of quads with mitred joints and round caps, drawn in paint order; a
  per-stroke depth with a GREATER test keeps a stroke from blending twice where its
  ribbon folds.

Either way strokes paint only on the object (unless ``bleed``), and the outline is
the pipeline's, drawn over the painting.
"""

from __future__ import annotations

import numpy as np

from ..config import REFERENCE_HEIGHT, Config, Layer, merge_layers, param
from ..core.frame import Frame, draw_fullscreen, set_uniforms
from ..core.passkind import PassContext, PassKind, PassSpec
from ..errors import StyleError
from ..painterly import PainterlyParams, default_spacing, plan_strokes, spline_samples
from .painterly_coherent import CoherentPainter, settings_from

_VERTEX = np.dtype([("pos", "f4", 2), ("off", "f4", 2), ("radius", "f4"), ("color", "f4", 4), ("depth", "f4")])



def _schema() -> dict:
    return {
        "reference": param("str", "toon", "style whose rendering is painted (any non-painterly style: toon, "
                           "shaded, gooch, ...)"),
        "radii": param("floats", [16.0, 8.0, 4.0], "brush radii R1 > ... > Rn in pixels (at a 1024-px image "
                       "height, see render.pixel_sizes); the coherent painter uses the first four", (0.5, 256.0)),
        "threshold": param("float", 100.0, "T: mean colour error (0..255 scale) of a grid cell above which a "
                           "stroke starts", (0.0, 1000.0)),
        "f_sigma": param("float", 0.5, "blur of the reference per layer: sigma = f_sigma * R", (0.0, 8.0)),
        "f_grid": param("float", 1.0, "grid step of stroke starts: f_grid * R", (0.1, 8.0)),
        "f_curvature": param("float", 1.0, "curvature filter: 1 follows the gradient freely, lower values "
                             "straighten strokes", (0.0, 1.0)),
        "min_length": param("int", 4, "minimum stroke length in steps of R", (0, 64)),
        "max_length": param("int", 16, "maximum stroke length in steps of R (0 = dabs)", (0, 64)),
        "opacity": param("float", 1.0, "paint opacity a", (0.01, 1.0)),
        "jitter_hue": param("float", 0.0, "random hue offset per stroke", (0.0, 2.0)),
        "jitter_saturation": param("float", 0.0, "random saturation offset per stroke", (0.0, 2.0)),
        "jitter_value": param("float", 0.0, "random value (brightness) offset per stroke", (0.0, 2.0)),
        "jitter_r": param("float", 0.0, "random red offset per stroke", (0.0, 2.0)),
        "jitter_g": param("float", 0.0, "random green offset per stroke", (0.0, 2.0)),
        "jitter_b": param("float", 0.0, "random blue offset per stroke", (0.0, 2.0)),
        "flat_gradient": param("float", 4.0, "in flat areas (toon bands) steer by the gradient at sigma = k*R so "
                               "strokes follow nearby forms (0 = as the paper: dabs there)", (0.0, 32.0)),
        "max_turn": param("float", 30.0, "most a stroke turns per step of one radius, degrees (limits curvature: "
                          "no spirals)", (0.0, 180.0)),
        "mode": param("choice", "auto", "coherent: strokes anchored to the surface (particles, Meier 1996), frames "
                      "of a turn differ by the motion; planner: Hertzmann's per-frame planner; auto: coherent for "
                      "the frames of a turn (turntables, batch views), planner for single views",
                      choices=("auto", "coherent", "planner")),
        "bleed": param("float", 0.0, "pixels (at a 1024-px height) strokes may paint beyond the object's "
                       "silhouette (0 = none)", (0.0, 64.0)),
        "edge_angle": param("float", 60.0, "coherent: a stroke paints only on faces turned less than this from "
                            "its own, degrees (keeps creases; 180 = off)", (0.0, 180.0)),
        "edge_stop": param("float", 60.0, "coherent: a stroke ends where the reference departs from its colour "
                           "by more than this (0..255 scale)", (0.0, 1000.0)),
        "density": param("float", 1.0, "coherent: how many surface particles (strokes) per layer: 1 covers "
                         "the surface about 4 / sqrt(f_grid) times", (0.05, 8.0)),
        "underpaint": param("float", 1.0, "coherent: the canvas under the strokes, from paper (0) to the "
                            "reference blurred at the largest brush (1)", (0.0, 1.0)),
    }

#: parameters the CPU planner does not read
_COHERENT_ONLY = ("reference", "mode", "bleed", "edge_angle", "edge_stop", "density", "underpaint")


def stroke_geometry(strokes, scale: float = 1.0) -> np.ndarray:
    """Triangles (as a flat vertex array) for every stroke, in paint order."""
    n = len(strokes)
    if n == 0:
        return np.zeros(0, _VERTEX)
    samples, sid = spline_samples(strokes.points, strokes.counts, default_spacing(strokes.radius))
    samples = samples.astype(np.float64) * scale
    radius = strokes.radius.astype(np.float64) * scale
    # per-sample tangents from neighbours in the same stroke
    first = np.r_[True, sid[1:] != sid[:-1]]
    last = np.r_[sid[1:] != sid[:-1], True]
    prev = np.where(first, np.arange(len(sid)), np.arange(len(sid)) - 1)
    nxt = np.where(last, np.arange(len(sid)), np.arange(len(sid)) + 1)
    tang = samples[nxt] - samples[prev]
    tl = np.linalg.norm(tang, axis=1)
    tang = np.where(tl[:, None] > 1e-9, tang / np.maximum(tl, 1e-9)[:, None], np.array([1.0, 0.0]))
    normal = np.stack([-tang[:, 1], tang[:, 0]], axis=1)
    r = radius[sid]
    half = r + 1.0                                    # ribbon half-width incl. the AA fringe
    depth = (np.arange(n, dtype=np.float64) + 1.0) / (n + 1.0)
    col = strokes.color.astype(np.float32)

    # ribbon quads between consecutive samples of one stroke
    seg = np.nonzero(~last)[0]                        # sample i -> i+1
    a, b = seg, seg + 1
    pa_l, pa_r = samples[a] + normal[a] * half[a, None], samples[a] - normal[a] * half[a, None]
    pb_l, pb_r = samples[b] + normal[b] * half[b, None], samples[b] - normal[b] * half[b, None]
    quad_pos = np.stack([pa_l, pa_r, pb_l, pb_r], axis=1)                          # (Q,4,2)
    side = np.stack([half[a], -half[a], half[b], -half[b]], axis=1)
    quad_off = np.stack([side, np.zeros_like(side)], axis=2)
    quad_sid = sid[a]

    # round caps beyond both ends: a square of side 2*half, off = (lateral, along)
    ends = np.concatenate([np.nonzero(first)[0], np.nonzero(last)[0]])
    dirs = np.concatenate([-tang[first], tang[last]])
    nrm = np.stack([-dirs[:, 1], dirs[:, 0]], axis=1)
    c = samples[ends]
    h = half[ends, None]
    cap_pos = np.stack([c + nrm * h, c - nrm * h, c + nrm * h + dirs * h, c - nrm * h + dirs * h], axis=1)
    hh = half[ends]
    cap_off = np.stack([np.stack([hh, np.zeros_like(hh)], 1), np.stack([-hh, np.zeros_like(hh)], 1),
                        np.stack([hh, hh], 1), np.stack([-hh, hh], 1)], axis=1)
    cap_sid = sid[ends]

    pos = np.concatenate([quad_pos, cap_pos])
    off = np.concatenate([quad_off, cap_off])
    qs = np.concatenate([quad_sid, cap_sid])
    order = np.argsort(qs, kind="stable")              # paint order: stroke by stroke
    pos, off, qs = pos[order], off[order], qs[order]
    tri = np.array([0, 1, 2, 2, 1, 3])
    v = np.zeros(len(qs) * 6, _VERTEX)
    v["pos"] = pos[:, tri].reshape(-1, 2)
    v["off"] = off[:, tri].reshape(-1, 2)
    v["radius"] = np.repeat(radius[qs], 6)
    v["color"] = np.repeat(col[qs], 6, axis=0)
    v["depth"] = np.repeat(depth[qs], 6)
    return v


class StrokePainter:
    """Paints stroke batches into a target on the GPU (blending as the CPU painter)."""

    def __init__(self, engine, program) -> None:
        self.engine = engine
        self.program = program
        self.buffer = None
        self.vao = None
        self.capacity = 0

    def _upload(self, verts: np.ndarray):
        ctx = self.engine.ctx
        data = verts.tobytes()
        if self.buffer is None or len(data) > self.capacity:
            if self.buffer is not None:
                self.vao.release()
                self.buffer.release()
            self.capacity = max(len(data), 1 << 16) * 2
            self.buffer = ctx.buffer(reserve=self.capacity, dynamic=True)
            self.vao = ctx.vertex_array(self.program, [(self.buffer, "2f 2f 1f 4f 1f", "in_pos", "in_off",
                                                        "in_radius", "in_color", "in_depth")])
        self.buffer.orphan(self.capacity)
        self.buffer.write(data)

    def paint(self, fbo, size, verts: np.ndarray, clear=None, clip=None) -> None:
        """Paint ``verts`` over what ``fbo`` holds (or over ``clear``, colour and depth).
        ``clip``: ``{"gbuffer_normal": texture, "u_bleed": pixels of that texture}``, strokes
        paint only where that G-buffer (of any size: scaled to ``size``) covers the
        object, or within ``u_bleed`` of it."""
        import moderngl

        ctx = self.engine.ctx
        fbo.use()
        fbo.viewport = (0, 0, *size)
        if clear is not None:
            fbo.clear(*clear, depth=0.0)
        if len(verts) == 0:
            return
        self._upload(verts)
        values = {"u_target": (float(size[0]), float(size[1])), "u_clip": 0}
        if clip is not None:
            g = clip["gbuffer_normal"]
            g.use(0)
            values.update(u_clip=1, gbuffer_normal=0, u_gscale=g.size[1] / float(size[1]),
                          u_bleed=float(clip["u_bleed"]))
        set_uniforms(self.program, values)
        ctx.enable(moderngl.BLEND | moderngl.DEPTH_TEST)
        ctx.depth_func = ">"
        ctx.blend_func = (moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)
        try:
            self.vao.render(moderngl.TRIANGLES, vertices=len(verts))
        finally:
            ctx.depth_func = "<"
            ctx.blend_func = moderngl.DEFAULT_BLENDING
            ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)


def _reference_config(config: Config, style) -> Config:
    layers = [Layer(f"style {style.name!r} defaults", style.defaults),
              Layer("painterly frame", {"camera": dict(config.camera), "light": dict(config.light),
                                        "render": dict(config.render)})]
    ref = merge_layers(style.name, style.params, layers)
    ref.render["background"] = "transparent"     # the object's colours and its mask
    ref.render["ssaa"] = 1                       # only sampled through blurs
    ref.outline["enabled"] = False               # the painting's own outline is drawn over it
    return ref


class PainterlyPass(PassKind):
    """Painting over the rendering of a reference style: Hertzmann's planner for single
    views, surface-anchored strokes for the frames of a turn (the ``mode`` parameter).

    Spec: ``shader`` (the planner's stroke program, default ``strokes.glsl`` of the
    style); the style's folder also holds ``unpremultiply.glsl`` and the coherent
    painter's shaders.
    """

    @classmethod
    def param_schema(cls, spec: PassSpec) -> dict:
        return _schema()

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx)
        ref_name = ctx.params["reference"]
        if ref_name == ctx.style_name:
            raise ctx.error("a painterly style cannot use itself as its reference",
                            "params.reference: name another style, e.g. toon or shaded")
        try:
            ref_style = ctx.lookup_style(ref_name)
        except StyleError as exc:        # name the parameter, not --style
            raise StyleError(exc.what, f"params.reference of style {ctx.style_name!r}", exc.hint) from None
        if any(p.kind == "painterly" for p in ref_style.passes):
            raise ctx.error(f"reference style {ref_name!r} is itself painterly",
                            "params.reference: use a non-painterly reference such as toon or shaded")
        self.reference = ctx.nested(ref_style, _reference_config(ctx.config, ref_style))
        self.program = ctx.program(ctx.shader_path(ctx.spec.shader or "strokes.glsl"))
        self.unpremultiply = ctx.program(ctx.shader_path("unpremultiply.glsl"))
        self.painter = StrokePainter(ctx.engine, self.program)
        self.coherent = CoherentPainter(ctx)
        self.strokes = None      # the planner's last strokes (tests, metadata)
        self.last_mode = None    # the painter of the last frame: "coherent" or "planner"

    def needs(self) -> set[str]:
        return {"gbuffer.normal"}

    def _params(self, seed: int, background) -> PainterlyParams:
        p = self.ctx.params
        kw = {name: p[name] for name in _schema() if name not in _COHERENT_ONLY}
        kw["radii"] = tuple(kw["radii"])
        kw["min_length"], kw["max_length"] = int(kw["min_length"]), int(kw["max_length"])
        kw["seed"] = seed
        kw["background"] = tuple(float(c) for c in background[:3])
        # sizes are pixels at a 1024-px height, or output pixels (render.pixel_sizes)
        absolute = self.ctx.config.render.get("pixel_sizes") == "absolute"
        kw["reference_height"] = None if absolute else float(REFERENCE_HEIGHT)
        return PainterlyParams(**kw).validated(f"style {self.ctx.style_name!r}")

    def _mode(self, frame: Frame) -> str:
        mode = self.ctx.params["mode"]
        if mode == "auto":
            mode = "coherent" if frame.camera.fit == "turn" else "planner"
        return mode

    def run(self, frame: Frame) -> None:
        ctx = self.ctx
        bg = ctx.config.render["background"]
        transparent = bg == "transparent"
        paper = (1.0, 1.0, 1.0, 1.0) if transparent else tuple(bg)
        seed = int(ctx.config.render["seed"])
        self.last_mode = self._mode(frame)
        if self.last_mode == "coherent":
            ref = self.reference.render_targets(frame.mesh, frame.camera, frame.index).targets["out"]
            out = ctx.output_target(frame.size)
            frame.targets[self.output] = self.coherent.paint(frame, ref, settings_from(ctx.params), out, paper,
                                                             transparent, seed)
            return
        self._run_planner(frame, paper, transparent, seed)

    def _run_planner(self, frame: Frame, paper, transparent: bool, seed: int) -> None:
        ctx = self.ctx
        eng = ctx.engine
        cam = frame.camera
        w, h = cam.width, cam.height
        ref = self.reference.render(frame.mesh, cam, 0)      # (h, w, 4) uint8, top row first
        rgb = ref[..., :3].astype(np.float32) / 255.0
        mask = ref[..., 3].astype(np.float32) / 255.0
        params = self._params(seed, paper)
        # strokes paint only on the object: the G-buffer's coverage, at the canvas size
        # for the layers (a copy, read in order) and at its own for the final painting
        bleed = float(ctx.params["bleed"]) * frame.px
        gnormal = frame.targets["gbuffer.normal"]
        clip = {"gbuffer_normal": gnormal, "u_bleed": bleed}
        clip_small = clip
        if frame.ssaa > 1:
            small = ctx.target("painterly.clip", (w, h), "rgba16f")
            draw_fullscreen(eng, self.coherent.clipmap, eng.fbo((small,)), (w, h), {"u_factor": frame.ssaa},
                            {"gbuffer_normal": gnormal})
            clip_small = {"gbuffer_normal": small, "u_bleed": bleed / frame.ssaa}

        # planning canvas at output size, painted on the GPU between layers
        canvas_tex = eng.target(f"{ctx.prefix}:painterly.canvas", (w, h), "rgba8")
        zbuf = eng.depth_target((w, h))
        canvas_fbo = eng.fbo((canvas_tex,), zbuf)
        canvas_fbo.use()
        canvas_fbo.clear(*paper[:3], 0.0, depth=0.0)
        buf = bytearray(w * h * 4)

        def gpu_painter(canvas, batch):
            self.painter.paint(canvas_fbo, (w, h), stroke_geometry(batch, 1.0), clip=clip_small)
            canvas_fbo.read_into(buf, components=4, alignment=1)
            img = np.frombuffer(buf, np.uint8).reshape(h, w, 4)[::-1]
            return img.astype(np.float32) / 255.0

        strokes = plan_strokes(rgb, params, mask=mask, painter=gpu_painter)
        self.strokes = strokes

        # the final painting at the supersampled size
        size = frame.size
        out = ctx.output_target(size)
        ss_z = eng.depth_target(size)
        fbo = eng.fbo((out,), ss_z)
        self.painter.paint(fbo, size, stroke_geometry(strokes, float(frame.ssaa)),
                           clear=(*paper[:3], 0.0 if transparent else 1.0), clip=clip)
        if transparent:
            straight = eng.target(f"{ctx.prefix}:painterly.straight", size, "rgba8")
            draw_fullscreen(eng, self.unpremultiply, eng.fbo((straight,)), size, {}, {"canvas": out})
            out = straight
        frame.targets[self.output] = out
