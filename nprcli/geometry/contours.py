"""Contours of piecewise-smooth meshes: smooth n·v = 0 curves inside smooth patches, and
the silhouette along the creases between them, as one connected line.

The normal field is given per face corner (:class:`CornerField`: the render normals,
smooth inside a patch, split at creases and object borders).  Inside a face the contour is the zero set of
``n·v`` interpolated linearly from its corners (DeCarlo et al. 2003); two faces that
share a smooth edge have the same corner values there, so their crossings coincide
exactly.  Along a *split* edge the two faces' values differ: where one face is front-
and the other back-facing, the silhouette runs on the edge itself (Hertzmann & Zorin
2000 treat creases so).  Its ends are where one side's ``n·v`` crosses zero on the edge
-- where that side's smooth contour arrives -- so the pieces join into one curve.  On a
CAD part the outline runs exactly on its edges; on a scan it is the smooth curve,
without the zig-zag of mesh silhouette edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .features import FeatureEdges, _view


@dataclass
class CornerField:
    """The render normals of a mesh as a per-corner field, without a (F,3,3) copy:
    corner j of face f has the normal ``normals[index[f, j]]``; render vertex r lies on
    topology vertex ``vertex[r]``."""

    normals: np.ndarray   # (N,3) unit render normals
    index: np.ndarray     # (F,3) render vertex of each face corner
    vertex: np.ndarray    # (N,) topology vertex of each render vertex
    identity: bool = False  # vertex is 0..N-1: render and topology vertices are the same

    @classmethod
    def of(cls, render_normals: np.ndarray, render_index: np.ndarray, vertex: np.ndarray) -> "CornerField":
        """The field of a mesh's render normals, faces (``render_index``) and topology
        vertex of each render vertex (``MeshData.r_vertex``)."""
        n = np.asarray(render_normals, np.float64)
        n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
        index = np.asarray(render_index, np.int64).reshape(-1, 3)
        vertex = np.asarray(vertex, np.int64)
        return cls(n, index, vertex, bool(np.array_equal(vertex, np.arange(len(n)))))


@dataclass
class SplitEdges:
    """Edges whose two faces do not share their corners' render vertices (creases,
    object borders, UV seams), per mesh."""

    edges: np.ndarray    # (S,) indices into the feature edges
    f1: np.ndarray       # (S,) faces
    f2: np.ndarray
    c1: np.ndarray       # (S, 2) corner (0..2) of each end vertex in f1
    c2: np.ndarray       # (S, 2) the same in f2
    r1: np.ndarray       # (S, 2) the render vertex of each end in f1
    r2: np.ndarray       # (S, 2) the same in f2


def split_edges(fe: FeatureEdges, faces: np.ndarray, field: CornerField, chunk: int = 1 << 17) -> SplitEdges:
    """The interior edges across which the corner field is split (in chunks of edges:
    a scan has millions, nearly all of them smooth)."""
    faces = np.asarray(faces, np.int64)
    inner = np.flatnonzero((fe.faces[:, 1] >= 0) & fe.consistent)
    parts = []
    for s in range(0, len(inner), chunk):
        ic = inner[s:s + chunk]
        e = fe.edges[ic]
        f1, f2 = fe.faces[ic, 0], fe.faces[ic, 1]
        fa, fb = np.take(faces, f1, axis=0), np.take(faces, f2, axis=0)
        c1 = np.stack([np.argmax(fa == e[:, :1], axis=1), np.argmax(fa == e[:, 1:], axis=1)], axis=1)
        c2 = np.stack([np.argmax(fb == e[:, :1], axis=1), np.argmax(fb == e[:, 1:], axis=1)], axis=1)
        r1 = np.take_along_axis(np.take(field.index, f1, axis=0), c1, axis=1)
        r2 = np.take_along_axis(np.take(field.index, f2, axis=0), c2, axis=1)
        jump = np.any(r1 != r2, axis=1)
        parts.append((ic[jump], f1[jump], f2[jump], c1[jump], c2[jump], r1[jump], r2[jump]))
    if not parts:
        z, z2 = np.zeros(0, np.int64), np.zeros((0, 2), np.int64)
        return SplitEdges(z, z, z, z2, z2, z2, z2)
    return SplitEdges(*(np.concatenate(col) for col in zip(*parts)))


def _vertex_ndotv(vertices, field: CornerField, eye, orthographic, direction, towards=None) -> np.ndarray:
    """(N,) n.v at every render vertex (unit vectors); corner j of face f has
    ``[field.index[f, j]]``.  ``towards``: the unit vectors from each vertex to the eye
    when the caller has them."""
    e, d = _view(eye, orthographic, direction)
    if d is not None:
        return field.normals @ (-d)
    if towards is not None:
        wu = towards
    else:
        w = e - vertices                                   # per topology vertex, towards the eye
        wl = np.sqrt(np.einsum("ij,ij->i", w, w))
        wl[wl == 0] = 1.0
        wu = w / wl[:, None]
    if len(field.vertex) != len(wu) or not field.identity:
        wu = np.take(wu, field.vertex, axis=0)         # row gathers: np.take is the fast one
    return np.einsum("ij,ij->i", field.normals, wu)


def piecewise_contours(vertices, faces, field: CornerField, split: SplitEdges, fe: FeatureEdges, eye,
                       orthographic: bool = False, direction=None, towards=None) -> tuple[np.ndarray, np.ndarray]:
    """The contour of this view: (segments (N,2,3), mesh edge (N,) of the pieces that run on
    a split edge, -1 for the smooth pieces inside faces).  ``towards``: (V,3) unit vectors
    from the vertices to the eye, when already computed for this view."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    gv = _vertex_ndotv(v, field, eye, orthographic, direction, towards)     # (N,) per render vertex
    pos = (gv > 0)[field.index]                                     # (F,3) per corner
    # faces whose corners disagree (column compares: axis reductions over 3 are slow)
    mixed = np.flatnonzero((pos[:, 0] != pos[:, 1]) | (pos[:, 0] != pos[:, 2]))
    parts, ids = [], []
    if len(mixed):
        # flat (corner) indices into the (F,3) tables: faster than indexing rows and columns
        sm = pos[mixed]
        lone = np.where(sm[:, 0] == sm[:, 1], 2, np.where(sm[:, 0] == sm[:, 2], 1, 0))
        base = 3 * mixed
        others = ((lone + 1) % 3, (lone + 2) % 3)
        f_flat, r_flat = f.reshape(-1), field.index.reshape(-1)

        def crossing(ci, cj):                          # per edge, from its lower-index end
            ki, kj = base + ci, base + cj
            vi, vj = f_flat[ki], f_flat[kj]
            swap = vi > vj
            lo_k, hi_k = np.where(swap, kj, ki), np.where(swap, ki, kj)
            glo, ghi = gv[r_flat[lo_k]], gv[r_flat[hi_k]]
            t = glo / (glo - ghi)
            return (1.0 - t)[:, None] * np.take(v, f_flat[lo_k], axis=0) + t[:, None] * np.take(v, f_flat[hi_k], axis=0)

        seg = np.stack([crossing(lone, others[0]), crossing(others[1], lone)], axis=1)
        keep = (seg[:, 0, 0] != seg[:, 1, 0]) | (seg[:, 0, 1] != seg[:, 1, 1]) | (seg[:, 0, 2] != seg[:, 1, 2])
        parts.append(seg[keep])
        ids.append(np.full(int(keep.sum()), -1, np.int64))
    if len(split.edges):
        s = split
        ga = gv[s.r1]                                                    # (S,2): face 1 at a, b
        gb = gv[s.r2]
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = np.where((ga[:, 0] > 0) != (ga[:, 1] > 0), ga[:, 0] / (ga[:, 0] - ga[:, 1]), np.nan)
            tb = np.where((gb[:, 0] > 0) != (gb[:, 1] > 0), gb[:, 0] / (gb[:, 0] - gb[:, 1]), np.nan)
        cuts = np.sort(np.stack([np.zeros(len(ta)), np.nan_to_num(ta, nan=1.0), np.nan_to_num(tb, nan=1.0),
                                 np.ones(len(ta))], axis=1), axis=1)
        e = fe.edges[s.edges]
        pa, pb = v[e[:, 0]], v[e[:, 1]]
        for k in range(3):
            t0, t1 = cuts[:, k], cuts[:, k + 1]
            tm = 0.5 * (t0 + t1)
            front_a = (ga[:, 0] + tm * (ga[:, 1] - ga[:, 0])) > 0
            front_b = (gb[:, 0] + tm * (gb[:, 1] - gb[:, 0])) > 0
            on = (front_a != front_b) & (t1 > t0)
            if on.any():
                # the smooth pieces' crossing formula, so the ends meet exactly
                p0 = (1.0 - t0[on, None]) * pa[on] + t0[on, None] * pb[on]
                p1 = (1.0 - t1[on, None]) * pa[on] + t1[on, None] * pb[on]
                parts.append(np.stack([p0, p1], axis=1))
                ids.append(s.edges[on])
    if not parts:
        return np.zeros((0, 2, 3)), np.zeros(0, np.int64)
    return np.concatenate(parts), np.concatenate(ids)
