"""Line sources of the surface's shape, beside :mod:`nprcli.lines.sources`' edges and
contours: ridges and valleys of curvature (Ohtake et al. 2004), apparent ridges (Judd et
al. 2007), principal highlights (DeCarlo & Rusinkiewicz 2007) and isophotes; the
geometry is :mod:`nprcli.geometry.ridges`.  All off until their switch is set, in any
line style (:data:`nprcli.lines.catalog.OPTIONAL_SOURCES`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..config import param
from .sources import LineSet, LineSource, _curvature_params, mesh_curvature
from .types import APPARENT_RIDGE, CURVATURE_RIDGE, CURVATURE_VALLEY, ISOPHOTE, PRINCIPAL_HIGHLIGHT


class CurvatureRidges(LineSource):
    """Ridges and valleys of curvature (Ohtake, Belyaev & Seidel 2004): where the principal
    curvature of larger magnitude is extremal along its own direction
    (:mod:`nprcli.geometry.ridges`); view-independent, unlike the crease ridge/valley
    (dihedral angles of mesh edges)."""

    name = "curvature_ridges"
    types = (CURVATURE_RIDGE, CURVATURE_VALLEY)
    switch = "curvature_ridges"
    switch_doc = ("draw ridges and valleys of curvature (Ohtake et al. 2004): the larger principal curvature "
                  "at a maximum along its direction")
    switch_default = False

    @classmethod
    def own_params(cls):
        return {
            "ridge_threshold": param("float", 0.5, "curvature a ridge or valley needs, as a fraction of the mesh's "
                                     "curvature scale (the 90th percentile of |k|): scale-independent", (0.0, 10.0)),
            "ridge_sharpness": param("float", 4.0, "how strict a maximum of curvature a ridge must be (-d2k/dt2 in "
                                     "curvature scales per radius^2; 0 keeps the ties of a cylinder or a torus)",
                                     (0.0, 1000.0)),
            "ridge_length": param("float", 0.3, "shortest chain of ridge or valley drawn, as a fraction of the "
                                  "model's radius (noise makes short ones)", (0.0, 4.0)),
            "ridge_smooth": param("int", 8, "smoothing passes over the curvature tensors for ridges and valleys",
                                  (0, 30)),
        }

    @classmethod
    def prepare(cls, mesh, p) -> None:
        cls.lines(mesh, p)

    @classmethod
    def lines(cls, mesh, p):
        """(ridges, valleys) of the mesh, once per mesh and settings."""
        key = ("curvature-ridges", int(p.get("ridge_smooth", 8)), float(p.get("ridge_threshold", 0.5)),
               float(p.get("ridge_sharpness", 4.0)), float(p.get("ridge_length", 0.3)))

        def build():
            from ..geometry.ridges import ridge_segments

            mc = mesh_curvature(mesh, p.get("ridge_smooth", 8))
            v, f = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
            kw = dict(threshold=p.get("ridge_threshold", 0.5), sharpness=p.get("ridge_sharpness", 4.0),
                      min_length=p.get("ridge_length", 0.3))
            return ridge_segments(v, f, mc, **kw), ridge_segments(v, f, mc, valleys=True, **kw)
        return mesh.derived(key, build)

    @classmethod
    def select(cls, mesh, view, p, types_on):
        ridges, valleys = cls.lines(mesh, p)
        parts = [(lines, code) for lines, code in ((ridges, CURVATURE_RIDGE), (valleys, CURVATURE_VALLEY))
                 if types_on[code] and len(lines)]
        if not parts:
            return LineSet.empty()
        return LineSet.of(np.concatenate([lines.points for lines, _ in parts]).astype(np.float64),
                          np.concatenate([np.full(len(lines), code, np.int64) for lines, code in parts]),
                          np.concatenate([lines.alpha.mean(axis=1) for lines, _ in parts]).astype(np.float32))


class _ViewCurvatureLines(LineSource):
    """A per-view line of the curvature tensors (:func:`mesh_curvature`): ``segments``, a
    function of :mod:`nprcli.geometry.ridges` taking (vertices, faces, curvature, view,
    threshold=...), with its threshold parameter ``threshold_param``."""

    segments: ClassVar[str]
    threshold_param: ClassVar[str]
    threshold_default: ClassVar[float]

    @classmethod
    def prepare(cls, mesh, p) -> None:
        mesh_curvature(mesh, p.get("smooth", 5))

    @classmethod
    def select(cls, mesh, view, p, types_on):
        from ..geometry import ridges

        mc = mesh_curvature(mesh, p.get("smooth", 5))
        lines = getattr(ridges, cls.segments)(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64),
                                              mc, view, threshold=p.get(cls.threshold_param, cls.threshold_default))
        if not len(lines):
            return LineSet.empty()
        return LineSet.of(lines.points.astype(np.float64), np.full(len(lines), cls.types[0], np.int64),
                          lines.alpha.mean(axis=1).astype(np.float32))


class ApparentRidges(_ViewCurvatureLines):
    """Apparent ridges (Judd, Durand & Adelson 2007): where the view-dependent curvature is
    at a maximum in the image, per view (:mod:`nprcli.geometry.ridges`)."""

    name = "apparent_ridges"
    types = (APPARENT_RIDGE,)
    switch = "apparent_ridges"
    switch_doc = "draw apparent ridges (Judd et al. 2007): maxima of the view-dependent curvature, per view"
    switch_default = False
    segments, threshold_param, threshold_default = "apparent_ridge_segments", "apparent_threshold", 0.1

    @classmethod
    def own_params(cls):
        return {
            "apparent_threshold": param("float", 0.1, "view-dependent curvature an apparent ridge needs (squared, "
                                        "in 1 / feature size^2, as in Judd et al.): higher = fewer lines",
                                        (0.0, 100.0)),
            "smooth": _curvature_params()["smooth"],
        }


class PrincipalHighlights(_ViewCurvatureLines):
    """Principal highlights (DeCarlo & Rusinkiewicz 2007): where n.v is at a maximum along
    the most curved direction, per view (:mod:`nprcli.geometry.ridges`)."""

    name = "principal_highlights"
    types = (PRINCIPAL_HIGHLIGHT,)
    switch = "principal_highlights"
    switch_doc = ("draw principal highlights (DeCarlo & Rusinkiewicz 2007): n.v at a maximum along the most "
                  "curved direction, per view")
    switch_default = False
    segments, threshold_param, threshold_default = "principal_highlight_segments", "highlight_threshold", 0.04

    @classmethod
    def own_params(cls):
        return {
            "highlight_threshold": param("float", 0.04, "strength a principal highlight needs, (k_max^2 - k_min^2) "
                                         "n.v in 1 / feature size^2: higher = fewer lines", (0.0, 100.0)),
            "smooth": _curvature_params()["smooth"],
        }


class Isophotes(LineSource):
    """Isophotes: level sets of n.v (equal brightness under a light at the eye), per view,
    on the mesh's smooth vertex normals."""

    name = "isophotes"
    types = (ISOPHOTE,)
    switch = "isophotes"
    switch_doc = "draw isophotes: curves of equal n.v (the levels of isophote_levels), per view"
    switch_default = False

    @classmethod
    def own_params(cls):
        return {"isophote_levels": param("floats", [0.25, 0.5, 0.75], "the n.v values whose level curves "
                                         "isophotes draws (each in 0..1; 1 faces the eye)")}

    @classmethod
    def prepare(cls, mesh, p) -> None:
        _ = mesh.vertex_normals          # (built once, kept by the mesh)

    @classmethod
    def select(cls, mesh, view, p, types_on):
        from ..geometry.ridges import isophote_segments

        levels = [float(c) for c in p.get("isophote_levels", (0.25, 0.5, 0.75)) if 0.0 < float(c) < 1.0]
        lines = isophote_segments(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64),
                                  mesh.vertex_normals, view, levels)
        if not len(lines):
            return LineSet.empty()
        return LineSet.of(lines.points.astype(np.float64), np.full(len(lines), ISOPHOTE, np.int64))
