"""The line-type table: one row per kind of line a source can produce.

Everything that depends on the line type is generated from this table: the type codes
the shaders index (``LINE_<NAME>`` defines, ``MAX_LINE_TYPES``), each type's colour and
width parameters, its SVG group and which type keeps a mesh edge that several sources
select (the lowest ``priority``).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LineType:
    code: int            # index in the shaders' per-type arrays
    name: str            # "silhouette"
    svg_group: str       # <g id=...> in SVG output
    color_param: str     # the style parameter holding its colour
    width_param: str     # the style parameter holding its width factor
    color_doc: str       # doc of the colour parameter
    width_doc: str       # doc of the width parameter
    color: str = "#000000"
    width: float = 1.0
    priority: int = 9    # a mesh edge selected as several types is drawn once, as the lowest
    per_view: bool = False  # new lines every view (contours), not the same mesh edges in each


LINE_TYPES: tuple[LineType, ...] = (
    LineType(0, "silhouette", "silhouette", "silhouette_color", "silhouette_width",
             "colour of silhouette lines", "width factor of silhouette lines (0 = off)", priority=0,
             per_view=True),
    LineType(1, "ridge", "crease-ridge", "ridge_color", "crease_width",
             "colour of convex creases (ridges)", "width factor of crease lines (0 = off)", priority=4),
    LineType(2, "valley", "crease-valley", "valley_color", "crease_width",
             "colour of concave creases (valleys)", "width factor of crease lines (0 = off)", priority=4),
    LineType(3, "boundary", "boundary", "boundary_color", "boundary_width",
             "colour of boundary lines", "width factor of boundary lines (0 = off)", priority=1),
    LineType(4, "material", "border-material", "border_color", "border_width",
             "colour of material/object border lines", "width factor of border lines (0 = off)", priority=3),
    LineType(5, "object", "border-object", "border_color", "border_width",
             "colour of material/object border lines", "width factor of border lines (0 = off)", priority=2),
    LineType(6, "contour", "contour", "contour_color", "contour_width",
             "colour of smooth contour lines", "width factor of smooth contour lines (0 = off)", priority=5,
             per_view=True),
    LineType(7, "suggestive", "suggestive-contour", "suggestive_color", "suggestive_width",
             "colour of suggestive contours", "width factor of suggestive contours (0 = off)", per_view=True),
    LineType(8, "highlight", "suggestive-highlight", "highlight_color", "highlight_width",
             "colour of suggestive highlights", "width factor of suggestive highlights (0 = off)", per_view=True),
    # curvature ridges and valleys (Ohtake et al. 2004): not the crease ridge/valley above
    LineType(9, "curvature_ridge", "curvature-ridge", "curvature_ridge_color", "curvature_lines_width",
             "colour of curvature ridges", "width factor of curvature ridges and valleys (0 = off)", priority=6),
    LineType(10, "curvature_valley", "curvature-valley", "curvature_valley_color", "curvature_lines_width",
             "colour of curvature valleys", "width factor of curvature ridges and valleys (0 = off)", priority=6),
    LineType(11, "apparent_ridge", "apparent-ridge", "apparent_ridge_color", "apparent_ridge_width",
             "colour of apparent ridges", "width factor of apparent ridges (0 = off)", priority=7, per_view=True),
    LineType(12, "principal_highlight", "principal-highlight", "principal_highlight_color",
             "principal_highlight_width", "colour of principal highlights",
             "width factor of principal highlights (0 = off)", color="#808080", priority=8, per_view=True),
    LineType(13, "isophote", "isophote", "isophote_color", "isophote_width", "colour of isophotes (n.v levels)",
             "width factor of isophotes (0 = off)", color="#606060", width=0.75, priority=9, per_view=True),
)

#: size of the shaders' per-type uniform arrays (room to grow)
MAX_LINE_TYPES = 16

BY_NAME: dict[str, LineType] = {t.name: t for t in LINE_TYPES}
(SILHOUETTE, RIDGE, VALLEY, BOUNDARY, MATERIAL_BORDER, OBJECT_BORDER, CONTOUR, SUGGESTIVE, HIGHLIGHT,
 CURVATURE_RIDGE, CURVATURE_VALLEY, APPARENT_RIDGE, PRINCIPAL_HIGHLIGHT, ISOPHOTE) = (t.code for t in LINE_TYPES)
assert len(LINE_TYPES) <= MAX_LINE_TYPES and all(t.code == i for i, t in enumerate(LINE_TYPES))


def glsl_defines() -> dict[str, int]:
    """``MAX_LINE_TYPES`` and ``LINE_<NAME>`` = code, for the line shaders."""
    out = {"MAX_LINE_TYPES": MAX_LINE_TYPES}
    out.update({f"LINE_{t.name.upper()}": t.code for t in LINE_TYPES})
    return out


def parse_type_names(value, where: str = "output.line_layers") -> tuple[int, ...] | None:
    """The type codes of a list of line type names (a list, or a comma-separated string);
    None for an empty list or ``all``.  An unknown name is a PresetError listing the known."""
    from ..errors import PresetError, did_you_mean

    names = [n.strip() for n in value.split(",")] if isinstance(value, str) else list(value or ())
    names = [n for n in names if n]
    if not names or names == ["all"]:
        return None
    out = []
    for n in names:
        if n not in BY_NAME:
            raise PresetError(f"unknown line type {n!r}", where, did_you_mean(n, BY_NAME, listing="line types: "))
        out.append(BY_NAME[n].code)
    return tuple(dict.fromkeys(out))
