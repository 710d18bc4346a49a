"""The line sources of a ``lines`` pass (nprcli.lines.sources), called directly on
procedural meshes: which mesh edges and pieces each source yields, as which type, with
which parameters, and the per-mesh data they share.  No rendering."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import ball, box_and_cylinder, brick, ring, step_block, two_colour_boxes

import nprcli.lines.sources as S
from nprcli.geometry import features as F
from nprcli.geometry.suggestive import ViewPoint
from nprcli.lines.types import (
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
from nprcli.mesh import from_trimesh

ALL_ON = (True,) * len(LINE_TYPES)
FRONT = ViewPoint(position=(0.0, 0.0, 5.0), direction=(0.0, 0.0, -1.0), orthographic=True)
OBLIQUE = ViewPoint(position=(3.0, 2.1, 0.9), direction=None, orthographic=False)


def on(*codes):
    return tuple(i in codes for i in range(len(LINE_TYPES)))


def defaults(source) -> dict:
    return {k: f.default for k, f in source.params().items()}


def edge_set(mesh, ls) -> set:
    """The segments as unordered pairs of vertex positions."""
    return {frozenset(map(tuple, s)) for s in np.round(ls.segments, 9).tolist()}


def open_box():
    """A unit cube without its top (+z) face: four boundary edges round the rim."""
    b = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    keep = b.face_normals[:, 2] < 0.5
    return trimesh.Trimesh(b.vertices, b.faces[keep], process=False)


def quad():
    return trimesh.Trimesh([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [(0, 1, 2), (0, 2, 3)], process=False)


# ------------------------------------------------------------------ LineSet, merge


def test_empty_lineset_has_zero_rows_of_each_array_with_their_dtypes():
    e = S.LineSet.empty()
    assert len(e) == 0
    assert e.segments.shape == (0, 2, 3) and e.types.shape == (0,) and e.strength.shape == (0,)
    assert e.edges.shape == (0,)
    assert e.types.dtype == np.int64 and e.edges.dtype == np.int64 and e.strength.dtype == np.float32
    assert e.segments.dtype == np.float64


def test_lineset_of_shapes_its_arrays_and_fills_full_strength_and_no_edge():
    ls = S.LineSet.of(np.arange(12, dtype=np.float32).reshape(2, 6), [RIDGE, VALLEY])
    assert len(ls) == 2
    assert ls.segments.shape == (2, 2, 3) and ls.segments.dtype == np.float64
    np.testing.assert_array_equal(ls.segments[1, 1], [9, 10, 11])
    assert ls.types.tolist() == [RIDGE, VALLEY] and ls.types.dtype == np.int64
    assert ls.strength.tolist() == [1.0, 1.0] and ls.strength.dtype == np.float32
    assert ls.edges.tolist() == [-1, -1] and ls.edges.dtype == np.int64


def test_lineset_of_keeps_given_strength_and_edges():
    ls = S.LineSet.of(np.zeros((2, 2, 3)), [[SILHOUETTE], [CONTOUR]], strength=[0.25, 0.5], edges=[7, 3])
    assert ls.types.tolist() == [SILHOUETTE, CONTOUR]
    assert ls.strength.tolist() == [0.25, 0.5] and ls.strength.dtype == np.float32
    assert ls.edges.tolist() == [7, 3] and ls.edges.dtype == np.int64


def _set(types, edges, tag):
    n = len(types)
    seg = np.zeros((n, 2, 3))
    seg[:, 0, 0] = tag + np.arange(n)          # tells the segments apart
    return S.LineSet.of(seg, types, strength=np.full(n, tag / 100.0), edges=edges)


def test_merge_of_nothing_or_empty_sets_is_empty():
    assert len(S.merge([])) == 0
    m = S.merge([S.LineSet.empty(), S.LineSet.empty()])
    assert len(m) == 0 and m.segments.shape == (0, 2, 3)


def test_merge_skips_empty_sets_and_concatenates_the_rest_in_order():
    a, b = _set([RIDGE, VALLEY], [-1, -1], 10), _set([CONTOUR], [-1], 20)
    m = S.merge([a, S.LineSet.empty(), b])
    assert m.types.tolist() == [RIDGE, VALLEY, CONTOUR]
    assert m.segments[:, 0, 0].tolist() == [10, 11, 20]
    np.testing.assert_allclose(m.strength, [0.1, 0.1, 0.2])
    assert m.edges.tolist() == [-1, -1, -1]


def test_merge_of_one_set_is_that_set():
    a = _set([RIDGE, SILHOUETTE], [4, 4], 10)
    m = S.merge([a])
    assert m.types.tolist() == [SILHOUETTE] and m.edges.tolist() == [4]


def test_merge_keeps_an_edge_selected_twice_once_as_the_type_of_lowest_priority():
    creases = _set([RIDGE, VALLEY, RIDGE], [5, 2, 9], 10)
    borders = _set([OBJECT_BORDER, MATERIAL_BORDER], [2, 9], 20)
    sil = _set([SILHOUETTE, SILHOUETTE], [9, 1], 30)
    bound = _set([BOUNDARY], [5], 40)
    m = S.merge([creases, borders, sil, bound])
    got = sorted(zip(m.edges.tolist(), m.types.tolist()))
    # silhouette (0) over boundary (1) over object (2) over material (3) over creases (4)
    assert got == [(1, SILHOUETTE), (2, OBJECT_BORDER), (5, BOUNDARY), (9, SILHOUETTE)]
    # the kept rows are the kept type's own segments and strengths, in the sets' order
    assert m.segments[:, 0, 0].tolist() == [20, 30, 31, 40]
    np.testing.assert_allclose(m.strength, [0.2, 0.3, 0.3, 0.4])


def test_merge_never_drops_segments_on_no_edge_and_keeps_distinct_edges():
    a = _set([SUGGESTIVE, SUGGESTIVE, RIDGE], [-1, -1, 0], 10)
    b = _set([CONTOUR, SILHOUETTE, CONTOUR], [-1, 1, -1], 20)
    m = S.merge([a, b])
    assert m.types.tolist() == [SUGGESTIVE, SUGGESTIVE, RIDGE, CONTOUR, SILHOUETTE, CONTOUR]
    assert m.segments[:, 0, 0].tolist() == [10, 11, 12, 20, 21, 22]


def test_merge_breaks_a_tie_of_priority_by_the_first_listed():
    a = _set([RIDGE], [3], 10)
    b = _set([VALLEY], [3], 20)            # the same priority as a ridge
    m = S.merge([a, b])
    assert m.types.tolist() == [RIDGE] and m.segments[:, 0, 0].tolist() == [10]
    m = S.merge([b, a])
    assert m.types.tolist() == [VALLEY] and m.segments[:, 0, 0].tolist() == [20]


# ------------------------------------------------------------------ per-mesh data


def test_feature_edges_are_built_once_per_mesh_and_angle(monkeypatch):
    calls = []
    real = F.extract_feature_edges
    monkeypatch.setattr(S.F, "extract_feature_edges", lambda *a, **k: calls.append(a) or real(*a, **k))
    mesh = from_trimesh(brick())
    a = S.feature_edges(mesh, 40)
    assert S.feature_edges(mesh, 40.0) is a and len(calls) == 1
    b = S.feature_edges(mesh, 60.0)
    assert b is not a and len(calls) == 2
    verts, faces, obj, mat, angle = calls[0]
    assert verts.dtype == np.float64 and faces.dtype == np.int64
    assert obj is None and mat is None          # one object, one material: no id borders
    assert isinstance(angle, float) and angle == 40.0


def test_feature_edges_at_the_angle_given():
    mesh = from_trimesh(ball(1))                  # dihedral angles of about 20 degrees
    assert not (S.feature_edges(mesh, 40.0).kind & F.CREASE).any()
    assert (S.feature_edges(mesh, 10.0).kind & F.CREASE).all()
    fe = S.feature_edges(from_trimesh(brick()), 40.0)
    assert ((fe.kind & F.CREASE_RIDGE) != 0).sum() == 12


def test_feature_edges_of_two_objects_carry_their_border():
    fe = S.feature_edges(two_colour_boxes(), 40.0)
    assert (fe.kind & (F.OBJECT | F.MATERIAL)).any()


def test_mesh_curvature_is_built_once_per_smoothing(monkeypatch):
    import nprcli.geometry.curvature as C

    calls = []
    real = C.compute_curvature
    monkeypatch.setattr(C, "compute_curvature", lambda *a, **k: calls.append((a, k)) or real(*a, **k))
    mesh = from_trimesh(ball(2))
    a = S.mesh_curvature(mesh, 2.0)
    assert S.mesh_curvature(mesh, 2) is a and len(calls) == 1
    (v, f, n), kw = calls[0]
    assert v.dtype == np.float64 and f.dtype == np.int64 and n.dtype == np.float64
    np.testing.assert_allclose(n, mesh.vertex_normals)
    assert kw == {"smooth": 2} and type(kw["smooth"]) is int
    assert S.mesh_curvature(mesh, 3) is not a and len(calls) == 2
    assert calls[1][1] == {"smooth": 3}


def test_mesh_corner_normals_once_per_mesh_and_angle():
    mesh = from_trimesh(brick())
    field, split = S.mesh_corner_normals(mesh, 40)
    assert S.mesh_corner_normals(mesh, 40.0) == (field, split)
    assert S.mesh_corner_normals(mesh, 60.0)[0] is not field
    # the render normals are split across the box's twelve crease edges
    fe = S.feature_edges(mesh, 40.0)
    assert sorted(split.edges.tolist()) == np.flatnonzero(fe.kind & F.CREASE).tolist()


class _Camera:
    orthographic = True

    def eye_in_model(self):
        return np.array([1.0, 2.0, 3.0])

    def view_dir_in_model(self):
        return np.array([0.0, -1.0, 0.0])


def test_view_of_is_the_camera_in_the_model_frame():
    cam = _Camera()
    v = S.view_of(cam)
    np.testing.assert_array_equal(v.position, [1, 2, 3])
    np.testing.assert_array_equal(v.direction, [0, -1, 0])
    assert v.orthographic is True
    cam.orthographic = False
    assert S.view_of(cam).orthographic is False


# ------------------------------------------------------------------ parameters


def test_each_source_declares_its_switch_and_its_types_colour_and_width():
    for src in (S.Creases, S.Boundaries, S.Borders, S.Silhouettes, S.Contours, S.Suggestive, S.Highlights):
        p = src.params()
        sw = p[src.switch]
        assert sw.type == "bool" and sw.default is src.switch_default and sw.doc == src.switch_doc
        assert list(p)[0] == src.switch
        for c in src.types:
            t = LINE_TYPES[c]
            col, wid = p[t.color_param], p[t.width_param]
            assert col.type == "color" and col.doc == t.color_doc
            assert wid.type == "float" and wid.default == t.width and wid.doc == t.width_doc
            assert (wid.min, wid.max) == (0.0, 8.0)
        for k, f in src.own_params().items():
            assert p[k] is not None and p[k].default == f.default


def test_shared_colour_and_width_parameters_are_declared_once_by_their_first_type():
    from nprcli.config import param

    p = S._type_params((MATERIAL_BORDER, OBJECT_BORDER, RIDGE, VALLEY))
    assert list(p) == ["border_color", "border_width", "ridge_color", "crease_width", "valley_color"]
    assert p["border_color"].default == param("color", "#000000", "x").default
    assert p["crease_width"].doc == LINE_TYPES[RIDGE].width_doc
    grey = S._type_params((13,))
    assert grey["isophote_color"].default == param("color", "#606060", "x").default
    assert grey["isophote_width"].default == 0.75


def test_switches_and_their_defaults():
    assert (S.Creases.switch, S.Boundaries.switch, S.Borders.switch, S.Silhouettes.switch) == (
        "crease", "boundary", "border", "silhouette")
    assert (S.Contours.switch, S.Suggestive.switch, S.Highlights.switch) == (
        "smooth_contours", "suggestive", "highlights")
    for src in (S.Creases, S.Boundaries, S.Borders, S.Silhouettes, S.Contours, S.Suggestive):
        assert src.switch_default is True
        assert src.enabled({}) is True
        assert src.enabled({src.switch: False}) is False
        assert src.enabled({src.switch: 1}) is True
    assert S.Highlights.switch_default is False
    assert S.Highlights.enabled({}) is False and S.Highlights.enabled({"highlights": True}) is True


def test_silhouette_edges_are_off_while_smooth_contours_replace_them():
    assert S.Silhouettes.enabled({"silhouette": True}) is True
    assert S.Silhouettes.enabled({"silhouette": True, "smooth_contours": False}) is True
    assert S.Silhouettes.enabled({"silhouette": True, "smooth_contours": True}) is False
    assert S.Silhouettes.enabled({"silhouette": False, "smooth_contours": False}) is False


def test_names_and_types():
    assert [s.name for s in (S.Creases, S.Boundaries, S.Borders, S.Silhouettes, S.Contours, S.Suggestive,
                             S.Highlights)] == ["creases", "boundaries", "borders", "silhouettes", "contours",
                                                "suggestive", "highlights"]
    assert S.Creases.types == (RIDGE, VALLEY) and S.Borders.types == (MATERIAL_BORDER, OBJECT_BORDER)
    assert S.Boundaries.types == (BOUNDARY,) and S.Silhouettes.types == (SILHOUETTE,)
    assert S.Contours.types == (CONTOUR,) and S.Suggestive.types == (SUGGESTIVE,)
    assert S.Highlights.types == (HIGHLIGHT,)
    assert S.Suggestive.highlights is False and S.Highlights.highlights is True


def test_crease_parameters():
    p = S.Creases.params()
    a, length = p["crease_angle"], p["crease_length"]
    assert (a.type, a.default, a.min, a.max) == ("float", 40.0, 0.0, 180.0)
    assert (length.type, length.default, length.min, length.max) == ("float", 0.08, 0.0, 2.0)
    assert a.doc == "angle between face normals (degrees) from which an edge is a crease"
    assert length.doc == ("shortest chain of such edges drawn, as a fraction of the model's radius, unless "
                          "sharper than 70 degrees (0 = every edge)")
    assert S._crease_angle({}) == 40.0 == S.DEFAULT_CREASE_ANGLE
    assert S._crease_angle({"crease_angle": 25}) == 25.0 and type(S._crease_angle({"crease_angle": 25})) is float
    assert set(S.Boundaries.own_params()) == set() and set(S.Silhouettes.params()) == {
        "silhouette", "silhouette_color", "silhouette_width"}


def test_curvature_line_parameters():
    p = S.Suggestive.params()
    want = {"threshold": ("float", 0.03, 0.0, 10.0), "fade": ("float", 0.03, 0.0, 10.0),
            "smooth": ("int", 5, 0, 20), "min_ndotv": ("float", 0.0, 0.0, 0.9),
            "contour_gap": ("float", 4.0, 0.0, 50.0), "min_curvature": ("float", 0.3, 0.0, 10.0)}
    for k, (t, d, lo, hi) in want.items():
        f = p[k]
        assert (f.type, f.default, f.min, f.max) == (t, d, lo, hi), k
    assert p["threshold"].doc == ("strength a suggestive contour needs (D_w kr / n.v), in units of 1 / feature "
                                  "size^2: scale-independent; higher = fewer, stronger lines")
    assert p["fade"].doc == "width of the fade-in above the threshold, same units (0 = no fading)"
    assert p["smooth"].doc == ("smoothing passes over the curvature tensors (scans want 3-5: longer, steadier "
                               "lines)")
    assert p["min_ndotv"].doc == ("draw suggestive lines only where every vertex of the triangle has n.v above "
                                  "this (keeps them off the contour)")
    assert p["contour_gap"].doc == ("suggestive lines closer than this many pixels to the contour on screen are "
                                    "not drawn: one line where the two meet, not a doubled or dashed pair (0 = off)")
    assert p["min_curvature"].doc == ("no suggestive lines where the surface is flatter than this fraction of the "
                                      "median curvedness of the mesh's curved vertices: a CAD part's nearly flat "
                                      "faces draw none, a scan keeps its folds (0 = off)")
    assert S.Highlights.own_params().keys() == p.keys() - {"suggestive", "suggestive_color", "suggestive_width"}


def test_switch_docs():
    assert S.Creases.switch_doc == ("draw creases: edges whose faces meet at more than crease_angle "
                                    "(see crease_length)")
    assert S.Boundaries.switch_doc == "draw boundary edges (edges with one face: the rims of open surfaces)"
    assert S.Borders.switch_doc == "draw material and object borders (edges between faces of different ids)"
    assert S.Silhouettes.switch_doc == ("draw silhouette edges: mesh edges between a front- and a back-facing "
                                        "face, per view")
    assert S.Contours.switch_doc == ("draw contours as smooth curves (n.v = 0 inside smooth patches, on the edge "
                                     "at creases) instead of mesh silhouette edges")
    assert S.Suggestive.switch_doc == ("draw suggestive contours: radial curvature = 0 with a positive derivative "
                                       "along the view")
    assert S.Highlights.switch_doc == ("also draw suggestive highlights (radial curvature = 0 with a negative "
                                       "derivative)")


# ------------------------------------------------------------------ prepare


def test_prepare_builds_what_select_reads(monkeypatch):
    import nprcli.geometry.curvature as C

    mesh = from_trimesh(ring())
    S.Creases.prepare(mesh, {"crease_angle": 30.0})
    assert ("feature-edges", 30.0) in mesh._cache
    S.Boundaries.prepare(mesh, {})
    assert ("feature-edges", 40.0) in mesh._cache
    S.Contours.prepare(mesh, {"crease_angle": 50})
    assert ("corner-normals", 50.0) in mesh._cache
    S.Contours.prepare(mesh, {})
    assert ("corner-normals", 40.0) in mesh._cache

    calls = []
    real = C.compute_curvature
    monkeypatch.setattr(C, "compute_curvature", lambda *a, **k: calls.append(k) or real(*a, **k))
    for src in (S.Suggestive, S.Highlights):
        src.prepare(mesh, {})
        src.select(mesh, OBLIQUE, {}, ALL_ON)
    assert calls == [{"smooth": 3}]                       # one curvature, the default smoothing
    S.Suggestive.prepare(mesh, {"smooth": 1})
    S.Suggestive.select(mesh, OBLIQUE, {"smooth": 1}, ALL_ON)
    assert calls == [{"smooth": 3}, {"smooth": 1}]


# ------------------------------------------------------------------ edge sources


def test_creases_of_a_box_are_its_twelve_ridges_as_mesh_edges():
    mesh = from_trimesh(brick())
    ls = S.Creases.select(mesh, FRONT, defaults(S.Creases), ALL_ON)
    fe = S.feature_edges(mesh, 40.0)
    assert len(ls) == 12 and set(ls.types.tolist()) == {RIDGE}
    assert ls.edges.tolist() == sorted(ls.edges.tolist())            # the mesh's edge order
    assert np.all((fe.kind[ls.edges] & F.CREASE_RIDGE) != 0)
    np.testing.assert_array_equal(ls.segments, np.asarray(mesh.vertices, np.float64)[fe.edges[ls.edges]])
    assert ls.strength.tolist() == [1.0] * 12
    lengths = np.sort(np.linalg.norm(ls.segments[:, 1] - ls.segments[:, 0], axis=1))
    np.testing.assert_allclose(lengths / lengths[-1], [0.4] * 4 + [0.6] * 4 + [1.0] * 4)
    # at a crease angle above the box's 90 degrees: nothing
    assert len(S.Creases.select(mesh, FRONT, {"crease_angle": 95.0}, ALL_ON)) == 0


def test_creases_type_ridges_and_valleys_and_each_can_be_off():
    mesh = from_trimesh(step_block())
    p = defaults(S.Creases)
    ls = S.Creases.select(mesh, FRONT, p, ALL_ON)
    valleys = ls.types == VALLEY
    assert valleys.sum() == 1 and (ls.types == RIDGE).sum() == 17
    fe = S.feature_edges(mesh, 40.0)
    assert np.all(fe.dihedral[ls.edges[valleys]] < 0) and np.all(fe.dihedral[ls.edges[~valleys]] > 0)
    assert ls.edges.tolist() == sorted(ls.edges.tolist())
    ridges = S.Creases.select(mesh, FRONT, p, on(RIDGE))
    assert set(ridges.types.tolist()) == {RIDGE} and len(ridges) == 17
    only = S.Creases.select(mesh, FRONT, p, on(VALLEY))
    assert only.types.tolist() == [VALLEY] and only.edges.tolist() == ls.edges[valleys].tolist()
    assert len(S.Creases.select(mesh, FRONT, p, on(SILHOUETTE, CONTOUR))) == 0


def test_edge_source_results_are_kept_per_parameters_and_types_on():
    mesh = from_trimesh(step_block())
    p = defaults(S.Creases)
    a = S.Creases.select(mesh, FRONT, p, ALL_ON)
    assert S.Creases.select(mesh, OBLIQUE, p, ALL_ON) is a                 # view-independent
    assert S.Creases.select(mesh, FRONT, p, on(RIDGE)) is not a
    assert len(S.Creases.select(mesh, FRONT, p, on(RIDGE))) == len(a) - 1 == 17
    assert len(S.Creases.select(mesh, FRONT, p, ALL_ON)) == len(a)
    assert S.Creases.select(mesh, FRONT, {**p, "crease_length": 0.0}, ALL_ON) is not a
    assert S.Creases.select(mesh, FRONT, {**p, "crease_angle": 95.0}, ALL_ON) is not a
    assert len(S.Creases.select(mesh, FRONT, {**p, "crease_angle": 95.0}, ALL_ON)) == 0
    assert S.Creases.cache_key({}) == (40.0, 0.08) and S.Boundaries.cache_key({}) == (40.0,)
    assert S.Creases.cache_key({"crease_angle": 30, "crease_length": 1}) == (30.0, 1.0)


def _fold(angle_deg: float, size: float):
    """A flat square sheet of side 4 (a 9 x 9 grid) whose centre vertex is raised into a
    small tent, ``size * tan(angle_deg / 2)`` high: a few short crease edges round it."""
    n = 9
    xs = np.linspace(-2, 2, n)
    v = np.array([(x, y, 0.0) for y in xs for x in xs])
    f = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            f += [(a, a + 1, a + n + 1), (a, a + n + 1, a + n)]
    v = v.copy()
    mid = n // 2
    v[mid * n + mid, 2] = size * np.tan(np.radians(angle_deg) / 2)
    return trimesh.Trimesh(v, np.array(f), process=False)


def test_short_crease_chains_are_dropped_unless_crease_length_is_zero():
    # a small tent in a flat sheet: crease edges under 70 degrees, in chains far shorter than 2 radii
    mesh = from_trimesh(_fold(100.0, 0.5))
    p = defaults(S.Creases)
    fe = S.feature_edges(mesh, 40.0)
    candidates = np.flatnonzero(fe.kind & F.CREASE)
    assert len(candidates) > 0 and np.abs(fe.dihedral[candidates]).max() < 70
    assert len(S.Creases.select(mesh, FRONT, {**p, "crease_length": 2.0}, ALL_ON)) == 0
    every = S.Creases.select(mesh, FRONT, {**p, "crease_length": 0.0}, ALL_ON)
    assert sorted(every.edges.tolist()) == candidates.tolist()


def test_boundaries_are_the_rims_of_open_surfaces():
    mesh = from_trimesh(open_box())
    ls = S.Boundaries.select(mesh, FRONT, {}, ALL_ON)
    assert len(ls) == 4 and set(ls.types.tolist()) == {BOUNDARY}
    np.testing.assert_allclose(ls.segments[:, :, 2], np.asarray(mesh.vertices)[:, 2].max())   # round the open top
    fe = S.feature_edges(mesh, 40.0)
    assert ls.edges.tolist() == np.flatnonzero(fe.kind & F.BOUNDARY).tolist()
    assert len(S.Boundaries.select(mesh, FRONT, {}, on(RIDGE))) == 0
    assert len(S.Boundaries.select(from_trimesh(brick()), FRONT, {}, ALL_ON)) == 0   # closed: none


def test_borders_are_edges_between_objects_or_materials_once_per_type():
    mesh = two_colour_boxes()
    ls = S.Borders.select(mesh, FRONT, {}, ALL_ON)
    fe = S.feature_edges(mesh, 40.0)
    obj, mat = np.flatnonzero(fe.kind & F.OBJECT), np.flatnonzero(fe.kind & F.MATERIAL)
    assert len(obj) == 4 and obj.tolist() == mat.tolist()       # the square between the boxes is both
    # each edge once per type, in the mesh's edge order (the material border first: its bit is listed first)
    assert ls.edges.tolist() == np.repeat(obj, 2).tolist()
    assert ls.types.tolist() == [MATERIAL_BORDER, OBJECT_BORDER] * 4
    np.testing.assert_allclose(ls.segments[:, :, 0], 0.0, atol=1e-9)   # on the shared face
    objs = S.Borders.select(mesh, FRONT, {}, on(OBJECT_BORDER))
    assert objs.types.tolist() == [OBJECT_BORDER] * 4 and objs.edges.tolist() == obj.tolist()
    mats = S.Borders.select(mesh, FRONT, {}, on(MATERIAL_BORDER))
    assert mats.types.tolist() == [MATERIAL_BORDER] * 4 and mats.edges.tolist() == mat.tolist()
    assert len(S.Borders.select(mesh, FRONT, {}, on(RIDGE, SILHOUETTE))) == 0
    assert len(S.Borders.select(from_trimesh(brick()), FRONT, {}, ALL_ON)) == 0


# ------------------------------------------------------------------ per-view sources


def test_silhouettes_are_the_edges_between_front_and_back_faces():
    mesh = from_trimesh(ball(3))
    for view in (FRONT, OBLIQUE):
        ls = S.Silhouettes.select(mesh, view, {}, ALL_ON)
        fe = S.feature_edges(mesh, 40.0)
        want = F.silhouette_edges(fe, None, view.position, view.orthographic, view.direction)
        assert len(ls) == len(want) > 20 and ls.edges.tolist() == want.tolist()
        assert set(ls.types.tolist()) == {SILHOUETTE} and ls.strength.tolist() == [1.0] * len(ls)
        np.testing.assert_array_equal(ls.segments, np.asarray(mesh.vertices)[fe.edges[want]])
    ls = S.Silhouettes.select(mesh, FRONT, {}, ALL_ON)
    assert np.abs(ls.segments[:, :, 2]).max() < 0.15                    # round the rim, across the view
    # a sheet facing the camera has no back faces: no silhouette
    assert len(S.Silhouettes.select(from_trimesh(quad()), FRONT, {}, ALL_ON)) == 0


def test_silhouettes_use_the_crease_angle_given():
    mesh = from_trimesh(brick())
    S.Silhouettes.select(mesh, OBLIQUE, {"crease_angle": 33.0}, ALL_ON)
    assert ("feature-edges", 33.0) in mesh._cache


def test_contours_of_a_sphere_are_smooth_pieces_on_the_rim():
    mesh = from_trimesh(ball(3))
    ls = S.Contours.select(mesh, FRONT, {}, ALL_ON)
    assert len(ls) > 40 and set(ls.types.tolist()) == {CONTOUR}
    assert np.all(ls.edges == -1) and ls.strength.tolist() == [1.0] * len(ls)
    p = ls.segments.reshape(-1, 3)
    assert np.abs(p[:, 2]).max() < 0.03
    assert np.abs(np.linalg.norm(p, axis=1) - 1).max() < 0.02
    length = np.linalg.norm(ls.segments[:, 1] - ls.segments[:, 0], axis=1).sum()
    assert length == pytest.approx(2 * np.pi, rel=0.01)
    assert ("corner-normals", 40.0) in mesh._cache


def test_contours_in_perspective_are_the_rim_seen_from_the_eye():
    mesh = from_trimesh(ball(3))
    eye = np.array([0.0, 0.0, 3.0])
    ls = S.Contours.select(mesh, ViewPoint(position=eye), {}, ALL_ON)
    p = ls.segments.reshape(-1, 3)
    # the rim seen from 3 units away: the circle z = 1/3 (n.v = 0 where p.(p - e) = 0)
    assert len(ls) > 40 and np.abs(p[:, 2] - 1 / 3).max() < 0.03


def test_contours_of_a_box_run_on_its_crease_edges():
    mesh = from_trimesh(brick())
    ls = S.Contours.select(mesh, OBLIQUE, {}, ALL_ON)
    assert len(ls) == 6 and np.all(ls.edges >= 0)                       # the hexagon outline
    fe = S.feature_edges(mesh, 40.0)
    assert np.all((fe.kind[ls.edges] & F.CREASE) != 0)
    lengths = np.sort(np.linalg.norm(ls.segments[:, 1] - ls.segments[:, 0], axis=1))
    np.testing.assert_allclose(lengths / lengths[-1], [0.4, 0.4, 0.6, 0.6, 1.0, 1.0])
    # a sheet facing the camera: no contour at all
    assert len(S.Contours.select(from_trimesh(quad()), FRONT, {}, ALL_ON)) == 0


def test_contours_split_normals_at_the_crease_angle_given():
    mesh = from_trimesh(box_and_cylinder())
    S.Contours.select(mesh, OBLIQUE, {"crease_angle": 50.0}, ALL_ON)
    assert ("corner-normals", 50.0) in mesh._cache and ("feature-edges", 50.0) in mesh._cache


def _sugg_params(**kw):
    p = defaults(S.Suggestive)
    p.update(kw)
    return p


def bumpy():
    """A sphere with smooth bumps: concave folds, hence suggestive contours."""
    m = trimesh.creation.icosphere(subdivisions=4)
    p = m.vertices
    rad = 1 + 0.1 * np.sin(5 * p[:, 0] + 0.3) * np.sin(5 * p[:, 1] + 1) * np.sin(5 * p[:, 2] + 2)
    return from_trimesh(trimesh.Trimesh(p * rad[:, None], m.faces, process=False))


BUMPY_VIEW = ViewPoint(position=(0.0, -4.0, 1.5))


def test_suggestive_contours_of_a_bumpy_sphere_are_faded_free_segments():
    from nprcli.geometry.suggestive import suggestive_segments

    mesh = bumpy()
    p = _sugg_params()
    ls = S.Suggestive.select(mesh, BUMPY_VIEW, p, ALL_ON)
    assert len(ls) > 5 and set(ls.types.tolist()) == {SUGGESTIVE}
    assert np.all(ls.edges == -1) and ls.segments.dtype == np.float64 and ls.strength.dtype == np.float32
    lines = suggestive_segments(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64),
                                S.mesh_curvature(mesh, p["smooth"]), BUMPY_VIEW, threshold=p["threshold"],
                                fade=p["fade"], min_ndotv=p["min_ndotv"], min_curvature=p["min_curvature"])
    np.testing.assert_allclose(ls.segments, lines.points)
    np.testing.assert_allclose(ls.strength, lines.alpha.mean(axis=1), rtol=1e-6)
    assert 0 < ls.strength.min() < 0.9 and ls.strength.max() <= 1


def test_suggestive_parameters_are_passed_on():
    mesh = bumpy()
    base = len(S.Suggestive.select(mesh, BUMPY_VIEW, _sugg_params(), ALL_ON))
    assert base > 5
    for kw in ({"threshold": 5.0}, {"min_ndotv": 0.6}, {"min_curvature": 10.0}):
        assert len(S.Suggestive.select(mesh, BUMPY_VIEW, _sugg_params(**kw), ALL_ON)) == 0, kw
    assert len(S.Suggestive.select(mesh, BUMPY_VIEW, _sugg_params(min_curvature=0.0), ALL_ON)) > base
    soft = S.Suggestive.select(mesh, BUMPY_VIEW, _sugg_params(fade=5.0), ALL_ON)
    hard = S.Suggestive.select(mesh, BUMPY_VIEW, _sugg_params(fade=0.0), ALL_ON)
    assert len(soft) == len(hard) == base and soft.strength.mean() < 0.1 < 0.5 < hard.strength.mean()
    # min_ndotv and min_curvature left out are 0 (off), smooth left out is 3
    loose = S.Suggestive.select(mesh, BUMPY_VIEW, {"threshold": 0.03, "fade": 0.03}, ALL_ON)
    same = S.Suggestive.select(mesh, BUMPY_VIEW, {"threshold": 0.03, "fade": 0.03, "smooth": 3,
                                                  "min_ndotv": 0.0, "min_curvature": 0.0}, ALL_ON)
    np.testing.assert_array_equal(loose.segments, same.segments)
    assert len(loose) > len(S.Suggestive.select(mesh, BUMPY_VIEW, {"threshold": 0.03, "fade": 0.03,
                                                                   "min_curvature": 0.3}, ALL_ON))
    assert ("curvature", 3) in mesh._cache and ("curvature", 5) in mesh._cache


def test_suggestive_contours_of_a_sphere_are_none():
    mesh = from_trimesh(ball(3))
    ls = S.Suggestive.select(mesh, OBLIQUE, _sugg_params(), ALL_ON)
    assert len(ls) == 0 and ls.segments.shape == (0, 2, 3)
    assert len(S.Highlights.select(mesh, OBLIQUE, _sugg_params(), ALL_ON)) == 0


def test_highlights_are_the_other_sign_and_their_own_type():
    mesh = bumpy()
    p = _sugg_params()
    hi = S.Highlights.select(mesh, BUMPY_VIEW, p, ALL_ON)
    sug = S.Suggestive.select(mesh, BUMPY_VIEW, p, ALL_ON)
    assert len(hi) > 5 and set(hi.types.tolist()) == {HIGHLIGHT}
    assert not edge_set(mesh, hi) & edge_set(mesh, sug)
