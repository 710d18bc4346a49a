"""Render normals: smooth normals split at creases (corners joined across flat edges)."""

from __future__ import annotations

import numpy as np

from .creases import MIN_LENGTH, crease_chains


def _corner_angles(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    p = v[f]  # (F,3,3)
    a = p[:, [1, 2, 0]] - p
    b = p[:, [2, 0, 1]] - p
    na = np.linalg.norm(a, axis=2)
    nb = np.linalg.norm(b, axis=2)
    cos = np.einsum("fij,fij->fi", a, b) / np.maximum(na * nb, 1e-30)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def half_edge_pairs(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of half-edges (as indices f*3+j of the edge starting at corner j) on the same edge.

    Manifold edges give one pair; on non-manifold edges consecutive half-edges in
    sorted order are paired.  Returns (h1, h2).
    """
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(a, b) * (int(faces.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = np.nonzero(ks[1:] == ks[:-1])[0]
    return order[same], order[same + 1]


def smooth_normals_with_creases(v, f, face_normals, face_angle_w, face_object, crease_angle,
                                crease_length=MIN_LENGTH):
    """Per-corner normals: corners around a vertex join across every edge that is not a
    crease (:mod:`nprcli.geometry.creases`: sharper than ``crease_angle`` and in a chain
    at least ``crease_length`` long or sharp) within one object; each group gets the
    angle-weighted mean of its faces' normals.  Returns (corner group labels (F*3,),
    group normals)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n_corners = f.size
    h1, h2 = half_edge_pairs(f)
    f1, f2 = h1 // 3, h2 // 3
    cos_lim = np.cos(np.radians(crease_angle))
    cosines = np.einsum("ij,ij->i", face_normals[f1], face_normals[f2])
    sharp = np.flatnonzero(cosines < cos_lim)
    if len(sharp):
        keep = crease_chains(v, *_signed_edges(v, f, face_normals, h1[sharp], h2[sharp], cosines[sharp]),
                             min_length=crease_length)
        cosines = cosines.copy()
        cosines[sharp[~keep]] = 1.0          # not a crease: smooth across it
    smooth = cosines >= cos_lim
    smooth &= face_object[f1] == face_object[f2]
    h1, h2, f1, f2 = h1[smooth], h2[smooth], f1[smooth], f2[smooth]
    # half-edge h = 3f+j runs from corner j to corner (j+1)%3 of face f
    j1, j2 = h1 % 3, h2 % 3
    a1, b1 = f1 * 3 + j1, f1 * 3 + (j1 + 1) % 3
    a2, b2 = f2 * 3 + j2, f2 * 3 + (j2 + 1) % 3
    flat = f.reshape(-1)
    same_dir = flat[a1] == flat[a2]
    # match the corners sharing a vertex
    ca = np.where(same_dir, a2, b2)
    cb = np.where(same_dir, b2, a2)
    rows = np.concatenate([a1, b1])
    cols = np.concatenate([ca, cb])
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n_corners, n_corners))
    _, labels = connected_components(graph, directed=False)
    weights = (face_normals[:, None, :] * face_angle_w[:, :, None]).reshape(-1, 3)
    n_groups = int(labels.max()) + 1
    acc = np.zeros((n_groups, 3))
    np.add.at(acc, labels, weights)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    # a group whose faces cancel out (degenerate): fall back to its first face normal
    fallback = np.zeros((n_groups, 3))
    fallback[labels] = np.repeat(face_normals, 3, axis=0)
    acc = np.where(norm > 1e-12, acc / np.maximum(norm, 1e-30), fallback)
    return labels, acc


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
