"""The ``lines`` pass kind: lines selected on the mesh by its sources
(:mod:`nprcli.lines.sources`), drawn as wide antialiased screen-space capsules with
hidden-line removal; the visible strokes of a frame are also given as data
(:class:`~nprcli.lines.vector.VectorLines`, which the caller may write as SVG).  docs/styles.md (``lines``,
``suggestive``) tells what the parameters do.

Drawing: one instance of 8 floats per segment (two model-space end points, the line
type, the strength) in one dynamic vertex buffer per engine (orphaned each frame,
grown by doubling); ``styles/_include/lines.glsl`` expands each instance into a
capsule of constant pixel width with round caps, antialiased, into a premultiplied
line layer (MAX blending, so joints do not darken), composited over the target under
it.  Visibility is tested on the segment's centre line against the geometry pass's
depth (see the shader).  Widths are pixels at a 1024-px image height, scaled with the
output (``render.pixel_sizes``), at least one output pixel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import Field
from ..core.frame import Frame, draw_fullscreen, set_uniforms
from ..core.passkind import PassContext, PassKind, PassSpec
from ..core.targets import OUT, ZBUFFER
from ..errors import OutputError
from ..lines import types as T
from ..lines.ahead import StrokeAhead, ahead_workers, mesh_bytes, view_strokes
from ..lines.catalog import DEFAULT_SOURCES, OPTIONAL_SOURCES, SOURCES
from ..lines.settings import LineSettings, common_params
from ..lines.sources import LineSet
from ..lines.strokes import Strokes, stroke_params
from ..lines.vector import VectorLines

# end points (window px), their depths, widths and arc lengths, the line type, the strength
FLOATS_PER_SEGMENT = 12
LAYOUT = ("2f 2f 2f 2f 2f 1f 1f/i", "in_a", "in_b", "in_z", "in_w", "in_s", "in_type", "in_strength")


@dataclass
class FrameLines:
    """What the last frame drew: for vector output and tests."""

    mesh: Any
    camera: dict
    size: tuple[int, int]
    ssaa: int
    zbuffer: Any
    lines: LineSet
    strokes: Strokes
    settings: LineSettings

    @property
    def types(self) -> np.ndarray:
        return self.lines.types

    @property
    def segments(self) -> np.ndarray:
        return self.lines.segments


class _SegmentBuffer:
    """The dynamic instance buffer of one engine, with its vertex arrays."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        self.buffer = None
        self.vaos: dict[int, Any] = {}

    def upload(self, data: np.ndarray) -> None:
        raw = np.ascontiguousarray(data, dtype="f4").tobytes()
        need = max(len(raw), FLOATS_PER_SEGMENT * 4)
        if self.buffer is None or self.buffer.size < need:
            old = self.buffer.size if self.buffer is not None else 0
            for v in self.vaos.values():
                v.release()
            self.vaos.clear()
            if self.buffer is not None:
                self.buffer.release()
            self.buffer = self.ctx.buffer(reserve=max(need, 2 * old, 4096 * FLOATS_PER_SEGMENT * 4),
                                          dynamic=True)
        else:
            self.buffer.orphan()
        if raw:
            self.buffer.write(raw)

    def vao(self, program):
        v = self.vaos.get(program.glo)
        if v is None:
            v = self.ctx.vertex_array(program, [(self.buffer, *LAYOUT)])
            self.vaos[program.glo] = v
        return v


class LinesPass(PassKind):
    """Lines over the image written before.

    Spec: ``sources`` (names of :data:`nprcli.lines.catalog.SOURCES`, default
    :data:`~nprcli.lines.catalog.DEFAULT_SOURCES`), ``inputs`` (the target the lines
    are drawn over, default ``out``), ``shader`` (a replacement for
    ``styles/_include/lines.glsl``).
    """

    spec_keys = ("sources",)
    default_sources: tuple[str, ...] = DEFAULT_SOURCES

    @classmethod
    def source_names(cls, spec: PassSpec) -> tuple[str, ...]:
        """The spec's sources, then the optional ones it does not list (off unless their
        switch is on: :data:`~nprcli.lines.catalog.OPTIONAL_SOURCES`)."""
        listed = tuple(spec.options.get("sources", cls.default_sources))
        return listed + tuple(n for n in OPTIONAL_SOURCES if n not in listed)

    @classmethod
    def check_spec(cls, spec: PassSpec) -> None:
        names = spec.options.get("sources", cls.default_sources)
        if not isinstance(names, (list, tuple)) or not names or not all(isinstance(n, str) for n in names):
            raise ValueError(f"pass {spec.name!r}: sources must be a list of names, e.g. "
                             '["creases", "silhouettes"]')
        from ..errors import did_you_mean

        for n in names:
            if n not in SOURCES:
                raise ValueError(f"pass {spec.name!r}: unknown line source {n!r} "
                                 f"({did_you_mean(n, SOURCES, listing='sources: ')})")
        if len(spec.inputs) > 1:
            raise ValueError(f"pass {spec.name!r} (kind lines) draws over one input")

    @classmethod
    def param_schema(cls, spec: PassSpec) -> dict[str, Field]:
        out = common_params()
        out.update(stroke_params())
        for n in cls.source_names(spec):
            for k, f in SOURCES[n].params().items():
                out.setdefault(k, f)
        return out

    @classmethod
    def prepare(cls, spec: PassSpec, config, mesh) -> None:
        p = config.params
        for n in cls.source_names(spec):
            if SOURCES[n].enabled(p):
                SOURCES[n].prepare(mesh, p)

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx)
        self.under = next(iter(ctx.spec.inputs.values()), "out")
        line_defines = T.glsl_defines()
        self.program = ctx.program(ctx.shader_path(ctx.spec.shader, "lines.glsl"), line_defines)
        lines_glsl = ctx.shader_path(None, "lines.glsl")
        self.composite = ctx.program(lines_glsl, {**line_defines, "LINES_COMPOSITE": 1})
        self.last: FrameLines | None = None
        self._peel_program = None
        self._peel_depth: dict = {}
        self._ahead = None
        self._begun = None

    def needs(self) -> set[str]:
        return set()

    # -- the views of a turntable, ahead ---------------------------------------------
    def ahead(self, mesh, views) -> None:
        """Start the strokes of every view in processes forked from this one where that
        pays (:mod:`nprcli.lines.ahead`: a hardware rasteriser with many cores, a long
        turntable; ``NPR_LINE_WORKERS`` sets the count)."""
        self.end_ahead()
        n = ahead_workers(len(views), bool(self.ctx.engine.info.software), mesh_bytes(mesh))
        if n <= 0:
            return
        todo = [(v.camera, v.size, v.px, v.ssaa, v.uniforms["u_light_dir"]) for v in views]
        # the per-mesh analysis once here (the first frame would build it anyway), so the
        # workers receive it instead of each building it again
        type(self).prepare(self.spec, self.ctx.config, mesh)
        try:
            self._ahead = StrokeAhead(mesh, self.source_names(self.ctx.spec), dict(self.ctx.params),
                                      dict(self.ctx.config.render), todo, n)
        except (OSError, RuntimeError):    # no processes here: every view is computed in run()
            self._ahead = None

    def end_ahead(self) -> None:
        ahead, self._ahead = self._ahead, None
        if ahead is not None:
            ahead.close()

    def begin(self, frame: Frame) -> None:
        """The view's strokes, computed while the geometry pass rasterises."""
        self._begun = (frame, self.view_strokes(frame))

    def view_strokes(self, frame: Frame) -> tuple[LineSettings, LineSet, Strokes]:
        """The frame's settings, lines and strokes: from :meth:`begin` or the look-ahead
        when they computed this view, else here."""
        begun, self._begun = self._begun, None
        if begun is not None and begun[0] is frame:
            return begun[1]
        got = self._ahead.take(frame.mesh, frame.camera, frame.size, frame.ssaa) if self._ahead else None
        if got is not None:
            return got
        return view_strokes(self.source_names(self.ctx.spec), self.ctx.params, self.ctx.config.render,
                            frame.mesh, frame.camera, frame.size, frame.px, frame.ssaa,
                            frame.uniforms["u_light_dir"])

    # -- drawing ------------------------------------------------------------------
    def run(self, frame: Frame) -> None:

        eng = self.ctx.engine
        ctx = eng.ctx
        mesh = frame.mesh
        under = frame.targets.get(self.under)
        if under is None:
            raise self.ctx.error(f"pass {self.name!r} draws over target {self.under!r}, which nothing writes",
                                 "put a pass that writes it (e.g. a fill) before the lines")
        s, lines, strokes = self.view_strokes(frame)
        i = strokes.segment_index()
        zbuf = frame.targets[ZBUFFER]
        peel = self._second_layer(frame, zbuf, s.depth_bias) if s.hidden and s.hidden_layers and len(i) else None
        if s.hidden and len(i):
            # hidden fragments shorter than a dash would draw as specks: drop them
            from ..lines.vector import short_hidden_segments

            w, h = frame.size
            raw = np.frombuffer(zbuf.read(), dtype="f4").reshape(h, w)
            second = None if peel is None else np.frombuffer(peel.read(), dtype="f4").reshape(h, w)
            i = i[~short_hidden_segments(strokes, raw, frame.camera, s.depth_bias,
                                         max(s.dash_length * frame.ssaa, 1.0), second)]
        n = len(i)
        data = np.empty((n, FLOATS_PER_SEGMENT), np.float32)
        data[:, 0:2] = strokes.points[i]
        data[:, 2:4] = strokes.points[i + 1]
        data[:, 4] = strokes.depth[i]
        data[:, 5] = strokes.depth[i + 1]
        data[:, 6] = strokes.width[i]
        data[:, 7] = strokes.width[i + 1]
        arc = strokes.arc_length()
        data[:, 8] = arc[i]
        data[:, 9] = arc[i + 1]
        data[:, 10] = strokes.types[strokes.point_stroke()[i]]
        data[:, 11] = 0.5 * (strokes.strength[i] + strokes.strength[i + 1])
        buf = eng.shared("lines.segments", lambda: _SegmentBuffer(ctx))
        buf.upload(data)

        ssaa = frame.ssaa
        layer = self.ctx.target("layer", frame.size, "rgba8")
        prog, masks = self.program, []
        if frame.layers is not None:
            # --layers: the masks in the same draw, four line types an attachment -- only
            # the types with a segment in the view: the others' masks are blank, known
            # without drawing or reading them (most of a frame's: a CAD part has no
            # boundary, a scan no border)
            codes, blank = self.mask_types(s, data[:, 10])
            groups = [tuple(codes[k:k + 4]) for k in range(0, len(codes), 4)]
            masks = [(g, self.ctx.target(f"mask{j}", frame.size, "rgba8")) for j, g in enumerate(groups)]
            frame.layers.setdefault("lines", []).extend(masks + ([(blank, None)] if blank else []))
            if masks:
                prog = self._mask_program(len(masks))
        fbo = eng.fbo((layer, *(t for _, t in masks)))
        fbo.use()
        fbo.viewport = (0, 0, *frame.size)
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        values = {}
        if n:
            values = dict(frame.uniforms)
            values.update({
                "u_color": list(s.colors),
                "u_zbuffer": 0,     # comparison is off on the pipeline's depth textures
                "u_hidden": s.hidden,
                "u_hidden_alpha": s.hidden_alpha,
                "u_hidden_width": s.hidden_width,
                "u_dash": max(s.dash_length * ssaa, 1.0),
                "u_depth_bias": s.depth_bias,
                "u_hidden_layers": s.hidden_layers if peel is not None else 0,
                "u_peel": 1,
            })
            if masks:
                types = [g + (-1,) * (4 - len(g)) for g, _ in masks]
                values["u_mask_types"] = types[0] if len(types) == 1 else types   # (an array of one is its element)
            self._draw(prog, buf, zbuf, values, n, peel)
        if frame.overlay_ok and self.output == OUT:
            # the frame's resolve composites the layer over `under`: no full-screen pass here
            frame.overlay = layer
            frame.targets[self.output] = under
        else:
            out = self.ctx.target("out", frame.size, self.format)
            draw_fullscreen(eng, self.composite, eng.fbo((out,)), frame.size, {},
                            {"u_under": under, "u_layer": layer})
            frame.targets[self.output] = out
        self.last = FrameLines(mesh=mesh, camera=frame.camera.as_dict(), size=frame.size, ssaa=ssaa,
                               zbuffer=zbuf, lines=lines, strokes=strokes, settings=s)

    def _draw(self, prog, buf, zbuf, values: dict, n: int, peel=None) -> None:
        """The ``n`` capsules of ``buf`` with ``prog`` into the bound framebuffer, MAX-blended
        (``peel``: the second depth layer of hidden lines, else the z-buffer again)."""
        import moderngl

        ctx = self.ctx.engine.ctx
        zbuf.use(0)
        (peel if peel is not None else zbuf).use(1)
        set_uniforms(prog, values)
        ctx.enable(moderngl.BLEND)
        ctx.blend_equation = moderngl.MAX
        try:
            buf.vao(prog).render(moderngl.TRIANGLE_STRIP, vertices=4, instances=n)
        finally:
            ctx.blend_equation = moderngl.FUNC_ADD
            ctx.blend_func = moderngl.DEFAULT_BLENDING
            ctx.disable(moderngl.BLEND)

    def drawn_types(self) -> tuple[int, ...]:
        """The line type codes this pass draws (a source on, a width above 0): its layers."""
        s = LineSettings.from_params(self.ctx.params, [SOURCES[n] for n in self.source_names(self.ctx.spec)])
        return tuple(c for c in range(len(T.LINE_TYPES)) if s.enabled[c])

    @staticmethod
    def mask_types(s: LineSettings, segment_types: np.ndarray) -> tuple[list[int], tuple[int, ...]]:
        """(the types whose masks are drawn, those left blank) of the types ``s`` draws,
        from the line type of each segment in the view."""
        seen = set(np.unique(segment_types).astype(int).tolist())
        on = [c for c in range(len(T.LINE_TYPES)) if s.enabled[c]]
        return [c for c in on if c in seen], tuple(c for c in on if c not in seen)

    def _mask_program(self, count: int):
        """The capsules' program that also writes ``count`` mask attachments (``--layers``;
        the built-in shader, whatever the spec's ``shader``: its masks are the lines')."""
        progs = self.__dict__.setdefault("_mask_programs", {})
        if count not in progs:
            progs[count] = self.ctx.program(self.ctx.shader_path(None, "lines.glsl"),
                                            {**T.glsl_defines(), "LINES_MASKS": count})
        return progs[count]

    def _second_layer(self, frame: Frame, zbuf, depth_bias: float):
        """The linear depth of the nearest front-facing surface behind the visible one
        (``styles/_include/peel.glsl``): the mesh drawn once more against its own depth."""
        import moderngl

        eng = self.ctx.engine
        ctx = eng.ctx
        if self._peel_program is None:
            self._peel_program = self.ctx.program(self.ctx.shader_path(None, "peel.glsl"))
        prog = self._peel_program
        color = self.ctx.target("second-layer", frame.size, "r32f")
        depth = self._peel_depth.get(frame.size)
        if depth is None:
            for old in self._peel_depth.values():
                old.release()
            self._peel_depth = {frame.size: ctx.depth_texture(frame.size)}
            depth = self._peel_depth[frame.size]
        fbo = eng.fbo((color,), depth)
        fbo.use()
        fbo.viewport = (0, 0, *frame.size)
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        try:
            zbuf.use(0)
            set_uniforms(prog, {**frame.uniforms, "u_zbuffer": 0, "u_depth_bias": depth_bias})
            vao = frame.mesh_gpu.vao(ctx, prog)
            for first, count, _ in frame.mesh_gpu.groups:
                eng.draw_triangles(vao, first, count)
        finally:
            ctx.disable(moderngl.DEPTH_TEST)
        return color

    # -- vector output --------------------------------------------------------------
    def visible_strokes(self, mesh, camera) -> tuple[list[np.ndarray], list[np.ndarray], list[int]]:
        """The visible strokes of the frame just rendered: polylines (output pixels, y down),
        their per-point widths (output pixels) and the line type of each."""
        from ..lines.vector import visible_strokes

        last = self.last
        if last is None or last.camera != camera.as_dict() or last.mesh is not mesh:
            raise OutputError("no rendered frame for this camera to take lines from", "lines pass",
                              "render the frame before asking for its vector lines")
        w, h = last.size
        raw = np.frombuffer(last.zbuffer.read(), dtype="f4").reshape(h, w)
        return visible_strokes(last.strokes, raw, camera, last.ssaa, last.settings.depth_bias)

    def has_frame(self, mesh, camera) -> bool:
        """Whether the frame just rendered is ``mesh`` seen by ``camera`` (its lines can be read)."""
        last = self.last
        return last is not None and last.mesh is mesh and last.camera == camera.as_dict()

    def vector_lines(self, mesh, camera) -> VectorLines:
        """The visible strokes of the frame just rendered, one group per line type, with
        the raster's widths and colours: the data of its SVG document."""
        polylines, widths, line_types = self.visible_strokes(mesh, camera)
        s = self.last.settings
        bg = self.ctx.config.render["background"]
        return VectorLines(polylines, widths, list(line_types), [s.colors[t] for t in line_types],
                           [T.LINE_TYPES[t].svg_group for t in line_types], (camera.width, camera.height),
                           None if bg == "transparent" else bg)


class SuggestivePass(LinesPass):
    """``kind = "suggestive"``: a lines pass whose sources default to contours plus
    suggestive contours and highlights (kept for style files that name this kind)."""

    default_sources = ("creases", "boundaries", "borders", "silhouettes", "contours", "suggestive",
                       "highlights")
