"""Feature lines of triangle meshes: creases, borders, id boundaries, silhouettes and
smooth contours.

Everything here works on *welded* topology: one vertex per position, so that two
triangles that touch along an edge reference the same two vertex indices.  A mesh whose
vertices were split for rendering (flat or crease-split normals, UV seams) reads as a
pile of separate triangles, every edge a border; weld it first (:func:`nprcli.geometry.weld.weld`).

The per-mesh work (:func:`extract_feature_edges`) is done once; the per-view work
(:func:`silhouette_edges`, :func:`smooth_contours`) is a few vectorised passes over the
faces and edges and is cheap enough to run for every frame.

Conventions
-----------
- Faces are expected to be oriented outward (counter-clockwise seen from outside).
  Where two neighbouring faces disagree in orientation (their shared edge runs the same
  way in both), the second face is treated as flipped for the dihedral angle and for
  the silhouette test, so a badly wound face does not produce a spurious line.
- Degenerate faces (zero area, or a height below ``degenerate_tol`` times the bounding
  box diagonal) have no usable normal.  They are ignored: they add no edges, no face
  adjacency and no crease; their normal is reported as zero.  A degenerate sliver that
  closes a crack (e.g. a T-junction ``a-c-b`` next to an edge ``a-b``) keeps the edges
  along the crack from being reported as borders; a collapsed face ``(a, a, b)``
  changes nothing.
- Non-manifold edges (more than two non-degenerate faces) keep their two lowest face
  indices in ``faces`` (the dihedral angle is measured between those two) and get the
  extra ``NONMANIFOLD`` bit.  ``MATERIAL`` / ``OBJECT`` consider *all* faces of the edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .weld import key_order

CREASE_RIDGE = 1
CREASE_VALLEY = 2
BOUNDARY = 4
MATERIAL = 8
OBJECT = 16
NONMANIFOLD = 32
CREASE = CREASE_RIDGE | CREASE_VALLEY

__all__ = [
    "CREASE_RIDGE",
    "CREASE_VALLEY",
    "CREASE",
    "BOUNDARY",
    "MATERIAL",
    "OBJECT",
    "NONMANIFOLD",
    "FeatureEdges",
    "face_normals",
    "extract_feature_edges",
    "face_facing",
    "silhouette_edges",
    "smooth_contours",
]


@dataclass
class FeatureEdges:
    """Every unique edge of a welded mesh, with what makes it a feature.

    ``faces[:, 1] == -1`` means the edge has a single (non-degenerate) face; it carries
    the ``BOUNDARY`` bit unless a degenerate sliver closes it (see the module notes).
    ``dihedral`` is 0 for edges without two faces.
    """

    edges: np.ndarray  # (E,2) int64 vertex indices, edges[:,0] < edges[:,1]
    faces: np.ndarray  # (E,2) int64 adjacent faces (lowest index first), -1 = none
    dihedral: np.ndarray  # (E,) float64 degrees, + ridge (convex), - valley (concave)
    kind: np.ndarray  # (E,) uint8 bit flags
    face_normals: np.ndarray  # (F,3) float64 unit normals, zero for degenerate faces
    consistent: np.ndarray = field(default=None)  # (E,) bool: faces agree in winding
    face_count: np.ndarray = field(default=None)  # (E,) int64 non-degenerate faces
    triangles: np.ndarray = field(default=None, repr=False)  # (F,3) the input faces
    face_offsets: np.ndarray = field(default=None, repr=False)  # (F,) dot(n, p) per face
    source_vertices: object = field(default=None, repr=False)  # the array given

    def __len__(self) -> int:
        return len(self.edges)

    def select(self, mask_bits: int) -> np.ndarray:
        """Indices of the edges having any of ``mask_bits``."""
        return np.flatnonzero(self.kind & np.uint8(mask_bits))

    def segments(self, vertices: np.ndarray, index: np.ndarray | None = None) -> np.ndarray:
        """(N,2,3) end points of the edges ``index`` (all edges when None)."""
        e = self.edges if index is None else self.edges[index]
        v = np.asarray(vertices, dtype=np.float64)
        return v[e]


# --------------------------------------------------------------------------- normals


def _face_geometry(v, f, degenerate_tol, chunk: int = 1 << 17):
    """(unit face normals (F,3), zero rows for degenerate faces; valid mask (F,)), in
    chunks of faces so that the temporaries stay small on large meshes."""
    diag = float(np.linalg.norm(np.ptp(v, axis=0))) if len(v) else 0.0
    n = np.zeros((len(f), 3))
    valid = np.empty(len(f), bool)
    for s in range(0, len(f), chunk):
        ff = f[s:s + chunk]
        p0 = np.take(v, ff[:, 0], axis=0)             # row gathers: np.take is the fast one
        e1 = np.take(v, ff[:, 1], axis=0) - p0
        e2 = np.take(v, ff[:, 2], axis=0) - p0
        e3 = e2 - e1
        c = np.cross(e1, e2)
        twice_area = np.sqrt(np.einsum("ij,ij->i", c, c))
        longest = np.sqrt(
            np.maximum(
                np.maximum(np.einsum("ij,ij->i", e1, e1), np.einsum("ij,ij->i", e2, e2)),
                np.einsum("ij,ij->i", e3, e3),
            )
        )
        # height of the triangle over its longest edge = twice_area / longest
        ok = np.isfinite(twice_area) & (twice_area > 0)
        ok &= twice_area > degenerate_tol * diag * longest
        if ok.all():
            np.divide(c, twice_area[:, None], out=n[s:s + chunk])
        else:
            n[s:s + chunk][ok] = c[ok] / twice_area[ok, None]
        valid[s:s + chunk] = ok
    return n, valid


def face_normals(vertices, faces, degenerate_tol: float = 1e-7):
    """Unit face normals (F,3), zero rows for degenerate faces; and the valid mask."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return _face_geometry(v, f, degenerate_tol)


# --------------------------------------------------------------------------- features


def extract_feature_edges(
    vertices,
    faces,
    face_object=None,
    face_material=None,
    crease_angle: float | None = 30.0,
    *,
    degenerate_tol: float = 1e-7,
) -> FeatureEdges:
    """Find every unique edge of a welded triangle mesh and classify it.

    ``crease_angle`` (degrees, angle between the two face normals): edges at or beyond
    it are creases, ``CREASE_RIDGE`` where convex, ``CREASE_VALLEY`` where concave;
    None disables creases.  ``face_object`` / ``face_material`` are per-face ids; edges
    whose faces carry different ids get ``OBJECT`` / ``MATERIAL``.  Edges with a single
    face get ``BOUNDARY``.  See the module notes for welding, degenerate faces,
    orientation and non-manifold edges.
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    nv = len(v)
    nf = len(f)
    if nf and (f.min() < 0 or f.max() >= nv):
        raise ValueError("face indices out of range of the vertex array")
    fn, valid = _face_geometry(v, f, degenerate_tol)

    # Half-edges: face k has (f0,f1), (f1,f2), (f2,f0); half-edge h belongs to face h//3,
    # its opposite vertex is the face's corner (h+2)%3.  Per-half-edge arrays are few
    # (large meshes have millions): the rest is gathered where it is needed.
    tail = f.ravel()
    head = f[:, [1, 2, 0]].ravel()
    nkey = np.int64(max(nv, 1))
    key = np.minimum(tail, head)
    key *= nkey
    key += np.maximum(tail, head)
    forward = tail < head
    del head

    def opp(h):
        return tail[(h // 3) * 3 + (h % 3 + 2) % 3]

    hvalid = np.repeat(valid, 3)
    # faces ascending within an edge: the stable order of the keys (the degenerate faces'
    # half-edges left out; their keys are needed below)
    if valid.all():
        order, ks = key_order(key, int(nkey) * int(nkey))
        del key
    else:
        ids = np.flatnonzero(hvalid)
        order, ks = key_order(key[ids], int(nkey) * int(nkey), ids, id_range=len(key))
        del ids
    nh = len(order)
    if nh:
        is_start = np.empty(nh, dtype=bool)
        is_start[0] = True
        np.not_equal(ks[1:], ks[:-1], out=is_start[1:])
        starts = np.flatnonzero(is_start)
        del is_start
    else:
        starts = np.zeros(0, np.int64)
    ne = len(starts)
    counts = np.diff(np.append(starts, nh))

    h0 = order[starts]
    two = counts >= 2
    second = np.minimum(starts + 1, max(nh - 1, 0))
    h1 = np.where(two, order[second] if nh else h0, -1)
    del second

    # material and object borders: the ids of an edge's faces differ (the half-edge order
    # is not needed after this)
    kind = np.zeros(ne, np.uint8)
    for ids, bit, name in ((face_material, MATERIAL, "face_material"), (face_object, OBJECT, "face_object")):
        if ids is None or ne == 0:
            continue
        ids = np.asarray(ids).reshape(-1)
        if len(ids) != nf:
            raise ValueError(f"{name} has {len(ids)} entries for {nf} faces")
        if ids.min() == ids.max():
            continue                                 # one id: no border
        fid = ids[order // 3]
        differs = np.minimum.reduceat(fid, starts) != np.maximum.reduceat(fid, starts)
        kind[differs] |= bit
        del fid, differs
    uk = ks[starts]
    del order, starts, ks
    edges = np.stack([uk // nkey, uk % nkey], axis=1) if ne else np.zeros((0, 2), np.int64)
    f0 = h0 // 3
    f1 = np.where(two, np.maximum(h1, 0) // 3 if ne else f0, -1)
    efaces = np.stack([f0, f1], axis=1) if ne else np.zeros((0, 2), np.int64)
    del f1, f0

    # Orientation: consistent neighbours traverse the shared edge in opposite directions.
    consistent = np.ones(ne, dtype=bool)
    i2 = np.flatnonzero(two)
    a2, b2 = h0[i2], h1[i2]
    del h0, h1
    consistent[i2] = forward[a2] != forward[b2]

    dihedral = np.zeros(ne, np.float64)
    angle = np.empty(len(i2), np.float64)
    for c0 in range(0, len(i2), 1 << 16):             # in chunks: small temporaries (~10 MB)
        c1 = c0 + (1 << 16)
        ii, ca, cb = i2[c0:c1], a2[c0:c1], b2[c0:c1]
        n0 = np.take(fn, efaces[ii, 0], axis=0)
        n1 = np.take(fn, efaces[ii, 1], axis=0) * np.where(consistent[ii], 1.0, -1.0)[:, None]
        cr = np.cross(n0, n1)
        ang = np.degrees(np.arctan2(np.sqrt(np.einsum("ij,ij->i", cr, cr)), np.einsum("ij,ij->i", n0, n1)))
        # Convex when each face's opposite vertex lies behind the other face's plane; both
        # tests are summed so the sign stays stable on nearly flat edges.
        pe = np.take(v, edges[ii, 0], axis=0)
        side = (np.einsum("ij,ij->i", n0, np.take(v, opp(cb), axis=0) - pe)
                + np.einsum("ij,ij->i", n1, np.take(v, opp(ca), axis=0) - pe))
        dihedral[ii] = np.where(side > 0, -ang, ang)
        angle[c0:c1] = ang
    del a2, b2

    if crease_angle is not None:
        crease = np.zeros(ne, dtype=bool)
        crease[i2] = angle >= float(crease_angle)
        kind[crease & (dihedral >= 0)] |= CREASE_RIDGE
        kind[crease & (dihedral < 0)] |= CREASE_VALLEY

    # Borders, unless a degenerate sliver closes the edge (net winding of the degenerate
    # half-edges on it is non-zero; a collapsed face (a,a,b) contributes +1 and -1).
    single = counts == 1
    if ne and not valid.all():
        dh = np.flatnonzero(~hvalid)
        dh = dh[tail[dh] != tail[(dh // 3) * 3 + (dh % 3 + 1) % 3]]
        if len(dh):
            pos = np.searchsorted(uk, key[dh])
            pos = np.minimum(pos, ne - 1)
            hit = uk[pos] == key[dh]
            net = np.bincount(
                pos[hit], weights=np.where(forward[dh[hit]], 1.0, -1.0), minlength=ne
            )
            single &= net == 0
    kind[single] |= BOUNDARY
    kind[counts > 2] |= NONMANIFOLD

    return FeatureEdges(
        edges=edges,
        faces=efaces,
        dihedral=dihedral,
        kind=kind,
        face_normals=fn,
        consistent=consistent,
        face_count=counts.astype(np.int64, copy=False),
        triangles=f,
        face_offsets=_face_offsets(fn, v, f),
        source_vertices=vertices,
    )


def _face_offsets(fn: np.ndarray, v: np.ndarray, f: np.ndarray, chunk: int = 1 << 18) -> np.ndarray:
    """(F,) plane offsets n . p0 of the faces, in chunks (no (F,3) gather of corners)."""
    out = np.empty(len(f))
    for s in range(0, len(f), chunk):
        np.einsum("ij,ij->i", fn[s:s + chunk], np.take(v, f[s:s + chunk, 0], axis=0), out=out[s:s + chunk])
    return out


# --------------------------------------------------------------------------- per view


def _view(eye, orthographic, direction):
    if orthographic:
        if direction is None:
            if eye is None:
                raise ValueError("an orthographic view needs a direction or an eye")
            direction = -np.asarray(eye, dtype=np.float64)  # looking at the origin
        d = np.asarray(direction, dtype=np.float64).reshape(3)
        norm = np.linalg.norm(d)
        if not norm > 0:
            raise ValueError("view direction must be non-zero")
        return None, d / norm
    if eye is None:
        raise ValueError("a perspective view needs an eye position")
    return np.asarray(eye, dtype=np.float64).reshape(3), None


def face_facing(fe: FeatureEdges, vertices, eye, orthographic: bool = False, direction=None) -> np.ndarray:
    """(F,) bool: True where the face is front-facing for this view.

    Perspective: ``dot(n, eye - p) > 0`` for a point p of the face.  Orthographic:
    ``dot(n, -direction) > 0``.  Faces seen exactly edge-on, and degenerate faces,
    count as back-facing.  ``vertices`` None, or the very array object given to
    :func:`extract_feature_edges`, uses the face planes stored then (faster).
    """
    e, d = _view(eye, orthographic, direction)
    n = fe.face_normals
    if d is not None:
        return n @ (-d) > 0
    if fe.face_offsets is not None and (vertices is None or vertices is fe.source_vertices):
        offsets = fe.face_offsets
    else:
        v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        offsets = np.einsum("ij,ij->i", n, v[fe.triangles[:, 0]])
    return n @ e > offsets


def silhouette_edges(fe: FeatureEdges, vertices, eye, orthographic: bool = False, direction=None) -> np.ndarray:
    """Indices of interior edges whose two faces differ in facing for this view (one
    front, one back: the tutorial's "edges where adjoining faces are differently
    culled").

    A face faces the eye where ``dot(n, eye - face_point) > 0`` (perspective) or
    ``dot(n, -direction) > 0`` (orthographic; ``direction`` defaults to looking from
    ``eye`` at the origin).  Neighbours of inconsistent winding are compared with one
    of them flipped.  Border edges are not included: select ``BOUNDARY`` for them.
    """
    facing = face_facing(fe, vertices, eye, orthographic, direction)
    fa = facing[fe.faces[:, 0]]
    fb = facing[fe.faces[:, 1]]
    sil = fa != fb
    if fe.consistent is not None:
        sil ^= ~fe.consistent
    sil &= fe.faces[:, 1] >= 0
    return np.flatnonzero(sil)


def smooth_contours(vertices, faces, vertex_normals, eye, orthographic: bool = False, direction=None) -> np.ndarray:
    """(N,2,3) segments of the smooth contour: the zero set of ``n . v`` with
    ``v = eye - p`` (DeCarlo et al. 2003), or ``v = -direction`` for an orthographic
    view, interpolated linearly inside every triangle whose vertices differ in sign.

    ``n . v`` is evaluated per vertex with n and v normalised (the zero set does not
    change; the interpolation is closer to the true curve).  Vertices where it is
    exactly zero count as back-facing.  Each crossing is computed per edge from its
    lower-index end, so the two triangles of an edge produce bit-identical points and
    the segments chain exactly.  Segments are oriented consistently with the winding:
    seen from outside, the front-facing side lies on the left of each segment.
    Zero-length segments are dropped.
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n = np.asarray(vertex_normals, dtype=np.float64).reshape(-1, 3)
    if len(n) != len(v):
        raise ValueError("vertex_normals must have one row per vertex")
    e, d = _view(eye, orthographic, direction)
    nl = np.sqrt(np.einsum("ij,ij->i", n, n))
    nl[nl == 0] = 1.0
    if d is not None:
        g = (n @ (-d)) / nl
    else:
        w = e - v
        wl = np.sqrt(np.einsum("ij,ij->i", w, w))
        wl[wl == 0] = 1.0
        g = np.einsum("ij,ij->i", n, w) / (nl * wl)
    pos = g > 0
    s = pos[f]
    mixed = np.flatnonzero(s.any(axis=1) & ~s.all(axis=1))
    if len(mixed) == 0:
        return np.zeros((0, 2, 3), np.float64)
    fm = f[mixed]
    sm = s[mixed]
    # The lone vertex is the one whose sign differs from the other two.
    lone = np.where(sm[:, 0] == sm[:, 1], 2, np.where(sm[:, 0] == sm[:, 2], 1, 0))
    rows = np.arange(len(fm))
    a = fm[rows, lone]
    b = fm[rows, (lone + 1) % 3]
    c = fm[rows, (lone + 2) % 3]

    def crossing(i, j):
        lo_ = np.minimum(i, j)
        hi_ = np.maximum(i, j)
        gl = g[lo_]
        t = gl / (gl - g[hi_])
        return (1.0 - t)[:, None] * v[lo_] + t[:, None] * v[hi_]

    pab = crossing(a, b)
    pca = crossing(c, a)
    flip = ~sm[rows, lone]
    seg = np.stack([pab, pca], axis=1)
    seg[flip] = seg[flip][:, ::-1]
    keep = np.any(seg[:, 0] != seg[:, 1], axis=1)
    return seg[keep]
