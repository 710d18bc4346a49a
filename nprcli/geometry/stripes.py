"""Hatching directions that follow the form, and stripe phases along them.

1. :func:`hatch_field`: a smooth line field per vertex -- the principal curvature
   direction of larger |curvature| (strokes around the form, as in Hertzmann & Zorin
   2000), weighted by how anisotropic the curvature is, smoothed as a symmetric tensor
   field (sign-free) over the mesh, with a fixed fallback (horizontal rings about the
   up axis) where the surface is umbilic or flat and nothing nearby says otherwise.
2. :func:`stripe_phases`: Knöppel, Crane, Pinkall & Schröder 2015, "Stripe patterns on
   surfaces": a complex phase per vertex whose gradient follows a line field with a
   given frequency (the smallest eigenvector of the connection energy, by inverse
   iteration), turned into per-corner phases that are linear in each triangle and agree
   across edges up to whole periods.  Stripes (level sets) run along the strokes.

docs/styles.md (``hatching``) tells how the renderer draws strokes from the phases.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["HatchField", "hatch_field", "stripe_phases", "corner_phases", "tangent_frames"]


@dataclass
class HatchField:
    """A crease-split mesh with a line field: ``vertices`` (V, 3), ``normals`` (V, 3),
    ``faces`` (F, 3) into them, ``direction`` (V, 3) unit tangent stroke directions
    (defined up to sign), ``confidence`` (V,) in [0, 1] (0 = from the fallback)."""

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    direction: np.ndarray
    confidence: np.ndarray


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (V, 3) each, orthogonal to ``normals`` (V, 3) and each other."""
    n = _unit(normals)
    a = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    t = _unit(np.cross(n, a))
    return t, np.cross(n, t)


def _adjacency(faces: np.ndarray, n: int):
    """Symmetric vertex adjacency (CSR, ones) of a triangle mesh."""
    from scipy import sparse

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    m = sparse.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    m = m + m.T
    m.data[:] = 1.0
    return m


def hatch_field(vertices, normals, faces, directions, weights, up=(0.0, 1.0, 0.0),
                smooth: int = 30, fallback: float = 0.02) -> HatchField:
    """Smooth the line field ``directions`` (V, 3; any sign) with confidences
    ``weights`` (V,) over the mesh (vertices (V, 3), normals (V, 3), faces (F, 3)).

    Each vertex holds the traceless tangent tensor ``w (d d^T - e e^T)`` (``e = n x d``);
    ``smooth`` rounds replace it by its data plus the mean of its neighbours' (the
    data term weighted by the confidence, so umbilic and flat parts take their
    neighbours' directions), projected to the tangent plane; the fallback tensor, of
    weight ``fallback``, is that of horizontal rings ``up x n`` (about the x axis where
    the normal is along ``up``).  The result is the tensor's major direction.
    """
    v = np.asarray(vertices, np.float64)
    n = _unit(np.asarray(normals, np.float64))
    f = np.asarray(faces, np.int64)
    t1, t2 = tangent_frames(n)

    def to2(d):          # tangent vectors (V, 3) -> tensor (cos 2a, sin 2a)
        a = np.arctan2(np.einsum("ij,ij->i", d, t2), np.einsum("ij,ij->i", d, t1))
        return np.stack([np.cos(2 * a), np.sin(2 * a)], -1)

    w = np.clip(np.asarray(weights, np.float64), 0.0, 1.0)
    data = to2(np.asarray(directions, np.float64)) * w[:, None]
    upv = np.asarray(up, np.float64)
    ring = np.cross(upv[None, :], n)
    side = np.linalg.norm(ring, axis=1)
    alt = np.cross(np.array([[1.0, 0.0, 0.0]]), n)
    ring = np.where(side[:, None] > 0.2, ring, alt)
    data = data + fallback * to2(_unit(ring))
    adj = _adjacency(f, len(v))
    deg = np.asarray(adj.sum(axis=1)).ravel()
    # neighbours' tensors in this vertex's frame: carry each as a 3-D tensor
    m3 = _to3(data, t1, t2)
    cur = m3
    for _ in range(int(smooth)):
        mean = np.stack([adj @ cur[:, k] for k in range(6)], -1) / np.maximum(deg, 1)[:, None]
        cur = _to3(_from3(m3 + mean * (1.0 - 0.5 * w[:, None]), t1, t2), t1, t2)
    z = _from3(cur, t1, t2)
    ang = 0.5 * np.arctan2(z[:, 1], z[:, 0])
    d = np.cos(ang)[:, None] * t1 + np.sin(ang)[:, None] * t2
    return HatchField(vertices=v, normals=n, faces=f, direction=d, confidence=w)


def _to3(z, t1, t2):
    """2-D tensors (cos 2a, sin 2a) * r in frames (t1, t2) -> 3-D symmetric (V, 6)."""
    # r (u u^T - v v^T) with u at angle a: = z0 (t1 t1 - t2 t2) + z1 (t1 t2 + t2 t1)
    a = t1[:, :, None] * t1[:, None, :] - t2[:, :, None] * t2[:, None, :]
    b = t1[:, :, None] * t2[:, None, :] + t2[:, :, None] * t1[:, None, :]
    m = z[:, 0, None, None] * a + z[:, 1, None, None] * b
    return m[:, [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]


def _from3(m6, t1, t2):
    """3-D symmetric (V, 6) -> 2-D tensor (V, 2) in frames (t1, t2) (its tangent part)."""
    m = np.empty((len(m6), 3, 3))
    for k, (i, j) in enumerate([(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]):
        m[:, i, j] = m6[:, k]
        m[:, j, i] = m6[:, k]
    m11 = np.einsum("ni,nij,nj->n", t1, m, t1)
    m22 = np.einsum("ni,nij,nj->n", t2, m, t2)
    m12 = np.einsum("ni,nij,nj->n", t1, m, t2)
    return np.stack([0.5 * (m11 - m22), m12], -1)


def _edges(faces):
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    opp = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    return e, opp


def stripe_phases(vertices, faces, grad_dir, frequency: float, iterations: int = 20,
                  seed: int = 0) -> np.ndarray:
    """Complex phases psi (V,) whose argument grows at ``frequency`` radians per model
    unit along the line field ``grad_dir`` (V, 3; any sign): its level sets run across
    ``grad_dir``.  Every connected part gets its own lowest-energy solution."""
    from scipy import sparse
    from scipy.sparse.linalg import splu

    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    x = _unit(np.asarray(grad_dir, np.float64))
    nv = len(v)
    he, opp = _edges(f)
    # cotangent weight of each half-edge's opposite corner, clipped positive
    a, b, c = v[he[:, 0]], v[he[:, 1]], v[opp]
    u1, u2 = a - c, b - c
    cot = np.einsum("ij,ij->i", u1, u2) / np.maximum(np.linalg.norm(np.cross(u1, u2), axis=1), 1e-300)
    key = np.minimum(he[:, 0], he[:, 1]) * nv + np.maximum(he[:, 0], he[:, 1])
    uk, inv = np.unique(key, return_inverse=True)
    w = np.maximum(np.bincount(inv, 0.5 * cot, len(uk)), 1e-3)
    i, j = uk // nv, uk % nv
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
                          shape=(2 * nv, 2 * nv)).tocsc()
    fa = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    mass = np.bincount(f.ravel(), np.repeat(fa / 3.0, 3), nv)
    mass = np.repeat(np.maximum(mass, 1e-12), 2)
    shift = float(frequency) ** 2 * 1e-3
    solve = splu((A + sparse.diags(shift * mass)).tocsc()).solve
    rng = np.random.default_rng([int(seed), 0x57A1])
    z = rng.normal(size=2 * nv)
    for _ in range(int(iterations)):
        z = solve(mass * z)
        z /= np.sqrt(np.sum(mass * z * z))
    return z[0::2] + 1j * z[1::2]


def corner_phases(vertices, faces, grad_dir, psi, frequency: float) -> np.ndarray:
    """Per-corner phases (F, 3): linear in each triangle, equal to arg psi at its first
    corner, stepping along each edge by the field's phase change corrected to reach the
    neighbour's arg psi; two triangles agree along their shared edge up to whole periods
    (except the few around a singularity of the pattern)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    x = _unit(np.asarray(grad_dir, np.float64))
    out = np.empty((len(f), 3))
    pa = psi[f[:, 0]]
    xa = x[f[:, 0]]
    out[:, 0] = np.angle(pa)
    for k in (1, 2):
        vb = f[:, k]
        sb = np.sign(np.einsum("ij,ij->i", xa, x[vb]))
        sb[sb == 0] = 1.0
        pb = np.where(sb > 0, psi[vb], np.conj(psi[vb]))
        e = v[vb] - v[f[:, 0]]
        om = 0.5 * frequency * (np.einsum("ij,ij->i", xa, e) + sb * np.einsum("ij,ij->i", x[vb], e))
        out[:, k] = out[:, 0] + om + np.angle(pb * np.conj(pa) * np.exp(-1j * om))
    return out
