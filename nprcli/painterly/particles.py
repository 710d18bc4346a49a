"""Surface particles for coherent painterly animation (after Meier 1996, "Painterly
rendering for animation"): seeded points on the mesh surface, one set per brush layer,
that the GPU painter projects every frame (docs/painterly.md, "Coherent mode").

Particles are sampled once per mesh, brush set and density, area-weighted and seeded,
so the same surface point carries the same stroke in every frame of a turn.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

#: Most particles of one set (bounds memory for tiny brushes on huge framings).
MAX_PARTICLES = 400_000
#: How many times the first layer's strokes cover the surface (density 1, f_grid 1).
COVERAGE = 5.0
#: Density steps per octave: framings within 2**(1/8) of each other share a set.
_DENSITY_STEPS = 8
#: floats per particle (see ParticleSet)
FLOATS = 17
#: the normal's gradients are smoothed over this many of the first layer's steps (one
#: radius each): about the reference's blur at that layer (sigma f_sigma R, gradient over
#: 2.5 R)
GRADIENT_SMOOTH = 2.5


@dataclass(frozen=True)
class ParticleSet:
    """Particles in paint order (layer by layer, largest brush first, then a seeded
    permutation).  ``data`` (P, 17) float32: model-space position (3), smooth normal (3),
    layer index, a uniform random number in [0, 1) (colour jitter, fading), and the
    surface gradients of the normal's x, y and z (3 x 3, model units; see
    :func:`normal_gradients`) -- the stroke's direction on the surface follows from them
    and the light, the same in every view."""

    data: np.ndarray
    layer_counts: tuple

    def __len__(self) -> int:
        return int(self.data.shape[0])


def quantised_density(px_per_unit: float) -> float:
    """``px_per_unit`` rounded to a step of 2**(1/8), so nearby framings share particles."""
    if not (px_per_unit > 0 and math.isfinite(px_per_unit)):
        raise ValueError(f"particle density needs a positive scale, got {px_per_unit!r}")
    return float(2.0 ** (round(math.log2(px_per_unit) * _DENSITY_STEPS) / _DENSITY_STEPS))


def layer_counts(area: float, px_per_unit: float, radii, f_grid: float, density: float = 1.0,
                 min_length: int = 4, max_length: int = 16) -> list[int]:
    """Particles per layer, so that the first layer's strokes cover the surface about
    ``COVERAGE / sqrt(f_grid)`` (5) times over and each finer layer's (drawn only where the
    reference has detail at its scale) ``2.5 / sqrt(f_grid)`` times, times ``density``:
    ``area``
    (model units squared) at
    ``px_per_unit`` pixels per model unit, over the area of one stroke of radius ``R``
    pixels -- a disc for dabs, plus ``2 R`` times the mean length
    ``(min_length + max_length) / 2`` radii for strokes (each stroke's length is fixed
    between the two).
    Hertzmann's grid (one start per ``f_grid R`` cell) covers a first layer of long
    strokes ten to thirty times over; the coherent painter has an underpainting, so
    fewer strokes leave no holes.  The total is capped at :data:`MAX_PARTICLES`."""
    counts = []
    coverage = COVERAGE * float(density) / math.sqrt(max(float(f_grid), 0.05))
    mean_len = 0.5 * (int(min_length) + int(max_length))                 # radii
    for i, r in enumerate(radii):
        rr = max(float(r), 0.5) / px_per_unit                               # model units
        stroke = math.pi * rr * rr + 2.0 * rr * mean_len * rr
        counts.append(max(1, int(round((coverage if i == 0 else 0.625 * coverage) * area / stroke))))
    total = sum(counts)
    if total > MAX_PARTICLES:
        counts = [max(1, int(c * MAX_PARTICLES / total)) for c in counts]
    return counts


def normal_gradients(positions: np.ndarray, normals: np.ndarray, triangles: np.ndarray,
                     smooth: float = 0.0) -> np.ndarray:
    """Per vertex, the surface gradients of the smooth normal's three components
    ((N, 9): d n_x, d n_y, d n_z, each a model-space vector in the tangent plane, per model
    unit): the normals smoothed over about ``smooth`` model units (repeated averaging
    with the neighbours along the mesh's edges), interpolated linearly over each
    triangle, each triangle's constant gradient averaged over a vertex's triangles by
    area.  The gradient of ``n . l`` for any light ``l`` is
    ``l_x d n_x + l_y d n_y + l_z d n_z``: its level sets, the isophotes of a light fixed
    on the model, are curves fixed on the surface.  Vertices split at creases share no
    edge, so the smoothing stops at creases."""
    pos = np.asarray(positions, np.float64)
    nrm = np.asarray(normals, np.float64)
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    nv = len(pos)
    if len(tri) == 0 or nv == 0:
        return np.zeros((nv, 9), np.float64)
    p0, p1, p2 = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    sm = nrm
    if smooth > 0.0:
        edge = float(np.mean(np.linalg.norm(p1 - p0, axis=1)))
        iters = int(min(160, math.ceil(2.0 * (smooth / max(edge, 1e-12)) ** 2)))
        if iters > 0:
            sm = _smoothed(nrm, tri, iters)
            sm /= np.maximum(np.linalg.norm(sm, axis=1, keepdims=True), 1e-12)
    cr = np.cross(p1 - p0, p2 - p0)
    area2 = np.linalg.norm(cr, axis=1)                                   # twice the area
    inv = 1.0 / np.maximum(area2, 1e-30)
    fn = cr * inv[:, None]
    # grad of the linear basis function of vertex i: N x (the edge opposite i) / 2A
    g1 = np.cross(fn, p0 - p2) * inv[:, None]
    g2 = np.cross(fn, p1 - p0) * inv[:, None]
    n0, n1, n2 = sm[tri[:, 0]], sm[tri[:, 1]], sm[tri[:, 2]]
    # (F, 3 components, 3 space): d n_c = (n1_c - n0_c) g1 + (n2_c - n0_c) g2
    jac = (n1 - n0)[:, :, None] * g1[:, None, :] + (n2 - n0)[:, :, None] * g2[:, None, :]
    jac = jac.reshape(-1, 9) * area2[:, None]
    idx = tri.ravel()
    weight = np.bincount(idx, weights=np.repeat(area2, 3), minlength=nv)
    out = np.empty((nv, 9), np.float64)
    for c in range(9):
        out[:, c] = np.bincount(idx, weights=np.repeat(jac[:, c], 3), minlength=nv)
    out /= np.maximum(weight, 1e-30)[:, None]
    # keep the gradients in the tangent plane of the vertex
    g = out.reshape(-1, 3, 3)
    g -= (g @ nrm[:, :, None]) * nrm[:, None, :]
    return g.reshape(-1, 9)


#: vertex-iterations of the smoothing past which scipy's sparse product is used: its
#: import (about 0.3 s on a 2-core VM, most of it array-API and f2py modules) costs more
#: than the numpy form below up to about there; both give the same bits
_SPARSE_FROM = 6_000_000


def _smoothed(nrm: np.ndarray, tri: np.ndarray, iters: int, sparse_from: int = _SPARSE_FROM) -> np.ndarray:
    """``iters`` steps of ``x <- keep x + W x`` on the normals ``nrm`` (N, 3): ``W`` the
    mesh's edge adjacency, each row scaled by ``0.5 / degree`` (``keep`` 0.5; a vertex on
    no edge keeps its normal).  The same arithmetic, in the same order, as the CSR
    product ``scipy.sparse.csr_matrix((w[rows], (rows, cols))) @ x`` (per row, the
    neighbours in increasing index, each term ``w * x`` added in turn to 0), so the
    result is bit for bit that; without scipy's import where the mesh is small enough
    (``nv * iters`` up to ``sparse_from``) and scipy.sparse is not imported already."""
    nv = len(nrm)
    a = np.concatenate([tri[:, 0], tri[:, 1], tri[:, 2]])
    b = np.concatenate([tri[:, 1], tri[:, 2], tri[:, 0]])
    key = np.sort(np.minimum(a, b) * nv + np.maximum(a, b))
    key = key[np.concatenate([[True], key[1:] != key[:-1]])]     # np.unique's (a sort: 20x its hash here)
    lo, hi = key // nv, key % nv
    rows, cols = np.concatenate([lo, hi]), np.concatenate([hi, lo])
    deg = np.bincount(rows, minlength=nv)
    w = 0.5 / np.maximum(deg, 1).astype(np.float64)
    keep = np.where(deg > 0, 0.5, 1.0)
    x = np.asarray(nrm, np.float64)
    if nv * iters > sparse_from or "scipy.sparse" in sys.modules:
        from scipy import sparse

        step = sparse.csr_matrix((w[rows], (rows, cols)), shape=(nv, nv))
        x = x.copy()
        for _ in range(iters):
            x = keep[:, None] * x + step @ x
        return x
    # the entries by row, then column (the CSR's order); np.bincount adds each row's
    # terms one after the other from 0, as the CSR product does
    order = np.argsort(rows * nv + cols)                # (distinct keys)
    rows, cols = rows[order], cols[order]
    ws = w[rows]
    xt = np.ascontiguousarray(x.T)                       # (3, N)
    term = np.empty(len(cols))
    y = np.empty_like(xt)
    for _ in range(iters):
        for c in range(3):
            np.take(xt[c], cols, out=term)
            term *= ws
            y[c] = np.bincount(rows, weights=term, minlength=nv)
        xt *= keep
        xt += y
    return np.ascontiguousarray(xt.T)


def sample_surface(positions: np.ndarray, normals: np.ndarray, triangles: np.ndarray, counts,
                   seed: int, gradients: np.ndarray | None = None) -> ParticleSet:
    """Area-weighted random points on the triangles (positions (N, 3), per-vertex normals
    (N, 3), triangles (F, 3) indices), ``counts[i]`` for layer ``i``, deterministic for
    ``seed``; ``gradients`` (N, 9): the normal's gradients per vertex
    (:func:`normal_gradients`, unsmoothed where not given)."""
    pos = np.asarray(positions, np.float64)
    nrm = np.asarray(normals, np.float64)
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    grad = normal_gradients(pos, nrm, tri) if gradients is None else np.asarray(gradients, np.float64)
    a, b, c = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    cdf = np.cumsum(area)
    parts = []
    for layer, n in enumerate(counts):
        rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0x9A27, layer])
        n = int(n)
        # one row of random numbers per particle, drawn in one call: the first m
        # particles of a set of n are those of a set of m (prefix-stable), so framings
        # whose densities differ by a step share most of their strokes
        draws = rng.random((n, 5))
        face = np.minimum(np.searchsorted(cdf, draws[:, 0] * cdf[-1], side="right"), len(tri) - 1)
        u, v = draws[:, 1], draws[:, 2]
        flip = u + v > 1.0
        u, v = np.where(flip, 1.0 - u, u), np.where(flip, 1.0 - v, v)
        w = 1.0 - u - v
        t = tri[face]
        p = w[:, None] * pos[t[:, 0]] + u[:, None] * pos[t[:, 1]] + v[:, None] * pos[t[:, 2]]
        nn = w[:, None] * nrm[t[:, 0]] + u[:, None] * nrm[t[:, 1]] + v[:, None] * nrm[t[:, 2]]
        nn /= np.maximum(np.linalg.norm(nn, axis=1, keepdims=True), 1e-12)
        gg = w[:, None] * grad[t[:, 0]] + u[:, None] * grad[t[:, 1]] + v[:, None] * grad[t[:, 2]]
        d = np.empty((n, FLOATS), np.float32)
        d[:, 0:3], d[:, 3:6] = p, nn
        d[:, 6] = layer
        d[:, 7] = draws[:, 3]
        d[:, 8:17] = gg
        parts.append(d[np.argsort(draws[:, 4], kind="stable")])   # the layer's paint order
    data = np.concatenate(parts) if parts else np.zeros((0, FLOATS), np.float32)
    return ParticleSet(np.ascontiguousarray(data), tuple(int(n) for n in counts))


def mesh_particles(mesh, px_per_unit: float, radii, f_grid: float, density: float, seed: int,
                   min_length: int = 4, max_length: int = 16) -> ParticleSet:
    """The particle set of ``mesh`` (a MeshData) for brush ``radii`` (pixels) at about
    ``px_per_unit`` pixels per model unit (see :func:`layer_counts`); cached on the
    mesh (``MeshData.derived``)."""
    q = quantised_density(px_per_unit)
    radii = tuple(float(r) for r in radii)
    key = ("painterly-particles", q, radii, float(f_grid), float(density), int(seed), int(min_length),
           int(max_length))

    def build() -> ParticleSet:
        pos, nrm, tri = mesh.r_positions, mesh.r_normals, mesh.r_indices
        p = np.asarray(pos, np.float64)
        t = np.asarray(tri, np.int64).reshape(-1, 3)
        area = float(0.5 * np.linalg.norm(np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]), axis=1).sum())
        r0 = max(radii) if radii else 1.0
        grad = mesh.derived(("painterly-normal-gradients", float(GRADIENT_SMOOTH * r0 / q)),
                            lambda: normal_gradients(pos, nrm, tri, GRADIENT_SMOOTH * r0 / q))
        return sample_surface(pos, nrm, tri, layer_counts(area, q, radii, f_grid, density, min_length, max_length),
                              seed, grad)

    return mesh.derived(key, build)
