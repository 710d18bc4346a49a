"""Blue-noise point hierarchies on a triangle mesh's surface (stippling).

:func:`point_hierarchy` returns area-uniform points, each with a rank in [0, 1): every
prefix (the points of rank below q) is a Poisson-disk set of density q times the whole
set's, so a renderer picks a continuous density by a rank threshold.  docs/styles.md
(``stipple``) tells how the renderer uses it; the measured cost is in
docs/performance.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PointHierarchy", "point_hierarchy", "poisson_subset", "surface_samples"]

#: maximal Poisson-disk sets in the plane hold about this many points per r^2
POISSON_PACKING = 0.68


@dataclass
class PointHierarchy:
    """Points on a surface, ordered coarse to fine.

    ``points`` (N, 3) float32 model space, ``normals`` (N, 3) float32 face normals,
    ``rank`` (N,) float32 in [0, 1), ascending (row i has rank i / N), ``area`` the
    surface area the points cover: the whole set has ``N / area`` points per unit area.
    """

    points: np.ndarray
    normals: np.ndarray
    rank: np.ndarray
    area: float

    @property
    def density(self) -> float:
        return len(self.points) / max(self.area, 1e-12)


def surface_samples(vertices: np.ndarray, faces: np.ndarray, count: int, rng: np.random.Generator):
    """``count`` points uniform by area: (points (count, 3), face index (count,)).

    vertices (V, 3), faces (F, 3)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    cum = np.cumsum(area)
    face = np.searchsorted(cum, rng.random(count) * cum[-1], side="right")
    face = np.minimum(face, len(f) - 1)
    r1 = np.sqrt(rng.random(count))
    r2 = rng.random(count)
    w0, w1, w2 = 1.0 - r1, r1 * (1.0 - r2), r1 * r2
    pts = a[face] * w0[:, None] + b[face] * w1[:, None] + c[face] * w2[:, None]
    return pts, face


def _conflicts(points: np.ndarray, normals: np.ndarray, radius: float) -> np.ndarray:
    """Pairs (P, 2) of points closer than ``radius`` on the same side of the surface
    (two sides of a thin sheet do not push each other's points away)."""
    from scipy.spatial import cKDTree

    # an unbalanced tree builds in half the time and finds the same pairs
    tree = cKDTree(points, balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    del tree
    if len(pairs):
        same = np.empty(len(pairs), bool)
        for s in range(0, len(pairs), 1 << 18):      # in chunks: two (P, 3) gathers otherwise
            pc = pairs[s:s + (1 << 18)]
            same[s:s + (1 << 18)] = np.einsum("ij,ij->i", np.take(normals, pc[:, 0], axis=0),
                                              np.take(normals, pc[:, 1], axis=0)) > -0.5
        pairs = pairs[same]
    return pairs


def _greedy_mis(n: int, pairs: np.ndarray, priority: np.ndarray) -> np.ndarray:
    """The greedy maximal independent set by ascending ``priority`` (what dart throwing
    in that order would keep), in parallel rounds: a point whose priority is below that
    of every undecided neighbour is taken, and its neighbours are dropped.  Returns a
    bool mask (n,)."""
    import scipy.sparse as sp

    state = np.zeros(n, np.int8)          # 0 undecided, 1 taken, -1 dropped
    # both directions of every pair, grouped by source (a sparse matrix's rows: a
    # counting sort, several times faster than an argsort of millions of pairs)
    adj = sp.coo_matrix((np.ones(2 * len(pairs), np.int8),
                         (np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]]))),
                        shape=(n, n)).tocsr()
    dst = adj.indices
    src = np.repeat(np.arange(n, dtype=dst.dtype), np.diff(adj.indptr))
    del adj                               # kept grouped by source: filtering keeps the order
    while True:
        und = state == 0
        if not und.any():
            break
        live = und[src] & und[dst]
        src, dst = src[live], dst[live]
        low = np.full(n, np.inf)
        if len(src):
            starts = np.flatnonzero(np.r_[True, src[1:] != src[:-1]])
            low[src[starts]] = np.minimum.reduceat(priority[dst], starts)
        take = und & (priority < low)
        state[take] = 1
        if len(src):
            state[dst[take[src]]] = -1
    return state == 1


def poisson_subset(points: np.ndarray, normals: np.ndarray, radius: float, rng: np.random.Generator,
                   keep: np.ndarray | None = None) -> np.ndarray:
    """Indices of a maximal Poisson-disk subset of ``points`` (N, 3) at ``radius``
    (dart throwing in a random order; the points in ``keep`` first)."""
    priority = rng.random(len(points))
    if keep is not None:
        priority[keep] -= 1.0
    return np.flatnonzero(_greedy_mis(len(points), _conflicts(points, normals, radius), priority))


def point_hierarchy(vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0,
                    candidates: float = 5.0) -> PointHierarchy:
    """About ``count`` blue-noise points on the surface of (vertices (V, 3), faces (F, 3)),
    ranked coarse to fine.

    ``candidates`` x ``count`` uniform samples are thinned to a maximal Poisson-disk set
    whose radius gives about ``count`` points; that set is thinned again at radius
    x sqrt(2) (about half the points), and so on down to a few hundred.  The coarsest
    set comes first (random order within it), then each finer level's added points.
    """
    rng = np.random.default_rng([int(seed), 0x5717])
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    twice = np.linalg.norm(fn, axis=1)
    area = float(0.5 * twice.sum())
    fn = fn / np.maximum(twice, 1e-300)[:, None]
    count = max(int(count), 16)
    pts, face = surface_samples(v, f, int(candidates * count), rng)
    nrm = fn[face]
    radius = float(np.sqrt(POISSON_PACKING * area / count))
    sel = poisson_subset(pts, nrm, radius, rng)
    pts, nrm = pts[sel], nrm[sel]
    # level of each point: 0 = finest only; coarser subsets nest inside finer ones, a
    # quarter octave of radius apart (each holds about 0.7 of the one below)
    level = np.zeros(len(pts), np.int64)
    idx = np.arange(len(pts))
    k = 0
    while len(idx) > 256:
        k += 1
        sub = poisson_subset(pts[idx], nrm[idx], radius * 2.0 ** (k / 4.0), rng)
        if len(sub) == len(idx):
            break
        idx = idx[sub]
        level[idx] = k
    # within a level, the points farthest from the coarser ones come first (largest holes
    # filled first), with a little jitter
    from scipy.spatial import cKDTree

    gap = np.zeros(len(pts))
    for j in range(k):
        new, old = np.flatnonzero(level == j), np.flatnonzero(level > j)
        if len(new) and len(old):
            gap[new] = cKDTree(pts[old]).query(pts[new])[0]
    order = np.lexsort((-gap * (1.0 + 0.1 * rng.random(len(pts))), -level))
    n = len(order)
    return PointHierarchy(points=pts[order].astype(np.float32), normals=nrm[order].astype(np.float32),
                          rank=(np.arange(n, dtype=np.float64) / n).astype(np.float32), area=area)
