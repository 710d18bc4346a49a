"""Principal curvatures, principal directions and the curvature-derivative tensor.

The estimator follows Rusinkiewicz (2004), "Estimating curvatures and their
derivatives on triangle meshes":

1. Vertex normals (given, or computed with Max's weights).
2. Per face, the second fundamental form II (a symmetric 2x2 tensor in a face frame
   ``(t, b)``) is fitted by least squares to the differences of the vertex normals
   along the three edges: ``II · e = Δn`` gives 2 equations per edge, 6 in all, for the
   3 unknowns of II.
3. Each face tensor is re-expressed in the tangent frame of each of its vertices (the
   vertex frame is rotated about ``n_v × n_f`` until it is coplanar with the face;
   the code rotates the face frame the other way, which is the same) and accumulated
   with mixed Voronoi corner areas (Meyer et al. 2003: the circumcentric Voronoi
   area, or area/2 at an obtuse corner and area/4 at the other two).
4. Each vertex tensor is diagonalised: ``k1 >= k2`` with unit directions ``d1, d2``.
5. Per face, the symmetric curvature-derivative 3-tensor ``C`` (4 unknowns in 2D) is
   fitted to the differences of the per-vertex curvature tensors along the edges
   (``C · e = ΔII``, 3 distinct equations per edge), and accumulated to the vertices in
   their ``(d1, d2)`` frames with the same weights.

Sign convention: with outward normals (counter-clockwise faces seen from outside),
convex surfaces have *positive* curvature; a sphere of radius r has ``k1 = k2 = +1/r``.
The tensor is defined by ``dn = II(dp)``, so ``k`` is the rate at which the normal turns
towards the direction of travel.

The derivative tensor ``dcurv[:, 0..3] = C0..C3`` holds, in the ``(d1, d2)`` frame,
``C0 = C(d1,d1,d1)``, ``C1 = C(d1,d1,d2)``, ``C2 = C(d1,d2,d2)``, ``C3 = C(d2,d2,d2)``;
in a principal frame ``C0 = ∂k1/∂d1``, ``C1 = ∂k1/∂d2``, ``C2 = ∂k2/∂d1`` and
``C3 = ∂k2/∂d2``.

Everything is vectorised over faces and vertices.

Long module: the five steps above are one estimator sharing frames, weights and the
smoother; split apart they would have to pass all of it around.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Curvature",
    "compute_curvature",
    "vertex_normals",
    "corner_areas",
    "feature_size",
]

_TINY = 1e-300


@dataclass
class Curvature:
    """Per-vertex curvature of a triangle mesh (see :func:`compute_curvature`)."""

    k1: np.ndarray  #: (V,) maximum principal curvature, ``k1 >= k2``
    k2: np.ndarray  #: (V,) minimum principal curvature
    d1: np.ndarray  #: (V, 3) unit tangent direction of k1
    d2: np.ndarray  #: (V, 3) unit tangent direction of k2, ``d2 = normal × d1``
    dcurv: np.ndarray  #: (V, 4) derivative tensor C0..C3 in the ``(d1, d2)`` frame
    normals: np.ndarray  #: (V, 3) unit vertex normals the estimate used
    feature_size: float  #: length scale of the surface's smallest features
    point_areas: np.ndarray | None = None  #: (V,) mixed Voronoi area of each vertex

    @property
    def gaussian(self) -> np.ndarray:
        """Gaussian curvature ``k1 * k2``."""
        return self.k1 * self.k2

    @property
    def mean(self) -> np.ndarray:
        """Mean curvature ``(k1 + k2) / 2``."""
        return 0.5 * (self.k1 + self.k2)


# --------------------------------------------------------------------------- helpers


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product along the last axis (length 3)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product along the last axis (faster than ``np.cross`` for large batches)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    for k, (p, q, r, t) in enumerate(((a1, b2, a2, b1), (a2, b0, a0, b2), (a0, b1, a1, b0))):
        o = out[..., k]
        np.multiply(p, q, out=o)
        o -= r * t
    return out


def _normalize(v: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis; zero vectors stay zero (no NaNs)."""
    n = np.sqrt(_dot(v, v))
    return v / np.where(n > 0, n, 1.0)[..., None]


def _accumulate(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Sum rows of ``values`` (M, k) into ``n`` bins given by ``index`` (M,)."""
    values = values.reshape(len(index), -1)
    out = np.empty((n, values.shape[1]))
    for j in range(values.shape[1]):  # loop over a handful of components only
        out[:, j] = np.bincount(index, weights=values[:, j], minlength=n)
    return out


#: faces (or vertex pairs) per step of the chunked passes: their (C, 3, 3) temporaries
#: stay a few MB, in cache, whatever the mesh's size
CHUNK = 1 << 15


def _chunks(n: int, size: int = CHUNK):
    """Slices covering ``range(n)`` in steps of ``size``."""
    return [slice(s, min(s + size, n)) for s in range(0, n, size)]


def _gather(a: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``a[idx]`` for rows of ``a`` (np.take: several times faster for row gathers)."""
    return np.take(a, idx, axis=0)


def _check_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (V, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces must have shape (F, 3), got {f.shape}")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError("faces index vertices that do not exist")
    return v, f


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit vertex normals with Max's (1999) weights.

    Each corner contributes ``(a × b) / (|a|² |b|²)`` for its two edges ``a, b``; the
    estimate is exact for vertices on a sphere.  Vertices without a usable face get
    the normal ``(0, 0, 1)``.
    """
    v, f = _check_mesh(vertices, faces)
    c = np.empty((len(f), 3, 3))
    for sl in _chunks(len(f)):
        p = _gather(v, f[sl])  # (C, 3, 3)
        a = np.roll(p, -1, axis=1) - p  # edge to the next corner
        b = np.roll(p, 1, axis=1) - p  # edge to the previous corner
        cc = _cross(a, b)
        w = _dot(a, a) * _dot(b, b)
        c[sl] = cc / np.where(w > 0, w, np.inf)[..., None]
    n = _accumulate(f.ravel(), c.reshape(-1, 3), len(v))
    del c
    n = _normalize(n)
    bad = _dot(n, n) == 0
    n[bad] = (0.0, 0.0, 1.0)
    return n


def corner_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Mixed Voronoi area of each corner, shape (F, 3) (Meyer et al. 2003).

    A non-obtuse triangle is split at its circumcentre; in an obtuse triangle the
    obtuse corner gets half the area and the other corners a quarter each.  Degenerate
    (zero-area) faces get zeros.  The corner areas of a face sum to its area.
    """
    v, f = _check_mesh(vertices, faces)
    out = np.empty(f.shape)
    for sl in _chunks(len(f)):
        out[sl] = _corner_areas(_gather(v, f[sl]))
    return out


def _corner_areas(p: np.ndarray) -> np.ndarray:
    """:func:`corner_areas` of faces given by their corner positions ``p`` (C, 3, 3)."""
    e = np.stack([p[:, 2] - p[:, 1], p[:, 0] - p[:, 2], p[:, 1] - p[:, 0]], axis=1)
    fn = _cross(e[:, 0], e[:, 1])
    area = 0.5 * np.sqrt(_dot(fn, fn))
    l2 = _dot(e, e)  # (F, 3) squared length of the edge opposite each corner
    # (l2_j + l2_k - l2_i) = 2 |e_j| |e_k| cos(angle_i): negative at an obtuse corner.
    cos_term = l2.sum(axis=1, keepdims=True) - 2.0 * l2
    w = l2 * cos_term  # proportional to the circumcentre's barycentric coordinates
    wsum = w.sum(axis=1, keepdims=True)
    scale = 0.5 * area[:, None] / np.where(wsum > 0, wsum, np.inf)
    ca = scale * (np.roll(w, -1, axis=1) + np.roll(w, 1, axis=1))
    obtuse = cos_term < 0
    any_obtuse = obtuse.any(axis=1)
    ca_obtuse = np.where(obtuse, 0.5, 0.25) * area[:, None]
    ca = np.where(any_obtuse[:, None], ca_obtuse, ca)
    return np.where(np.isfinite(ca), ca, 0.0)


def feature_size(k1: np.ndarray, k2: np.ndarray, vertices: np.ndarray,
                 valid: np.ndarray | None = None) -> float:
    """Length scale of the smallest features (the rule of the public rtsc code).

    ``min(0.01 / p10, 0.05 * R)`` where ``p10`` is the 10th percentile of the pooled
    ``|k1|`` and ``|k2|`` and ``R`` the bounding radius (largest distance from the
    centre of the bounding box).  Unlike rtsc, all vertices are used, not a random
    sample, so the value is deterministic.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if len(v) == 0:
        return 1.0
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    radius = float(np.sqrt(_dot(v - centre, v - centre).max()))
    if valid is None:
        valid = np.ones(len(k1), dtype=bool)
    ks = np.abs(np.concatenate([k1[valid], k2[valid]]))
    size = np.inf
    if ks.size:
        p10 = float(np.percentile(ks, 10.0))
        if p10 > 0:
            size = 0.01 / p10
    size = min(size, 0.05 * radius)
    return float(size) if size > 0 else 1.0


def _tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic orthonormal tangent frames ``(u, v)`` with ``v = n × u``."""
    n = normals
    # Cross with the coordinate axis least aligned with the normal.
    axis = np.argmin(np.abs(n), axis=1)
    ref = np.zeros_like(n)
    ref[np.arange(len(n)), axis] = 1.0
    u = _normalize(_cross(n, ref))
    v = _cross(n, u)
    return u, v


def _rotate_into(x: np.ndarray, n_from: np.ndarray, n_to: np.ndarray) -> np.ndarray:
    """Rotate vectors ``x`` by the smallest rotation taking unit ``n_from`` to ``n_to``.

    Opposite normals (a folded-over face) fall back to ``-x``.
    """
    c = _dot(n_from, n_to)
    s = _cross(n_from, n_to)
    flipped = c <= -0.9999
    inv = 1.0 / np.where(flipped, 1.0, 1.0 + c)
    r = _cross(s, x)          # c x + s × x + (s·x / (1 + c)) s, summed in that order
    r += c[..., None] * x
    r += (_dot(s, x) * inv)[..., None] * s
    if flipped.any():
        r[flipped] = -np.broadcast_to(x, r.shape)[flipped]
    return r


def _solve_tridiagonal(diag: list, off: list, rhs: list, ok: np.ndarray) -> np.ndarray:
    """Solve a batch of symmetric positive definite tridiagonal systems (Thomas).

    ``diag`` holds the k diagonals, ``off`` the k-1 off-diagonals and ``rhs`` the k
    right-hand sides, each an (F,) array.  Rows with ``ok`` False give zeros.
    """
    k = len(diag)
    d = [np.where(ok, x, 1.0) for x in diag]
    o = [np.where(ok, x, 0.0) for x in off]
    r = [np.where(ok, x, 0.0) for x in rhs]
    # forward elimination
    cp, rp = [None] * k, [None] * k
    piv = d[0]
    for i in range(k):
        if i:
            piv = d[i] - o[i - 1] * cp[i - 1]
        piv = np.where(np.abs(piv) > _TINY, piv, _TINY)
        if i < k - 1:
            cp[i] = o[i] / piv
        rp[i] = (r[i] - (o[i - 1] * rp[i - 1] if i else 0.0)) / piv
    # back substitution
    x = [None] * k
    x[k - 1] = rp[k - 1]
    for i in range(k - 2, -1, -1):
        x[i] = rp[i] - cp[i] * x[i + 1]
    out = np.stack(x, axis=-1)
    out[~np.all(np.isfinite(out), axis=1)] = 0.0
    return out


def _sym3_in_frame(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Components of symmetric 2D 3-tensors in rotated orthonormal frames.

    ``t`` (..., 4) holds ``(a, b, c, d) = (T111, T112, T122, T222)``, ``p`` (..., 2)
    the unit first vectors of the new frames (broadcast against ``t``), the second
    being ``q = p`` turned by +90°.  Returns (..., 4):
    ``T(p,p,p), T(p,p,q), T(p,q,q), T(q,q,q)``.

    With ``p = (cos φ, sin φ)``, ``f(φ) = T(p,p,p)`` is the trigonometric polynomial
    ``α cos φ + β sin φ + γ cos 3φ + δ sin 3φ``; the other components are
    ``f'(φ)/3``, ``-f'(φ + π/2)/3`` and ``f(φ + π/2)``.
    """
    a, b, c, d = (t[..., i] for i in range(4))
    alpha = 0.75 * (a + c)
    beta = 0.75 * (b + d)
    gamma = 0.25 * (a - 3.0 * c)
    delta = 0.25 * (3.0 * b - d)
    co, si = p[..., 0], p[..., 1]
    co3 = co * (4.0 * co * co - 3.0)
    si3 = si * (3.0 - 4.0 * si * si)
    lin_p = alpha * co + beta * si  # first-harmonic part at φ
    lin_q = beta * co - alpha * si  # ... at φ + π/2
    tri_p = gamma * co3 + delta * si3  # third-harmonic part at φ
    tri_q = gamma * si3 - delta * co3  # ... at φ + π/2
    return np.stack([lin_p + tri_p,
                     (lin_q - 3.0 * tri_q) / 3.0,
                     (lin_p - 3.0 * tri_p) / 3.0,
                     lin_q + tri_q], -1)


def _diagonalize(a, b, c, u, v, n):
    """Eigen-decomposition of per-vertex tensors ``[[a, b], [b, c]]`` in frames (u, v)."""
    half_diff = 0.5 * (a - c)
    rad = np.sqrt(half_diff * half_diff + b * b)
    mid = 0.5 * (a + c)
    k1 = mid + rad
    k2 = mid - rad
    theta = 0.5 * np.arctan2(2.0 * b, a - c)
    ct, st = np.cos(theta), np.sin(theta)
    d1 = ct[:, None] * u + st[:, None] * v
    d2 = _cross(n, d1)
    return k1, k2, d1, d2


class _Smoother:
    """Area-weighted one-ring averaging of tangent tensor fields.

    One step replaces each vertex's value by the average over the faces around it of
    the faces' mean vertex value, weighted by corner area.  Each neighbour's tensor is
    carried into the vertex's tangent plane by the rotation that takes the
    neighbour's normal to the vertex's (as in the face-to-vertex step of the
    estimator), so a constant field on a sphere stays exactly constant.

    A step is linear, and a tensor turned by an angle φ turns its harmonics by
    multiples of φ: a symmetric 2-tensor is a mean (unchanged) and one complex number
    turning by 2φ, a symmetric 3-tensor two complex numbers turning by φ and 3φ (see
    :func:`_sym3_in_frame`).  So every step is one sparse product per harmonic, with
    the per-pair factors computed once; the same arithmetic as rotating every pair's
    tensor each step, up to rounding.
    """

    def __init__(self, faces, ca, point_area, normals):
        import scipy.sparse as sp

        nv = len(normals)
        nf = len(faces)
        face_from_vertex = sp.csr_matrix(
            (np.full(3 * nf, 1.0 / 3.0), (np.repeat(np.arange(nf), 3), faces.ravel())),
            shape=(nf, nv))
        w = ca / np.where(point_area > 0, point_area, np.inf)[faces]
        vertex_from_face = sp.csr_matrix(
            (w.ravel(), (faces.ravel(), np.repeat(np.arange(nf), 3))), shape=(nv, nf))
        del w
        lonely = np.flatnonzero(point_area <= 0)  # keep their own value
        op = vertex_from_face @ face_from_vertex
        del vertex_from_face, face_from_vertex
        if lonely.size:
            op = op + sp.csr_matrix((np.ones(lonely.size), (lonely, lonely)), shape=(nv, nv))
        op = op.tocsr()
        op.sum_duplicates()
        self.indptr, self.j, self.w = op.indptr, op.indices, op.data
        self.i = np.repeat(np.arange(nv, dtype=self.j.dtype), np.diff(op.indptr))
        self.n = normals
        self.nv = nv

    def _operator(self, factor):
        """The (V, V) step whose pair (i, j) weighs j's value by ``w_ij * factor``
        (``factor``: a fresh (M,) array, weighted in place to become the matrix data)."""
        import scipy.sparse as sp

        factor *= self.w
        return sp.csr_matrix((factor, self.j, self.indptr), shape=(self.nv, self.nv))

    def _coords(self, frame_u):
        """Per pair (i, j): vertex i's first frame vector in j's frame carried to i, (M, 2)."""
        i, j, n = self.i, self.j, self.n
        out = np.empty((len(j), 2))
        for sl in _chunks(len(j), 4 * CHUNK):
            ii, jj = i[sl], j[sl]
            ni = _gather(n, ii)
            uj = _rotate_into(_gather(frame_u, jj), _gather(n, jj), ni)
            vj = _cross(ni, uj)
            ui = _gather(frame_u, ii)
            out[sl, 0] = _dot(ui, uj)
            out[sl, 1] = _dot(ui, vj)
        return out

    def second_order(self, tens, frame_u, iterations):
        """Smooth (V, 3) tensors ``(xx, xy, yy)`` given in frames ``(u, n × u)``."""
        if iterations <= 0:
            return tens
        p = self._coords(frame_u)
        co, si = p[:, 0], p[:, 1]
        mean_step = self._operator(co * co + si * si)
        turn = co - 1j * si
        del p, co, si
        turn_step = self._operator(turn ** 2)
        del turn
        mean = 0.5 * (tens[:, 0] + tens[:, 2])
        dev = 0.5 * (tens[:, 0] - tens[:, 2]) + 1j * tens[:, 1]
        for _ in range(iterations):
            mean = mean_step @ mean
            dev = turn_step @ dev
        return np.stack([mean + dev.real, dev.imag, mean - dev.real], -1)

    def third_order(self, tens, frame_u, iterations):
        """Smooth (V, 4) symmetric 3-tensors given in frames ``(u, n × u)``."""
        if iterations <= 0:
            return tens
        p = self._coords(frame_u)
        co, si = p[:, 0], p[:, 1]
        first_step = self._operator(co - 1j * si)
        co3 = co * (4.0 * co * co - 3.0)
        si3 = si * (3.0 - 4.0 * si * si)
        del p, co, si
        third_step = self._operator(co3 - 1j * si3)
        del co3, si3
        a, b, c, d = (tens[:, k] for k in range(4))
        first = 0.75 * (a + c) + 0.75j * (b + d)      # (α, β) of _sym3_in_frame
        third = 0.25 * (a - 3.0 * c) + 0.25j * (3.0 * b - d)   # (γ, δ)
        for _ in range(iterations):
            first = first_step @ first
            third = third_step @ third
        al, be, ga, de = first.real, first.imag, third.real, third.imag
        return np.stack([al + ga, (be + 3.0 * de) / 3.0, (al - 3.0 * ga) / 3.0, be - de], -1)


class _FaceFrames:
    """The per-face quantities of the estimator for the faces ``fc`` (C, 3): the face
    frame ``(t, b)``, the edges in it, the least-squares sums, which faces are usable,
    the corners' weights, and the face frame seen from each corner (``tc``, ``bc``).
    Edge j is opposite corner j and runs from corner j+1 to corner j+2."""

    NXT = [1, 2, 0]
    PRV = [2, 0, 1]

    def __init__(self, v, fc, n, ca, area_safe):
        p = _gather(v, fc)  # (C, 3, 3) corner positions
        self.nc = nc = _gather(n, fc)  # (C, 3, 3) corner normals
        e = p[:, self.PRV] - p[:, self.NXT]  # (C, 3, 3)
        fn = _cross(e[:, 0], e[:, 1])
        fn_len = np.sqrt(_dot(fn, fn))
        face_area = ca.sum(axis=1)
        # A face is usable if it has area relative to its edges (not a sliver of zero area).
        edge_scale = _dot(e, e).max(axis=1)
        self.ok = ok = (fn_len > 1e-12 * edge_scale) & (face_area > 0)
        nf_ = _normalize(fn)  # face normal
        self.t = t = _normalize(e[:, 2])  # face frame: t along edge 2, b = n_f × t
        self.b = b = _cross(nf_, t)
        self.eu = eu = _dot(e, t[:, None])  # (C, 3) edge coordinates in the face frame
        self.ev = ev = _dot(e, b[:, None])
        self.suu = (eu * eu).sum(1)
        self.suv = (eu * ev).sum(1)
        self.svv = (ev * ev).sum(1)
        wt = ca / area_safe[fc]  # (C, 3)
        self.wt = np.where(ok[:, None], wt, 0.0)
        # the face frame as seen from each corner: (t, b) rotated about n_f × n_v into
        # the vertex's tangent plane.  A vertex tangent vector x, rotated into the face
        # plane, has face coordinates (x·tc, x·bc).
        nfc = np.broadcast_to(nf_[:, None], nc.shape)
        self.tc = tc = _rotate_into(np.broadcast_to(t[:, None], nc.shape), nfc, nc)
        self.bc = _cross(nc, tc)  # the rotation of b = n_f × t

    def coords(self, x):  # x: (C, 3, 3) per-corner tangent vectors -> (C, 3, 2)
        return np.stack([_dot(x, self.tc), _dot(x, self.bc)], -1)


# --------------------------------------------------------------------------- main entry


def compute_curvature(vertices: np.ndarray, faces: np.ndarray,
                      normals: np.ndarray | None = None, *,
                      smooth: int = 0) -> Curvature:
    """Estimate curvatures and their derivatives per vertex (Rusinkiewicz 2004).

    Parameters
    ----------
    vertices : (V, 3) array
        Vertex positions.  The mesh must be *welded*: one vertex per position, shared
        by all faces that meet there (``trimesh.Trimesh.merge_vertices``).  Vertices
        split at seams or creases see only part of their neighbourhood and get wrong
        curvature.
    faces : (F, 3) int array
        Triangles, counter-clockwise seen from outside (outward normals).
    normals : (V, 3) array, optional
        Vertex normals to use; they are normalised.  Default: Max-weighted normals
        (:func:`vertex_normals`).
    smooth : int, default 0
        Iterations of area-weighted one-ring averaging applied to the curvature
        tensor field (before the derivatives are fitted) and then to the derivative
        tensor field; the tensors are averaged as ambient 3D tensors and projected
        back onto each vertex's tangent plane.  Each iteration blurs over roughly one
        edge length, so the effect depends on the tessellation.  0 (the default) is
        the plain estimator.  Scanned meshes such as the Stanford bunny (70k faces)
        give much smoother suggestive contours with 4; use more on finer meshes of
        the same noisy surface.  The normals are not smoothed (smoothing them costs
        the estimator its accuracy); pass smoothed ``normals`` for that.

    Returns
    -------
    Curvature
        ``k1 >= k2`` (signed; positive for convex parts with outward normals), unit
        directions ``d1, d2`` with ``d2 = n × d1``, the derivative tensor ``dcurv``
        (C0..C3 in the ``(d1, d2)`` frame), the normals used and the feature size.

    Degenerate (zero-area) faces contribute nothing; vertices that belong to no
    usable face get zero curvature.  No NaNs are produced for finite input.

    Accuracy: on regular or semi-regular tessellations (grids, subdivided
    icosahedra) the curvature error falls as O(h²); spheres and cylinders come out
    exact.  On irregular triangulations the default normals are only O(h) accurate,
    so the curvature error stops falling at a few percent; with exact normals it
    falls as O(h) again.  The derivative tensor, fitted to differences of
    curvatures, inherits these errors divided by the edge length.
    """
    v, f = _check_mesh(vertices, faces)
    nv = len(v)
    if normals is None:
        n = vertex_normals(v, f)
    else:
        n = np.asarray(normals, dtype=np.float64)
        if n.shape != v.shape:
            raise ValueError(f"normals must have shape {v.shape}, got {n.shape}")
        n = _normalize(n)
        n[_dot(n, n) == 0] = (0.0, 0.0, 1.0)

    ca = corner_areas(v, f)
    point_area = np.bincount(f.ravel(), weights=ca.ravel(), minlength=nv)
    area_safe = np.where(point_area > 0, point_area, np.inf)
    prv, nxt = _FaceFrames.PRV, _FaceFrames.NXT
    nf = len(f)
    up, vp = _tangent_frames(n)

    def quad(tensor, x, y):  # tensor (C, 3) face II; x, y (C, 3, 2)
        return (tensor[:, None, 0] * x[..., 0] * y[..., 0]
                + tensor[:, None, 1] * (x[..., 0] * y[..., 1] + x[..., 1] * y[..., 0])
                + tensor[:, None, 2] * x[..., 1] * y[..., 1])

    # ---- per face (in chunks): the second fundamental form from normal differences,
    # unknowns (xx, xy, yy); per edge  xx*u + xy*v = Δn·t  and  xy*u + yy*v = Δn·b;
    # rotated into the vertex frames, weighted, accumulated once over all corners
    ok = np.empty(nf, bool)
    contrib = np.empty((nf, 3, 3))
    for sl in _chunks(nf):
        fc = f[sl]
        fr = _FaceFrames(v, fc, n, ca[sl], area_safe)
        dn = fr.nc[:, prv] - fr.nc[:, nxt]
        dnt = _dot(dn, fr.t[:, None])
        dnb = _dot(dn, fr.b[:, None])
        eu, ev = fr.eu, fr.ev
        ii = _solve_tridiagonal(
            [fr.suu, fr.suu + fr.svv, fr.svv], [fr.suv, fr.suv],
            [(eu * dnt).sum(1), (ev * dnt + eu * dnb).sum(1), (ev * dnb).sum(1)], fr.ok)
        uf = fr.coords(_gather(up, fc))
        vf = fr.coords(_gather(vp, fc))
        comps = np.stack([quad(ii, uf, uf), quad(ii, uf, vf), quad(ii, vf, vf)], -1)
        contrib[sl] = comps * fr.wt[..., None]
        ok[sl] = fr.ok
    tens = _accumulate(f.ravel(), contrib.reshape(-1, 3), nv)
    del contrib

    smoother = None
    if smooth > 0:
        smoother = _Smoother(f, np.where(ok[:, None], ca, 0.0), point_area, n)
        tens = smoother.second_order(tens, up, int(smooth))

    k1, k2, d1, d2 = _diagonalize(tens[:, 0], tens[:, 1], tens[:, 2], up, vp, n)
    del tens, up, vp

    # ---- derivative tensor per face from differences of the vertex tensors
    contrib = np.empty((nf, 3, 4))
    for sl in _chunks(nf):
        fc = f[sl]
        fr = _FaceFrames(v, fc, n, ca[sl], area_safe)
        pf = fr.coords(_gather(d1, fc))  # vertex d1 in face coordinates, (C, 3, 2)
        # d2 = n × d1 and the rotation keeps orientation, so in the right-handed face
        # frame (t, b, n_f) the rotated d2 is d1 turned by +90°.
        qf = np.stack([-pf[..., 1], pf[..., 0]], -1)
        k1c, k2c = k1[fc], k2[fc]
        iiv = np.stack([
            k1c * pf[..., 0] ** 2 + k2c * qf[..., 0] ** 2,
            k1c * pf[..., 0] * pf[..., 1] + k2c * qf[..., 0] * qf[..., 1],
            k1c * pf[..., 1] ** 2 + k2c * qf[..., 1] ** 2,
        ], -1)  # (C, 3 corners, 3 comps) vertex II in the face frame
        dii = iiv[:, prv] - iiv[:, nxt]  # (C, 3 edges, 3 comps)
        d00, d01, d11 = dii[..., 0], dii[..., 1], dii[..., 2]
        # Unknowns (a, b, c, d) of C; per edge  ΔII_xx = a u + b v,  ΔII_xy = b u + c v,
        # ΔII_yy = c u + d v.  Least squares of the Frobenius norm of the residual (the
        # off-diagonal equation counted twice), which again gives a tridiagonal system.
        eu, ev, suu, suv, svv = fr.eu, fr.ev, fr.suu, fr.suv, fr.svv
        cf = _solve_tridiagonal(
            [suu, svv + 2 * suu, 2 * svv + suu, svv], [suv, 2 * suv, suv],
            [(eu * d00).sum(1), (ev * d00 + 2 * eu * d01).sum(1),
             (2 * ev * d01 + eu * d11).sum(1), (ev * d11).sum(1)], fr.ok)[:, None, :]
        contrib[sl] = _sym3_in_frame(cf, pf) * fr.wt[..., None]
    dcurv = _accumulate(f.ravel(), contrib.reshape(-1, 4), nv)
    del contrib

    if smoother is not None:
        dcurv = smoother.third_order(dcurv, d1, int(smooth))

    valid = point_area > 0
    fs = feature_size(k1, k2, v, valid)
    return Curvature(k1=k1, k2=k2, d1=d1, d2=d2, dcurv=dcurv, normals=n,
                     feature_size=fs, point_areas=point_area)
