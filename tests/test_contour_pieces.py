"""The contour of piecewise-smooth meshes (nprcli.geometry.contours): the smooth n.v = 0
curve inside smooth patches, the silhouette on the creases between them, and the pieces
joined into closed curves.  No rendering: the segments are checked against the shapes'
analytic outlines."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
import trimesh

from nprcli.geometry.contours import CornerField, _vertex_ndotv, piecewise_contours, split_edges
from nprcli.geometry.features import extract_feature_edges
from nprcli.lines.sources import feature_edges, mesh_corner_normals
from nprcli.mesh import from_trimesh

OBLIQUE = np.array([1.0, 0.7, 0.3])


def _mesh(tm, crease=40.0):
    m = from_trimesh(tm)
    field, split = mesh_corner_normals(m, crease)
    return m, feature_edges(m, crease), field, split


def _contour(tm, eye=None, orthographic=True, direction=OBLIQUE, towards=None):
    m, fe, field, split = _mesh(tm)
    seg, ids = piecewise_contours(m.vertices, m.faces, field, split, fe, eye, orthographic, direction, towards)
    return m, fe, seg, ids


def _degrees(seg) -> Counter:
    """How many segment ends meet at each point (exactly: pieces must join bit for bit)."""
    return Counter(tuple(p) for p in seg.reshape(-1, 3).tolist())


def _closed(seg) -> bool:
    return len(seg) > 0 and all(c == 2 for c in _degrees(seg).values())


def _length(seg) -> float:
    return float(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1).sum())


# ------------------------------------------------------------------------- smooth shapes

def test_sphere_contour_is_the_great_circle_across_an_orthographic_view():
    _, _, seg, ids = _contour(trimesh.creation.icosphere(subdivisions=3))
    d = OBLIQUE / np.linalg.norm(OBLIQUE)
    p = seg.reshape(-1, 3)
    assert len(seg) > 40 and np.all(ids == -1)                  # no creases: every piece is smooth
    assert np.abs(p @ d).max() < 0.03                           # in the plane across the view
    assert np.abs(np.linalg.norm(p, axis=1) - 1).max() < 0.02   # on the surface
    assert _closed(seg)
    assert np.all(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1) > 0)
    assert _length(seg) == pytest.approx(2 * np.pi, rel=0.01)


def test_sphere_contour_from_an_eye_is_the_rim_that_eye_sees():
    """From an eye at distance D the unit sphere's outline is the circle at 1/D along the
    eye's direction, of radius sqrt(1 - 1/D^2) -- nearer than the orthographic great circle."""
    tm = trimesh.creation.icosphere(subdivisions=3)
    eye = 3.0 * OBLIQUE / np.linalg.norm(OBLIQUE)
    _, _, seg, ids = _contour(tm, eye=eye, orthographic=False, direction=None)
    p = seg.reshape(-1, 3)
    u = eye / 3.0
    assert np.all(ids == -1) and _closed(seg)
    assert np.abs(p @ u - 1 / 3).max() < 0.03
    assert _length(seg) == pytest.approx(2 * np.pi * np.sqrt(1 - 1 / 9), rel=0.01)
    # the unit vectors towards the eye, when the caller has them, give the same curve
    v = np.asarray(from_trimesh(tm).vertices, np.float64)
    w = eye - v
    _, _, seg2, _ = _contour(tm, eye=eye, orthographic=False, direction=None,
                             towards=w / np.linalg.norm(w, axis=1, keepdims=True))
    assert np.allclose(seg2, seg)
    # a view is perspective unless it says otherwise
    m, fe, field, split = _mesh(tm)
    seg3, _ = piecewise_contours(m.vertices, m.faces, field, split, fe, eye)
    assert np.array_equal(seg3, seg)


def test_orthographic_view_from_the_eye_alone_looks_at_the_origin():
    tm = trimesh.creation.icosphere(subdivisions=3)
    _, _, a, _ = _contour(tm, eye=4.0 * OBLIQUE, orthographic=True, direction=None)
    _, _, b, _ = _contour(tm, direction=-OBLIQUE)
    assert len(a) and np.array_equal(a, b)


def test_the_contour_of_a_view_and_of_its_opposite_is_the_same_curve():
    tm = trimesh.creation.icosphere(subdivisions=2)
    _, _, a, _ = _contour(tm, direction=OBLIQUE)
    _, _, b, _ = _contour(tm, direction=-OBLIQUE)
    assert len(a) and sorted(_degrees(a)) == sorted(_degrees(b))


# ------------------------------------------------------------------------- creased shapes

def test_box_outline_runs_on_its_edges():
    """Seen obliquely a cube's outline is the hexagon of six of its edges, each piece
    tagged with the edge it runs on."""
    m, fe, seg, ids = _contour(trimesh.creation.box())
    assert len(seg) == 6 and np.all(ids >= 0)
    v = np.asarray(m.vertices)
    e = fe.edges[ids]
    ends = {frozenset(map(tuple, pair)) for pair in seg.tolist()}
    assert ends == {frozenset((tuple(v[a]), tuple(v[b]))) for a, b in e}
    side = 2 * np.abs(v).max()                                  # the mesh is scaled to fit the unit sphere
    assert _closed(seg) and _length(seg) == pytest.approx(6 * side)
    # the hexagon, not the box's front faces' edges: every edge has one face front-, one back-facing
    d = OBLIQUE
    n = fe.face_normals[fe.faces[ids]]
    assert np.all(np.sign(n[:, 0] @ d) != np.sign(n[:, 1] @ d))


def test_box_outline_from_an_eye():
    m, fe, seg, ids = _contour(trimesh.creation.box(), eye=np.array([3.0, 2.0, 1.5]), orthographic=False,
                               direction=None)
    assert len(seg) == 6 and np.all(ids >= 0) and _closed(seg)
    assert _length(seg) == pytest.approx(6 * 2 * np.abs(m.vertices).max())


def test_cylinder_outline_joins_smooth_sides_and_rim_edges_into_one_curve():
    """A capped cylinder seen obliquely: the two side lines are smooth pieces, the rims'
    halves run on the crease edges, and the pieces meet end to end exactly."""
    tm = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=24)
    m, fe, seg, ids = _contour(tm)
    smooth, edge = seg[ids == -1], seg[ids >= 0]
    assert len(smooth) and len(edge)
    assert _closed(seg)
    v = np.asarray(m.vertices)
    h, r = np.abs(v[:, 2]).max(), np.hypot(v[:, 0], v[:, 1]).max()   # scaled to fit the unit sphere
    # the rim pieces lie on the rims (z = +-h, radius r) ...
    pe = edge.reshape(-1, 3)
    assert np.allclose(np.abs(pe[:, 2]), h) and np.allclose(np.hypot(pe[:, 0], pe[:, 1]), r, rtol=0.01)
    # ... and the side pieces run along the sides, where the side's normal is across the view
    ps = smooth.reshape(-1, 3)
    side = np.array([OBLIQUE[1], -OBLIQUE[0]]) / np.hypot(OBLIQUE[0], OBLIQUE[1])
    across = np.abs(ps[:, :2] @ side)
    assert np.allclose(across, r, rtol=0.01)
    assert _length(smooth) == pytest.approx(4 * h, rel=0.01)
    # the outline: two side lines and half of each rim
    assert _length(seg) == pytest.approx(4 * h + 2 * np.pi * r, rel=0.01)


def test_split_edge_pieces_start_where_each_sides_contour_arrives():
    """Two faces on a split edge v0-v1 with hand-made corner normals, seen along -z (n.v is
    the normal's z).  Face 1's n.v crosses zero three quarters along the edge, face 2's
    half-way; the silhouette runs on the edge where one side faces the eye and the other
    does not -- from v0 to the half and from three quarters to v1 -- and each side's
    smooth contour ends exactly where a piece on the edge begins."""
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0]])
    faces = np.array([[0, 1, 2], [1, 0, 3]])
    fe = extract_feature_edges(v, faces, crease_angle=40.0)
    z = np.array([-0.75, 0.25, 0.25,    # face 1 at v0, v1, v2: zero at t = 0.75
                  0.5, -0.5, -0.5])     # face 2 at v0, v1, v3: zero at t = 0.5
    normals = np.stack([np.zeros(6), np.zeros(6), z], axis=1)
    field = CornerField(normals, np.array([[0, 1, 2], [4, 3, 5]]), np.array([0, 1, 2, 0, 1, 3]))
    split = split_edges(fe, faces, field)
    assert len(split.edges) == 1
    seg, ids = piecewise_contours(v, faces, field, split, fe, None, True, np.array([0, 0, -1.0]))
    on_edge = sorted(sorted(map(tuple, s)) for s in seg[ids >= 0].tolist())
    assert on_edge == [[(0.0, 0.0, 0.0), (0.5, 0.0, 0.0)], [(0.75, 0.0, 0.0), (1.0, 0.0, 0.0)]]
    assert np.all(ids[ids >= 0] == split.edges[0])
    degrees = _degrees(seg)
    assert degrees[(0.5, 0.0, 0.0)] == 2 and degrees[(0.75, 0.0, 0.0)] == 2   # the smooth pieces arrive
    assert (ids == -1).sum() == 2


# ------------------------------------------------------------------------- the pieces

def test_split_edges_are_the_creases_of_a_box():
    m, fe, field, split = _mesh(trimesh.creation.box())
    assert len(split.edges) == 12
    assert np.allclose(np.abs(fe.dihedral[split.edges]), 90.0)
    f = np.asarray(m.faces)
    e = fe.edges[split.edges]
    for fa, c, r in ((split.f1, split.c1, split.r1), (split.f2, split.c2, split.r2)):
        assert np.array_equal(np.take_along_axis(f[fa], c, axis=1), e)    # corner c of face f is the end
        assert np.array_equal(np.take_along_axis(field.index[fa], c, axis=1), r)
    assert np.all(split.f1 != split.f2) and np.all(np.any(split.r1 != split.r2, axis=1))
    # in chunks of any size, the same edges
    for chunk in (1, 5):
        other = split_edges(fe, f, field, chunk=chunk)
        for name in ("edges", "f1", "f2", "c1", "c2", "r1", "r2"):
            assert np.array_equal(getattr(other, name), getattr(split, name)), (chunk, name)


@pytest.mark.parametrize("tm", [trimesh.creation.icosphere(subdivisions=2),          # smooth everywhere
                                trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])],  # no inner edge
                         ids=["sphere", "triangle"])
def test_a_mesh_without_creases_has_no_split_edges(tm):
    _, _, _, split = _mesh(tm)
    for name in ("edges", "f1", "f2"):
        assert getattr(split, name).shape == (0,) and getattr(split, name).dtype == np.int64
    for name in ("c1", "c2", "r1", "r2"):
        assert getattr(split, name).shape == (0, 2) and getattr(split, name).dtype == np.int64


def test_corner_field_of_unit_normals_and_identity():
    n = np.array([[0, 0, 2.0], [0.3, 0.4, 0], [0, 0, 0]])
    f = CornerField.of(n, np.array([0, 1, 2]), np.arange(3))
    assert np.allclose(f.normals[:2], [[0, 0, 1], [0.6, 0.8, 0]]) and np.all(np.isfinite(f.normals))
    assert f.index.shape == (1, 3) and f.identity
    assert not CornerField.of(n, np.array([0, 1, 2]), np.array([0, 1, 1])).identity


def test_vertex_ndotv_per_render_vertex():
    m, fe, field, split = _mesh(trimesh.creation.box())
    v = np.asarray(m.vertices, np.float64)
    d = np.array([0.0, 0.0, -2.0])                              # not unit: the direction only
    g = _vertex_ndotv(v, field, None, True, d)
    assert np.allclose(g, field.normals[:, 2])
    eye = np.array([0.5, 0.5, 4.0])
    g = _vertex_ndotv(v, field, eye, False, None)
    w = eye - v[field.vertex]
    assert np.allclose(g, np.einsum("ij,ij->i", field.normals, w / np.linalg.norm(w, axis=1, keepdims=True)))
    # an eye on a vertex: that vertex's value is 0, not NaN
    g = _vertex_ndotv(v, field, v[0], False, None)
    assert np.all(np.isfinite(g)) and np.allclose(g[field.vertex == 0], 0.0)


def test_vertex_ndotv_follows_the_render_to_topology_map():
    """n.v of render vertex r is taken at the position of its topology vertex
    ``vertex[r]``, whatever their order, and with vertices no render vertex uses."""
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]])          # the last one unused
    eye = np.array([0.0, 0.0, 2.0])
    normals = np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, 1.0]])
    ident = CornerField(normals, np.array([[0, 1, 2]]), np.arange(3), True)
    w = eye - v[:3]
    want = w[:, 2] / np.linalg.norm(w, axis=1)
    assert np.allclose(_vertex_ndotv(v, ident, eye, False, None), want)
    perm = np.array([2, 0, 1])
    shuffled = CornerField(normals, np.array([[1, 2, 0]]), perm, False)   # render r on topology perm[r]
    assert np.allclose(_vertex_ndotv(v[:3], shuffled, eye, False, None), want[perm])
    assert np.allclose(_vertex_ndotv(v, shuffled, eye, False, None), want[perm])


def test_nothing_faces_away_nothing_drawn():
    """A flat square seen face on has no contour."""
    tm = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    _, _, seg, ids = _contour(tm, direction=np.array([0, 0, -1.0]))
    assert seg.shape == (0, 2, 3) and ids.shape == (0,) and ids.dtype == np.int64


def _one_face(v, z):
    """One triangle seen along -z with hand-made corner normals (n.v = ``z``)."""
    v = np.asarray(v, np.float64)
    faces = np.array([[0, 1, 2]])
    fe = extract_feature_edges(v, faces, crease_angle=40.0)
    field = CornerField(np.stack([np.zeros(3), np.zeros(3), np.asarray(z, np.float64)], axis=1),
                        faces.copy(), np.arange(3), True)
    return piecewise_contours(v, faces, field, split_edges(fe, faces, field), fe, None, True, np.array([0, 0, -1.0]))


@pytest.mark.parametrize("axis", [0, 1, 2], ids=["x", "y", "z"])
@pytest.mark.parametrize("order", [(0, 1, 2), (0, 2, 1), (1, 2, 0)])
def test_a_contour_piece_along_an_axis_is_kept(order, axis):
    """n.v is -1, -1, +1 at the corners: the zero line joins the midpoints of the two edges
    to the third corner, here a piece parallel to an axis (the other two coordinates the
    same at both ends, and all of them 1 at one end)."""
    ab = np.array([[0.0, 0], [1, 0], [1, 2]])[list(order)]
    v = np.ones((3, 3))
    v[:, axis], v[:, (axis + 1) % 3] = ab[:, 0], ab[:, 1]
    z = np.array([-1.0, -1.0, 1.0])[list(order)]
    seg, ids = _one_face(v, z)
    assert len(seg) == 1 and ids.tolist() == [-1]
    ends = np.ones((2, 3))
    ends[:, axis], ends[:, (axis + 1) % 3] = [0.5, 1.0], 1.0
    assert sorted(map(tuple, seg[0].tolist())) == sorted(map(tuple, ends.tolist()))


def test_a_contour_touching_a_corner_draws_nothing():
    """n.v is 0 at one corner and positive at the others: the face touches the contour at
    that corner only -- no piece of zero length."""
    seg, ids = _one_face([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]], [0.0, 1.0, 1.0])
    assert seg.shape == (0, 2, 3) and ids.shape == (0,)


def test_a_box_seen_face_on_is_outlined_by_its_front_face():
    """Seen straight along an axis the box's sides are edge-on (n.v = 0, not front-facing):
    the outline is the rim of the face towards the eye, not of the one behind."""
    m, fe, seg, ids = _contour(trimesh.creation.box(), direction=np.array([0.0, 0.0, -1.0]))
    h = np.abs(m.vertices).max()
    assert len(seg) == 4 and np.all(ids >= 0)
    assert np.allclose(seg[..., 2], h)                       # the near face, z = +h


@pytest.mark.parametrize("direction", [np.array([0.0, 0.0, -1.0]), OBLIQUE], ids=["face-on", "oblique"])
@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_contours_of_flat_faces_warn_of_nothing(shape, direction):
    """Flat faces have the same n.v at both ends of an edge (0 / 0 on an edge-on face):
    no floating-point warnings for the user's terminal."""
    import warnings

    tm = trimesh.creation.box() if shape == "box" else trimesh.creation.cylinder(radius=1.0, height=2.0, sections=12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, _, seg, _ = _contour(tm, direction=direction)
    assert len(seg)
