"""Coarse copies of a mesh for its large solves: vertex clusters on a grid, and the parts
large enough to need them.

The per-mesh solves of hatching (the direction field, the stripe phases) grow faster than
the mesh when factorised; on a part of many vertices they run on clusters of about a
quarter of them (:mod:`nprcli.geometry.stripes`, :mod:`nprcli.geometry.phases`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["big_parts", "cluster_mesh"]


def big_parts(nv: int, faces, limit: int) -> tuple[np.ndarray, np.ndarray]:
    """(part label (V,), in a part of more than ``limit`` vertices (V,) bool) of the mesh
    with ``nv`` vertices and ``faces`` (F, 3): its connected pieces (a CAD face cut off at
    its creases is one)."""
    from .components import connected_components

    f = np.asarray(faces, np.int64)
    _, part = connected_components(nv, f.ravel(), np.roll(f, 1, axis=1).ravel())
    return part, np.bincount(part, minlength=1)[part] > limit


def cluster_mesh(vertices, normals, faces, target: int, parts=None, keep=None):
    """Vertex clustering to about ``target`` vertices on a grid, apart by normal octant
    (so the sides of a crease or a thin sheet stay apart) and by ``parts`` (V,; labels a
    cluster does not cross) where given; the vertices ``keep`` (V,) marks are clusters of
    their own (``target`` counts the others): (label per vertex (V,), vertices (C, 3),
    normals (C, 3), faces (G, 3))."""
    from .weld import unique_rows

    v = np.asarray(vertices, np.float64)
    n = np.asarray(normals, np.float64)
    f = np.asarray(faces, np.int64)
    fa = f if keep is None else f[~np.asarray(keep)[f].any(axis=1)]
    area = 0.5 * np.linalg.norm(np.cross(v[fa[:, 1]] - v[fa[:, 0]], v[fa[:, 2]] - v[fa[:, 0]]), axis=1).sum()
    cell = float(np.sqrt(area / max(target, 1)))
    grid = np.floor(v / max(cell, 1e-300)).astype(np.int64)
    extra = []
    if keep is not None:
        keep = np.asarray(keep, bool)
        grid[keep] = np.column_stack([np.nonzero(keep)[0], np.zeros((int(keep.sum()), 2), np.int64)])
        extra.append(keep.astype(np.int64))
    if parts is not None:
        extra.append(np.asarray(parts, np.int64))
    key = np.column_stack([grid, (n > 0).astype(np.int64) @ np.array([1, 2, 4])] + extra)
    _, lab = unique_rows(key)
    lab = np.asarray(lab).reshape(-1)
    c = int(lab.max()) + 1
    cnt = np.bincount(lab, None, c)[:, None]
    cv = np.stack([np.bincount(lab, v[:, k], c) for k in range(3)], -1) / cnt
    cn = np.stack([np.bincount(lab, n[:, k], c) for k in range(3)], -1)
    cn /= np.maximum(np.linalg.norm(cn, axis=1, keepdims=True), 1e-12)
    cf = lab[f]
    cf = cf[(cf[:, 0] != cf[:, 1]) & (cf[:, 1] != cf[:, 2]) & (cf[:, 2] != cf[:, 0])]
    _, first = np.unique(np.sort(cf, axis=1), axis=0, return_index=True)
    return lab, cv, cn, cf[np.sort(first)]
