"""Hatching directions that follow the form.

1. :func:`hatch_field`: a smooth line field per vertex -- the principal curvature
   direction of larger |curvature| (strokes around the form, as in Hertzmann & Zorin
   2000), weighted by how anisotropic the curvature is, smoothed as a symmetric tensor
   field (sign-free) over the mesh, with a fixed fallback (horizontal rings about the
   up axis) where the surface is umbilic or flat and nothing nearby says otherwise; on
   CAD parts held along or square to the feature lines (:func:`crease_borders`).
2. The stripe phases along it are :mod:`nprcli.geometry.phases`.

docs/styles.md (``hatching``) tells how the renderer draws strokes from the phases.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["HatchField", "crease_borders", "hatch_field", "tangent_frames", "taubin_smooth"]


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

    a = faces.ravel()
    b = faces[:, [1, 2, 0]].ravel()
    # both directions at once: the matrix of one direction plus its transpose, without
    # the addition (the same canonical CSR)
    m = sparse.coo_matrix((np.ones(2 * len(a)), (np.concatenate([a, b]), np.concatenate([b, a]))),
                          shape=(n, n)).tocsr()
    m.data[:] = 1.0
    return m


#: cotangent weights are clipped to [COT_MIN, COT_MAX]: positive, and finite on the
#: slivers and zero-area faces of CAD exports (their cotangents reach 1e298, and the
#: sums with them cancel to exactly singular factors)
COT_MIN, COT_MAX = 1e-3, 1e3


def _cotan_edges(v, f):
    """Unique edges (i, j) (E, 2) with i < j and their cotangent weights (E,), clipped
    to [COT_MIN, COT_MAX]."""
    nv = len(v)
    he, opp = _edges(f)
    u1, u2 = v[he[:, 0]] - v[opp], v[he[:, 1]] - v[opp]
    cot = np.einsum("ij,ij->i", u1, u2) / np.maximum(np.linalg.norm(np.cross(u1, u2), axis=1), 1e-300)
    key = np.minimum(he[:, 0], he[:, 1]) * nv + np.maximum(he[:, 0], he[:, 1])
    uk, inv = np.unique(key, return_inverse=True)
    w = np.clip(np.bincount(inv, 0.5 * np.clip(cot, -COT_MAX, COT_MAX), len(uk)), COT_MIN, COT_MAX)
    return np.stack([uk // nv, uk % nv], -1), w


def _lumped_mass(v, f):
    fa = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    return np.maximum(np.bincount(f.ravel(), np.repeat(fa / 3.0, 3), len(v)), 1e-12)


#: feature lines steer a part of the mesh whose area is at most their length^2 / LINED
LINED = 0.5
#: how firmly the field is held to a feature line it meets (x the data term's weight of
#: a fully confident curvature direction)
BORDER_WEIGHT = 1.0
#: on a part its feature lines steer, a curvature direction's weight is scaled by the
#: coherence of the directions about it (0-1) to this power
COHERENCE_POWER = 2.0


def crease_borders(vertices, normals, faces, topo, min_length: float = 0.0):
    """Where a crease-split mesh (vertices (V, 3), normals (V, 3), faces (F, 3); ``topo``
    (V,): each vertex's vertex of the welded mesh) is cut by a feature line: per vertex,
    the line's tangent (V, 3), a weight (V,) in [0, 1] -- 1 along a crease or at a square
    corner of two, towards 0 at a corner of creases that meet at 45 degrees (no direction
    is square to both), 0 off the creases -- and the chain (V,) of the line it lies on
    between two corners (-1 at corners and off the creases), and its share (V,) of the
    held lines' length (model units).  A crease edge: a boundary
    edge here whose welded edge is one twice, once on each side (the mesh's own open
    boundaries are not feature lines).  Lines shorter than ``min_length`` (model units,
    with the edges to their end corners) weigh 0, as do corners on no longer line.
    """
    v = np.asarray(vertices, np.float64)
    n = _unit(np.asarray(normals, np.float64))
    f = np.asarray(faces, np.int64)
    tv = np.asarray(topo, np.int64)
    nv = len(v)
    tangent = np.zeros((nv, 3))
    weight = np.zeros(nv)

    # the boundary edges of this mesh: seen once among the faces' sorted edges
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    key = e[:, 0] * nv + e[:, 1]
    order = np.argsort(key, kind="stable")
    ks = key[order]
    lone = np.ones(len(ks), bool)
    lone[1:] &= ks[1:] != ks[:-1]
    lone[:-1] &= ks[:-1] != ks[1:]
    e = e[order[lone]]
    # of them, the creases: a welded edge that is a boundary edge here on both of its
    # sides (twice), where an open boundary of the mesh is one once
    mt = int(tv.max()) + 1
    te = np.sort(tv[e], axis=1)
    tk = te[:, 0] * mt + te[:, 1]
    _, inv, cnt = np.unique(tk, return_inverse=True, return_counts=True)
    e = e[cnt[inv.reshape(-1)] >= 2]
    if not len(e):
        return tangent, weight, np.full(nv, -1), np.zeros(nv)
    t1, t2 = tangent_frames(n)
    d = v[e[:, 1]] - v[e[:, 0]]
    ends = np.concatenate([e[:, 0], e[:, 1]])
    dd = np.concatenate([d, d])
    # the edge's angle in each end's frame, as exp(4i angle): sign-free and the same for
    # the edge and its perpendicular, so a square corner agrees with itself
    th = np.arctan2(np.einsum("ij,ij->i", dd, t2[ends]), np.einsum("ij,ij->i", dd, t1[ends]))

    def mean_of(q):
        return np.bincount(ends, q.real, nv) + 1j * np.bincount(ends, q.imag, nv)
    s4 = mean_of(np.exp(4j * th))
    k = np.bincount(ends, None, nv)
    m = np.abs(s4) / np.maximum(k, 1)
    # a corner: not two crease edges, or two that turn by more than about 40 degrees (a
    # coarse circle's turns, 22-36 degrees on 10-16 sides, keep it one line)
    s2 = mean_of(np.exp(2j * th))
    corner = (k != 2) | (np.abs(s2) < 0.75 * np.maximum(k, 1))
    # along a line, its own direction (exp(2i angle): "along" means the same thing at
    # every vertex of the line); at a corner, one of the two square directions
    ang = np.where(corner, 0.25 * np.angle(s4), 0.5 * np.angle(s2))
    tangent = np.cos(ang)[:, None] * t1 + np.sin(ang)[:, None] * t2
    weight = np.where(k > 0, m ** 4, 0.0)
    # the feature lines as chains from corner to corner (a corner: not two crease edges, or
    # two that are not in line): the field takes one side of each chain's choice
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components

    keep = ~corner[e[:, 0]] & ~corner[e[:, 1]]
    g = sparse.coo_matrix((np.ones(int(keep.sum())), (e[keep, 0], e[keep, 1])), shape=(nv, nv))
    _, chain = connected_components(g, directed=False)
    chain = np.where((k > 0) & ~corner, chain, -1)
    # a line's length: its edges and those to its end corners.  Shorter than min_length
    # (a scan's stray sharp spot, a chamfer's facet) it bounds no face: let go, with the
    # corners that touch no line kept
    own = np.maximum(chain[e[:, 0]], chain[e[:, 1]])
    alone = own < 0                          # an edge from corner to corner: a line of its own
    own[alone] = int(chain.max()) + 1 + np.arange(int(alone.sum()))
    long_ = np.bincount(own, np.linalg.norm(d, axis=1), int(own.max()) + 1) >= float(min_length)
    held = np.zeros(nv, bool)
    held[e[long_[own], 0]] = True
    held[e[long_[own], 1]] = True
    weight = np.where(held, weight, 0.0)
    # each vertex's share of the held lines' length: half of each held edge at each end
    el = np.linalg.norm(d, axis=1) * long_[own]
    share = 0.5 * (np.bincount(e[:, 0], el, nv) + np.bincount(e[:, 1], el, nv))
    return tangent, weight, np.where(held, chain, -1), share


def hatch_field(vertices, normals, faces, directions, weights, up=(0.0, 1.0, 0.0),
                smooth: float = 0.1, fallback: float = 0.02, borders=None,
                border_weight: float = BORDER_WEIGHT) -> HatchField:
    """Smooth the line field ``directions`` (V, 3; any sign) with confidences
    ``weights`` (V,) in [0, 1] over the mesh (vertices (V, 3), normals (V, 3), faces
    (F, 3)).

    The field is ``z = exp(2i angle)`` in per-vertex tangent frames (sign-free); it
    minimises the connection Dirichlet energy (cotangent weights, frames carried along
    each edge by the rotation between the normals) plus ``1 / smooth^2`` x the
    confidence-weighted distance to the data (``smooth``: the smoothing length, model
    units) plus ``fallback`` x that weight x the distance to horizontal rings ``up x n``
    (about the x axis where the normal is along ``up``): umbilic and flat parts take
    their surroundings' directions, or the rings where nothing says otherwise.  One
    sparse solve.

    ``borders`` (optional): ``(tangents (V, 3), weights (V,), chains (V,), lengths (V,))``,
    the direction of the feature line a vertex lies on, how clearly it has one, which line
    it is and its share of the lines' length (:func:`crease_borders`); they steer the
    parts of the mesh they bound (length^2 >= LINED x area).  The field is then solved twice: the first
    solution picks, for each line, its direction or its perpendicular (whichever it is
    nearer over the line: the strokes run along the border or square to it, the
    crossing strokes the other way), and the
    second holds the field to that with ``border_weight`` x the weight -- each face
    bounded by creases (which cut the smoothness term: the mesh is split there) gets a
    smooth field that meets its borders square, and the interior's curvature takes over
    within about ``smooth`` of them where its directions agree over the smoothing length
    (the first solution's magnitude over what it would be had they all agreed, to the
    power COHERENCE_POWER, scales their weight there): where they wander, the borders'
    directions carry across the face.
    """
    from scipy import sparse

    v = np.asarray(vertices, np.float64)
    n = _unit(np.asarray(normals, np.float64))
    f = np.asarray(faces, np.int64)
    nv = len(v)
    t1, t2 = tangent_frames(n)

    def doubled(d):          # tangent vectors (V, 3) -> exp(2i angle) in the vertex frames
        return np.exp(2j * np.arctan2(np.einsum("ij,ij->i", d, t2), np.einsum("ij,ij->i", d, t1)))

    w = np.clip(np.asarray(weights, np.float64), 0.0, 1.0)
    upv = np.asarray(up, np.float64)
    ring = np.cross(upv[None, :], n)
    side = np.linalg.norm(ring, axis=1)
    ring = np.where(side[:, None] > 0.2, ring, np.cross(np.array([[1.0, 0.0, 0.0]]), n))
    edges, cw = _cotan_edges(v, f)
    i, j = edges[:, 0], edges[:, 1]
    # the angle of j's frame seen in i's: rotate t1_j by the rotation taking n_j to n_i
    axis = np.cross(n[j], n[i])
    s = np.linalg.norm(axis, axis=1)
    c = np.einsum("ij,ij->i", n[j], n[i])
    k = axis / np.maximum(s, 1e-300)[:, None]
    tj = t1[j]
    rot = tj * c[:, None] + np.cross(k, tj) * s[:, None] + k * np.einsum("ij,ij->i", k, tj)[:, None] * (1 - c)[:, None]
    rho = np.arctan2(np.einsum("ij,ij->i", rot, t2[i]), np.einsum("ij,ij->i", rot, t1[i]))
    r = np.exp(2j * rho)                       # z_j seen at i: r z_j
    mass = _lumped_mass(v, f)
    alpha = 1.0 / max(float(smooth), 1e-6) ** 2
    data = alpha * mass * (w + fallback)
    rhs = alpha * mass * (w * doubled(_unit(np.asarray(directions, np.float64))) + fallback * doubled(_unit(ring)))
    off = np.concatenate([-cw * r, -cw * np.conj(r)])
    rows = np.concatenate([i, j, np.arange(nv)])
    cols = np.concatenate([j, i, np.arange(nv)])
    lap = np.bincount(i, cw, nv) + np.bincount(j, cw, nv)

    coarse = []              # the two-level solve's prolongation (made once, for both solves)

    def solve(data, rhs):
        vals = np.concatenate([off, (lap + data).astype(np.complex128)])
        if nv > COARSE_FROM:
            if not coarse:
                coarse.append(_prolongation(v, n, f, t1, t2))
            if coarse[0] is not None:
                return _two_level_solve(sparse.coo_matrix((vals, (rows, cols)), shape=(nv, nv)).tocsr(), rhs,
                                        coarse[0])
        # the Hermitian system as a real symmetric one of twice the size, [[A, -B], [B, A]]:
        # SuperLU factors that in a fraction of a second where the complex one takes many
        a, b = vals.real, vals.imag
        L = sparse.coo_matrix((np.concatenate([a, -b, b, a]),
                               (np.concatenate([rows, rows, rows + nv, rows + nv]),
                                np.concatenate([cols, cols + nv, cols, cols + nv]))), shape=(2 * nv, 2 * nv)).tocsc()
        xy = _factor(L).solve(np.concatenate([rhs.real, rhs.imag]))
        return xy[:nv] + 1j * xy[nv:]

    z = solve(data, rhs)
    if borders is not None:
        bt, bw, chain, blen = borders
        bw = np.clip(np.asarray(bw, np.float64), 0.0, 1.0)
        chain = np.asarray(chain, np.int64)
        if (bw > 0.0).any():
            zb = doubled(_unit(np.asarray(bt, np.float64)))
            # along the border (zb) or square to it (-zb in the doubled angle): the nearer,
            # by the vote of its whole chain (one side per chain: a choice that flipped
            # along a line would put a singular point on it); corners choose alone
            vote = np.real(np.conj(zb) * z) * mass * bw
            on = chain >= 0
            if on.any():
                tally = np.bincount(chain[on], vote[on])
                spread = np.bincount(chain[on], np.abs(vote[on]))
                # a line the field crosses at every angle (a round cap's rim under one
                # direction) says nothing: held, it would wrap the field round the cap
                clear = np.clip((np.abs(tally) / np.maximum(spread, 1e-300) - 0.5) / 0.4, 0.0, 1.0)
                bw = np.where(on, bw * clear[np.maximum(chain, 0)], bw)
                vote = np.where(on, tally[np.maximum(chain, 0)], vote)
            zb = np.where(vote >= 0.0, zb, -zb)
            # the lines steer the parts (the mesh's connected pieces; creases cut it) they
            # bound: held length^2 at least LINED x the part's area (a CAD face 16, a
            # scan's stray crease far less, and its part is left to its curvature)
            from scipy.sparse.csgraph import connected_components

            _, part = connected_components(sparse.coo_matrix((np.ones(len(i)), (i, j)), shape=(nv, nv)),
                                           directed=False)
            held_len = np.bincount(part, np.asarray(blen, np.float64) * (bw > 0.0), part.max() + 1)
            lined = (held_len ** 2 >= LINED * np.bincount(part, mass, part.max() + 1))[part]
            bw = np.where(lined, bw, 0.0)
        if (bw > 0.0).any():
            hold = alpha * mass * float(border_weight) * bw
            # the rings are the last resort: a part with feature lines takes its
            # directions from them (and its curvature) alone
            ring_w = np.where(lined, 0.0, fallback)
            # and its curvature only where the directions agree over the smoothing length:
            # a gently curved CAD face's principal directions wander (near-umbilic, or a
            # saddle's), and a field that follows them turns faster than the stripes can,
            # so the stripe pattern gets singular points in the face (a hooked one where
            # a crease fades into fandisk's front face).  Coherence: |z| of the first
            # solve over what it would be were all the directions about it one (the same
            # solve without the connection; 1 where they agree, towards 0 where they cancel),
            # on the lined parts alone (the parts are apart in the system: creases cut it)
            wl = w.copy()
            on = np.nonzero(lined)[0]
            if len(on):
                agree = sparse.coo_matrix((np.concatenate([-cw, -cw, lap + data]), (rows, cols)),
                                          shape=(nv, nv)).tocsr()[on][:, on].tocsc()
                coherence = np.clip(np.abs(z[on]) / np.maximum(_factor(agree).solve(data[on]), 1e-300), 0.0, 1.0)
                wl[on] = w[on] * coherence ** COHERENCE_POWER
            z = solve(alpha * mass * (wl + ring_w) + hold,
                      alpha * mass * (wl * doubled(_unit(np.asarray(directions, np.float64)))
                                      + ring_w * doubled(_unit(ring))) + hold * zb)
    ang = 0.5 * np.angle(z)
    d = np.cos(ang)[:, None] * t1 + np.sin(ang)[:, None] * t2
    return HatchField(vertices=v, normals=n, faces=f, direction=d, confidence=w)


#: parts with more vertices are solved on clusters of about a quarter of them (never fewer
#: than COARSE_MIN): the field by a two-level solve, the stripe phases by relaxation
COARSE_FROM, COARSE_MIN = 12_000, 6_000
#: the field's two-level solve: conjugate-gradient steps after the coarse solve, at most
FIELD_STEPS, FIELD_RTOL = 20, 1e-7


def _prolongation(v, n, f, t1, t2):
    """(V, C) complex: a doubled-angle field on the clusters of the mesh's large parts
    (:func:`~nprcli.geometry.clusters.cluster_mesh`; every vertex of a smaller part its
    own) carried into each vertex's frame -- None where no part is large."""
    from scipy import sparse

    from .clusters import big_parts, cluster_mesh

    part, big = big_parts(len(v), f, COARSE_FROM)
    if not big.any():
        return None
    lab, _, cn, _ = cluster_mesh(v, n, f, max(COARSE_MIN, int(big.sum()) // 4), part, ~big)
    c1, _ = tangent_frames(cn)
    p = np.exp(2j * _frame_angle(cn[lab], c1[lab], n, t1, t2))
    return sparse.csr_matrix((p, (np.arange(len(v)), lab)), shape=(len(v), len(cn)))


def _frame_angle(n_from, t1_from, n_to, t1_to, t2_to) -> np.ndarray:
    """The angle, in the frames (t1_to, t2_to) at the normals n_to, of the tangents t1_from
    at the normals n_from carried over by the rotation taking n_from to n_to (rows paired)."""
    axis = np.cross(n_from, n_to)
    s = np.linalg.norm(axis, axis=1)
    c = np.einsum("ij,ij->i", n_from, n_to)
    k = axis / np.maximum(s, 1e-300)[:, None]
    t = t1_from
    rot = t * c[:, None] + np.cross(k, t) * s[:, None] + k * np.einsum("ij,ij->i", k, t)[:, None] * (1 - c)[:, None]
    return np.arctan2(np.einsum("ij,ij->i", rot, t2_to), np.einsum("ij,ij->i", rot, t1_to))


def _two_level_solve(A, b, P):
    """``A^-1 b`` for the sparse Hermitian positive definite ``A`` (V, V), approximately:
    the exact solution on the coarse space ``P`` (its Galerkin operator ``P^H A P``,
    factored: the field's smooth part), then at most FIELD_STEPS conjugate-gradient steps
    preconditioned by Jacobi plus that coarse solve (the detail the clusters miss)."""
    from scipy import sparse

    nc = P.shape[1]
    Ac = (P.conj().T @ A @ P).tocoo()
    lu = _factor(sparse.coo_matrix((np.concatenate([Ac.data.real, -Ac.data.imag, Ac.data.imag, Ac.data.real]),
                                    (np.concatenate([Ac.row, Ac.row, Ac.row + nc, Ac.row + nc]),
                                     np.concatenate([Ac.col, Ac.col + nc, Ac.col, Ac.col + nc]))),
                                   shape=(2 * nc, 2 * nc)).tocsc())
    PH = P.conj().T.tocsr()
    dinv = 1.0 / A.diagonal().real

    def on_clusters(r):
        rc = PH @ r
        xy = lu.solve(np.concatenate([rc.real, rc.imag]))
        return P @ (xy[:nc] + 1j * xy[nc:])

    return _pcg(A, b, on_clusters(b), lambda r: dinv * r + on_clusters(r), FIELD_STEPS, FIELD_RTOL)


def _rdot(a: np.ndarray, b: np.ndarray) -> float:
    """Re(a^H b) of complex vectors, by numpy's own loop: a threaded BLAS's dot of a 35 k
    vector (what ``np.vdot`` and scipy's ``cg`` call) took 7-8 ms against 0.03 on a busy
    2-core machine, waking its threads for each."""
    return float(np.einsum("i,i->", np.ascontiguousarray(a).view(np.float64),
                           np.ascontiguousarray(b).view(np.float64)))


def _pcg(A, b, x, precondition, steps: int, rtol: float) -> np.ndarray:
    """Preconditioned conjugate gradients on the Hermitian positive definite ``A`` from
    ``x``: at most ``steps`` steps, or until the residual is ``rtol`` of ``b``."""
    x = np.array(x, np.complex128)
    r = b - A @ x
    z = precondition(r)
    p = z.copy()
    rz = _rdot(r, z)
    stop = (rtol ** 2) * _rdot(b, b)
    for _ in range(int(steps)):
        if _rdot(r, r) <= stop or rz <= 0.0:
            break
        q = A @ p
        alpha = rz / _rdot(p, q)
        x += alpha * p
        r -= alpha * q
        z = precondition(r)
        rz, rz_last = _rdot(r, z), rz
        p = z + (rz / rz_last) * p
    return x


def _factor(A):
    """LU factors of the sparse symmetric positive definite ``A`` (CSC): an ordering made
    for symmetric patterns and no pivoting search (the diagonal dominates), several times
    less fill than SuperLU's default column ordering."""
    from scipy.sparse.linalg import splu

    try:
        return splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError:        # a zero pivot without pivoting: SuperLU's default, with it
        return splu(A)


def taubin_smooth(vertices, faces, rounds: int, lam: float = 0.5, mu: float = -0.53) -> np.ndarray:
    """Vertices (V, 3) after ``rounds`` of Taubin's lambda|mu smoothing (uniform weights):
    noise goes, the shape does not shrink."""
    v = np.array(vertices, np.float64)
    adj = _adjacency(np.asarray(faces, np.int64), len(v))
    deg = np.maximum(np.asarray(adj.sum(axis=1)).ravel(), 1.0)[:, None]
    for _ in range(int(rounds)):
        for k in (lam, mu):
            step = adj @ v           # v + k (adj v / deg - v), with one temporary
            step /= deg
            step -= v
            step *= k
            v += step
    return v


def _edges(faces):
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    opp = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    return e, opp
