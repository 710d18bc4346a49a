"""Painterly rendering after Hertzmann 1998, on the CPU: the stroke planner
(:mod:`.planner`), strokes and their splines (:mod:`.strokes`), the CPU painter
(:mod:`.canvas`) and the parameters (:mod:`.params`).  The algorithm is described in
docs/painterly.md; the GPU pass kind is :mod:`nprcli.passes.painterly`.
"""

from .canvas import new_canvas, paint_strokes
from .params import PainterlyParams
from .planner import (
                      blur_reference,
                      coarse_gradient,
                      jitter_colors,
                      luminance_gradient,
                      make_stroke,
                      make_strokes,
                      paint,
                      plan_strokes,
)
from .strokes import StrokeBatch, default_spacing, spline_samples

__all__ = [
    "PainterlyParams", "StrokeBatch", "blur_reference", "luminance_gradient", "coarse_gradient",
    "new_canvas", "plan_strokes", "paint", "make_stroke", "make_strokes", "jitter_colors",
    "spline_samples", "paint_strokes", "default_spacing",
]
