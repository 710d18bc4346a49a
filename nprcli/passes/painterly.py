"""The ``painterly`` pass kind: painting over a reference image of the frame, after
Hertzmann 1998, with strokes anchored to the surface after Meier 1996
(docs/painterly.md).

Per frame the pass makes its maps from the G-buffer (:class:`.painterly_coherent.PaintMaps`):
the built-in reference (``reference = "paint"``: the material colour with the light's
value, warm light and cool shadow, crevices darkened) or another style's rendering by a
nested pipeline (its outline off), and the field the strokes follow.  Two painters:

* *coherent* (the default): strokes grown from particles fixed on the surface, on the
  GPU (:class:`.painterly_coherent.CoherentPainter`), so consecutive frames of a turn,
  or single views at successive azimuths, differ by the motion only;
* *planner*: :func:`nprcli.painterly.plan_strokes` plans the layers on the CPU, largest
  brush first, and between layers the canvas is painted on the GPU and read back, so
  the next layer's error test sees the paint (Hertzmann's algorithm as published; a new
  painting in every view).

Both draw their strokes with the same brush (:class:`.painterly_coherent.Canvas`):
tapered, textured, with paint relief, clipped to their own part of the surface; the
outline is the pipeline's, drawn over the painting.
"""

from __future__ import annotations

import numpy as np

from ..config import REFERENCE_HEIGHT, Config, Layer, merge_layers, param
from ..core.frame import Frame
from ..core.passkind import PassContext, PassKind, PassSpec
from ..errors import StyleError
from ..painterly import PainterlyParams, plan_strokes
from .painterly_coherent import (
    MAX_POINTS,
    PAINT_REFERENCE,
    RECORD_FLOATS,
    Canvas,
    CoherentPainter,
    PaintMaps,
    settings_from,
)


def _schema() -> dict:
    return {
        "reference": param("str", PAINT_REFERENCE, "what is painted: \"paint\" (built in: the material colour with "
                           "the light's value, warm light, cool shadow, darker crevices) or the name of a "
                           "non-painterly style whose rendering is painted (toon, shaded, gooch, ...)"),
        "radii": param("floats", [16.0, 8.0, 4.0], "brush radii R1 > ... > Rn in pixels (at a 1024-px image "
                       "height, see render.pixel_sizes); the coherent painter uses the first four", (0.5, 256.0)),
        "threshold": param("float", 100.0, "T: colour error (0..255 scale) above which a finer brush paints "
                           "(planner: a grid cell's mean error; coherent: the reference's change between the "
                           "brushes' blurs, strokes fading in from T/2 to 3T/2)", (0.0, 1000.0)),
        "f_sigma": param("float", 0.5, "blur of the reference per layer: sigma = f_sigma * R", (0.0, 8.0)),
        "f_grid": param("float", 1.0, "spacing of stroke starts: f_grid * R (coherent: the particles' density "
                        "goes as 1 / sqrt(f_grid))", (0.1, 8.0)),
        "f_curvature": param("float", 1.0, "curvature filter: 1 follows the field freely, lower values "
                             "straighten strokes", (0.0, 1.0)),
        "min_length": param("int", 4, "shortest stroke, in steps of R (coherent: each stroke's length is fixed "
                            "between min and max; planner: the paper's rule)", (0, 16)),
        "max_length": param("int", 16, "longest stroke in steps of R (0 = dabs)", (0, 16)),
        "opacity": param("float", 1.0, "paint opacity a", (0.01, 1.0)),
        "jitter_hue": param("float", 0.02, "random hue offset per stroke", (0.0, 2.0)),
        "jitter_saturation": param("float", 0.1, "random saturation offset per stroke", (0.0, 2.0)),
        "jitter_value": param("float", 0.1, "random value (brightness) offset per stroke", (0.0, 2.0)),
        "jitter_r": param("float", 0.0, "random red offset per stroke", (0.0, 2.0)),
        "jitter_g": param("float", 0.0, "random green offset per stroke", (0.0, 2.0)),
        "jitter_b": param("float", 0.0, "random blue offset per stroke", (0.0, 2.0)),
        "flat_gradient": param("float", 4.0, "planner: in flat areas steer by the gradient at sigma = k*R so "
                               "strokes follow nearby forms (0 = as the paper: dabs there)", (0.0, 32.0)),
        "max_turn": param("float", 30.0, "most a stroke turns per step of one radius, degrees (limits curvature: "
                          "no spirals)", (0.0, 180.0)),
        "mode": param("choice", "coherent", "coherent: strokes anchored to the surface (particles, Meier 1996): "
                      "frames of a turn, and single views at successive azimuths, differ by the motion; planner: "
                      "Hertzmann's per-view planner on the CPU, a new painting in every view; auto: the planner "
                      "for single views, coherent for the frames of a turn", choices=("coherent", "planner", "auto")),
        "direction": param("choice", "surface", "coherent: what strokes follow -- surface: the isophotes of a light "
                           "fixed on the model (and planar sections where its shading is flat), the same on the "
                           "surface in every view; image: the normal of the reference's luminance gradient in this "
                           "frame (Hertzmann's rule)", choices=("surface", "image")),
        "bleed": param("float", 0.0, "pixels (at a 1024-px height) strokes may paint beyond the object's "
                       "silhouette (0 = none)", (0.0, 64.0)),
        "edge_angle": param("float", 35.0, "strokes stop at creases: where the surface turns by more than this, "
                            "degrees (180 = off)", (0.0, 180.0)),
        "edge_stop": param("float", 60.0, "coherent: strokes stop where the material's colour (texture patches) "
                           "changes by more than this (0..255 scale), and past min_length / 2 steps where the "
                           "reference departs from the stroke's colour by more", (0.0, 1000.0)),
        "density": param("float", 1.0, "coherent: how many surface particles (strokes) per layer: 1 covers "
                         "the surface about 5 / sqrt(f_grid) times", (0.05, 8.0)),
        "underpaint": param("float", 1.0, "coherent: the canvas under the strokes, from paper (0) to the "
                            "reference blurred at the largest brush (1)", (0.0, 1.0)),
        "fill": param("float", 0.25, "reference \"paint\": fill light, lifting the shadows (value = fill + "
                      "(1 - fill) * the key light's)", (0.0, 1.0)),
        "warmth": param("float", 0.6, "reference \"paint\": warm light, cool shadow (0 = neutral)", (0.0, 1.0)),
        "crevice": param("float", 0.8, "reference \"paint\": darkening where the surface is concave", (0.0, 2.0)),
        "highlight": param("float", 0.35, "reference \"paint\": strength of the key light's highlight", (0.0, 1.0)),
        "bristles": param("float", 0.7, "brush: bristle streaks along each stroke, in its value and its paint "
                          "(0 = smooth paint)", (0.0, 1.0)),
        "dry": param("float", 0.5, "brush: how far paint runs out towards a stroke's end, leaving only its "
                     "bristle streaks (dry brush)", (0.0, 1.0)),
        "divide": param("float", 0.0, "coherent: divisionism (Seurat) -- each stroke one of a few pure hues "
                        "round the reference's, with the reference's value, mixing in the eye (0 = off, 1 = "
                        "pure)", (0.0, 1.0)),
        "relief": param("float", 1.0, "brush: paint relief (impasto) -- the strokes' height field, lit from the "
                        "upper left (0 = flat)", (0.0, 4.0)),
    }


#: parameters the CPU planner does not read
_COHERENT_ONLY = ("reference", "mode", "bleed", "edge_angle", "edge_stop", "density", "underpaint", "direction",
                  "fill", "warmth", "crevice", "highlight", "bristles", "dry", "relief", "divide")


def stroke_records(strokes, height: int, seed: int = 0) -> np.ndarray:
    """The planner's strokes (pixel coordinates, y down) as stroke records for the
    stroke program (``RECORD_FLOATS`` float32 each, in paint order): the control points
    in canvas coordinates (y up), the anchor (the start), colour, radius, count, a
    seeded random number and the length in pixels."""
    n = len(strokes)
    rec = np.zeros((n, RECORD_FLOATS), np.float32)
    if n == 0:
        return rec
    pts = strokes.points.astype(np.float64)
    counts = np.clip(strokes.counts.astype(np.int64), 1, None)
    if pts.shape[1] > MAX_POINTS:               # resample to the program's most points
        idx = np.round(np.linspace(0, pts.shape[1] - 1, MAX_POINTS)).astype(int)
        pts = pts[:, idx]
        counts = np.minimum(counts, MAX_POINTS)
    k = np.arange(MAX_POINTS)
    take = np.minimum(k[None, :], counts[:, None] - 1)
    take = np.minimum(take, pts.shape[1] - 1)
    p = np.take_along_axis(pts, take[..., None], axis=1)
    p[..., 1] = height - p[..., 1]
    seg = np.linalg.norm(np.diff(p, axis=1), axis=2)
    length = np.where(k[None, 1:] < counts[:, None], seg, 0.0).sum(axis=1)
    flat = np.zeros((n, 18, 2))
    flat[:, :MAX_POINTS] = p
    flat[:, MAX_POINTS] = p[:, 0]               # the anchor
    rec[:, :36] = flat.reshape(n, 36)
    rec[:, 36:40] = strokes.color
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0x57A0])
    rec[:, 40] = strokes.radius
    rec[:, 41] = counts
    rec[:, 42] = rng.random(n)
    rec[:, 43] = length
    return rec


def _reference_config(config: Config, style) -> Config:
    layers = [Layer(f"style {style.name!r} defaults", style.defaults),
              Layer("painterly frame", {"camera": dict(config.camera), "light": dict(config.light),
                                        "render": dict(config.render)})]
    ref = merge_layers(style.name, style.params, layers)
    ref.render["background"] = "transparent"     # the object's colours and its mask
    ref.render["ssaa"] = 1                       # at the canvas size, only sampled through blurs
    ref.outline["enabled"] = False               # the painting's own outline is drawn over it
    return ref


class PainterlyPass(PassKind):
    """Painting over a reference of the frame: strokes anchored to the surface, or
    Hertzmann's planner (the ``mode`` parameter).  Shaders: the style folder's
    ``surface.glsl``, ``reference.glsl``, ``particles_setup.glsl``,
    ``particle_strokes.glsl``, ``relief.glsl``."""

    @classmethod
    def param_schema(cls, spec: PassSpec) -> dict:
        return _schema()

    @classmethod
    def referenced_styles(cls, spec: PassSpec, params) -> tuple[str, ...]:
        """The style whose frame is painted (``reference``), unless it is the built-in paint."""
        ref = params.get("reference")
        return (ref,) if ref and ref != PAINT_REFERENCE else ()

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx)
        ref_name = ctx.params["reference"]
        self.reference = None    # the nested pipeline of a reference style, or None ("paint")
        if ref_name != PAINT_REFERENCE:
            if ref_name == ctx.style_name:
                raise ctx.error("a painterly style cannot use itself as its reference",
                                'params.reference: "paint", or another style, e.g. toon or shaded')
            try:
                ref_style = ctx.lookup_style(ref_name)
            except StyleError as exc:        # name the parameter, not --style
                raise StyleError(exc.what, f"params.reference of style {ctx.style_name!r}",
                                 'use "paint" (built in) or a style `npr styles` lists') from None
            if any(p.kind == "painterly" for p in ref_style.passes):
                raise ctx.error(f"reference style {ref_name!r} is itself painterly",
                                'params.reference: "paint", or a non-painterly style such as toon or shaded')
            self.reference = ctx.nested(ref_style, _reference_config(ctx.config, ref_style))
        self.maps = PaintMaps(ctx)
        self.canvas = Canvas(ctx)
        self.coherent = CoherentPainter(ctx, self.canvas)
        self.strokes = None      # the planner's last strokes (tests, metadata)
        self.last_mode = None    # the painter of the last frame: "coherent" or "planner"
        self.last_maps = None    # the last frame's maps (tests)

    def needs(self) -> set[str]:
        return self.maps.needs()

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

    def reference_image(self) -> np.ndarray:
        """The last frame's reference, straight-alpha float32 RGBA (H, W, 4), top row first."""
        return self.maps.reference_image(self.last_maps)

    def run(self, frame: Frame) -> None:
        ctx = self.ctx
        bg = ctx.config.render["background"]
        transparent = bg == "transparent"
        paper = (1.0, 1.0, 1.0, 1.0) if transparent else tuple(bg)
        seed = int(ctx.config.render["seed"])
        settings = settings_from(ctx.params)
        nested = None
        if self.reference is not None:
            nested = self.reference.render_targets(frame.mesh, frame.camera, frame.index).targets["out"]
        self.last_mode = self._mode(frame)
        maps = self.last_maps = self.maps.make(frame, settings, nested, half=self.last_mode == "coherent")
        out = ctx.output_target(frame.size)
        if self.last_mode == "coherent":
            frame.targets[self.output] = self.coherent.paint(frame, maps, settings, out, paper, transparent, seed)
        else:
            frame.targets[self.output] = self._run_planner(frame, maps, settings, out, paper, transparent, seed)

    def _run_planner(self, frame: Frame, maps: dict, settings, out, paper, transparent: bool, seed: int):
        w, h = maps["size"]
        ref = self.maps.reference_image(maps)
        params = self._params(seed, paper)
        canvas = self.canvas
        gpu = canvas.gpu
        ortho = frame.camera.orthographic
        planning = canvas.clear(maps, name="painterly.plan")
        fbo = self.ctx.engine.fbo(planning)
        buf = bytearray(w * h * 4)
        kmax = min(MAX_POINTS, int(params.max_length) + 1)

        def upload(batch):
            rec = stroke_records(batch, h, seed)
            gpu.reserve(len(rec))
            gpu.records.write(rec.tobytes())
            return len(rec)

        def gpu_painter(_canvas, batch):
            canvas.draw(maps, settings, planning, upload(batch), kmax, ortho)
            fbo.read_into(buf, components=4, alignment=1)
            img = np.frombuffer(buf, np.uint8).reshape(h, w, 4)[::-1]
            return img.astype(np.float32) / 255.0

        strokes = plan_strokes(ref[..., :3], params, mask=ref[..., 3], painter=gpu_painter)
        self.strokes = strokes
        # the painting: every stroke over bare paper, then its relief
        final = canvas.clear(maps)
        canvas.draw(maps, settings, final, upload(strokes), kmax, ortho)
        return canvas.finish(frame, maps, settings, final, out, paper, transparent, underpaint=False)
