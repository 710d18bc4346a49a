"""Blue-noise point hierarchies on a triangle mesh's surface (stippling).

:func:`point_hierarchy` returns area-uniform points, each with a rank in [0, 1): every
prefix (the points of rank below q) is a blue-noise set of density q times the whole
set's, its points spread apart (a relaxed hierarchy, after Secord 2002), so a renderer
picks a continuous density by a rank threshold.  docs/styles.md
(``stipple``) tells how the renderer uses it; the measured cost is in
docs/performance.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PointHierarchy", "point_hierarchy", "poisson_subset", "surface_samples"]

#: maximal Poisson-disk sets in the plane hold about this many points per r^2
POISSON_PACKING = 0.68
#: points per chunk of the relaxation's (points, neighbours, 3) temporaries
_CHUNK = 1 << 16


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


def _closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The closest point to each p on triangle (a, b, c), all (..., 3) (Ericson's
    Voronoi-region test, vectorised)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("...i,...i", ab, ap), np.einsum("...i,...i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("...i,...i", ab, bp), np.einsum("...i,...i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("...i,...i", ab, cp), np.einsum("...i,...i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    tiny = 1e-300
    # inside the face
    den = np.maximum(va + vb + vc, tiny)
    v, w = vb / den, vc / den
    out = a + ab * v[..., None] + ac * w[..., None]
    # edges (bc, ca, ab), then vertices: later assignments take precedence
    e_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
    t = (d4 - d3) / np.maximum((d4 - d3) + (d5 - d6), tiny)
    out = np.where(e_bc[..., None], b + (c - b) * t[..., None], out)
    e_ca = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    t = d2 / np.maximum(d2 - d6, tiny)
    out = np.where(e_ca[..., None], a + ac * t[..., None], out)
    e_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    t = d1 / np.maximum(d1 - d3, tiny)
    out = np.where(e_ab[..., None], a + ab * t[..., None], out)
    out = np.where(((d1 <= 0) & (d2 <= 0))[..., None], a, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[..., None], b, out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[..., None], c, out)
    return out


class _Surface:
    """A triangle mesh that points moved along it are put back onto: the closest point
    among the point's own face and the faces whose centroids are nearest."""

    def __init__(self, v: np.ndarray, f: np.ndarray, fn: np.ndarray) -> None:
        from scipy.spatial import cKDTree

        self.a, self.b, self.c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        self.fn = fn
        self.tree = cKDTree((self.a + self.b + self.c) / 3.0)
        self.k = int(min(6, len(f)))

    def project(self, p: np.ndarray, face: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out, out_face = np.empty_like(p), np.empty_like(face)
        for s in range(0, len(p), _CHUNK):         # in chunks: (n, k, 3) temporaries otherwise
            pc, fc = p[s:s + _CHUNK], face[s:s + _CHUNK]
            near = self.tree.query(pc, k=self.k)[1].reshape(len(pc), -1)
            cand = np.concatenate([fc[:, None], near], axis=1)
            q = _closest_on_triangles(pc[:, None, :], self.a[cand], self.b[cand], self.c[cand])
            d = np.einsum("ijk,ijk->ij", q - pc[:, None, :], q - pc[:, None, :])
            best = np.argmin(np.where(np.isfinite(d), d, np.inf), axis=1)
            rows = np.arange(len(pc))
            out[s:s + _CHUNK], out_face[s:s + _CHUNK] = q[rows, best], cand[rows, best]
        return out, out_face


def _relax(pts: np.ndarray, face: np.ndarray, held, surface: _Surface, spacing: float,
           iterations: int) -> None:
    """Spread the points ``pts`` (N, 3), on faces ``face`` (N,), apart over the surface,
    the points of ``held`` (a cKDTree of them and their faces, or None) held: each is
    pushed off its nearest neighbours closer than ``spacing`` (on the same side of the
    surface) along its face's tangent plane, and put back onto the surface at the end
    (they move less than a spacing, the surface's distance from its tangent plane there a
    small part of it, and their neighbours are found once); one that the move takes off
    the surface, past a crease, stays where it was.  ``pts`` and ``face`` are updated in
    place."""
    from scipy.spatial import cKDTree

    if not len(pts):
        return
    h = float(spacing)
    n = surface.fn[face]
    p = pts.copy()
    if held is not None:
        held, held_face = held
        held_pts = held.data
        held_n = surface.fn[held_face]
    # the neighbours, found once (the points move less than a spacing)
    lists = []
    sources = [(cKDTree(p, balanced_tree=False, compact_nodes=False), None, n, 1)]
    if held is not None:
        sources.append((held, held_pts, held_n, 0))
    for tree, q, qn, skip in sources:
        k = int(min(6 + skip, tree.n))
        if k > skip:
            j = tree.query(p, k=k)[1].reshape(len(p), k)[:, skip:]
            lists.append((j, q, np.einsum("ik,ijk->ij", n, qn[j]) > -0.5))
    for _ in range(iterations):
        disp = np.zeros_like(p)
        for j, q, same in lists:
            src = p if q is None else q
            for s in range(0, len(p), _CHUNK):
                sl = slice(s, s + _CHUNK)
                diff = p[sl, None, :] - src[j[sl]]
                d = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
                push = np.where(same[sl], np.maximum(h - d, 0.0) / np.maximum(d, 1e-12 * h), 0.0)
                disp[sl] += 0.5 * np.einsum("ij,ijk->ik", push, diff)
        disp -= np.einsum("ij,ij->i", disp, n)[:, None] * n
        step = np.linalg.norm(disp, axis=1)
        disp *= (np.minimum(step, 0.5 * h) / np.maximum(step, 1e-12 * h))[:, None]
        p += disp
    q, qf = surface.project(p, face)
    # a point pushed off an edge of the surface into the air (a crease) would land on the
    # edge: it stays where it was
    off = np.linalg.norm(q - p, axis=1) <= 0.3 * np.linalg.norm(p - pts, axis=1) + 1e-9 * h
    pts[off], face[off] = q[off], qf[off]


def point_hierarchy(vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0,
                    candidates: float = 5.0, relax: int = 4) -> PointHierarchy:
    """About ``count`` blue-noise points on the surface of (vertices (V, 3), faces (F, 3)),
    ranked coarse to fine.

    Built from the coarsest level down (Secord's relaxed hierarchy): a level is a maximal
    Poisson-disk set of uniform candidates at its radius that holds every point of the
    coarser levels (dart throwing around them: the new points fill the holes they leave),
    whose new points are then spread apart with the coarser ones held (``relax``
    iterations, :func:`_relax`).  The radius shrinks a quarter octave a level (each
    level holds about 1.4x the one above) from a few hundred points to the finest,
    whose radius gives about ``count`` points from ``candidates`` x ``count``
    candidates.  The coarsest set comes first (random order within it), then each finer
    level's added points, those farthest from the coarser ones first.
    """
    from scipy.spatial import cKDTree

    rng = np.random.default_rng([int(seed), 0x5717])
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    twice = np.linalg.norm(fn, axis=1)
    area = float(0.5 * twice.sum())
    fn = fn / np.maximum(twice, 1e-300)[:, None]
    count = max(int(count), 16)
    cand, cand_face = surface_samples(v, f, int(candidates * count), rng)
    radius = float(np.sqrt(POISSON_PACKING * area / count))
    top = max(0, int(np.floor(2.0 * np.log2(count / 256.0)))) if count > 256 else 0
    surface = _Surface(v, f, fn) if relax else None
    pts = np.empty((0, 3))
    face = np.empty(0, np.int64)
    level = np.empty(0, np.int64)
    gap = np.empty(0)
    for lv in range(top, -1, -1):
        # candidates for this level: a prefix of the uniform ones (any prefix is uniform),
        # `candidates` times the points the level is expected to hold
        m = min(len(cand), int(np.ceil(candidates * count * 2.0 ** (-lv / 2.0))))
        r = radius * 2.0 ** (lv / 4.0)
        cp, cf = cand[:m], cand_face[:m]
        held = None
        if len(pts):
            # only the candidates in the holes the held points leave can be added
            held = cKDTree(pts, balanced_tree=False, compact_nodes=False)
            d, j = held.query(cp, distance_upper_bound=r)
            j = np.minimum(j, len(pts) - 1)
            free = d >= r
            # the nearest on the other side of a thin sheet: the next ones decide
            other = np.flatnonzero(~free & (np.einsum("ij,ij->i", fn[cf], fn[face[j]]) <= -0.5))
            if len(other):
                k = int(min(4, len(pts)))
                d, j = held.query(cp[other], k=k, distance_upper_bound=r)
                d, j = d.reshape(len(other), k), np.minimum(j.reshape(len(other), k), len(pts) - 1)
                near = (d < r) & (np.einsum("ik,ijk->ij", fn[cf[other]], fn[face[j]]) > -0.5)
                free[other] = ~near.any(axis=1)
            cp, cf = cp[free], cf[free]
        sel = np.flatnonzero(_greedy_mis(len(cp), _conflicts(cp, fn[cf], r), rng.random(len(cp))))
        new, new_face = cp[sel], cf[sel]
        if relax:
            # the hexagonal lattice's spacing at this level's density
            spacing = np.sqrt(2.0 / np.sqrt(3.0) * area / (len(pts) + len(new)))
            _relax(new, new_face, None if held is None else (held, face), surface, spacing, relax)
        # the distance of each new point from the coarser ones: the largest holes first
        new_gap = held.query(new)[0] if held is not None and len(new) else np.zeros(len(new))
        pts, face = np.concatenate([pts, new]), np.concatenate([face, new_face])
        level = np.concatenate([level, np.full(len(new), lv)])
        gap = np.concatenate([gap, new_gap])
    nrm = fn[face]
    # within a level, the points farthest from the coarser ones come first (largest holes
    # filled first), with a little jitter
    order = np.lexsort((-gap * (1.0 + 0.1 * rng.random(len(pts))), -level))
    n = len(order)
    return PointHierarchy(points=pts[order].astype(np.float32), normals=nrm[order].astype(np.float32),
                          rank=(np.arange(n, dtype=np.float64) / n).astype(np.float32), area=area)
