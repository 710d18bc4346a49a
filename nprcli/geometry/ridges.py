"""Curvature ridges and valleys (view-independent) and apparent ridges (per view).

**Ridges and valleys** follow Ohtake, Belyaev and Seidel (2004), "Ridge-valley lines on
meshes via implicit surface fitting", on the curvature and curvature-derivative tensors
of :mod:`nprcli.geometry.curvature` (Rusinkiewicz 2004): with ``k_max`` the principal
curvature of larger magnitude and ``t_max`` its direction, a *ridge* is where
``e = ∂k_max/∂t_max`` crosses zero with ``k_max > 0`` a maximum along ``t_max``
(``∂e/∂t_max < 0``); a *valley* where ``k_max < 0`` is a minimum.  With ``k1 >= k2``:
ridges use ``k1`` where ``k1 > |k2|`` (``e = C0``), valleys ``k2`` where ``-k2 > |k1|``
(``e = C3``).  Principal directions have no sign, so on each mesh edge the second end's
``e`` is flipped where its direction opposes the first's; the crossing on an edge is
computed from that edge's two vertices alone, ordered by index, so neighbouring faces
share their end points.  A segment's strength is ``|k_max|`` at its ends relative to
the mesh's curvature scale (the 90th percentile of ``max(|k1|, |k2|)``, as rtsc's data
exports normalise): ``threshold`` is a fraction of that scale, so the lines do not
depend on the model's size, and short chains are dropped (``min_length``: noise gives
short zig-zags, a ridge a long line).

**Apparent ridges** follow Judd, Durand and Adelson (2007): the view-dependent
curvature ``q1`` (the largest singular value of the shape operator composed with the
inverse of the projection onto the image plane, ``Q = S P^-1``) and its direction
``t1``; an apparent ridge is where ``D_{t1} q1`` (measured in the image) crosses zero
at a maximum, with ``q1`` above a threshold (in ``1 / feature_size``).  A sphere's
apparent ridge is its contour: ``q1`` grows without bound towards it.

**Principal highlights** follow DeCarlo and Rusinkiewicz (2007), "Highlight lines for
conveying shape": where ``n.v`` is at a maximum along the principal direction of larger
curvature ``t_max``, i.e. where ``v . t_max`` crosses zero (the surface there turns its
most curved direction square to the eye, as a cylinder's highlight runs along its
length), on convex (``k_max > 0``: highlight ridges) or concave (``k_max < 0``:
highlight valleys, in grooves) parts, kept where ``(k_max^2 - k_min^2) n.v`` is above a
threshold in ``1 / feature_size^2`` (anisotropic, facing parts: an umbilic sphere has
none).

**Isophotes** (:func:`isophote_segments`) are level sets of ``n.v`` (lines of equal
brightness under a light at the eye), one per asked level, on front-facing faces.
"""

from __future__ import annotations

import numpy as np

from .curvature import Curvature
from .suggestive import Lines, ViewPoint, _make_lines

__all__ = ["curvature_scale", "ridge_segments", "apparent_ridge_segments", "principal_highlight_segments",
           "isophote_segments"]


def _dot(a, b):
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _cross(a, b):
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def curvature_scale(curv: Curvature) -> float:
    """The mesh's curvature scale: the 90th percentile of ``max(|k1|, |k2|)``."""
    k = np.maximum(np.abs(curv.k1), np.abs(curv.k2))
    s = float(np.percentile(k, 90.0)) if len(k) else 0.0
    return s if s > 0 else 1.0


def _face_lines(v: np.ndarray, f: np.ndarray, e: np.ndarray, dirs: np.ndarray, strength: np.ndarray,
                face_ok: np.ndarray, extremum: float, sharpness: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Zero crossings of the direction-signed field ``e`` (V,) whose sign flips with the
    unsigned directions ``dirs`` (V, 3), in the faces ``face_ok``, where the field
    decreases (``extremum`` -1: a maximum) or increases (+1) along the directions faster
    than ``sharpness``.  Returns ((N, 2, 3) points, (N, 2) strength at the ends)."""
    fid = np.flatnonzero(face_ok)
    if not len(fid):
        return np.zeros((0, 2, 3)), np.zeros((0, 2))
    ff = f[fid]
    d = dirs[ff]                                              # (M, 3, 3)
    ev = e[ff]                                                # (M, 3)
    # on each edge (j, j+1): the ends' relative sign and the crossing, from the lower index
    pts, ks, crossing = [], [], []
    for j in range(3):
        a, b = ff[:, j], ff[:, (j + 1) % 3]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        rel = np.where(_dot(dirs[lo], dirs[hi]) < 0, -1.0, 1.0)
        e_lo, e_hi = e[lo], rel * e[hi]
        cross = (e_lo * e_hi) < 0
        t = np.where(cross, e_lo / np.where(cross, e_lo - e_hi, 1.0), 0.0)
        pts.append(v[lo] + t[:, None] * (v[hi] - v[lo]))
        ks.append(strength[lo] + t * (strength[hi] - strength[lo]))
        crossing.append(cross)
    crossing = np.stack(crossing, axis=1)
    two = crossing.sum(axis=1) == 2
    # the field's gradient in the face, with the corners' directions aligned to corner 0's
    s = np.where(_dot(d, d[:, :1]) < 0, -1.0, 1.0)            # (M, 3)
    es = ev * s
    dsum = (d * s[..., None]).sum(axis=1)
    p = v[ff]
    n = _cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n2 = _dot(n, n)
    grad = np.zeros((len(ff), 3))
    for j in range(3):
        edge = p[:, (j + 2) % 3] - p[:, (j + 1) % 3]          # opposite corner j
        grad += es[:, j, None] * _cross(n, edge)
    grad /= np.where(n2 > 0, n2, np.inf)[:, None]
    dn = np.sqrt(_dot(dsum, dsum))
    keep = two & (extremum * _dot(grad, dsum) > sharpness * dn)
    if not keep.any():
        return np.zeros((0, 2, 3)), np.zeros((0, 2))
    cr = crossing[keep]
    # the two crossed edges of each face, in edge order
    first = np.argmax(cr, axis=1)
    second = 2 - np.argmax(cr[:, ::-1], axis=1)
    P = np.stack(pts, axis=1)[keep]                          # (K, 3 edges, 3)
    K = np.stack(ks, axis=1)[keep]
    r = np.arange(len(P))
    seg = np.stack([P[r, first], P[r, second]], axis=1)
    return seg, np.stack([K[r, first], K[r, second]], axis=1)


def _chain_filter(seg: np.ndarray, min_length: float) -> np.ndarray:
    """Which segments lie on connected chains (end points shared exactly) at least
    ``min_length`` long."""
    if not len(seg) or min_length <= 0:
        return np.ones(len(seg), bool)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    ends = seg.reshape(-1, 3)
    _, node = np.unique(np.round(ends, 9), axis=0, return_inverse=True)
    node = node.reshape(-1, 2)
    nn = int(node.max()) + 1
    g = coo_matrix((np.ones(len(node)), (node[:, 0], node[:, 1])), shape=(nn, nn))
    _, label = connected_components(g, directed=False)
    comp = label[node[:, 0]]
    length = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
    total = np.bincount(comp, weights=length)
    return total[comp] >= min_length


def ridge_segments(vertices: np.ndarray, faces: np.ndarray, curv: Curvature, *, valleys: bool = False,
                   threshold: float = 0.5, sharpness: float = 4.0, min_length: float = 0.3,
                   radius: float = 1.0) -> Lines:
    """Curvature ridges (or ``valleys``) as :class:`Lines`: see the module.  ``threshold``:
    the ``|k_max|`` a segment end needs, as a fraction of :func:`curvature_scale`;
    ``sharpness``: how strict a maximum it must be, ``-∂²k_max/∂t_max²`` in units of the
    curvature scale over ``radius²`` (a surface whose ``k_max`` is constant along its
    lines -- a cylinder, a torus's tube -- has none, only ties that noise would break
    anywhere); ``min_length``: the shortest chain kept, as a fraction of ``radius``
    (the model's)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    k1, k2 = curv.k1, curv.k2
    if valleys:
        k, e, dirs, ok = -k2, curv.dcurv[:, 3], curv.d2, -k2 > np.abs(k1)
    else:
        k, e, dirs, ok = k1, curv.dcurv[:, 0], curv.d1, k1 > np.abs(k2)
    face_ok = ok[f[:, 0]] & ok[f[:, 1]] & ok[f[:, 2]]
    scale = curvature_scale(curv)
    strength = k / scale
    # valleys: k2 is a minimum along d2 where -k2 is a maximum: e of -k2 is -C3
    seg, ks = _face_lines(v, f, -e if valleys else e, dirs, strength, face_ok, -1.0,
                          float(sharpness) * scale / float(radius) ** 2)
    thr = float(threshold)
    good = (ks > thr).any(axis=1)
    seg, ks = seg[good], ks[good]
    keep = _chain_filter(seg, float(min_length) * float(radius))
    seg, ks = seg[keep], ks[keep]
    alpha = np.clip((ks - thr) / max(thr, 1e-6), 0.0, 1.0) if thr > 0 else np.ones_like(ks)
    return _make_lines(seg, alpha)


# --------------------------------------------------------------------------- apparent ridges

def _viewdep(curv: Curvature, view: np.ndarray):
    """Per vertex: ``n.v``, ``q1`` (the largest view-dependent curvature, squared as in
    Judd et al.'s code: an eigenvalue of ``Q^T Q``) and ``t1`` (3D unit tangent)."""
    ndotv = _dot(curv.normals, view) if view.ndim == 2 else curv.normals @ view
    u = _dot(curv.d1, view) if view.ndim == 2 else curv.d1 @ view
    w = _dot(curv.d2, view) if view.ndim == 2 else curv.d2 @ view
    w2 = u * u + w * w
    inv = 1.0 / np.where(w2 > 1e-12, w2, np.inf)
    u2, uv, v2 = u * u * inv, u * w * inv, w * w * inv
    sec1 = 1.0 / np.maximum(np.abs(ndotv), 1e-4) - 1.0
    q11 = curv.k1 * (1.0 + sec1 * u2)
    q12 = curv.k1 * (sec1 * uv)
    q21 = curv.k2 * (sec1 * uv)
    q22 = curv.k2 * (1.0 + sec1 * v2)
    a = q11 * q11 + q21 * q21
    b = q11 * q12 + q21 * q22
    c = q12 * q12 + q22 * q22
    half = 0.5 * (a + c)
    q1 = half + np.sqrt(b * b + 0.25 * (c - a) ** 2)          # QtQ is positive semi-definite
    t = np.stack([c - q1, -b], axis=1)
    tn = np.linalg.norm(t, axis=1)
    t = np.where(tn[:, None] > 1e-30, t / np.where(tn > 1e-30, tn, 1.0)[:, None],
                 np.array([1.0, 0.0]))
    t1 = t[:, :1] * curv.d1 + t[:, 1:] * curv.d2
    return ndotv, q1, t1


def _dt1q1(v: np.ndarray, f: np.ndarray, normals: np.ndarray, ndotv: np.ndarray, q1: np.ndarray,
           t1: np.ndarray) -> np.ndarray:
    """``D_{t1} q1`` per vertex, measured in the image (distances times ``|n.v|``): at
    each corner, the point of the opposite edge along ``t1`` and the difference of ``q1``
    to it, averaged over the one ring's (forward and backward) estimates."""
    nv = len(v)
    acc = np.zeros(nv)
    cnt = np.zeros(nv)
    for j in range(3):
        i0, i1, i2 = f[:, j], f[:, (j + 1) % 3], f[:, (j + 2) % 3]
        t = t1[i0]
        t2 = _cross(normals[i0], t)
        p0, p1, p2 = v[i0], v[i1], v[i2]
        a0, a1, a2 = _dot(p0, t2), _dot(p1, t2), _dot(p2, t2)
        den = a2 - a1
        w1 = np.where(np.abs(den) > 1e-300, (a2 - a0) / np.where(np.abs(den) > 1e-300, den, 1.0), -1.0)
        ok = (w1 >= 0.0) & (w1 < 1.0)
        w2 = 1.0 - w1
        p = w1[:, None] * p1 + w2[:, None] * p2
        qi = w1 * q1[i1] + w2 * q1[i2]
        dist = _dot(p - p0, t) * np.abs(ndotv[i0])
        ok &= np.abs(dist) > 1e-12
        est = np.where(ok, (qi - q1[i0]) / np.where(ok, dist, 1.0), 0.0)
        acc += np.bincount(i0, weights=est, minlength=nv)
        cnt += np.bincount(i0, weights=ok.astype(np.float64), minlength=nv)
    return acc / np.maximum(cnt, 1.0)


def apparent_ridge_segments(vertices: np.ndarray, faces: np.ndarray, curv: Curvature, view: ViewPoint, *,
                            threshold: float = 0.1, min_ndotv: float = -0.2) -> Lines:
    """Apparent ridges (Judd et al. 2007) seen from ``view``: see the module.
    ``threshold``: the ``q1`` a segment end needs, in ``1 / feature_size`` (squared, as
    ``q1`` is); faces with every vertex at ``n.v <= min_ndotv`` are skipped (the
    definition reaches just past the contour, where the ridge of a smooth body lies)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    towards = view.towards(v)
    ndotv, q1, t1 = _viewdep(curv, towards)
    dq = _dt1q1(v, f, curv.normals, ndotv, q1, t1)
    fs = float(curv.feature_size) if curv.feature_size > 0 else 1.0
    thr = float(threshold) / (fs * fs)
    above = q1 > thr
    front = ndotv > min_ndotv
    face_ok = (above[f[:, 0]] | above[f[:, 1]] | above[f[:, 2]]) & (front[f[:, 0]] | front[f[:, 1]] | front[f[:, 2]])
    seg, ks = _face_lines(v, f, dq, t1, q1, face_ok, -1.0)
    good = (ks > thr).any(axis=1)
    seg, ks = seg[good], ks[good]
    alpha = np.clip((ks - thr) / max(thr, 1e-300), 0.0, 1.0)
    return _make_lines(seg, alpha)


# --------------------------------------------------------------------------- highlights, isophotes

def principal_highlight_segments(vertices: np.ndarray, faces: np.ndarray, curv: Curvature, view: ViewPoint, *,
                                 threshold: float = 0.04, valleys: bool = True) -> Lines:
    """Principal highlights (DeCarlo & Rusinkiewicz 2007) seen from ``view``: see the
    module.  ``threshold``: the ``(k_max^2 - k_min^2) n.v`` a segment end needs, in
    ``1 / feature_size^2`` (rtsc's default 0.04); ``valleys``: also the concave kind."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    towards = view.towards(v)
    ndotv = _dot(curv.normals, towards) if towards.ndim == 2 else curv.normals @ towards
    k1, k2 = curv.k1, curv.k2
    ridge = k1 > np.abs(k2)                       # convex, most curved along d1
    valley = -k2 > np.abs(k1)                     # concave, most curved along d2
    dirs = np.where(ridge[:, None], curv.d1, curv.d2)
    e = _dot(dirs, towards) if towards.ndim == 2 else dirs @ towards
    fs = float(curv.feature_size) if curv.feature_size > 0 else 1.0
    thr = float(threshold) / (fs * fs)
    strength = np.abs(k1 * k1 - k2 * k2) * ndotv
    front = ndotv > 0.0
    lines = []
    for kind, sign in ((ridge, -1.0), (valley, 1.0)) if valleys else ((ridge, -1.0),):
        ok = kind & front
        face_ok = ok[f[:, 0]] & ok[f[:, 1]] & ok[f[:, 2]]
        # n.v is at a maximum where v.t crosses zero: decreasing along t on convex parts
        # (t turns away from the eye), increasing on concave ones
        seg, ks = _face_lines(v, f, e, dirs, strength, face_ok, sign)
        good = (ks > thr).any(axis=1)
        lines.append((seg[good], ks[good]))
    seg = np.concatenate([s for s, _ in lines])
    ks = np.concatenate([k for _, k in lines])
    alpha = np.clip((ks - thr) / max(thr, 1e-300), 0.0, 1.0) if thr > 0 else np.ones_like(ks)
    return _make_lines(seg, alpha)


def isophote_segments(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray, view: ViewPoint,
                      levels=(0.5,)) -> Lines:
    """Isophotes of ``n.v`` seen from ``view``: for each level ``c`` in ``levels`` (in
    (0, 1)), the curve where ``n.v = c``, on faces whose corners all face the eye;
    ``normals`` (V, 3) unit vertex normals.  Alpha 1."""
    from .suggestive import _lerp, _zero_crossings

    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    n = np.asarray(normals, np.float64)
    towards = view.towards(v)
    ndotv = _dot(n, towards) if towards.ndim == 2 else n @ towards
    front = ndotv > 0.0
    face_ok = front[f[:, 0]] & front[f[:, 1]] & front[f[:, 2]]
    parts = []
    for c in levels:
        lo, hi, t = _zero_crossings(f, ndotv - float(c), face_ok)
        if len(lo):
            parts.append(_lerp(v, lo, hi, t))
    if not parts:
        return Lines.empty()
    pts = np.concatenate(parts)
    return _make_lines(pts, np.ones(pts.shape[:2]))
