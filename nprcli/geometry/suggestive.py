"""View-dependent feature lines: smooth occluding contours and suggestive contours.

Follows DeCarlo, Finkelstein, Rusinkiewicz and Santella (2003), "Suggestive contours
for conveying shape", and the real-time per-vertex formulation of DeCarlo et al.
(2004).  Everything is computed per vertex and the zero sets are extracted per
triangle ("marching triangles"), fully vectorised.

Conventions
-----------
* The view vector ``v`` at a point ``p`` points from the surface *towards the eye*:
  ``v = eye - p`` for a perspective camera, ``v = -direction`` for an orthographic one.
  ``n·v > 0`` is front-facing.
* Curvature signs are those of :mod:`nprcli.geometry.curvature` (convex is positive
  with outward normals).
* ``w`` is the projection of ``v`` onto the tangent plane, ``κ_r`` the radial
  curvature (normal curvature in the direction ``w``) and ``D_w κ_r`` its derivative
  along ``w``.  Suggestive contours: ``κ_r = 0`` with ``D_w κ_r > 0``; suggestive
  highlights: ``κ_r = 0`` with ``D_w κ_r < 0``.
* A crossing of a zero set with a mesh edge is computed from that edge's two
  vertices only, always ordered by vertex index, so the two triangles that share an
  edge produce bit-identical end points and the segments join into continuous curves.
* Every segment is oriented so that, seen from the side the normals point to, the
  positive side of the function whose zero set it traces lies on its left
  (front-facing side for contours, ``κ_r > 0`` side for suggestive lines).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .curvature import Curvature

__all__ = [
    "ViewPoint",
    "Lines",
    "as_viewpoint",
    "view_vectors",
    "radial_curvature",
    "contour_segments",
    "suggestive_segments",
]

#: Default dimensionless threshold on ``num/den`` (times ``1 / feature_size²``).
DEFAULT_THRESHOLD = 0.01
#: Default dimensionless fade width (times ``1 / feature_size²``).
DEFAULT_FADE = 0.03


# --------------------------------------------------------------------------- data


@dataclass
class ViewPoint:
    """Where the eye is, in the mesh's own (object) space.

    ``position`` is the eye.  For an orthographic camera the view vector is
    ``-direction`` everywhere (``direction`` points from the eye into the scene); if
    ``direction`` is None it defaults to looking at the origin, ``-position``.  For a
    perspective camera ``direction`` is ignored.
    """

    position: np.ndarray
    direction: np.ndarray | None = None
    orthographic: bool = False

    def __post_init__(self):
        self.position = np.asarray(self.position, dtype=np.float64).reshape(3)
        if self.direction is not None:
            self.direction = np.asarray(self.direction, dtype=np.float64).reshape(3)
        self._towards: tuple | None = None

    def towards(self, vertices: np.ndarray) -> np.ndarray:
        """Unit view vectors of ``vertices`` (float64 (V,3)): (3,) for an orthographic
        camera, else (V,3); kept for the last array asked about, so the sources of one
        view compute them once."""
        held = self._towards
        if held is not None and held[0] is vertices:
            return held[1]
        out = _view(vertices, self)
        self._towards = (vertices, out)
        return out


@dataclass
class Lines:
    """A set of independent line segments with per-end-point strength."""

    points: np.ndarray  #: (N, 2, 3) float32 segment end points (object space)
    alpha: np.ndarray  #: (N, 2) float32 strength 0..1 at each end point (fading)

    @classmethod
    def empty(cls) -> "Lines":
        return cls(np.zeros((0, 2, 3), np.float32), np.zeros((0, 2), np.float32))

    def __len__(self) -> int:
        return len(self.points)

    def lengths(self) -> np.ndarray:
        """(N,) length of each segment."""
        d = self.points[:, 1].astype(np.float64) - self.points[:, 0]
        return np.sqrt((d * d).sum(axis=1))

    def total_length(self) -> float:
        return float(self.lengths().sum())

    @staticmethod
    def concatenate(items: "list[Lines]") -> "Lines":
        items = [x for x in items if len(x)]
        if not items:
            return Lines.empty()
        return Lines(np.concatenate([x.points for x in items]),
                     np.concatenate([x.alpha for x in items]))


def as_viewpoint(camera) -> ViewPoint:
    """Accept a :class:`ViewPoint`, a mapping or an object describing the eye.

    Mappings and objects may name the eye ``position`` or ``eye``, the viewing
    direction ``direction`` or ``forward`` and the projection with ``orthographic``
    (bool) or ``projection`` (``"orthographic"``/``"perspective"``).  A bare 3-vector
    is a perspective eye position.
    """
    if isinstance(camera, ViewPoint):
        return camera

    def get(name_list):
        for name in name_list:
            if isinstance(camera, Mapping):
                if name in camera:
                    return camera[name]
            elif hasattr(camera, name):
                return getattr(camera, name)
        return None

    if isinstance(camera, (list, tuple, np.ndarray)) and np.size(camera) == 3:
        return ViewPoint(np.asarray(camera, dtype=np.float64))
    position = get(["position", "eye"])
    if position is None:
        raise TypeError("camera needs an eye position ('position' or 'eye')")
    ortho = get(["orthographic", "ortho"])
    if ortho is None:
        projection = get(["projection"])
        ortho = isinstance(projection, str) and projection.lower().startswith("ortho")
    direction = get(["direction", "forward"])
    return ViewPoint(position, direction, bool(ortho))


# --------------------------------------------------------------------------- per vertex


def _view(vertices: np.ndarray, cam: ViewPoint) -> np.ndarray:
    """Unit view vectors: (3,) for an orthographic camera, else (V, 3)."""
    if cam.orthographic:
        d = cam.direction if cam.direction is not None else -cam.position
        norm = np.linalg.norm(d)
        if norm == 0:
            raise ValueError("orthographic camera needs a non-zero view direction")
        return -d / norm
    vv = cam.position - vertices
    x, y, z = vv[:, 0], vv[:, 1], vv[:, 2]
    norm = np.sqrt(x * x + y * y + z * z)      # = (vv * vv).sum(axis=1), without its slow reduction over 3
    return vv / np.where(norm > 0, norm, 1.0)[:, None]


def view_vectors(vertices: np.ndarray, camera) -> np.ndarray:
    """(V, 3) unit view vectors, from each vertex towards the eye."""
    p = np.asarray(vertices, dtype=np.float64)
    return np.broadcast_to(_view(p, as_viewpoint(camera)), p.shape)


def _dot_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    if a.ndim == 1:
        return b @ a
    if b.ndim == 1:
        return a @ b
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _per_vertex(curv: Curvature, view: np.ndarray):
    """Per-vertex ``n·v``, ``kr``, the numerator of the derivative test and ``|w|²``.

    ``view`` is (3,) (orthographic) or (V, 3).
    """
    ndotv = _dot_rows(curv.normals, view)
    u = _dot_rows(curv.d1, view)
    v = _dot_rows(curv.d2, view)
    u2, v2 = u * u, v * v
    kr = curv.k1 * u2 + curv.k2 * v2
    w2 = u2 + v2
    inv_w2 = 1.0 / np.where(w2 > 1e-12, w2, np.inf)  # view along the normal: no test
    c = curv.dcurv
    # tan(θ)·D_w κ_r:  (C(w,w,w)·|w|) − 2 (n·v) τ_r², with τ_r the geodesic torsion.
    tau = (curv.k2 - curv.k1) * u * v * inv_w2
    num = (u2 * (u * c[:, 0] + 3.0 * v * c[:, 1])
           + v2 * (3.0 * u * c[:, 2] + v * c[:, 3])) * inv_w2 - 2.0 * ndotv * tau * tau
    return ndotv, kr, num, w2


def radial_curvature(curv: Curvature, vertices: np.ndarray, camera) -> np.ndarray:
    """(V,) radial curvature ``κ_r`` for the given eye (normal curvature along ``w``)."""
    view = _view(np.asarray(vertices, dtype=np.float64), as_viewpoint(camera))
    _, kr, _, w2 = _per_vertex(curv, view)
    return np.where(w2 > 1e-12, kr / np.where(w2 > 1e-12, w2, 1.0), 0.0)


# --------------------------------------------------------------------------- extraction


def _make_lines(pts: np.ndarray, alpha: np.ndarray) -> Lines:
    """Cast to float32 and drop segments whose two ends coincide.

    A value (nearly) zero at a vertex puts both crossings of the faces around it on
    that vertex; such zero-length segments carry nothing and would make the vertex
    look like a branch point.
    """
    p32 = pts.astype(np.float32)
    solid = np.any(p32[:, 0] != p32[:, 1], axis=1)
    return Lines(p32[solid], alpha[solid].astype(np.float32))


def _zero_crossings(faces, values, face_mask):
    """Marching triangles on the zero set of per-vertex ``values``.

    Returns ``(lo, hi, t)``, each (M, 2): segment end k lies on the mesh edge from
    vertex ``lo[:, k]`` to ``hi[:, k]`` (ordered by index) at parameter ``t[:, k]``, so
    it is computed identically in the two faces sharing the edge (:func:`_lerp` gives
    it or any per-vertex field there).  Segments are oriented with the positive side
    on their left (seen from the side the face normals point to).
    """
    pos = values > 0
    fp = pos[faces]  # (F, 3)
    # corners on the positive side (column sums: a reduction over an axis of 3 is slow)
    cnt = fp[:, 0].astype(np.int8) + fp[:, 1] + fp[:, 2]
    sel = (cnt == 1) | (cnt == 2)
    if face_mask is not None:
        sel &= face_mask
    fid = np.flatnonzero(sel)
    if fid.size == 0:
        z = np.zeros((0, 2), np.int64)
        return z, z, np.zeros((0, 2))
    fpi = fp[fid]
    crosses = fpi != fpi[:, [1, 2, 0]]
    rows, cols = np.nonzero(crosses)  # exactly two per face, in edge order
    # edge j runs from corner j to corner j+1 (flat corner indices: faster than rows and columns)
    k = 3 * fid[rows]
    flat = faces.reshape(-1)
    ea = flat[k + cols].reshape(-1, 2)
    eb = flat[k + (cols + 1) % 3].reshape(-1, 2)
    # Orientation: the isolated corner i (sign unlike the other two) lies between
    # edges i-1 and i.  Emitted in edge order, the segment has the positive side on
    # its left when the isolated corner is 0 and positive, or non-zero and negative:
    # both are "corner 0 positive", so the others are flipped.
    flip = ~fpi[:, 0]
    ea[flip] = ea[flip][:, ::-1]
    eb[flip] = eb[flip][:, ::-1]
    lo = np.minimum(ea, eb)
    hi = np.maximum(ea, eb)
    f_lo = values[lo]
    t = f_lo / (f_lo - values[hi])  # signs differ, so the denominator is never zero
    return lo, hi, t


def _lerp(field: np.ndarray, lo: np.ndarray, hi: np.ndarray, t: np.ndarray) -> np.ndarray:
    """A per-vertex ``field`` (V,) or (V, k) at the crossings of :func:`_zero_crossings`."""
    g_lo = np.take(field, lo, axis=0)
    return g_lo + (t if field.ndim == 1 else t[..., None]) * (np.take(field, hi, axis=0) - g_lo)


def contour_segments(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray,
                     camera) -> Lines:
    """Smooth occluding contours, the zero set of ``n·v``, as :class:`Lines` (alpha 1):
    :func:`nprcli.geometry.features.smooth_contours` for a camera given as anything
    :func:`as_viewpoint` takes.  Visibility is not resolved here."""
    from .features import smooth_contours

    cam = as_viewpoint(camera)
    seg = smooth_contours(vertices, faces, normals, cam.position, cam.orthographic, cam.direction)
    return _make_lines(seg, np.ones(seg.shape[:2]))


def suggestive_segments(vertices: np.ndarray, faces: np.ndarray, curv: Curvature,
                        camera, *, threshold: float | None = None,
                        fade: float | None = None, highlights: bool = False,
                        min_ndotv: float = 0.0, min_curvature: float = 0.0) -> Lines:
    """Suggestive contours (or, with ``highlights=True``, suggestive highlights).

    Per vertex, with ``v̂`` the unit view vector, ``u = v̂·d1``, ``v = v̂·d2``:
    ``kr = k1 u² + k2 v²`` (the radial curvature times ``sin²θ``),
    ``num = (u²(u C0 + 3v C1) + v²(3u C2 + v C3)) / (u² + v²)
    − 2 (n·v) ((k2 − k1) u v / (u² + v²))²`` and ``den = n·v``, so that
    ``num/den = tanθ · D_w κ_r`` (θ the angle between n and v).  Segments are the
    zero set of ``kr`` in triangles whose three vertices are all front-facing
    (``n·v > min_ndotv``); the test ``num/den > thr`` is evaluated at each segment
    end (num and den interpolated along the edge) and segments are clipped where it
    fails.

    Parameters
    ----------
    threshold : float, optional
        Dimensionless; the test is ``num/den > threshold / feature_size²``.  Default
        0.01 (the public real-time implementation's default), so the result does not
        depend on the mesh's scale.
    fade : float, optional
        Dimensionless fade width; each end point gets
        ``alpha = t / (t + fade/feature_size² · den)`` with ``t = num − thr·den``, so
        lines fade in from 0 at the threshold.  Default 0.03; 0 disables fading
        (alpha 1).
    highlights : bool
        Extract suggestive highlights instead: ``κ_r = 0`` with ``D_w κ_r < 0``
        (``-num/den > thr``), on front-facing triangles.
    min_ndotv : float
        Triangles with any vertex at ``n·v <= min_ndotv`` are skipped, which keeps
        the lines off back faces and off the contour itself.  Default 0.
    min_curvature : float
        Dimensionless; triangles with a vertex of curvedness ``sqrt((k1² + k2²)/2)``
        below ``min_curvature`` times the mesh's median curvedness (over the vertices
        that curve at all) are skipped: on a nearly flat face the radial curvature's
        zero set is noise.  Default 0.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    fs = float(curv.feature_size) if curv.feature_size > 0 else 1.0
    thr = (DEFAULT_THRESHOLD if threshold is None else float(threshold)) / (fs * fs)
    fade_w = (DEFAULT_FADE if fade is None else float(fade)) / (fs * fs)

    ndotv, kr, num, _ = _per_vertex(curv, as_viewpoint(camera).towards(v))
    if highlights:
        num = -num
    front = ndotv > min_ndotv
    face_mask = front[f[:, 0]] & front[f[:, 1]] & front[f[:, 2]]   # (column ops: all(axis=1) is slow)
    if min_curvature > 0:
        c = np.sqrt(0.5 * (curv.k1 ** 2 + curv.k2 ** 2))
        # the median of the vertices that curve at all: a CAD part's planar faces, where
        # most of its vertices can lie, would set it to zero
        bent = c[c > 1e-6 * float(c.max())] if len(c) else c
        curved = c >= float(min_curvature) * (float(np.median(bent)) if len(bent) else 0.0)
        face_mask &= curved[f[:, 0]] & curved[f[:, 1]] & curved[f[:, 2]]
    # test t = num - thr * den: positive where the derivative test passes
    test = num - thr * ndotv
    lo, hi, t = _zero_crossings(f, kr, face_mask)
    t_end = _lerp(test, lo, hi, t)
    ok = t_end > 0
    keep = np.flatnonzero(ok[:, 0] | ok[:, 1])
    if len(keep) == 0:
        return Lines.empty()
    # only the segments that pass somewhere get their points
    lo, hi, t, t_end, ok = lo[keep], hi[keep], t[keep], t_end[keep], ok[keep]
    pts = _lerp(v, lo, hi, t)
    den_end = _lerp(ndotv, lo, hi, t)
    # Clip segments that pass the test at one end only, at the test's zero.
    idx = np.flatnonzero(ok[:, 0] != ok[:, 1])
    if idx.size:
        s = t_end[idx, 0] / (t_end[idx, 0] - t_end[idx, 1])
        bad = np.where(ok[idx, 0], 1, 0)  # which end fails
        pts[idx, bad] = pts[idx, 0] + s[:, None] * (pts[idx, 1] - pts[idx, 0])
        den_end[idx, bad] = den_end[idx, 0] + s * (den_end[idx, 1] - den_end[idx, 0])
        t_end[idx, bad] = 0.0
    if fade_w > 0:
        alpha = t_end / (t_end + fade_w * np.maximum(den_end, 0.0) + 1e-300)
    else:
        alpha = (t_end > 0).astype(np.float64)
    alpha = np.clip(alpha, 0.0, 1.0)
    return _make_lines(pts, alpha)
