"""SVG output for line drawings: polylines in pixel coordinates (x right, y down).

``write_svg`` writes an SVG 1.1 document whose viewBox is the image rectangle, one
``<polyline>`` per line (round caps and joins, no fill), optionally grouped into
``<g id=...>`` layers such as ``silhouette`` or ``crease``.  Files are written
atomically.  ``svg_polylines`` reads back what ``write_svg`` writes.
"""

from __future__ import annotations

import numbers
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .errors import OutputError
from .fileio import atomic_write_text

__all__ = ["write_svg", "write_svg_text", "svg_text", "svg_polylines", "svg_stroke_widths"]

SVG_NS = "http://www.w3.org/2000/svg"


def _colour(c) -> str:
    """A CSS colour string; RGB(A) tuples of floats in [0, 1] become #rrggbb."""
    if isinstance(c, str):
        c = c.strip()
        if not c or any(ch in c for ch in "<>&\"'"):
            raise ValueError(f"invalid colour {c!r}")
        return c
    arr = np.asarray(c, dtype=np.float64).reshape(-1)
    if arr.size not in (3, 4) or not np.all(np.isfinite(arr)):
        raise ValueError(f"invalid colour {c!r}: expected a string or 3 floats in [0, 1]")
    rgb = np.clip(np.round(arr[:3] * 255.0), 0, 255).astype(int)
    return "#%02x%02x%02x" % tuple(rgb)


def _num(x: float) -> str:
    s = f"{float(x):.3f}".rstrip("0").rstrip(".")
    return "0" if s in ("", "-0") else s


def _is_colour_tuple(value) -> bool:
    if isinstance(value, (str, bytes)):
        return False
    try:
        items = list(value)
    except TypeError:
        return False
    return len(items) in (3, 4) and all(isinstance(x, numbers.Real) for x in items)


def _per_line(value, n: int, convert, name: str) -> list:
    """Broadcast one value (a colour string or tuple, a number) to n polylines, or
    check and convert a per-polyline sequence."""
    single = isinstance(value, (str, numbers.Real)) or (name == "stroke" and _is_colour_tuple(value))
    if isinstance(value, np.ndarray) and value.ndim == 0:
        single = True
    if single:
        return [convert(value)] * n
    values = list(value)
    if len(values) != n:
        raise ValueError(f"{name} has {len(values)} entries for {n} polylines")
    return [convert(v) for v in values]


def _width(w):
    """A width, or per-point widths (an array; one value when they are all equal)."""
    if isinstance(w, np.ndarray) and w.ndim == 1:
        if not (np.all(np.isfinite(w)) and np.all(w >= 0)):
            raise ValueError("invalid stroke widths")
        if len(w) and float(w.max() - w.min()) <= 1e-3:
            return float(w.mean())
        return np.asarray(w, np.float64)
    w = float(w)
    if not (np.isfinite(w) and w >= 0):
        raise ValueError(f"invalid stroke width {w!r}")
    return w


def _varies(w) -> bool:
    return isinstance(w, np.ndarray)


def _outline(p: np.ndarray, w: np.ndarray) -> str:
    """The path data of a polyline of varying width: both sides offset by half the width
    along the point normals, joined by round caps (closed strokes: two rings)."""
    closed = len(p) > 2 and np.allclose(p[0], p[-1])
    d = np.gradient(p, axis=0) if len(p) > 2 else np.repeat(p[-1:] - p[:1], len(p), axis=0)
    if closed:
        d[0] = d[-1] = p[1] - p[-2]
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) * (0.5 * w)[:, None]
    left, right = p + n, (p - n)[::-1]
    if closed:
        return f"M{_points(left)}Z M{_points(right)}Z"
    r0, r1 = _num(0.5 * w[0]), _num(0.5 * w[-1])
    return (f"M{_points(left)} A{r1},{r1} 0 0 1 {_points(right[:1])} L{_points(right)} "
            f"A{r0},{r0} 0 0 1 {_points(left[:1])}Z")


_ID_BAD = re.compile(r"[^A-Za-z0-9_.\-]")


def _group_id(name: str, used: set[str]) -> str:
    gid = _ID_BAD.sub("-", str(name)) or "group"
    if not (gid[0].isalpha() or gid[0] == "_"):
        gid = "g-" + gid
    base, k = gid, 2
    while gid in used:
        gid = f"{base}-{k}"
        k += 1
    used.add(gid)
    return gid


def _points(p: np.ndarray) -> str:
    q = np.round(p, 2) + 0.0  # no "-0.00"
    return (" ".join(["%.2f,%.2f"] * len(q))) % tuple(q.ravel().tolist())


def svg_text(
    polylines: Sequence[np.ndarray],
    width: float,
    height: float,
    *,
    stroke="#000000",
    stroke_width=1.5,
    background=None,
    groups: Sequence[str] | None = None,
) -> str:
    """The SVG document ``write_svg`` writes, as a string."""
    if not (width > 0 and height > 0):
        raise ValueError(f"image size must be positive, got {width} x {height}")
    lines = [np.asarray(p, dtype=np.float64) for p in polylines]
    for i, p in enumerate(lines):
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"polyline {i} must have shape (M,2), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"polyline {i} has non-finite coordinates")
    n = len(lines)
    colours = _per_line(stroke, n, _colour, "stroke")
    widths = _per_line(stroke_width, n, _width, "stroke_width")
    if groups is None:
        names: list = [None] * n
    else:
        names = list(groups)
        if len(names) != n:
            raise ValueError(f"groups has {len(names)} entries for {n} polylines")

    # Layers in order of first appearance; drawable polylines only (2+ points).
    layer_order: list = []
    members: dict = {}
    for i, (p, g) in enumerate(zip(lines, names)):
        if len(p) < 2:
            continue
        if g not in members:
            members[g] = []
            layer_order.append(g)
        members[g].append(i)

    w, h = _num(width), _num(height)
    out = [
        '<?xml version="1.0" encoding="UTF-8" standalone="no"?>',
        f'<svg xmlns="{SVG_NS}" version="1.1" width="{w}" height="{h}" viewBox="0 0 {w} {h}">',
    ]
    if background is not None:
        out.append(f'<rect x="0" y="0" width="{w}" height="{h}" fill={quoteattr(_colour(background))}/>')
    used: set[str] = set()
    for g in layer_order:
        idx = members[g]
        attrs = ['fill="none"', 'stroke-linecap="round"', 'stroke-linejoin="round"']
        if g is not None:
            attrs.insert(0, f"id={quoteattr(_group_id(g, used))}")
        same_colour = len({colours[i] for i in idx}) == 1
        same_width = not any(_varies(widths[i]) for i in idx) and len({widths[i] for i in idx}) == 1
        if same_colour:
            attrs.append(f"stroke={quoteattr(colours[idx[0]])}")
        if same_width:
            attrs.append(f'stroke-width="{_num(widths[idx[0]])}"')
        out.append("<g " + " ".join(attrs) + ">")
        for i in idx:
            if _varies(widths[i]):      # a filled outline; the centre line and widths as data
                wd = " ".join(_num(x) for x in np.round(widths[i], 2))
                out.append(f'<path fill={quoteattr(colours[i])} stroke="none" fill-rule="evenodd" '
                           f'd="{_outline(lines[i], widths[i])}" data-points="{_points(lines[i])}" '
                           f'data-widths="{wd}"/>')
                continue
            extra = ""
            if not same_colour:
                extra += f" stroke={quoteattr(colours[i])}"
            if not same_width:
                extra += f' stroke-width="{_num(widths[i])}"'
            out.append(f'<polyline{extra} points="{_points(lines[i])}"/>')
        out.append("</g>")
    out.append("</svg>")
    return "\n".join(out) + "\n"


def write_svg(
    path,
    polylines: Sequence[np.ndarray],
    width: float,
    height: float,
    *,
    stroke="#000000",
    stroke_width=1.5,
    background=None,
    groups: Sequence[str] | None = None,
) -> None:
    """Write polylines (each ``(M,2)`` pixel coordinates, y down) as an SVG 1.1 file.

    ``stroke``: one colour (CSS string or RGB floats in [0, 1]) or one per polyline.
    ``stroke_width``: one width in pixels, or one per polyline; a polyline's entry may be
    an array of widths per point, and where they vary the stroke is a filled outline
    ``<path>`` (its centre line and widths in ``data-points`` / ``data-widths``).  ``background``: None for
    transparent, or a colour drawn as a full-size rectangle.  ``groups``: a layer name
    per polyline; each layer becomes a ``<g id=name>`` (names made XML-safe and unique),
    in order of first appearance.  Coordinates have two decimals; polylines with fewer
    than two points are skipped.  The file is written to a temporary file in the same
    folder and renamed over ``path`` (:mod:`nprcli.fileio`); the folder must exist.
    """
    write_svg_text(path, svg_text(
        polylines, width, height, stroke=stroke, stroke_width=stroke_width, background=background, groups=groups
    ))


def write_svg_text(path, text: str) -> None:
    """Write an SVG document (``svg_text``) to ``path``: a temporary file in the same
    folder renamed over it (:mod:`nprcli.fileio`); the folder must exist."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise OutputError(f"cannot write SVG: folder {folder} does not exist", str(path),
                          "create the folder first")
    try:
        atomic_write_text(path, text)
    except OSError as exc:
        raise OutputError(f"cannot write SVG ({exc.strerror or exc})", str(path),
                          "check that the folder is writable and the disk not full") from None


_NUM = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _document(path_or_text) -> str:
    if isinstance(path_or_text, bytes):
        return path_or_text.decode("utf-8")
    if isinstance(path_or_text, str) and path_or_text.lstrip().startswith("<"):
        return path_or_text
    return Path(path_or_text).read_text(encoding="utf-8")


def svg_polylines(path_or_text, group: str | None = None) -> list[np.ndarray]:
    """Read the ``<polyline>`` elements of an SVG (a path, or the document text) back as
    ``(M,2)`` arrays in document order; only those inside ``<g id=group>`` when given."""
    root = ET.fromstring(_document(path_or_text))
    if group is not None:
        scopes = [g for g in root.iter(f"{{{SVG_NS}}}g") if g.get("id") == group]
        if not scopes:
            scopes = [g for g in root.iter("g") if g.get("id") == group]
    else:
        scopes = [root]
    out = []
    for scope in scopes:
        for el in scope.iter():
            tag = el.tag.rsplit("}", 1)[-1]
            text = el.get("points") if tag == "polyline" else el.get("data-points") if tag == "path" else None
            if text is not None:
                vals = np.array([float(x) for x in _NUM.findall(text)], dtype=np.float64)
                out.append(vals.reshape(-1, 2))
    return out


def svg_stroke_widths(path_or_text) -> list[np.ndarray]:
    """Per-point widths of each drawn line of an SVG that :func:`write_svg` wrote, in
    document order (a polyline's ``stroke-width``, its own or its group's, at every
    point; a variable-width path's ``data-widths``)."""
    text = _document(path_or_text)
    root = ET.fromstring(text)
    out = []

    def walk(el, inherited):
        width = el.get("stroke-width", inherited)
        tag = el.tag.rsplit("}", 1)[-1]
        if tag == "polyline":
            n = len(_NUM.findall(el.get("points", ""))) // 2
            out.append(np.full(n, float(width or 1.0)))
        elif tag == "path" and el.get("data-widths"):
            out.append(np.array([float(x) for x in _NUM.findall(el.get("data-widths"))]))
        for child in el:
            walk(child, width)

    walk(root, None)
    return out
