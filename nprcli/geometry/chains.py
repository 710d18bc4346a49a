"""Chaining line segments into polylines.

Segments (feature edges, contour pieces, projected to 2D or not) come unordered.  They
are joined at shared end points into polylines through a graph of end points: nodes of
degree 2 are passed through, every other node (a free end, a T-junction, a crossing)
ends the polylines that meet there.  Closed loops repeat their first point at the end.

The work is vectorised and O(N) apart from two sorts: end points are merged by a hash
of their quantised positions, and linked-list ranking (pointer jumping, which also finds
the pure cycles; random splitters first for long inputs) orders all segments at once.
Python loops only run over the rounds of those.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Chains", "chain_flat", "chain_segments", "clip_polylines_by_mask", "is_closed"]


@dataclass
class Chains:
    """Polylines, flat: ``points`` (M,D), polyline k is ``points[offsets[k]:offsets[k+1]]``
    (closed loops repeat their first point); ``point_node`` (M,) the node of each point,
    ``endpoint_node`` (N,2) the node of each input segment's ends (-1 for dropped,
    non-finite segments), so per-segment attributes can be carried to the points."""

    points: np.ndarray
    offsets: np.ndarray
    point_node: np.ndarray
    endpoint_node: np.ndarray

    def __len__(self) -> int:
        return len(self.offsets) - 1


_MIX = (0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9, 0x27D4EB2F165667C5)


def _node_ids(points: np.ndarray, tol: float):
    """Node id per point: points whose quantised positions are equal share an id.

    Ids are ordered by a hash of the quantised position, so they do not depend on the
    input order; a hash collision (checked) falls back to a lexicographic sort.
    Returns the id per point and the coordinates per node (those of its first point in
    input order).
    """
    if tol > 0:
        q = np.floor(points / tol + 0.5).astype(np.int64)
    else:
        q = (points + 0.0).view(np.int64)  # bit patterns; -0.0 folded into 0.0
    qu = q.view(np.uint64)
    h = np.zeros(len(q), np.uint64)
    with np.errstate(over="ignore"):
        for i in range(q.shape[1]):
            h ^= qu[:, i] * np.uint64(_MIX[i % 4])
            h = (h ^ (h >> np.uint64(29))) * np.uint64(_MIX[(i + 1) % 4])
    order = np.argsort(h)  # unstable (twice as fast): a node's first point is found below
    hs = h[order]
    new = np.empty(len(q), dtype=bool)
    new[0] = True
    np.not_equal(hs[1:], hs[:-1], out=new[1:])
    qs = np.take(q, order, axis=0)   # row gathers: np.take is the fast one
    firsts = np.flatnonzero(new)
    gid = np.cumsum(new) - 1
    if np.any(qs != np.take(qs, firsts[gid], axis=0)):  # collision: two positions share a hash
        order = np.lexsort(q.T[::-1])
        qs = q[order]
        np.any(qs[1:] != qs[:-1], axis=1, out=new[1:])
        gid = np.cumsum(new) - 1
        firsts = np.flatnonzero(new)
    node = np.empty(len(q), np.int64)
    node[order] = gid
    return node, np.take(points, np.minimum.reduceat(order, firsts), axis=0)


#: below this many elements lists are ranked by plain pointer jumping (a few rounds over
#: short arrays); above it random splitters first cut them into short pieces
JUMP_BELOW = 1 << 16


def _jump(prev: np.ndarray, cycles: bool = False):
    """:func:`_rank` by pointer jumping: each round every element not yet at its root
    adds its pointer's distance and skips to its pointer's pointer.

    With ``cycles`` the pointers may also form cycles.  Each element then also keeps the
    lowest element of the stretch it has looked back over (2^k elements after k rounds)
    and how far back that is; a round in which no element reaches a root and no lowest
    element changes leaves only elements of cycles, each knowing its cycle's lowest
    element.  Those are rooted there, as if the cycle were cut before it.  Returns
    (root, distance, the elements on cycles)."""
    n = len(prev)
    has_prev = prev >= 0
    up = np.where(has_prev, prev, np.arange(n))
    dist = has_prev.astype(np.int64)
    active = np.flatnonzero(has_prev)
    if cycles:
        low = np.arange(n)
        back = np.zeros(n, np.int64)
    for _ in range(2 * 64):
        if len(active) == 0:
            return up, dist, active
        ua = up[active]
        changed = False
        if cycles:
            lu = low[ua]
            take = np.flatnonzero(lu < low[active])
            if len(take):
                changed = True
                at = active[take]
                low[at] = lu[take]
                back[at] = dist[at] + back[ua[take]]
        dist[active] += dist[ua]
        nu = up[ua]
        up[active] = nu
        went = len(active)
        active = active[has_prev[nu]]
        if cycles and len(active) == went and not changed:
            up[active], dist[active] = low[active], back[active]
            return up, dist, active
    raise RuntimeError("linked lists contain a cycle")  # pragma: no cover - prev must describe lists


def _rank(prev: np.ndarray, spacing: int = 16):
    """Root and distance to the root of every element of a forest of linked lists
    given by predecessor pointers (-1 at the roots; no cycles).

    Short forests are ranked by pointer jumping (:func:`_jump`).  In long ones random
    splitters (about one in ``spacing``, plus the roots) walk forward in lockstep until
    the next splitter, which cuts the lists into short pieces; the list of splitters is
    then ranked by pointer jumping.  O(n) work; the result does not depend on the
    splitters.
    """
    n = len(prev)
    if n < JUMP_BELOW:
        return _jump(prev)[:2]
    idx = np.arange(n)
    has_prev = prev >= 0
    nxt = np.full(n, -1, np.int64)
    nxt[prev[has_prev]] = idx[has_prev]
    split = ~has_prev | (np.random.default_rng(0).random(n) < 1.0 / spacing)
    sp = np.flatnonzero(split)
    owner = np.empty(n, np.int64)
    offset = np.zeros(n, np.int64)
    owner[sp] = np.arange(len(sp))
    walker = np.arange(len(sp))
    cur = nxt[sp]
    step = 1
    while True:
        ok = cur >= 0
        walker, cur = walker[ok], cur[ok]
        ok = ~split[cur]
        walker, cur = walker[ok], cur[ok]
        if len(cur) == 0:
            break
        owner[cur] = walker
        offset[cur] = step
        cur = nxt[cur]
        step += 1
    # Pointer jumping over the splitters, weighted by the piece lengths.
    ps = prev[sp]
    sprev = np.where(ps >= 0, owner[np.maximum(ps, 0)], -1)
    m = len(sp)
    up = np.where(sprev < 0, np.arange(m), sprev)
    d = np.where(ps >= 0, offset[np.maximum(ps, 0)] + 1, 0)
    active = np.flatnonzero(sprev >= 0)
    for _ in range(64):
        if len(active) == 0:
            break
        ua = up[active]
        uu = up[ua]
        d[active] += d[ua]
        up[active] = uu
        active = active[uu != ua]
    else:  # pragma: no cover - prev must describe lists, not cycles
        raise RuntimeError("linked lists contain a cycle")
    return sp[up][owner], d[owner] + offset


def chain_flat(segments, tol: float = 1e-6) -> Chains:
    """Join segments ``(N,2,D)`` (D = 2 or 3) that share end points into polylines.

    End points are merged when they fall in the same cell of a grid of step ``tol``
    (quantisation: two points closer than ``tol`` but on either side of a cell border
    stay apart; points computed identically always merge; ``tol`` 0 merges only exactly
    equal points).  Zero-length and duplicate
    segments (either direction) are dropped.  Closed loops repeat the first point at the
    end.  Polylines stop at nodes
    where other than two segments meet (free ends, T-junctions, crossings).

    The result does not depend on the order or direction of the input segments: nodes
    are numbered by a hash of their position, and polylines, their direction and the
    start of closed loops follow from that numbering (up to which of several merged
    points gives a node its coordinates).
    """
    seg = np.asarray(segments, dtype=np.float64)
    if seg.size and (seg.ndim != 3 or seg.shape[1] != 2):
        raise ValueError(f"segments must have shape (N,2,D), got {seg.shape}")
    dim = seg.shape[2] if seg.ndim == 3 else 2
    finite = np.isfinite(seg).all(axis=(1, 2)) if seg.size else np.zeros(0, bool)
    end_node = np.full((len(seg), 2), -1, np.int64)
    empty = Chains(np.zeros((0, dim)), np.zeros(1, np.int64), np.zeros(0, np.int64), end_node)
    seg = seg[finite] if seg.size else seg
    if len(seg) == 0:
        return empty
    node, xyz = _node_ids(seg.reshape(-1, dim), tol)
    end_node[finite] = node.reshape(-1, 2)
    empty.endpoint_node = end_node
    nn = len(xyz)
    u, w = node[0::2], node[1::2]
    keep = u != w
    lo = np.minimum(u, w)[keep]
    hi = np.maximum(u, w)[keep]
    if len(lo) == 0:
        return empty
    ekey = np.sort(lo * np.int64(nn) + hi)  # canonical edges ...
    ekey = ekey[np.r_[True, ekey[1:] != ekey[:-1]]]  # ... without duplicates
    lo = ekey // nn
    hi = ekey % nn
    ne = len(ekey)

    # Half-edges: 2e runs lo -> hi, 2e+1 runs hi -> lo.
    nh = 2 * ne
    tail = np.empty(nh, np.int64)
    head = np.empty(nh, np.int64)
    tail[0::2], tail[1::2] = lo, hi
    head[0::2], head[1::2] = hi, lo
    deg = np.bincount(tail, minlength=nn)

    # Predecessor of h (leaving node n): if n has degree 2, the twin of the other
    # half-edge leaving n, i.e. the half-edge that arrives at n along the other edge.
    hid = np.arange(nh, dtype=np.int64)
    out_sum = np.bincount(tail, weights=hid, minlength=nn)  # exact below 2**53
    prev = np.full(nh, -1, np.int64)
    through = np.flatnonzero(deg[tail] == 2)
    prev[through] = (out_sum[tail[through]].astype(np.int64) - through) ^ 1

    # Pure cycles (every node of degree 2) have no free end: cut each one at its lowest
    # edge, keep the direction lo -> hi of that edge and drop the other direction.
    drop = np.zeros(nh, dtype=bool)
    if not (deg == 2).any():
        root, dist = _rank(prev)
    elif nh < JUMP_BELOW:
        # one pointer jumping ranks the lists and roots each cycle at its lowest half-edge
        root, dist, cyc = _jump(prev, cycles=True)
        drop[root[cyc] | 1] = True
    else:
        from .components import connected_components

        ncomp, comp = connected_components(nn, lo, hi)
        has_break = np.zeros(ncomp, dtype=bool)
        has_break[comp[deg != 2]] = True
        ecomp = comp[lo]
        lowest = np.full(ncomp, ne, np.int64)
        np.minimum.at(lowest, ecomp, np.arange(ne, dtype=np.int64))
        cut = lowest[(~has_break) & (lowest < ne)]
        prev[2 * cut] = -1
        prev[2 * cut + 1] = -1
        drop[2 * cut + 1] = True
        root, dist = _rank(prev)

    size = np.bincount(root, minlength=nh)
    roots = np.flatnonzero(size)  # ascending: the canonical order of the output
    at_end = dist == size[root] - 1
    last = np.empty(nh, np.int64)
    last[root[at_end]] = hid[at_end]
    # Every open chain is found once from each end; keep the one whose first half-edge
    # is lower than the reverse chain's first half-edge (the twin of this one's last).
    roots = roots[~drop[roots] & (roots < (last[roots] ^ 1))]
    if len(roots) == 0:
        return empty
    npts = size[roots] + 1
    offsets = np.concatenate([[0], np.cumsum(npts)])
    chain_at = np.full(nh, -1, np.int64)
    chain_at[roots] = offsets[:-1]
    member = np.flatnonzero(chain_at[root] >= 0)
    out = np.empty(offsets[-1], np.int64)
    out[offsets[:-1]] = tail[roots]
    out[chain_at[root[member]] + 1 + dist[member]] = head[member]
    return Chains(xyz[out], offsets, out, end_node)


def chain_segments(segments, tol: float = 1e-6) -> list[np.ndarray]:
    """Join segments ``(N,2,D)`` that share end points into polylines: :func:`chain_flat`
    as a list of ``(M,D)`` float64 arrays."""
    c = chain_flat(segments, tol)
    bounds = c.offsets.tolist()
    return [c.points[a:b] for a, b in zip(bounds[:-1], bounds[1:])]


def is_closed(polyline: np.ndarray) -> bool:
    """True when the polyline ends where it starts (and has at least 3 points)."""
    p = np.asarray(polyline)
    return len(p) >= 3 and bool(np.array_equal(p[0], p[-1]))


def clip_polylines_by_mask(polylines, masks, min_points: int = 2) -> list[np.ndarray]:
    """Split polylines where a per-point flag is False (e.g. hidden points).

    Points whose flag is False are removed together with the segments touching them;
    each run of True points with at least ``min_points`` points becomes a polyline.  A
    closed loop (first point equal to the last) that is visible across its seam yields
    one polyline running across the seam, and stays closed when fully visible.
    """
    out: list[np.ndarray] = []
    for p, m in zip(polylines, masks):
        p = np.asarray(p)
        m = np.asarray(m, dtype=bool).reshape(-1)
        if len(m) != len(p):
            raise ValueError("each mask needs one flag per point")
        if m.all():
            if len(p) >= min_points:
                out.append(p)
            continue
        if is_closed(p):
            core = p[:-1]
            mc = m[:-1].copy()
            mc[0] &= m[-1]
            k = int(np.argmin(mc))  # first hidden point
            core = np.roll(core, -k, axis=0)
            mc = np.roll(mc, -k)
            p, m = core, mc
        d = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
        for s, e in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):
            if e - s >= min_points:
                out.append(p[s:e])
    return out
