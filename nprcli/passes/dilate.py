"""Python-backed pass kinds, registered with the pipeline on first use.

- ``lines`` (:mod:`nprcli.passes.lines`): geometric feature lines drawn as wide,
  antialiased screen-space capsules with hidden-line removal, and their SVG output.
- ``dilate``: the tutorial's dilation of an edge map, repeated, then optionally a
  round dilation to a radius (below).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import StyleError
from ..pipeline import Frame, PassKind, register_pass_kind, set_uniforms
from .lines import LinesPass


class DilatePass(PassKind):
    """Thicken an edge map (one channel, 1 = ink).

    1. The tutorial's 5-tap filter, ``dilation`` times per output pixel: a pixel
       becomes ink (the strongest of the five taps) where the centre and its four
       neighbours sum to at least ``dilation_threshold``, and keeps its value
       otherwise.  Each run grows a line by one internal pixel on each side, so at
       ``--ssaa s`` it runs ``s`` times per step, plus ``s - 1`` runs that bring the
       one-internal-pixel edges to about one output pixel.
    2. With ``radius`` > 0 (output pixels): a round dilation by an exact Euclidean
       distance transform inside a window (a horizontal then a vertical pass) with
       antialiased coverage; pixels under 0.5 keep their own value.

    Spec: ``shader`` (the style's file with the three stages selected by the defines
    DILATE_5TAP, DILATE_DIST_H, DILATE_DIST_V), ``inputs`` (one target), ``output``.
    Parameters (``dilation``, ``dilation_threshold``, ``radius``) come from the
    style's params; missing ones default to 1, 0.5 and 0.
    """

    def __init__(self, pipeline, spec: dict) -> None:
        super().__init__(pipeline, spec)
        inputs = spec.get("inputs", [])
        if isinstance(inputs, dict):
            inputs = list(inputs.values())
        where = str(pipeline.style.path / "style.toml") if pipeline.style is not None else "pipeline"
        if len(inputs) != 1 or "shader" not in spec:
            raise StyleError(f"pass {self.name!r} (kind dilate) needs one input and a shader", where,
                             'write e.g. inputs = ["edges"], shader = "dilate.glsl"')
        self.source = inputs[0]
        path = Path(pipeline.style.path) / spec["shader"]
        eng = pipeline.engine
        self.prog_tap = eng.program(path, {"DILATE_5TAP": 1})
        self.prog_h = eng.program(path, {"DILATE_DIST_H": 1})
        self.prog_v = eng.program(path, {"DILATE_DIST_V": 1})
        p = pipeline.config.params
        self.dilation = int(p.get("dilation", 1))
        self.threshold = float(p.get("dilation_threshold", 0.5))
        self.radius = float(p.get("radius", 0.0))

    def needs(self) -> set[str]:
        return {self.source} if self.source.startswith("gbuffer.") else set()

    def _draw(self, frame: Frame, prog, src, out, uniforms: dict) -> None:
        eng = frame.engine
        fbo = eng.fbo((out,))
        fbo.use()
        fbo.viewport = (0, 0, *frame.size)
        src.use(0)
        set_uniforms(prog, {**frame.uniforms, "u_src": 0, **uniforms})
        eng.fullscreen_vao(prog).render(vertices=3)

    def run(self, frame: Frame) -> None:
        eng = frame.engine
        src = frame.targets.get(self.source)
        if src is None:
            raise StyleError(f"pass {self.name!r} reads target {self.source!r}, which nothing writes",
                             str(self.pipeline.style.path), "write it in an earlier pass")
        ssaa = frame.ssaa
        runs = self.dilation * ssaa + (ssaa - 1)
        base = f"{self.pipeline.key}:{self.name}"
        ping = [eng.target(f"{base}:a", frame.size, self.format), eng.target(f"{base}:b", frame.size, self.format)]
        cur = src
        for i in range(runs):
            nxt = ping[i % 2]
            self._draw(frame, self.prog_tap, cur, nxt, {"u_threshold": self.threshold})
            cur = nxt
        if self.radius > 0:
            half = self.radius * ssaa
            window = int(np.ceil(half)) + 1
            dist = eng.target(f"{base}:dist", frame.size, "r16f")
            self._draw(frame, self.prog_h, cur, dist, {"u_window": window})
            out = ping[runs % 2] if cur is not src else ping[0]
            dist.use(1)
            self._draw(frame, self.prog_v, cur, out, {"u_dist_h": 1, "u_window": window, "u_half": half})
            cur = out
        frame.targets[self.output] = cur


register_pass_kind("lines", LinesPass)
register_pass_kind("dilate", DilatePass)

from . import painterly, suggestive  # noqa: E402,F401  (register their pass kinds)

__all__ = ["LinesPass", "DilatePass"]
