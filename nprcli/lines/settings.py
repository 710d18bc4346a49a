"""The ``lines`` pass's parameters resolved per line type (enable, colour, width)."""

from __future__ import annotations

from dataclasses import dataclass

from ..config import Field, param
from .types import LINE_TYPES, MAX_LINE_TYPES

HIDDEN_MODES = ("off", "faint", "dashed")
BLACK = (0.0, 0.0, 0.0, 1.0)


def common_params() -> dict[str, Field]:
    """Parameters of every ``lines`` pass, whatever its sources."""
    return {
        "line_width": param("float", 2.0, "line width in pixels at a 1024-px image height (before the per-type "
                            "factors; see render.pixel_sizes)", (0.25, 32.0)),
        "hidden": param("choice", "off", "hidden lines: not drawn, drawn faint, or drawn dashed",
                        choices=HIDDEN_MODES),
        "hidden_layers": param("int", 1, "hidden lines drawn behind at most this many front-facing surfaces "
                               "(quantitative invisibility, Appel 1967: 1 = a part's back edges and what lies "
                               "just behind one wall, not the inner parts of an assembly seen through several; "
                               "0 = every hidden line)", (0, 1)),
        "hidden_alpha": param("float", 0.35, "opacity of hidden lines (faint and dashed)", (0.0, 1.0)),
        "hidden_width": param("float", 0.6, "width factor of hidden lines", (0.05, 1.0)),
        "dash_length": param("float", 6.0, "dash period of dashed hidden lines in pixels (half dash, half gap)",
                             (1.0, 100.0)),
        "depth_bias": param("float", 0.002, "depth tolerance of the visibility test, relative to the depth "
                            "(raise if lines break up)", (0.0, 0.1)),
    }


@dataclass
class LineSettings:
    """Per type code: on, straight RGBA colour, width in output pixels (sizes scaled to
    the image, at least one output pixel); and the hidden-line settings.  Built from the
    parameters and the pass's sources."""

    enabled: tuple[bool, ...]
    colors: tuple[tuple, ...]
    widths: tuple[float, ...]
    hidden: int                  # index into HIDDEN_MODES
    hidden_layers: int           # 0: every hidden line; 1: quantitative invisibility 1 only
    hidden_alpha: float
    hidden_width: float
    dash_length: float           # output pixels
    depth_bias: float

    @classmethod
    def from_params(cls, params, sources, scale: float = 1.0) -> "LineSettings":
        """``scale``: output pixels per pixel of a size setting (:func:`nprcli.config.size_scale`)."""
        w = float(params["line_width"]) * scale
        on = [False] * MAX_LINE_TYPES
        for src in sources:
            if src.enabled(params):
                for c in src.types:
                    on[c] = True
        enabled, colors, widths = [], [], []
        for code in range(MAX_LINE_TYPES):
            if code < len(LINE_TYPES) and on[code]:
                t = LINE_TYPES[code]
                col, fac = params[t.color_param], float(params[t.width_param])
            else:
                col, fac = BLACK, 0.0
            enabled.append(on[code] and fac > 0)
            colors.append(tuple(float(c) for c in col))
            widths.append(max(w * fac, 1.0) if fac > 0 else 0.0)
        return cls(tuple(enabled), tuple(colors), tuple(widths), HIDDEN_MODES.index(params["hidden"]),
                   int(params.get("hidden_layers", 0)),
                   float(params["hidden_alpha"]), float(params["hidden_width"]),
                   max(float(params["dash_length"]) * scale, 1.0), float(params["depth_bias"]))
