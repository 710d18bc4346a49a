"""Stripe phases along a line field: Knöppel, Crane, Pinkall & Schröder 2015, "Stripe
patterns on surfaces".

:func:`stripe_phases` gives a complex phase per vertex whose gradient follows a line field
(:func:`nprcli.geometry.stripes.hatch_field`) at a given frequency -- the smallest
eigenvector of the connection energy, by inverse iteration on a sparse factorisation; a
part of more than COARSE_FROM vertices is solved on its clusters
(:func:`~nprcli.geometry.clusters.cluster_mesh`)
and relaxed on its vertices --; :func:`corner_phases` turns them into per-corner phases
that are linear in each triangle and agree across edges up to whole periods.  Stripes
(level sets) run along the strokes.
"""

from __future__ import annotations

import numpy as np

from .clusters import big_parts, cluster_mesh
from .stripes import COARSE_FROM, COARSE_MIN, _cotan_edges, _factor, _lumped_mass, _unit

__all__ = ["corner_phases", "stripe_phases"]


def _stripe_system(v, f, x, frequency: float):
    """The stripe energy's matrix (2V, 2V; real and imaginary parts interleaved) and the
    lumped masses (2V,) for phases growing at ``frequency`` along the unit line field ``x``."""
    from scipy import sparse

    nv = len(v)
    edges, w = _cotan_edges(v, f)
    i, j = edges[:, 0], edges[:, 1]
    e = v[j] - v[i]
    s = np.sign(np.einsum("ij,ij->i", x[i], x[j]))
    s[s == 0] = 1.0
    om = 0.5 * frequency * (np.einsum("ij,ij->i", x[i], e) + s * np.einsum("ij,ij->i", x[j], e))
    co, si = np.cos(om), np.sin(om)
    # |S psi_j - R psi_i|^2 with R the rotation by om, S = I or conj (s < 0)
    # -S R = -[[c, -s], [s*sg, c*sg]] (rows of S R), entries at (j, i)
    sr = np.stack([np.stack([co, -si], -1), np.stack([s * si, s * co], -1)], 1)  # (E, 2, 2)
    rows, cols, vals = [], [], []
    for p in range(2):
        for q in range(2):
            rows += [2 * j + p, 2 * i + q]
            cols += [2 * i + q, 2 * j + p]
            vals += [-w * sr[:, p, q], -w * sr[:, p, q]]
    diag = np.bincount(i, w, nv) + np.bincount(j, w, nv)
    rows.append(np.arange(2 * nv))
    cols.append(np.arange(2 * nv))
    vals.append(np.repeat(diag, 2))
    A = sparse.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(2 * nv, 2 * nv)).tocsr()
    return A, np.repeat(_lumped_mass(v, f), 2)


#: relaxation sweeps of the carried phases on the full mesh
RELAX_SWEEPS = 5


def stripe_phases(vertices, faces, grad_dir, frequency: float, iterations: int = 20,
                  seed: int = 0) -> np.ndarray:
    """Complex phases psi (V,) whose argument grows at ``frequency`` radians per model
    unit along the line field ``grad_dir`` (V, 3; any sign): its level sets run across
    ``grad_dir``.  Every connected part gets its own lowest-energy solution: the
    eigenvector of the stripe energy's smallest eigenvalue (Knoeppel et al. 2015), by
    ``iterations`` of inverse iteration on a sparse factorisation.

    Above COARSE_FROM vertices that runs on a clustered copy of the mesh (its factorisation
    is most of the cost, growing faster than the mesh), whose phases each vertex takes
    from its cluster, carried along the field to where the vertex is, and RELAX_SWEEPS
    sweeps of the energy's local minimisation then join the clusters' seams (that result
    has unit modulus: only the phases' arguments mean anything)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    x = _unit(np.asarray(grad_dir, np.float64))
    nv = len(v)
    if nv > COARSE_FROM:
        part, big = big_parts(nv, f, COARSE_FROM)
        if big.any():
            return _stripe_phases_coarse(v, f, x, frequency, iterations, seed, part, big)
    A, mass = _stripe_system(v, f, x, frequency)
    return _smallest_mode(A, mass, frequency, iterations, seed)


def _smallest_mode(A, mass, frequency: float, iterations: int, seed: int) -> np.ndarray:
    from scipy import sparse

    shift = float(frequency) ** 2 * 1e-3
    solve = _factor((A + sparse.diags(shift * mass)).tocsc()).solve
    rng = np.random.default_rng([int(seed), 0x57A1])
    z = rng.normal(size=len(mass))
    for _ in range(int(iterations)):
        z = solve(mass * z)
        z /= np.sqrt(np.sum(mass * z * z))
    return z[0::2] + 1j * z[1::2]


def _unit_phase(psi: np.ndarray) -> np.ndarray:
    a = np.abs(psi)
    return np.where(a > 0.0, psi / np.maximum(a, 1e-300), 1.0 + 0j)


def _stripe_phases_coarse(v, f, x, frequency: float, iterations: int, seed: int, part, big) -> np.ndarray:
    """:func:`stripe_phases` with the parts ``big`` (V,) marks solved on clusters of about
    a quarter of their vertices (never crossing a part) and relaxed; the others as they are."""
    from scipy import sparse

    from .curvature import vertex_normals

    nv = len(v)
    lab, cv, cn, cf = cluster_mesh(v, vertex_normals(v, f), f, max(COARSE_MIN, int(big.sum()) // 4), part, ~big)
    nc = len(cv)
    # the clusters' field: their members' directions summed, each turned to the sign of
    # the cluster's first member (a line field has none of its own)
    ref = np.zeros((nc, 3))
    ref[lab[::-1]] = x[::-1]
    sg = np.sign(np.einsum("ij,ij->i", x, ref[lab]))
    sg[sg == 0] = 1.0
    cx = np.stack([np.bincount(lab, x[:, k] * sg, nc) for k in range(3)], -1)
    cx -= cn * np.einsum("ij,ij->i", cx, cn)[:, None]
    cx = _unit(cx)
    A, mass = _stripe_system(cv, cf, cx, frequency)
    coarse = _smallest_mode(A, mass, frequency, iterations, seed)
    # each vertex: its cluster's phase carried along the field to where it is, in the
    # sign of its own direction (the phase of -x is the conjugate)
    psi = coarse[lab] * np.exp(1j * frequency * np.einsum("ij,ij->i", cx[lab], v - cv[lab]))
    psi = _unit_phase(np.where(np.einsum("ij,ij->i", cx[lab], x) >= 0.0, psi, np.conj(psi)))
    # relaxed on the mesh: each vertex to the phase its neighbours' transported phases
    # agree on (a Jacobi sweep of the energy's minimisation, kept at unit modulus)
    # (a vertex on no edge, or whose neighbours cancel out, keeps its phase)
    A, _ = _stripe_system(v, f, x, frequency)
    d = A.diagonal()[0::2]
    off = (A - sparse.diags(A.diagonal())).tocsr()
    z = np.empty(2 * nv)
    for _ in range(RELAX_SWEEPS):
        z[0::2], z[1::2] = psi.real, psi.imag
        z = off @ z
        pull = d * psi - (z[0::2] + 1j * z[1::2])      # itself and its neighbours (damped)
        a = np.abs(pull)
        psi = np.where(big & (a > 1e-9 * np.maximum(d, 1e-300)), pull / np.maximum(a, 1e-300), psi)
    return psi


def corner_phases(vertices, faces, grad_dir, psi, frequency: float) -> np.ndarray:
    """Per-corner phases (F, 3): linear in each triangle, equal to arg psi at its first
    corner, stepping along each edge by the field's phase change corrected to reach the
    neighbour's arg psi; two triangles agree along their shared edge up to whole periods
    (except the few around a singularity of the pattern)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    x = _unit(np.asarray(grad_dir, np.float64))
    out = np.empty((len(f), 3))
    for s in range(0, len(f), 1 << 16):           # in chunks of faces: small temporaries
        fc = f[s:s + (1 << 16)]
        o = out[s:s + (1 << 16)]
        va = fc[:, 0]
        pa = np.take(psi, va)
        xa = np.take(x, va, axis=0)
        pos_a = np.take(v, va, axis=0)
        o[:, 0] = np.angle(pa)
        for k in (1, 2):
            vb = fc[:, k]
            xb = np.take(x, vb, axis=0)
            sb = np.sign(np.einsum("ij,ij->i", xa, xb))
            sb[sb == 0] = 1.0
            psib = np.take(psi, vb)
            pb = np.where(sb > 0, psib, np.conj(psib))
            e = np.take(v, vb, axis=0) - pos_a
            om = 0.5 * frequency * (np.einsum("ij,ij->i", xa, e) + sb * np.einsum("ij,ij->i", xb, e))
            o[:, k] = o[:, 0] + om + np.angle(pb * np.conj(pa) * np.exp(-1j * om))
    return out
