"""Feature edges, silhouette edges and smooth contours on procedural meshes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from nprcli.geometry.chains import chain_segments, is_closed
from nprcli.geometry.features import (
    BOUNDARY,
    CREASE,
    CREASE_RIDGE,
    CREASE_VALLEY,
    MATERIAL,
    NONMANIFOLD,
    OBJECT,
    extract_feature_edges,
    face_facing,
    silhouette_edges,
    smooth_contours,
)
from nprcli.geometry.weld import weld


def edge_set(fe, idx):
    return {tuple(e) for e in fe.edges[idx].tolist()}


def l_prism():
    """An L-shaped extrusion, outward oriented; the notch corner (1,1) is reflex."""
    poly = np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], float)
    n = len(poly)
    v = np.vstack([np.c_[poly, np.zeros(n)], np.c_[poly, np.ones(n)]])
    cap = np.array([(3, 4, 5), (3, 5, 0), (3, 0, 1), (3, 1, 2)])  # fan from the reflex corner
    faces = [cap + n, cap[:, ::-1]]
    for i in range(n):
        j = (i + 1) % n
        faces.append([(i, j, j + n), (i, j + n, i + n)])
    return v, np.vstack(faces)


def grid(n=8):
    """A flat n x n grid on [0,1]^2, z = 0, normals +z."""
    xs = np.linspace(0, 1, n + 1)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    v = np.c_[gx.ravel(), gy.ravel(), np.zeros(gx.size)]
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    f = np.vstack([np.c_[a, b, c], np.c_[a, c, d]])
    return v, f


# ------------------------------------------------------------------ feature edges


def test_cube_has_twelve_ridges():
    box = trimesh.creation.box()
    fe = extract_feature_edges(box.vertices, box.faces)
    assert len(fe.edges) == 18
    ridges = fe.select(CREASE_RIDGE)
    assert len(ridges) == 12
    assert len(fe.select(CREASE_VALLEY)) == 0
    assert len(fe.select(BOUNDARY | MATERIAL | OBJECT | NONMANIFOLD)) == 0
    np.testing.assert_allclose(fe.dihedral[ridges], 90.0, atol=1e-9)
    flat = np.setdiff1d(np.arange(18), ridges)
    np.testing.assert_allclose(fe.dihedral[flat], 0.0, atol=1e-9)
    # ridges are the 12 axis-aligned box edges
    d = np.abs(np.diff(box.vertices[fe.edges[ridges]], axis=1)[:, 0])
    assert np.all(np.sort(d, axis=1)[:, :2] < 1e-12)
    assert fe.face_normals.shape == (12, 3)
    assert fe.edges.dtype.kind == "i" and fe.kind.dtype == np.uint8


def test_l_prism_has_one_valley_at_the_notch():
    v, f = l_prism()
    mesh = trimesh.Trimesh(v, f, process=False)
    assert mesh.is_winding_consistent and mesh.is_volume and mesh.volume > 0
    fe = extract_feature_edges(v, f)
    valleys = fe.select(CREASE_VALLEY)
    assert edge_set(fe, valleys) == {(3, 9)}  # the vertical edge at the reflex corner
    np.testing.assert_allclose(fe.dihedral[valleys], -90.0, atol=1e-9)
    ridges = fe.select(CREASE_RIDGE)
    assert len(ridges) == 17  # 6 bottom + 6 top + 5 convex vertical edges
    np.testing.assert_allclose(fe.dihedral[ridges], 90.0, atol=1e-9)
    # the flipped mesh (inside-out) swaps ridges and valleys
    fi = extract_feature_edges(v, f[:, ::-1])
    assert edge_set(fi, fi.select(CREASE_RIDGE)) == {(3, 9)}
    assert len(fi.select(CREASE_VALLEY)) == 17


def test_icosphere_has_no_creases():
    s = trimesh.creation.icosphere(subdivisions=3)
    fe = extract_feature_edges(s.vertices, s.faces, crease_angle=30.0)
    assert len(fe.edges) == 1920
    assert len(fe.select(CREASE | BOUNDARY | NONMANIFOLD)) == 0
    assert np.all(fe.dihedral > 0) and fe.dihedral.max() < 30
    assert fe.consistent.all()


def test_dihedral_matches_trimesh_on_a_bumpy_sphere():
    s = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.default_rng(3)
    v = s.vertices * (1 + 0.15 * rng.standard_normal(len(s.vertices)))[:, None]
    m = trimesh.Trimesh(v, s.faces, process=False)
    fe = extract_feature_edges(v, s.faces, crease_angle=20.0)
    ed = np.sort(m.face_adjacency_edges, axis=1)
    lookup = {e: i for i, e in enumerate(map(tuple, fe.edges.tolist()))}
    idx = np.array([lookup[tuple(e)] for e in ed.tolist()])
    ang = np.degrees(m.face_adjacency_angles)
    np.testing.assert_allclose(np.abs(fe.dihedral[idx]), ang, atol=1e-6)
    big = ang > 3
    assert np.array_equal(fe.dihedral[idx][big] > 0, m.face_adjacency_convex[big])
    crease = np.zeros(len(fe.edges), bool)
    crease[fe.select(CREASE)] = True
    assert np.array_equal(crease[idx], ang >= 20.0)
    assert len(fe.select(CREASE_VALLEY)) > 0 and len(fe.select(CREASE_RIDGE)) > 0


def test_open_tube_boundary_is_the_rims():
    c = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=24)
    side = np.abs(c.face_normals[:, 2]) < 0.5
    fe = extract_feature_edges(c.vertices, c.faces[side])
    b = fe.select(BOUNDARY)
    assert len(b) == 48
    ends = c.vertices[fe.edges[b]]
    np.testing.assert_allclose(np.abs(ends[..., 2]), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(ends[..., :2], axis=-1), 1.0, atol=1e-9)
    # no rim edge is missed: every side edge with both ends on one rim is a border
    e = fe.edges
    on_rim = (np.abs(c.vertices[e[:, 0], 2]) == 1) & (c.vertices[e[:, 0], 2] == c.vertices[e[:, 1], 2])
    assert set(np.flatnonzero(on_rim)) == set(b)
    assert np.all(fe.faces[b, 1] == -1) and np.all(fe.faces[b, 0] >= 0)
    assert len(fe.select(CREASE)) == 0  # 24 sections: 15 degrees between sides


def test_material_and_object_edges_lie_on_the_borders_only():
    n = 8
    v, f = grid(n)
    cen = v[f].mean(axis=1)
    mat = (cen[:, 0] > 0.5).astype(int)
    obj = (cen[:, 1] > 0.25).astype(int) + 5
    fe = extract_feature_edges(v, f, face_object=obj, face_material=mat)
    m = fe.select(MATERIAL)
    assert len(m) == n
    np.testing.assert_allclose(v[fe.edges[m]][..., 0], 0.5)
    o = fe.select(OBJECT)
    assert len(o) == n
    np.testing.assert_allclose(v[fe.edges[o]][..., 1], 0.25)
    assert len(fe.select(BOUNDARY)) == 4 * n
    assert len(fe.select(CREASE)) == 0
    # a box with one differently coloured side: the 4 edges around it
    box = trimesh.creation.box()
    mat = (box.face_normals[:, 0] > 0.5).astype(int)
    fb = extract_feature_edges(box.vertices, box.faces, face_material=mat)
    mb = fb.select(MATERIAL)
    assert len(mb) == 4
    assert np.all(box.vertices[fb.edges[mb]][..., 0] > 0)
    with pytest.raises(ValueError):
        extract_feature_edges(box.vertices, box.faces, face_material=mat[:-1])


def test_degenerate_faces_make_no_creases_and_no_false_borders():
    # a T-junction: one face above a-b, two below a-c and c-b, a sliver a-c-b closes
    # the crack (c a hair off the line), a collapsed face (x, x, a) sits at a-x.
    a, b, c, x, y = (0, 0, 0), (2, 0, 0), (1, 1e-12, 0), (1, 1, 0), (1, -1, 0)
    v = np.array([a, b, c, x, y], float)
    A, B, C, X, Y = range(5)
    good = [(A, B, X), (A, Y, C), (C, Y, B)]
    f = np.array(good + [(A, C, B), (X, X, A)])
    fe = extract_feature_edges(v, f)
    assert len(fe.select(CREASE)) == 0
    assert edge_set(fe, fe.select(BOUNDARY)) == {(0, 3), (1, 3), (0, 4), (1, 4)}
    np.testing.assert_array_equal(fe.face_normals[3:], 0.0)
    np.testing.assert_allclose(fe.face_normals[:3], [(0, 0, 1)] * 3, atol=1e-9)
    # without the sliver the crack is a border
    fc = extract_feature_edges(v, f[[0, 1, 2, 4]])
    assert len(fc.select(BOUNDARY)) == 7
    # the sliver alone, if it were not ignored, would fold 180 degrees against a-b-x
    assert np.all(np.abs(fe.dihedral) < 1e-6)


def test_inconsistent_winding_and_non_manifold_edges():
    s = trimesh.creation.icosphere(subdivisions=2)
    f = s.faces.copy()
    f[7] = f[7, ::-1]
    fe = extract_feature_edges(s.vertices, f)
    assert (~fe.consistent).sum() == 3
    assert len(fe.select(CREASE | BOUNDARY)) == 0
    ref = extract_feature_edges(s.vertices, s.faces)
    np.testing.assert_allclose(fe.dihedral, ref.dihedral, atol=1e-9)
    near7 = 0
    for eye in np.random.default_rng(1).standard_normal((20, 3)) * 4:
        sil = silhouette_edges(fe, s.vertices, eye)
        near7 += np.isin(7, fe.faces[sil])
        assert np.array_equal(sil, silhouette_edges(ref, s.vertices, eye))
    assert near7 > 0  # some views put the flipped face on the silhouette
    # a fin: three faces on one edge
    v = np.array([(0, 0, 0), (1, 0, 0), (0.5, 1, 0), (0.5, -1, 0), (0.5, 0, 1)], float)
    f = np.array([(0, 1, 2), (1, 0, 3), (0, 1, 4)])
    fn = extract_feature_edges(v, f)
    nm = fn.select(NONMANIFOLD)
    assert edge_set(fn, nm) == {(0, 1)}
    assert tuple(fn.faces[nm[0]]) == (0, 1) and fn.face_count[nm[0]] == 3


def test_weld_merges_split_vertices():
    box = trimesh.creation.box()
    soup = box.vertices[box.faces].reshape(-1, 3)
    v, index = weld(soup, 1e-9)
    f = index.reshape(-1, 3)
    assert len(v) == 8
    np.testing.assert_array_equal(v[f], box.vertices[box.faces])
    np.testing.assert_array_equal(v[index], soup)
    fe = extract_feature_edges(v, f)
    assert len(fe.select(CREASE_RIDGE)) == 12
    v2, _ = weld(soup + 1e-9, 1e-6)
    assert len(v2) == 8
    # unwelded, every edge is a border
    raw = extract_feature_edges(soup, np.arange(len(soup)).reshape(-1, 3))
    assert len(raw.select(BOUNDARY)) == 36


# ------------------------------------------------------------------ silhouettes


def test_sphere_silhouette_edges_follow_the_analytic_circle():
    s = trimesh.creation.icosphere(subdivisions=4)
    v = s.vertices
    fe = extract_feature_edges(v, s.faces)
    h = np.linalg.norm(v[fe.edges[:, 0]] - v[fe.edges[:, 1]], axis=1).max()
    d = 10.0
    sil = silhouette_edges(fe, v, (0, 0, d))
    ends = v[fe.edges[sil]]
    # tangent points of a unit sphere seen from distance d: the circle z = 1/d
    assert np.all(np.abs(ends[..., 2] - 1.0 / d) < h)
    # the edge straddles the contour: one face of it front, one back
    facing = face_facing(fe, v, (0, 0, d))
    assert np.all(facing[fe.faces[sil, 0]] != facing[fe.faces[sil, 1]])
    # all around the circle
    az = np.arctan2(ends[..., 1], ends[..., 0]).ravel()
    assert len(np.unique(np.floor((az + np.pi) / (2 * np.pi) * 48) % 48)) == 48
    # silhouette edges of a closed mesh form closed loops
    deg = np.bincount(fe.edges[sil].ravel(), minlength=len(v))
    assert np.all(deg % 2 == 0)
    loops = chain_segments(ends)
    assert all(is_closed(p) for p in loops)


def test_silhouette_symmetries():
    s = trimesh.creation.icosphere(subdivisions=3)
    v = s.vertices
    fe = extract_feature_edges(v, s.faces)
    direction = np.array([0.3, -0.5, 0.8])
    a = silhouette_edges(fe, v, None, orthographic=True, direction=direction)
    b = silhouette_edges(fe, v, None, orthographic=True, direction=-direction)
    assert len(a) > 0 and np.array_equal(a, b)
    # perspective: eye and -eye on a centrally symmetric mesh give mirrored sets
    dist, anti = cKDTree(v).query(-v)
    assert dist.max() < 1e-12
    eye = 6.0 * direction
    pa = edge_set(fe, silhouette_edges(fe, v, eye))
    pb = edge_set(fe, silhouette_edges(fe, v, -eye))
    mirrored = {tuple(sorted((anti[i], anti[j]))) for i, j in pa}
    assert len(pa) > 0 and mirrored == pb
    # the same vertices as a copy (no stored planes) give the same answer
    assert edge_set(fe, silhouette_edges(fe, v.copy(), eye)) == pa


def test_box_silhouette_is_a_hexagon():
    box = trimesh.creation.box()
    fe = extract_feature_edges(box.vertices, box.faces)
    sil = silhouette_edges(fe, box.vertices, (3.0, 2.0, 5.0))
    assert len(sil) == 6
    loops = chain_segments(box.vertices[fe.edges[sil]])
    assert len(loops) == 1 and len(loops[0]) == 7 and is_closed(loops[0])
    # open mesh: borders are not silhouette edges
    keep = box.face_normals[:, 2] < 0.5
    fo = extract_feature_edges(box.vertices, box.faces[keep])
    so = silhouette_edges(fo, box.vertices, (3.0, 2.0, 5.0))
    assert not np.isin(so, fo.select(BOUNDARY)).any()


# ------------------------------------------------------------------ smooth contours


@pytest.mark.parametrize("dist", [5.0, 20.0])
def test_smooth_contour_of_a_sphere_is_the_analytic_circle(dist):
    s = trimesh.creation.icosphere(subdivisions=4)
    v = s.vertices
    segs = smooth_contours(v, s.faces, v, (0, 0, dist))
    assert segs.shape[1:] == (2, 3) and len(segs) > 100
    p = segs.reshape(-1, 3)
    rho = np.hypot(p[:, 0], p[:, 1])
    z0, r0 = 1.0 / dist, np.sqrt(1 - 1.0 / dist**2)
    err = np.hypot(rho - r0, p[:, 2] - z0)
    assert err.max() < 5e-3
    loops = chain_segments(segs, tol=1e-9)
    assert len(loops) == 1 and is_closed(loops[0]) and len(loops[0]) == len(segs) + 1


def test_smooth_contour_orthographic_equator_and_orientation():
    s = trimesh.creation.icosphere(subdivisions=3)  # has vertices exactly on z = 0
    v = s.vertices
    segs = smooth_contours(v, s.faces, v, None, orthographic=True, direction=(0, 0, -1))
    assert np.abs(segs[..., 2]).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(segs, axis=-1), 1.0, atol=0.01)
    loops = chain_segments(segs, tol=1e-9)
    assert len(loops) == 1 and is_closed(loops[0])
    # all segments run the same way round the z axis
    turn = segs[:, 0, 0] * segs[:, 1, 1] - segs[:, 0, 1] * segs[:, 1, 0]
    assert np.all(turn > 0) or np.all(turn < 0)
    # shared crossings are bit-identical: every end point appears exactly twice
    _, counts = np.unique(segs.reshape(-1, 3), axis=0, return_counts=True)
    assert np.all(counts == 2)


def test_smooth_contours_empty_when_nothing_crosses():
    s = trimesh.creation.icosphere(subdivisions=1)
    out = smooth_contours(s.vertices, s.faces, s.vertices, (0, 0, 0))  # eye inside
    assert out.shape == (0, 2, 3)
    with pytest.raises(ValueError):
        smooth_contours(s.vertices, s.faces, s.vertices[:-1], (0, 0, 5))


@pytest.mark.parametrize("case", ["no faces", "only slivers", "only collapsed"])
def test_no_valid_face_gives_no_edges(case):
    """With nothing to pair (no faces, or every face degenerate) the extraction gives no
    edges rather than failing."""
    v = {"no faces": np.zeros((3, 3)), "only slivers": np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0.0]]),
         "only collapsed": np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])}[case]
    f = {"no faces": np.zeros((0, 3), np.int64), "only slivers": np.array([[0, 1, 2], [1, 2, 3]]),
         "only collapsed": np.array([[0, 0, 1], [1, 2, 2]])}[case]
    fe = extract_feature_edges(v, f, None, None, 30.0)
    assert len(fe.edges) == 0 and len(fe.kind) == 0 and fe.face_normals.shape == (len(f), 3)


# ------------------------------------------------------------------ piecewise contours


def _unit_square():
    """Two triangles on [0,1]^2 (z = 0) sharing the diagonal 0-2."""
    v = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], float)
    return v, np.array([(0, 1, 2), (0, 2, 3)])


def _normals_with_ndotv(g):
    """Unit normals whose n.v is ``g`` for the orthographic view along -z."""
    g = np.asarray(g, float)
    return np.c_[np.sqrt(1.0 - g**2), np.zeros(len(g)), g]


def _segment_set(segs):
    return {tuple(sorted(tuple(np.round(p, 12) + 0.0) for p in s)) for s in segs}


def test_piecewise_contours_cross_an_edge_at_the_interpolated_zero():
    """Inside faces the contour crosses each edge where n.v, linear between its ends,
    is zero (not at the edge's midpoint): n.v = 0.6 and -0.2 at the ends of edge 0-1
    put the crossing at 3/4 of it."""
    from nprcli.geometry.contours import CornerField, piecewise_contours, split_edges

    v, f = _unit_square()
    g = [0.6, -0.2, -0.4, 0.2]
    field = CornerField.of(_normals_with_ndotv(g), f, np.arange(4))
    fe = extract_feature_edges(v, f)
    split = split_edges(fe, f, field)
    assert len(split.edges) == 0                       # one smooth patch
    segs, ids = piecewise_contours(v, f, field, split, fe, None, orthographic=True, direction=(0, 0, -1))
    assert np.all(ids == -1)
    # edge 0-1: t = 0.6 / 0.8; edge 0-2: t = 0.6 / 1.0; edge 2-3: t = -0.4 / -0.6
    assert _segment_set(segs) == _segment_set([[(0.75, 0, 0), (0.6, 0.6, 0)], [(0.6, 0.6, 0), (1 / 3, 1, 0)]])


def test_piecewise_contours_run_on_a_split_edge_between_its_sides_crossings():
    """Across a split edge (each face has its own corner normals on the diagonal) the
    contour runs on the edge where one side faces the eye and the other does not; its
    pieces end where each side's n.v crosses zero on the edge, which is where that
    side's smooth piece arrives."""
    from nprcli.geometry.contours import CornerField, piecewise_contours, split_edges

    v, f = _unit_square()
    # render vertices 0..3 on the topology vertices 0..3; 4 and 5 are face 2's own
    # copies of vertices 0 and 2
    g = [0.6, 0.3, -0.2, -0.2, -0.4, 0.4]
    index = np.array([(0, 1, 2), (4, 5, 3)])
    field = CornerField.of(_normals_with_ndotv(g), index, np.array([0, 1, 2, 3, 0, 2]))
    fe = extract_feature_edges(v, f)
    split = split_edges(fe, f, field)
    diagonal = [i for i, e in enumerate(fe.edges.tolist()) if sorted(e) == [0, 2]]
    assert split.edges.tolist() == diagonal
    segs, ids = piecewise_contours(v, f, field, split, fe, None, orthographic=True, direction=(0, 0, -1))
    on = ids >= 0
    assert set(ids[on].tolist()) == set(diagonal)
    # face 1 crosses the diagonal at t = 0.6 / 0.8, face 2 at t = 0.4 / 0.8: the sides
    # disagree on [0, 1/2] and [3/4, 1] and agree (both front) between
    assert _segment_set(segs[on]) == _segment_set([[(0, 0, 0), (0.5, 0.5, 0)], [(0.75, 0.75, 0), (1, 1, 0)]])
    # smooth pieces: face 1 from the diagonal's 3/4 to edge 1-2 at t = 0.3 / 0.5;
    # face 2 from the diagonal's 1/2 to edge 2-3 at t = 0.4 / 0.6
    assert _segment_set(segs[~on]) == _segment_set([[(0.75, 0.75, 0), (1, 0.6, 0)],
                                                    [(0.5, 0.5, 0), (1 / 3, 1, 0)]])
