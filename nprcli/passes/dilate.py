"""The ``dilate`` pass kind: the tutorial's dilation of an edge map, repeated, then
optionally a round dilation to a radius (docs/styles.md, the ``edges`` style)."""

from __future__ import annotations

import numpy as np

from ..config import param
from ..core.frame import Frame, draw_fullscreen
from ..core.passkind import PassContext, PassKind, PassSpec


class DilatePass(PassKind):
    """Thicken an edge map (one channel, 1 = ink).

    Sizes are pixels at a 1024-px image height (``render.pixel_sizes``).

    1. The tutorial's 5-tap filter, ``dilation`` times per pixel: a pixel
       becomes ink (the strongest of the five taps) where the centre and its four
       neighbours sum to at least ``dilation_threshold``, and keeps its value
       otherwise.  Each run grows a line by one internal pixel on each side, so at
       ``--ssaa s`` it runs ``s`` times per step, plus ``s - 1`` runs that bring the
       one-internal-pixel edges to about one output pixel.
    2. With ``radius`` > 0 (pixels): a round dilation by an exact Euclidean
       distance transform inside a window (a horizontal then a vertical pass) with
       antialiased coverage, so a one-pixel line becomes ``2 x radius`` wide (at least
       one output pixel); pixels under 0.5 keep their own value.

    Spec: ``inputs`` (one target), ``output``, and optionally ``shader`` (a file with
    the three stages selected by the defines DILATE_5TAP, DILATE_DIST_H, DILATE_DIST_V;
    default ``styles/_include/dilate.glsl``).
    """

    @classmethod
    def param_schema(cls, spec: PassSpec) -> dict:
        return {
            "dilation": param("int", 1, "runs of the tutorial's 5-tap dilation, each thickening lines by one "
                                        "pixel per side", (0, 8)),
            "dilation_threshold": param("float", 0.5, "the 5-tap sum from which a pixel becomes ink (about 1 = "
                                                      "any full-ink neighbour; higher fills only where several "
                                                      "are)", (0.01, 5.0)),
            "radius": param("float", 0.0, "round dilation after the 5-tap runs: a one-pixel line becomes "
                                          "2 x radius pixels wide (0 = off)", (0.0, 16.0)),
            "seed_width": param("int", 2, "width in internal pixels of the lines the round dilation widens: 2 "
                                          "for two-sided edge operators (a step marks a pixel on each side), 1 "
                                          "for seeds marked on one side only", (1, 2)),
        }

    @classmethod
    def check_spec(cls, spec: PassSpec) -> None:
        if len(spec.inputs) != 1:
            raise ValueError(f"pass {spec.name!r} (kind dilate) needs one input (e.g. inputs = [\"edges\"])")

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx)
        self.source = next(iter(ctx.spec.inputs.values()))
        self.path = path = ctx.shader_path(ctx.spec.shader, "dilate.glsl")
        self.prog_tap = ctx.program(path, {"DILATE_5TAP": 1})
        self._distance: dict[int, tuple] = {}
        p = ctx.params
        self.dilation = int(p["dilation"])
        self.threshold = float(p["dilation_threshold"])
        self.radius = float(p["radius"])
        self.seed = int(p["seed_width"])

    def _distance_programs(self, window: int):
        """The two distance stages for a window of ``window`` pixels: ``WINDOW`` is a
        define, so their loops unroll (one pair per window the frames need)."""
        progs = self._distance.get(window)
        if progs is None:
            progs = self._distance[window] = (
                self.ctx.program(self.path, {"DILATE_DIST_H": 1, "WINDOW": window}),
                self.ctx.program(self.path, {"DILATE_DIST_V": 1, "WINDOW": window}))
        return progs

    def _draw(self, frame: Frame, prog, out, uniforms: dict, textures: dict) -> None:
        eng = self.ctx.engine
        draw_fullscreen(eng, prog, eng.fbo((out,)), frame.size, {**frame.uniforms, **uniforms}, textures)

    def run(self, frame: Frame) -> None:
        src = self.input(frame, self.source)
        ssaa = frame.ssaa
        runs = int(round(self.dilation * frame.px))
        if runs or self.radius <= 0:
            runs += ssaa - 1          # one-internal-pixel edges to about one output pixel

        ping = [self.ctx.target("a", frame.size, self.format), self.ctx.target("b", frame.size, self.format)]
        cur = src
        for i in range(runs):
            nxt = ping[i % 2]
            self._draw(frame, self.prog_tap, nxt, {"u_threshold": self.threshold}, {"u_src": cur})
            cur = nxt
        if self.radius > 0:
            # a line 2 x radius wide around one-pixel edges (at least one output pixel)
            # pixels within `half` of a seed pixel's centre are covered, antialiased over
            # one pixel: the line is 2 x half wide around a one-pixel seed, 2 x half + 1
            # around a two-pixel one
            half = max(self.radius * frame.px, 0.5 * ssaa) - 0.5 * (self.seed - 1)
            window = int(np.ceil(half)) + 1
            dist = self.ctx.target("dist", frame.size, "r16f")
            prog_h, prog_v = self._distance_programs(window)
            self._draw(frame, prog_h, dist, {"u_window": window}, {"u_src": cur})
            out = ping[runs % 2] if cur is not src else ping[0]
            self._draw(frame, prog_v, out, {"u_window": window, "u_half": half},
                       {"u_src": cur, "u_dist_h": dist})
            cur = out
        frame.targets[self.output] = cur
