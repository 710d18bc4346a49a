"""Render normals: smooth normals split at creases (corners joined across flat edges)."""

from __future__ import annotations

import numpy as np

from .components import connected_components
from .creases import MIN_LENGTH, crease_chains
from .weld import key_order


def face_cross(v: np.ndarray, f: np.ndarray, chunk: int = 1 << 18) -> np.ndarray:
    """(F,3) cross products (p1 - p0) x (p2 - p0) of the faces ``f`` (F,3) over ``v`` (V,3),
    in chunks so that the temporaries stay small on large meshes."""
    out = np.empty((len(f), 3), dtype=np.float64)
    for s in range(0, len(f), chunk):
        ff = f[s:s + chunk]
        p0 = np.take(v, ff[:, 0], axis=0)        # row gathers: np.take is several times faster
        ea, eb = np.take(v, ff[:, 1], axis=0) - p0, np.take(v, ff[:, 2], axis=0) - p0
        o = out[s:s + chunk]
        o[:, 0] = ea[:, 1] * eb[:, 2] - ea[:, 2] * eb[:, 1]
        o[:, 1] = ea[:, 2] * eb[:, 0] - ea[:, 0] * eb[:, 2]
        o[:, 2] = ea[:, 0] * eb[:, 1] - ea[:, 1] * eb[:, 0]
    return out


def unit_face_normals(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit normals (F,3), twice the areas (F,)) of the faces ``f`` over ``v``, float64
    (zero rows for faces of zero area).  Row by row the same numbers whatever the faces
    given, so the normals of a subset are those rows of the whole's."""
    fn = face_cross(v, f)
    area2 = np.sqrt(np.einsum("ij,ij->i", fn, fn))
    fn /= np.maximum(area2, 1e-300)[:, None]
    return fn, area2


_CHUNK = 1 << 16          # faces a chunk


def _corner_angles(v: np.ndarray, f: np.ndarray, chunk: int = 1 << 16) -> np.ndarray:
    """(F,3) interior angle of every face corner (radians), in chunks of faces so that
    the temporaries stay small on large meshes."""
    out = np.empty(f.shape, dtype=np.float64)

    def angle(a, b, la, lb):                        # between a and -b
        return np.arccos(np.clip(-np.einsum("ij,ij->i", a, b) / np.maximum(la * lb, 1e-30), -1.0, 1.0))

    for s in range(0, len(f), chunk):
        ff = f[s:s + chunk]
        p0, p1, p2 = (np.take(v, ff[:, k], axis=0) for k in range(3))   # np.take: fast row gathers
        e0, e1, e2 = p1 - p0, p2 - p1, p0 - p2          # edge j leaves corner j
        l0, l1, l2 = (np.sqrt(np.einsum("ij,ij->i", e, e)) for e in (e0, e1, e2))
        o = out[s:s + chunk]
        o[:, 0], o[:, 1], o[:, 2] = angle(e0, e2, l0, l2), angle(e1, e0, l1, l0), angle(e2, e1, l2, l1)
    return out


def half_edge_pairs(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of half-edges (as indices f*3+j of the edge starting at corner j) on the same edge.

    Manifold edges give one pair; on non-manifold edges consecutive half-edges in
    sorted order are paired.  Returns (h1, h2), int32 where the ids fit.

    The half-edges are put in the order of a stable sort of their keys (their two
    vertices, smaller first) by :func:`~nprcli.geometry.weld.key_order`.
    """
    a = faces.reshape(-1)
    n = len(a)
    m = int(faces.max()) + 1
    b = faces[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(a, b).astype(np.int64, copy=False)    # in place from here: one key, one buffer
    key *= m
    key += np.maximum(a, b, out=b)
    del b
    itype = np.int32 if n < 2**31 else np.int64             # half-edge ids: half the bytes in int32
    order, key = key_order(key, m * m, dtype=itype)
    same = np.flatnonzero(key[1:] == key[:-1]).astype(itype)
    del key
    h1 = order[same]                # (indexing: np.take would copy int32 indices to int64)
    same += 1
    return h1, order[same]


def smooth_normals_with_creases(v, f, face_normals, face_object, crease_angle, crease_length=MIN_LENGTH):
    """Per-corner normals: corners around a vertex join across every edge that is not a
    crease (:mod:`nprcli.geometry.creases`: sharper than ``crease_angle`` and in a chain
    at least ``crease_length`` long or sharp) within one object; each group gets the
    mean of its faces' normals weighted by the corners' angles.  Returns (corner group
    labels (F*3,), group normals).

    Only the corners of vertices on a split edge need the connected-components pass; the
    corners of every other vertex form one group, the vertex itself.  The topology's
    temporaries (half-edge pairs, masks) are dropped before the corner angles are
    computed, so the two never take memory at once on a large mesh."""
    flat = f.reshape(-1)
    h1, h2 = half_edge_pairs(f)
    f1, f2 = h1 // 3, h2 // 3
    cos_lim = np.cos(np.radians(crease_angle))
    cosines = np.empty(len(h1))
    for s in range(0, len(h1), 1 << 16):            # in chunks: two (P,3) gathers otherwise
        np.einsum("ij,ij->i", np.take(face_normals, f1[s:s + (1 << 16)], axis=0),
                  np.take(face_normals, f2[s:s + (1 << 16)], axis=0), out=cosines[s:s + (1 << 16)])
    sharp = np.flatnonzero(cosines < cos_lim)
    if len(sharp):
        keep = crease_chains(v, *_signed_edges(v, f, face_normals, h1[sharp], h2[sharp], cosines[sharp]),
                             min_length=crease_length)
        cosines[sharp[~keep]] = 1.0          # not a crease: smooth across it
    smooth = cosines >= cos_lim
    several = len(face_object) > 0 and face_object.min() != face_object.max()
    if several:                                # (and within one object)
        smooth &= np.take(face_object, f1) == np.take(face_object, f2)
    del cosines, sharp, f2
    h1, h2, f1 = h1[smooth], h2[smooth], f1[smooth]     # only the smooth pairs from here
    del smooth
    across = f1 * 3 + (h1 % 3 + 1) % 3       # the corner at the other end of each h1
    del f1
    # every vertex on a split edge (and on a boundary or non-manifold edge: its fan may
    # be open or several) is resolved by components; the others are one group each
    # (counted with np.add.at: bincount would copy int32 indices to int64 first)
    deg = np.zeros(len(v), np.int64)
    np.add.at(deg, flat, 1)
    paired = np.zeros(len(v), np.int64)
    np.add.at(paired, flat[h1], 1)
    np.add.at(paired, flat[across], 1)
    # a closed fan of k corners has k smooth edges around the vertex
    simple = paired == deg
    del deg, paired
    if several:
        # a vertex where closed fans of two objects touch is resolved too: a group, and so
        # a render vertex, never spans objects
        lo = np.full(len(v), np.iinfo(np.int32).max, np.int32)
        hi = np.zeros(len(v), np.int32)
        for j in range(3):
            np.minimum.at(lo, f[:, j], face_object)
            np.maximum.at(hi, f[:, j], face_object)
        simple &= lo == hi
        del lo, hi
    # group ids: the vertex, or V + a component (int32 where they fit: fewer than 3F + V)
    labels = flat.astype(np.int32 if len(v) + len(flat) < 2**31 else np.int64)
    complex_corner = ~simple[flat]
    del simple
    if complex_corner.any():
        near = complex_corner[h1] | complex_corner[across]
        labels[complex_corner] = len(v) + _corner_components(f, flat, h1[near], h2[near], complex_corner)
    del h1, h2, across, complex_corner
    n_groups = int(labels.max()) + 1
    # each group's face normals weighted by its corners' angles, summed corner by corner in
    # corner order (np.add.at over chunks in order adds what one bincount adds, in the same
    # order): the angles and weights of a chunk at a time, not (F,3) arrays of both
    comp = [np.zeros(n_groups) for _ in range(3)]
    for s in range(0, len(f), _CHUNK):
        ang = _corner_angles(v, f[s:s + _CHUNK])
        lab = labels[3 * s:3 * (s + len(ang))]
        for j in range(3):
            np.add.at(comp[j], lab, (ang * face_normals[s:s + _CHUNK, j, None]).reshape(-1))
    acc = np.stack(comp, axis=1)
    del comp
    norm = np.sqrt(np.einsum("ij,ij->i", acc, acc))
    acc /= np.maximum(norm, 1e-30)[:, None]
    # a group whose faces cancel out (degenerate): fall back to one of its face normals
    bad = norm <= 1e-12
    if bad.any():
        corners = np.flatnonzero(bad[labels])
        acc[labels[corners]] = face_normals[corners // 3]
    return labels, acc


def _corner_components(f, flat, h1, h2, use):
    """Connected components of the corners ``use`` (mask over F*3) joined across the
    smooth half-edge pairs (h1, h2); labels 0.. for those corners."""
    f1, f2 = h1 // 3, h2 // 3
    # half-edge h = 3f+j runs from corner j to corner (j+1)%3 of face f
    j1, j2 = h1 % 3, h2 % 3
    a1, b1 = f1 * 3 + j1, f1 * 3 + (j1 + 1) % 3
    a2, b2 = f2 * 3 + j2, f2 * 3 + (j2 + 1) % 3
    same_dir = flat[a1] == flat[a2]
    # match the corners sharing a vertex
    ca = np.where(same_dir, a2, b2)
    cb = np.where(same_dir, b2, a2)
    rows = np.concatenate([a1, b1])
    cols = np.concatenate([ca, cb])
    sel = use[rows]
    corners = np.flatnonzero(use)            # a corner's node is its rank among these
    _, labels = connected_components(len(corners), np.searchsorted(corners, rows[sel]),
                                     np.searchsorted(corners, cols[sel]))
    return labels


def _signed_edges(v, f, fn, h1, h2, cosines):
    """(edges (K,2), signed angles (K,) degrees: + convex) of half-edge pairs."""
    f1, f2 = h1 // 3, h2 // 3
    j1, j2 = h1 % 3, h2 % 3
    a, b = f[f1, j1], f[f1, (j1 + 1) % 3]
    opp1, opp2 = f[f1, (j1 + 2) % 3], f[f2, (j2 + 2) % 3]
    angle = np.degrees(np.arccos(np.clip(cosines, -1.0, 1.0)))
    p = v[a]
    side = np.einsum("ij,ij->i", fn[f1], v[opp2] - p) + np.einsum("ij,ij->i", fn[f2], v[opp1] - p)
    return np.stack([a, b], axis=1), np.where(side > 0, -angle, angle)
