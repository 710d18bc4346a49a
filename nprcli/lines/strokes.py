"""Strokes: a frame's lines chained into polylines on screen, each point with a width.

Select -> chain -> shade, after Freestyle.  The merged segments of a frame
(:class:`~nprcli.lines.sources.LineSet`) are chained per line type where they share end
points (in model space, so chains follow the surface), projected to window pixels,
dropped where shorter than ``min_stroke``, smoothed (``smoothing`` passes of a
Laplacian that keeps corners and the ends of long segments: it is for the jaggies of a
dense contour, not the edges of a part), and given a width per point: the type's width times a
taper towards the ends (``taper``), a depth factor (nearer is heavier,
``weight_depth``), a light factor (heavier on the shadow side, ``weight_light``) and a
curvature factor (heavier where the stroke bends, ``weight_curvature``).  The raster
pass and the SVG writer draw the same strokes.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..config import Field, param
from ..geometry.chains import chain_flat
from .types import LINE_TYPES

#: corners sharper than this (degrees of turn) are kept by the smoothing
CORNER = 60.0
#: a run of points turning one way between two straight ones (each turning under
#: :data:`STRAIGHT` degrees) that turns at least this many degrees in all is a corner
#: too: a machined part's edges meeting at a shallow angle, or rounded into a fillet or an
#: arc between straight runs.  A jaggy of a tessellated contour is never alone -- a point
#: off the line turns its neighbours the other way by half as much.  A projection keeps
#: straight lines straight, so such a corner is one in every view of a turntable
CORNER_ALONE = 8.0
STRAIGHT = 0.5
#: the smoothing is for the jaggies of a dense mesh's contour, segments a few pixels long
#: (pixels at a 1024-px height): a point between segments up to ``SMOOTH_SHORT`` long is
#: smoothed fully, one next to a segment ``SMOOTH_LONG`` or longer not at all (a long
#: segment is the mesh's geometry: its ends stay), linearly between
SMOOTH_SHORT = 16.0
SMOOTH_LONG = 32.0
#: thinnest taper, as a fraction of the stroke's width
TAPER_MIN = 0.08
#: chained segment sets remembered per mesh (most recently used): the view-independent
#: lines (creases, boundaries, borders) chain to the same strokes in every view
CHAIN_MEMORY = 8


def stroke_params() -> dict[str, Field]:
    """Parameters of the strokes of a ``lines`` pass (sizes: pixels at a 1024-px height)."""
    return {
        "taper": param("float", 0.0, "length over which strokes thin to a point at their ends, in pixels "
                       "(0 = blunt ends)", (0.0, 400.0)),
        "weight_depth": param("float", 0.0, "nearer lines heavier: width x (model distance / depth)^k "
                              "(0 = off)", (0.0, 3.0)),
        "weight_light": param("float", 0.0, "lines heavier on the shadow side, thinner where lit: width x "
                              "(1 - k N.L) (0 = off)", (0.0, 0.95)),
        "weight_curvature": param("float", 0.0, "lines heavier where they bend (0 = off)", (0.0, 3.0)),
        "smoothing": param("int", 2, "smoothing passes over the chained strokes on screen (corners and long "
                           "segments are kept)",
                           (0, 20)),
        "min_stroke": param("float", 3.0, "strokes shorter than this many pixels are not drawn", (0.0, 100.0)),
        "min_width": param("float", 0.0, "no stroke thinner than this many pixels (and one output pixel) but "
                           "at its tapered ends, whatever the weights: full-black ink, not grey hairlines "
                           "(0 = off)", (0.0, 16.0)),
    }


@dataclass
class Strokes:
    """Polylines in window pixels of the internal size (x right, y up): stroke k is
    points ``offsets[k]:offsets[k+1]`` with line type ``types[k]``; per point its linear
    view ``depth``, full ``width`` (internal pixels) and ``strength`` (alpha factor)."""

    points: np.ndarray
    depth: np.ndarray
    width: np.ndarray
    strength: np.ndarray
    offsets: np.ndarray
    types: np.ndarray

    def __len__(self) -> int:
        return len(self.offsets) - 1

    @classmethod
    def empty(cls) -> "Strokes":
        z = np.zeros(0)
        return cls(np.zeros((0, 2)), z, z, z, np.zeros(1, np.int64), np.zeros(0, np.int64))

    def segment_index(self) -> np.ndarray:
        """Index i of every segment (point i to i + 1) inside a stroke."""
        last = np.zeros(len(self.points), bool)
        last[self.offsets[1:] - 1] = True
        return np.flatnonzero(~last)

    def point_stroke(self) -> np.ndarray:
        return np.repeat(np.arange(len(self)), np.diff(self.offsets))

    def arc_length(self) -> np.ndarray:
        """(M,) distance along its stroke from the stroke's start, internal pixels."""
        return _arc(self.points, self.offsets)[0]


# --------------------------------------------------------------------------- building

def _chained(mesh, segments: np.ndarray, tol: float):
    """``chain_flat(segments, tol)``, remembered on ``mesh`` by the segments' bytes (the
    last :data:`CHAIN_MEMORY` sets): a turntable's creases, boundaries and borders are
    the same segments in every view and chain once (a third of a CAD part's strokes)."""
    seg = np.ascontiguousarray(segments, np.float64)
    memory = mesh.derived(("chained-segments",), OrderedDict)
    key = (hashlib.blake2b(seg.reshape(-1).view(np.uint8), digest_size=16).digest(), seg.shape, tol)
    hit = memory.get(key)
    if hit is None:
        hit = memory[key] = chain_flat(seg, tol)
        while len(memory) > CHAIN_MEMORY:
            memory.popitem(last=False)
    else:
        memory.move_to_end(key)
    return hit


def _chain(lines, mesh, tol: float = 1e-9):
    """Chain per type: model points (M,3), strengths (M,), offsets, types, point normals'
    source positions.  Types whose lines are new every view (contours) are not looked up
    in the mesh's memory of chained sets."""
    pts, strength, offsets, types = [], [], [0], []
    for t in np.unique(lines.types):
        sel = lines.types == t
        seg = lines.segments[sel]
        c = chain_flat(seg, tol) if LINE_TYPES[t].per_view else _chained(mesh, seg, tol)
        if not len(c):
            continue
        nodes = c.endpoint_node.ravel()
        ok = nodes >= 0
        w = np.repeat(lines.strength[sel], 2)[ok]
        nn = int(c.point_node.max()) + 1
        node_strength = np.bincount(nodes[ok], weights=w, minlength=nn) / np.maximum(
            np.bincount(nodes[ok], minlength=nn), 1)
        pts.append(c.points)
        strength.append(node_strength[c.point_node])
        offsets.extend((c.offsets[1:] + offsets[-1]).tolist())
        types.append(np.full(len(c), t, np.int64))
    if not pts:
        return None
    return (np.concatenate(pts), np.concatenate(strength), np.asarray(offsets, np.int64),
            np.concatenate(types))


def _neighbours(offsets: np.ndarray, closed: np.ndarray, n: int):
    """prev, next index of every point within its stroke (itself at open ends; closed
    strokes wrap, skipping the repeated last point)."""
    idx = np.arange(n)
    prev, nxt = idx - 1, idx + 1
    first, last = offsets[:-1], offsets[1:] - 1
    prev[first] = np.where(closed, last - 1, first)
    nxt[last] = np.where(closed, first + 1, last)
    return prev, nxt


def _smooth(p: np.ndarray, z: np.ndarray, offsets, closed, iterations: int,
            px: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """``iterations`` Laplacian passes (each point to half itself, a quarter each
    neighbour) over window points ``p`` and depths ``z``.  Corners stay where they are:
    turns of :data:`CORNER` or more, turns of :data:`CORNER_ALONE` or more between
    straight neighbours, and the ends of long segments (a point's step is weighted by
    its longer segment, full up to :data:`SMOOTH_SHORT` ``* px``, none from
    :data:`SMOOTH_LONG` ``* px``).  So a pass moves a point at most a quarter of its
    longer segment, under ``SMOOTH_LONG / 4`` pixels, and the straight edges of a part
    and their corners not at all; ``px``: internal pixels per pixel at a 1024-px height."""
    if iterations <= 0 or len(p) < 3:
        return p, z
    prev, nxt = _neighbours(offsets, closed, len(p))
    d0, d1 = p - np.take(p, prev, axis=0), np.take(p, nxt, axis=0) - p
    l0, l1 = np.linalg.norm(d0, axis=1), np.linalg.norm(d1, axis=1)
    cos = np.einsum("ij,ij->i", d0, d1) / np.maximum(l0 * l1, 1e-12)
    turn = np.where((l0 > 0) & (l1 > 0), np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))), 0.0)
    weight = np.clip((SMOOTH_LONG * px - np.maximum(l0, l1)) / ((SMOOTH_LONG - SMOOTH_SHORT) * px), 0.0, 1.0)
    weight[turn >= CORNER] = 0.0
    weight[_turning_runs(d0, d1, turn, prev, nxt, offsets, closed)] = 0.0
    weight[offsets[:-1][~closed]] = 0.0                           # open ends stay
    weight[offsets[1:][~closed] - 1] = 0.0
    keep = np.flatnonzero(weight == 0.0)
    part = np.flatnonzero((weight > 0.0) & (weight < 1.0))
    w_part = weight[part][:, None]
    last, first = offsets[1:][closed] - 1, offsets[:-1][closed]
    for _ in range(iterations):
        # every point averaged, then the fixed ones put back and the partly weighted ones
        # moved their share (fewer gathers than averaging only the moving ones)
        p_new = 0.5 * p + 0.25 * (np.take(p, prev, axis=0) + np.take(p, nxt, axis=0))
        z_new = 0.5 * z + 0.25 * (z[prev] + z[nxt])
        p_new[keep], z_new[keep] = p[keep], z[keep]
        if len(part):
            p_new[part] = p[part] + w_part * (p_new[part] - p[part])
            z_new[part] = z[part] + w_part[:, 0] * (z_new[part] - z[part])
        p_new[last] = p_new[first]                              # closed strokes stay closed
        z_new[last] = z_new[first]
        p, z = p_new, z_new
    return p, z


def _turning_runs(d0, d1, turn, prev, nxt, offsets, closed) -> np.ndarray:
    """(M,) bool: the points of runs turning one way between two straight points
    (turning under :data:`STRAIGHT` degrees; an open end is straight) that turn
    :data:`CORNER_ALONE` degrees or more in all.  ``d0``, ``d1``: each point's incoming
    and outgoing segment, ``turn`` its turn in degrees, ``prev``/``nxt`` its neighbours
    (:func:`_neighbours`)."""
    cross = d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0]
    side = np.where(turn >= STRAIGHT, np.where(cross >= 0.0, 1, -1), 0)
    start = np.r_[True, side[1:] != side[:-1]]
    start[offsets[:-1]] = True
    run = np.cumsum(start) - 1
    first = np.flatnonzero(start)
    last = np.r_[first[1:], len(turn)] - 1
    total = np.bincount(run, weights=turn, minlength=len(first))
    before, after = prev[first], nxt[last]
    # a closed stroke that starts inside a run: its first and last runs are one (its last
    # point repeats the first, turn and all)
    s0, e = offsets[:-1][closed], offsets[1:][closed] - 1
    wrap = side[s0] != 0
    ra, rb = run[s0[wrap]], run[e[wrap]]
    two = ra != rb
    ra, rb = ra[two], rb[two]
    total[ra] += total[rb] - turn[e[wrap][two]]
    before[ra] = before[rb]
    alias = np.arange(len(first))
    alias[rb] = ra
    corner = (side[first] != 0) & (side[before] == 0) & (side[after] == 0) & (total >= CORNER_ALONE)
    return corner[alias[run]]


def _arc(p, offsets):
    """Arc length from each stroke's start (per point) and each stroke's length."""
    seg = np.r_[0.0, np.linalg.norm(np.diff(p, axis=0), axis=1)]
    seg[offsets[:-1]] = 0.0
    s = np.cumsum(seg)
    start = s[offsets[:-1]]
    s = s - np.repeat(start, np.diff(offsets))
    length = s[offsets[1:] - 1]
    return s, length


def point_normals(mesh, points: np.ndarray) -> np.ndarray:
    """Unit surface normals (model space) near model-space ``points`` (M,3): the smooth
    vertex normals of the three nearest vertices, weighted by inverse distance."""
    def build():
        from scipy.spatial import cKDTree

        return cKDTree(np.asarray(mesh.vertices, np.float64))
    tree = mesh.derived(("vertex-kdtree",), build)
    k = min(3, len(mesh.vertices))
    dist, idx = tree.query(points, k=k)
    dist, idx = np.asarray(dist).reshape(len(points), k), np.asarray(idx).reshape(len(points), k)
    w = 1.0 / np.maximum(dist, 1e-9)
    n = np.einsum("mk,mkj->mj", w, np.asarray(mesh.vertex_normals)[idx])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _off_the_contour(lines, camera, size, gap: float):
    """``lines`` without the suggestive-contour segments that run within ``gap`` internal
    pixels of the contour on screen: near a rim the two are one line, drawn once (as the
    contour), not a doubled or dashed pair."""
    from ..lines.sources import LineSet
    from .types import CONTOUR, SILHOUETTE, SUGGESTIVE

    sugg = np.flatnonzero(lines.types == SUGGESTIVE)
    rim = np.flatnonzero((lines.types == CONTOUR) | (lines.types == SILHOUETTE))
    if not len(sugg) or not len(rim):
        return lines
    from scipy.spatial import cKDTree

    mvp = camera.projection_matrix() @ camera.view_matrix() @ camera.model_matrix()

    def window(p):
        clip = np.c_[p, np.ones(len(p))] @ mvp.T
        return clip[:, :2] / clip[:, 3:4] * 0.5 * np.array(size, np.float64)

    seg = lines.segments[rim]
    # the contour's segments are a pixel or two long: their ends and midpoints sample it
    rim_pts = window(np.concatenate([seg[:, 0], seg[:, 1], seg.mean(axis=1)]))
    ss = lines.segments[sugg]
    probe = window(np.concatenate([ss[:, 0], ss[:, 1], ss.mean(axis=1)]))
    d, _ = cKDTree(rim_pts).query(probe, distance_upper_bound=gap)
    near = (d.reshape(3, -1) <= gap).all(axis=0)
    if not near.any():
        return lines
    keep = np.ones(len(lines), bool)
    keep[sugg[near]] = False
    return LineSet(lines.segments[keep], lines.types[keep], lines.strength[keep], lines.edges[keep])


def build_strokes(lines, mesh, camera, size: tuple[int, int], px: float, ssaa: int, widths,
                  params, light_view: np.ndarray) -> Strokes:
    """The strokes of ``lines`` for ``camera`` at the internal ``size``.

    ``widths``: full width per type code in output pixels; ``px``: internal pixels per
    size pixel; ``params``: the pass's parameters (:func:`stroke_params`);
    ``light_view``: unit vector towards the light in view space."""
    gap = float(params.get("contour_gap", 0.0)) * px
    if gap > 0:
        lines = _off_the_contour(lines, camera, size, gap)
    chained = _chain(lines, mesh)
    if chained is None:
        return Strokes.empty()
    pts, strength, offsets, types = chained
    n_strokes = len(types)
    closed = np.zeros(n_strokes, bool)
    two = np.diff(offsets) > 2
    closed[two] = np.all(pts[offsets[:-1][two]] == pts[offsets[1:][two] - 1], axis=1)

    mv = camera.view_matrix() @ camera.model_matrix()
    mvp = camera.projection_matrix() @ mv
    hom = np.c_[pts, np.ones(len(pts))]
    clip = hom @ mvp.T
    win = (clip[:, :2] / clip[:, 3:4] * 0.5 + 0.5) * np.array(size, np.float64)
    depth = -(hom @ mv.T)[:, 2]

    # short strokes (specks, dots of small bumps) go
    _, length = _arc(win, offsets)
    keep = length >= float(params["min_stroke"]) * px
    if not keep.all():
        sel = np.repeat(keep, np.diff(offsets))
        counts = np.diff(offsets)[keep]
        pts, win, depth, strength = pts[sel], win[sel], depth[sel], strength[sel]
        offsets = np.r_[0, np.cumsum(counts)].astype(np.int64)
        types, closed = types[keep], closed[keep]
    if not len(types):
        return Strokes.empty()

    win, depth = _smooth(win, depth, offsets, closed, int(params["smoothing"]), px)
    stroke_of = np.repeat(np.arange(len(types)), np.diff(offsets))
    base = np.asarray(widths, np.float64)[types] * ssaa
    w = base[stroke_of].copy()
    k = float(params["weight_depth"])
    if k > 0:
        ref = float(np.linalg.norm(camera.eye()))
        w *= np.clip(ref / np.maximum(depth, 1e-6), 0.25, 4.0) ** k
    k = float(params["weight_light"])
    if k > 0:
        light_model = mv[:3, :3].T @ np.asarray(light_view, np.float64)
        ndotl = point_normals(mesh, pts) @ light_model
        w *= np.clip(1.0 - k * ndotl, 0.05, 2.0)
    k = float(params["weight_curvature"])
    if k > 0:
        curvature = _smooth_curvature(win, offsets, closed, CURVATURE_SPAN * px)   # radians per internal px
        w *= 1.0 + k * np.minimum(1.0, curvature * 8.0 * px)
    m = float(params["min_width"])
    if m > 0:
        # full-black ink: never thinner than this (at least an output pixel) but at the taper
        w = np.maximum(w, max(m * px, float(ssaa)))
    strength = strength.astype(np.float64)
    taper = float(params["taper"]) * px
    if taper > 0:
        # the width is interpolated linearly between a stroke's points: a long straight
        # segment (a box edge is two points) would be thin all along between its two thin
        # ends, so the ramps get points of their own first
        free = _free_ends(pts, offsets)
        win, depth, w, strength, offsets = _ramp_points(win, depth, w, strength, offsets, free, taper)
        stroke_of = np.repeat(np.arange(len(types)), np.diff(offsets))
        s, length = _arc(win, offsets)
        ln = length[stroke_of]
        ramp = _ramp_length(length, free, taper)[stroke_of]
        t = np.minimum(np.where(free[stroke_of, 0], s / ramp, np.inf),
                       np.where(free[stroke_of, 1], (ln - s) / ramp, np.inf))
        t = TAPER_MIN + (1.0 - TAPER_MIN) * np.sqrt(np.clip(t, 0.0, 1.0))
        w *= t
    return Strokes(win, depth, w, strength, offsets, types)


#: arc length (pixels at a 1024-px height) over which the curvature of the curvature
#: weight is measured: the turn between the directions this far before and after a
#: point, so the jitter of a scan's chain (and its ends) does not swell into bulbs
CURVATURE_SPAN = 6.0


def _smooth_curvature(win: np.ndarray, offsets: np.ndarray, closed: np.ndarray, span: float) -> np.ndarray:
    """(M,) curvature per point in radians per pixel: the angle between the chords to the
    points ``span`` pixels of arc before and after it, over their length; 0 nearer an
    open end than ``span``."""
    s, length = _arc(win, offsets)
    stroke = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    gap = np.cumsum(np.r_[0.0, length[:-1] + 1.0])
    g = s + gap[stroke]
    ln = length[stroke]
    back, ahead = s - span, s + span
    wrap = closed[stroke]
    back = np.where(wrap, np.mod(back, np.maximum(ln, 1e-9)), np.maximum(back, 0.0))
    ahead = np.where(wrap, np.mod(ahead, np.maximum(ln, 1e-9)), np.minimum(ahead, ln))

    def at(arc):
        x = gap[stroke] + arc
        hi = np.clip(np.searchsorted(g, x, side="right"), offsets[stroke] + 1, offsets[stroke + 1] - 1)
        lo = hi - 1
        f = np.clip((x - g[lo]) / np.maximum(g[hi] - g[lo], 1e-12), 0.0, 1.0)
        return win[lo] + (win[hi] - win[lo]) * f[:, None]

    d0, d1 = win - at(back), at(ahead) - win
    l0, l1 = np.linalg.norm(d0, axis=1), np.linalg.norm(d1, axis=1)
    cos = np.einsum("ij,ij->i", d0, d1) / np.maximum(l0 * l1, 1e-12)
    turn = np.where((l0 > 1e-9) & (l1 > 1e-9), np.arccos(np.clip(cos, -1.0, 1.0)), 0.0)
    # within `span` of an open end a chain's last jitter (a hook at a junction) would be
    # all of the measure: none there
    # (and a small closed loop, a bump's contour, is all bend: none there either)
    inside = np.where(wrap, ln >= 4.0 * span, (s >= span) & (ln - s >= span))
    k = turn / np.maximum(l0 + l1, 1e-6) * 2.0 * inside
    # then averaged over 2 x span of arc each side: a cusp where the contour turns away
    # (and the stroke ends, hidden) swells the line gently instead of into a bulb
    seg = np.r_[0.0, np.linalg.norm(np.diff(win, axis=0), axis=1)]
    seg[offsets[:-1]] = 0.0
    c = np.cumsum(0.5 * (k + np.r_[0.0, k[:-1]]) * seg)           # integral of k along the arc
    c = c - np.repeat(c[offsets[:-1]], np.diff(offsets))

    def integral(arc):
        x = gap[stroke] + np.clip(arc, 0.0, ln)
        hi = np.clip(np.searchsorted(g, x, side="right"), offsets[stroke] + 1, offsets[stroke + 1] - 1)
        lo = hi - 1
        f = np.clip((x - g[lo]) / np.maximum(g[hi] - g[lo], 1e-12), 0.0, 1.0)
        return c[lo] + (c[hi] - c[lo]) * f

    a0, a1 = np.clip(s - 2.0 * span, 0.0, ln), np.clip(s + 2.0 * span, 0.0, ln)
    return (integral(a1) - integral(a0)) / np.maximum(a1 - a0, 1e-6)


#: points per taper ramp, at arc lengths taper x (k / RAMP_POINTS)^2 from each end (the
#: ramp's width grows as the square root of that distance)
RAMP_POINTS = 5


def _free_ends(pts: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(S, 2) bool: which ends (start, end) of each stroke are free -- no other stroke end
    at the same model point.  Strokes that meet at a junction (the corner of a box, a
    crease running into the contour) or close on themselves are not tapered there."""
    ends = np.concatenate([pts[offsets[:-1]], pts[offsets[1:] - 1]])
    _, inverse, counts = np.unique(ends, axis=0, return_inverse=True, return_counts=True)
    return (counts[inverse.reshape(-1)] == 1).reshape(2, -1).T


def _ramp_length(length: np.ndarray, free: np.ndarray, taper: float) -> np.ndarray:
    """Per stroke: the taper ramp's length, ``taper`` or the part of a short stroke that
    is its free ends' (half of it with two)."""
    return np.maximum(np.minimum(taper, length / np.maximum(free.sum(axis=1), 1)), 1e-9)


def _ramp_points(win, depth, width, strength, offsets, free, taper: float):
    """Insert points along the taper ramps at the free ends (``free`` (S,2), see
    :func:`_free_ends`) where the segments there are longer than the ramp's steps, so
    the width follows the ramp and is full past it.  Returns the new (points, depth,
    width, strength, offsets); the attributes are interpolated linearly (a ramp's step
    is a few pixels)."""
    n_strokes = len(offsets) - 1
    s, length = _arc(win, offsets)
    opened = np.flatnonzero(free.any(axis=1) & (length > 0))
    if not len(opened):
        return win, depth, width, strength, offsets
    ramp = _ramp_length(length, free, taper)[opened]
    frac = (np.arange(1, RAMP_POINTS + 1) / RAMP_POINTS) ** 2
    a = (ramp[:, None] * frac[None, :])
    arcs = np.concatenate([a, length[opened][:, None] - a], axis=1)        # (S, 2K)
    wanted = np.repeat(free[opened], RAMP_POINTS, axis=1).ravel()
    stroke = np.repeat(opened, arcs.shape[1])[wanted]
    arcs = arcs.ravel()[wanted]
    # the segment of each sample: global arc = stroke's start + arc, strokes one apart
    gap = np.cumsum(np.r_[0.0, length[:-1] + 1.0])                        # start of each stroke
    g = s + np.repeat(gap, np.diff(offsets))
    x = gap[stroke] + arcs
    hi = np.searchsorted(g, x, side="right")
    hi = np.clip(hi, offsets[stroke] + 1, offsets[stroke + 1] - 1)
    lo = hi - 1
    seg_len = g[hi] - g[lo]
    f = np.clip((x - g[lo]) / np.maximum(seg_len, 1e-12), 0.0, 1.0)
    # only where the sample is away from the segment's ends (dense strokes get none)
    step = np.repeat(ramp / RAMP_POINTS, 2 * RAMP_POINTS)[wanted]
    far = (np.minimum(f, 1.0 - f) * seg_len > 0.25 * np.minimum(step, 4.0)) & (seg_len > 0)
    if not far.any():
        return win, depth, width, strength, offsets
    lo, f, stroke = lo[far], f[far], stroke[far]
    # unique insertions, in order along each segment
    key = lo + f
    order = np.argsort(key, kind="stable")
    lo, f, stroke, key = lo[order], f[order], stroke[order], key[order]
    uniq = np.r_[True, np.diff(key) > 1e-9]
    lo, f, stroke, key = lo[uniq], f[uniq], stroke[uniq], key[uniq]

    def lerp(v):
        ff = f if v.ndim == 1 else f[:, None]
        return v[lo] + (v[lo + 1] - v[lo]) * ff

    all_key = np.r_[np.arange(len(win), dtype=np.float64), key]
    order = np.argsort(all_key, kind="stable")
    out = [np.concatenate([v, lerp(v)])[order] for v in (win, depth, width, strength)]
    added = np.bincount(stroke, minlength=n_strokes)
    new_offsets = offsets + np.r_[0, np.cumsum(added)]
    return (*out, new_offsets.astype(np.int64))
