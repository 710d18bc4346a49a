"""Line sources: each selects one kind of line on a mesh, for a view.

A style's ``lines`` pass lists its sources (``sources = ["creases", "silhouettes", ...]``);
each declares its parameters (an on/off switch, the colour and width of the types it
produces, and its own), so a style that uses a source gets exactly its parameters.
Per-mesh work (feature edges, curvature) is cached on the mesh
(:meth:`nprcli.mesh.MeshData.derived`); per-view work runs every frame.

Sources return :class:`LineSet` s; :func:`merge` keeps a mesh edge selected by several
sources once, as the type of lowest priority (:mod:`nprcli.lines.types`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..config import Field, param
from ..geometry import features as F
from ..geometry.creases import MIN_LENGTH, crease_chains
from ..geometry.suggestive import ViewPoint
from .types import (
    BOUNDARY,
    CONTOUR,
    HIGHLIGHT,
    LINE_TYPES,
    MATERIAL_BORDER,
    OBJECT_BORDER,
    RIDGE,
    SILHOUETTE,
    SUGGESTIVE,
    VALLEY,
)

DEFAULT_CREASE_ANGLE = 40.0


@dataclass
class LineSet:
    """Segments of one source: ``segments`` (N, 2, 3) model space, ``types`` (N,) type
    codes, ``strength`` (N,) alpha factors in 0..1, ``edges`` (N,) the mesh edge (index
    into the mesh's feature edges) each segment is, or -1."""

    segments: np.ndarray
    types: np.ndarray
    strength: np.ndarray
    edges: np.ndarray

    @classmethod
    def empty(cls) -> "LineSet":
        return cls(np.zeros((0, 2, 3)), np.zeros(0, np.int64), np.zeros(0, np.float32), np.zeros(0, np.int64))

    @classmethod
    def of(cls, segments, types, strength=None, edges=None) -> "LineSet":
        n = len(segments)
        return cls(np.asarray(segments, np.float64).reshape(n, 2, 3), np.asarray(types, np.int64).reshape(n),
                   np.ones(n, np.float32) if strength is None else np.asarray(strength, np.float32),
                   np.full(n, -1, np.int64) if edges is None else np.asarray(edges, np.int64))

    def __len__(self) -> int:
        return len(self.segments)


def merge(sets: list[LineSet]) -> LineSet:
    """Concatenate ``sets``; a mesh edge selected by several keeps the segment of lowest
    type priority (silhouette over boundary over borders over creases), once.  Order
    within each type is kept."""
    sets = [s for s in sets if len(s)]
    if not sets:
        return LineSet.empty()
    out = LineSet(np.concatenate([s.segments for s in sets]), np.concatenate([s.types for s in sets]),
                  np.concatenate([s.strength for s in sets]), np.concatenate([s.edges for s in sets]))
    on_edge = np.flatnonzero(out.edges >= 0)
    if len(on_edge) > 1:
        priority = np.array([t.priority for t in LINE_TYPES], np.int64)[out.types[on_edge]]
        order = np.lexsort((on_edge, priority, out.edges[on_edge]))      # by edge, then priority
        ranked = on_edge[order]
        first = np.r_[True, out.edges[ranked][1:] != out.edges[ranked][:-1]]
        drop = np.zeros(len(out), bool)
        drop[ranked[~first]] = True
        if drop.any():
            keep = ~drop
            out = LineSet(out.segments[keep], out.types[keep], out.strength[keep], out.edges[keep])
    return out


# --------------------------------------------------------------------------- per-mesh data

def feature_edges(mesh, crease_angle: float) -> F.FeatureEdges:
    """The mesh's feature edges at ``crease_angle`` (extracted once per mesh and angle).
    A mesh of one object and one material has no id borders: its per-face ids are not
    derived for them."""
    def build():
        one = mesh.one_id()
        return F.extract_feature_edges(
            np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64),
            None if one else mesh.face_object, None if one else mesh.face_material, float(crease_angle))
    return mesh.derived(("feature-edges", float(crease_angle)), build)


def mesh_curvature(mesh, smooth: int):
    """Curvatures, directions and derivative tensor (Rusinkiewicz 2004), once per mesh."""
    def build():
        from ..geometry.curvature import compute_curvature

        return compute_curvature(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64),
                                 np.asarray(mesh.vertex_normals, np.float64), smooth=int(smooth))
    return mesh.derived(("curvature", int(smooth)), build)


def mesh_corner_normals(mesh, crease_angle: float):
    """(the render normals as a corner field, the edges it is split across), once per
    mesh."""
    def build():
        from ..geometry.contours import CornerField, split_edges

        field = CornerField.of(mesh.r_normals, mesh.r_indices, mesh.r_vertex)
        return field, split_edges(feature_edges(mesh, crease_angle), mesh.faces, field)
    return mesh.derived(("corner-normals", float(crease_angle)), build)


def view_of(camera) -> ViewPoint:
    """The camera as seen from the model's own frame."""
    return ViewPoint(position=camera.eye_in_model(), direction=camera.view_dir_in_model(),
                     orthographic=camera.orthographic)


# --------------------------------------------------------------------------- sources

def _type_params(codes) -> dict[str, Field]:
    out: dict[str, Field] = {}
    for c in codes:
        t = LINE_TYPES[c]
        out.setdefault(t.color_param, param("color", t.color, t.color_doc))
        out.setdefault(t.width_param, param("float", t.width, t.width_doc, (0.0, 8.0)))
    return out


class LineSource:
    """A kind of line.  ``types``: the type codes it produces; ``switch``: the bool
    parameter that turns it on (with ``switch_doc``/``switch_default``)."""

    name: ClassVar[str]
    types: ClassVar[tuple[int, ...]]
    switch: ClassVar[str]
    switch_doc: ClassVar[str]
    switch_default: ClassVar[bool] = True

    @classmethod
    def own_params(cls) -> dict[str, Field]:
        return {}

    @classmethod
    def params(cls) -> dict[str, Field]:
        out = {cls.switch: param("bool", cls.switch_default, cls.switch_doc)}
        out.update(_type_params(cls.types))
        out.update(cls.own_params())
        return out

    @classmethod
    def enabled(cls, p) -> bool:
        return bool(p.get(cls.switch, cls.switch_default))

    @classmethod
    def select(cls, mesh, view: ViewPoint, p, types_on: tuple[bool, ...]) -> LineSet:  # pragma: no cover
        raise NotImplementedError

    @classmethod
    def prepare(cls, mesh, p) -> None:
        """Build the per-mesh data ``select`` reads (no GL; see ``PassKind.prepare``)."""
        feature_edges(mesh, _crease_angle(p))


def _crease_angle(p) -> float:
    return float(p.get("crease_angle", DEFAULT_CREASE_ANGLE))


class _EdgeSource(LineSource):
    """A view-independent selection of mesh edges by their feature bits."""

    bits: ClassVar[tuple[tuple[int, int], ...]]     # (feature bit, type code)

    @classmethod
    def keep(cls, mesh, fe: F.FeatureEdges, idx: np.ndarray, p) -> np.ndarray:
        """Which of the selected edges ``idx`` to draw (all, unless a source says)."""
        return np.ones(len(idx), bool)

    @classmethod
    def cache_key(cls, p) -> tuple:
        return (_crease_angle(p),)

    @classmethod
    def select(cls, mesh, view, p, types_on):
        key = ("line-source", cls.name, *cls.cache_key(p), tuple(types_on[c] for c in cls.types))

        def build():
            fe = feature_edges(mesh, _crease_angle(p))
            bits = [(bit, code) for bit, code in cls.bits if types_on[code]]
            any_bit = np.uint8(sum(bit for bit, _ in bits))
            idx = np.flatnonzero((fe.kind & any_bit) != 0) if bits else np.zeros(0, np.int64)
            idx = idx[cls.keep(mesh, fe, idx, p)]
            parts = []
            for bit, code in bits:
                sel = idx[(fe.kind[idx] & bit) != 0]
                parts.append((sel, np.full(len(sel), code, np.int64)))
            if not parts or not len(idx):
                return LineSet.empty()
            idx = np.concatenate([i for i, _ in parts])
            types = np.concatenate([t for _, t in parts])
            order = np.argsort(idx, kind="stable")            # edge order, as the mesh lists them
            idx, types = idx[order], types[order]
            return LineSet.of(np.asarray(mesh.vertices, np.float64)[fe.edges[idx]], types, edges=idx)
        return mesh.derived(key, build)


class Creases(_EdgeSource):
    """Ridges and valleys: edges sharper than ``crease_angle`` in chains that are long or
    sharp (:mod:`nprcli.geometry.creases`), so scan noise draws nothing."""

    name = "creases"
    types = (RIDGE, VALLEY)
    switch = "crease"
    switch_doc = "draw creases: edges whose faces meet at more than crease_angle (see crease_length)"
    bits = ((F.CREASE_RIDGE, RIDGE), (F.CREASE_VALLEY, VALLEY))

    @classmethod
    def own_params(cls):
        return {"crease_angle": param("float", DEFAULT_CREASE_ANGLE, "angle between face normals (degrees) "
                                      "from which an edge is a crease", (0.0, 180.0)),
                "crease_length": param("float", MIN_LENGTH, "shortest chain of such edges drawn, as a fraction of "
                                       "the model's radius, unless sharper than 70 degrees (0 = every edge)",
                                       (0.0, 2.0))}

    @classmethod
    def cache_key(cls, p) -> tuple:
        return (_crease_angle(p), float(p.get("crease_length", MIN_LENGTH)))

    @classmethod
    def keep(cls, mesh, fe, idx, p):
        return crease_chains(mesh.vertices, fe.edges[idx], fe.dihedral[idx],
                             min_length=float(p.get("crease_length", MIN_LENGTH)))


class Boundaries(_EdgeSource):
    name = "boundaries"
    types = (BOUNDARY,)
    switch = "boundary"
    switch_doc = "draw boundary edges (edges with one face: the rims of open surfaces)"
    bits = ((F.BOUNDARY, BOUNDARY),)


class Borders(_EdgeSource):
    name = "borders"
    types = (MATERIAL_BORDER, OBJECT_BORDER)
    switch = "border"
    switch_doc = "draw material and object borders (edges between faces of different ids)"
    bits = ((F.MATERIAL, MATERIAL_BORDER), (F.OBJECT, OBJECT_BORDER))


class Silhouettes(LineSource):
    """Mesh edges between a front- and a back-facing face, per view (off while smooth
    contours replace them)."""

    name = "silhouettes"
    types = (SILHOUETTE,)
    switch = "silhouette"
    switch_doc = "draw silhouette edges: mesh edges between a front- and a back-facing face, per view"

    @classmethod
    def enabled(cls, p) -> bool:
        return super().enabled(p) and not p.get("smooth_contours", False)

    @classmethod
    def select(cls, mesh, view, p, types_on):
        fe = feature_edges(mesh, _crease_angle(p))
        sil = F.silhouette_edges(fe, None, view.position, view.orthographic, view.direction)
        if not len(sil):
            return LineSet.empty()
        return LineSet.of(np.asarray(mesh.vertices, np.float64)[fe.edges[sil]],
                          np.full(len(sil), SILHOUETTE, np.int64), edges=sil)


class Contours(LineSource):
    """The contour of a piecewise-smooth surface: the zero set of n.v inside smooth patches
    (DeCarlo et al. 2003) and the silhouette along the creases between them, one
    connected line (:mod:`nprcli.geometry.contours`).  Normals are the render normals,
    split at creases (``render.crease_angle``)."""

    name = "contours"
    types = (CONTOUR,)
    switch = "smooth_contours"
    switch_doc = ("draw contours as smooth curves (n.v = 0 inside smooth patches, on the edge at creases) "
                  "instead of mesh silhouette edges")
    switch_default = True

    @classmethod
    def select(cls, mesh, view, p, types_on):
        from ..geometry.contours import piecewise_contours

        fe = feature_edges(mesh, _crease_angle(p))
        field, split = mesh_corner_normals(mesh, _crease_angle(p))
        v = np.asarray(mesh.vertices, np.float64)
        seg, edges = piecewise_contours(v, mesh.faces, field, split, fe, view.position, view.orthographic,
                                        view.direction, None if view.orthographic else view.towards(v))
        if not len(seg):
            return LineSet.empty()
        return LineSet.of(seg, np.full(len(seg), CONTOUR, np.int64), edges=edges)

    @classmethod
    def prepare(cls, mesh, p) -> None:
        mesh_corner_normals(mesh, _crease_angle(p))


def _curvature_params() -> dict[str, Field]:
    return {
        "threshold": param("float", 0.03, "strength a suggestive contour needs (D_w kr / n.v), in units of "
                           "1 / feature size^2: scale-independent; higher = fewer, stronger lines", (0.0, 10.0)),
        "fade": param("float", 0.03, "width of the fade-in above the threshold, same units (0 = no fading)",
                      (0.0, 10.0)),
        "smooth": param("int", 5, "smoothing passes over the curvature tensors (scans want 3-5: longer, "
                        "steadier lines)", (0, 20)),
        "min_ndotv": param("float", 0.0, "draw suggestive lines only where every vertex of the triangle has "
                           "n.v above this (keeps them off the contour)", (0.0, 0.9)),
        "contour_gap": param("float", 4.0, "suggestive lines closer than this many pixels to the contour on "
                             "screen are not drawn: one line where the two meet, not a doubled or dashed pair "
                             "(0 = off)", (0.0, 50.0)),
        "min_curvature": param("float", 0.3, "no suggestive lines where the surface is flatter than this "
                               "fraction of the median curvedness of the mesh's curved vertices: a CAD part's "
                               "nearly flat faces draw none, a scan keeps its folds (0 = off)", (0.0, 10.0)),
    }


class Suggestive(LineSource):
    """Suggestive contours: radial curvature = 0 with a positive derivative along the view."""

    name = "suggestive"
    types = (SUGGESTIVE,)
    switch = "suggestive"
    switch_doc = "draw suggestive contours: radial curvature = 0 with a positive derivative along the view"
    highlights: ClassVar[bool] = False

    @classmethod
    def own_params(cls):
        return _curvature_params()

    @classmethod
    def prepare(cls, mesh, p) -> None:
        mesh_curvature(mesh, p.get("smooth", 3))

    @classmethod
    def select(cls, mesh, view, p, types_on):
        from ..geometry.suggestive import suggestive_segments

        mc = mesh_curvature(mesh, p.get("smooth", 3))
        lines = suggestive_segments(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64),
                                    mc, view, threshold=p.get("threshold"), fade=p.get("fade"),
                                    highlights=cls.highlights, min_ndotv=p.get("min_ndotv", 0.0),
                                    min_curvature=p.get("min_curvature", 0.0))
        if not len(lines.points):
            return LineSet.empty()
        return LineSet.of(lines.points.astype(np.float64), np.full(len(lines.points), cls.types[0], np.int64),
                          lines.alpha.mean(axis=1).astype(np.float32))


class Highlights(Suggestive):
    """Suggestive highlights: radial curvature = 0 with a negative derivative."""

    name = "highlights"
    types = (HIGHLIGHT,)
    switch = "highlights"
    switch_doc = "also draw suggestive highlights (radial curvature = 0 with a negative derivative)"
    switch_default = False
    highlights = True
