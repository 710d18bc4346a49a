"""The line sources (nprcli.lines.sources) at the limits of what they are given: edge
cases of the selections and parameters that tests/test_line_sources.py does not reach.
No rendering."""

from __future__ import annotations

import numpy as np
import trimesh
from conftest import ball

import nprcli.lines.sources as S
from nprcli.geometry import features as F
from nprcli.geometry.suggestive import ViewPoint
from nprcli.lines.types import LINE_TYPES, MATERIAL_BORDER, OBJECT_BORDER, RIDGE, SILHOUETTE, VALLEY
from nprcli.mesh import from_trimesh

ALL_ON = (True,) * len(LINE_TYPES)
FRONT = ViewPoint(position=(0.0, 0.0, 5.0), direction=(0.0, 0.0, -1.0), orthographic=True)


def test_the_default_crease_angle_is_forty_degrees():
    assert S.DEFAULT_CREASE_ANGLE == 40.0


# ------------------------------------------------------------------ views

# an orthographic camera panned sideways: it looks along -z from a point off the axis, so
# its direction is not the one towards the origin
PANNED = ViewPoint(position=(2.5, 0.0, 5.0), direction=(0.0, 0.0, -1.0), orthographic=True)


def test_orthographic_silhouettes_follow_the_view_direction_not_the_eye():
    mesh = from_trimesh(ball(3))
    ls = S.Silhouettes.select(mesh, PANNED, {}, ALL_ON)
    assert len(ls) > 20
    assert np.abs(ls.segments[:, :, 2]).max() < 0.15            # the rim across -z, as from straight ahead


def test_orthographic_contours_follow_the_view_direction_not_the_eye():
    mesh = from_trimesh(ball(3))
    ls = S.Contours.select(mesh, PANNED, {}, ALL_ON)
    assert len(ls) > 40
    assert np.abs(ls.segments[:, :, 2]).max() < 0.03


# ------------------------------------------------------------------ prepare


def test_suggestive_prepare_builds_the_curvature_at_the_smoothing_asked_for():
    for src in (S.Suggestive, S.Highlights):
        mesh = from_trimesh(ball(2))
        src.prepare(mesh, {"smooth": 1})
        assert ("curvature", 1) in mesh._cache and ("curvature", 3) not in mesh._cache


# ------------------------------------------------------------------ edge sources


def two_part_ball():
    """A UV sphere cut at its equator into two objects of two materials: 32 edges round
    the equator that are both an object and a material border."""
    scene = trimesh.Scene()
    s = trimesh.creation.uv_sphere(radius=1.0, count=[16, 32])
    upper = s.triangles_center[:, 2] > 0
    for name, part, rgb in (("top", upper, (230, 40, 30)), ("bottom", ~upper, (30, 60, 230))):
        m = trimesh.Trimesh(s.vertices, s.faces[part])
        m.remove_unreferenced_vertices()
        m.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
            baseColorFactor=[*rgb, 255], name=name))
        scene.add_geometry(m, node_name=name, geom_name=name)
    return from_trimesh(scene, name="halves")


def test_an_edge_of_two_borders_lists_its_types_in_the_sources_order_however_many():
    mesh = two_part_ball()
    fe = S.feature_edges(mesh, 40.0)
    both = np.flatnonzero(((fe.kind & F.OBJECT) != 0) & ((fe.kind & F.MATERIAL) != 0))
    assert len(both) >= 32
    ls = S.Borders.select(mesh, ViewPoint(position=(0.0, 0.0, 5.0)), {}, ALL_ON)
    assert ls.edges.tolist() == np.repeat(both, 2).tolist()
    assert ls.types.tolist() == [MATERIAL_BORDER, OBJECT_BORDER] * len(both)


def ridge_strip():
    """A long roof, 10 x 2: a straight ridge whose sides fall steeply (edges at about 50
    degrees) along its middle tenth only, gently (6 degrees) elsewhere."""
    xs = np.linspace(0.0, 10.0, 21)
    s = np.where(np.abs(xs - 5.0) <= 0.5, 0.5, 0.05)
    n = len(xs)
    v = np.concatenate([np.c_[xs, np.zeros(n), np.zeros(n)], np.c_[xs, np.ones(n), -s],
                        np.c_[xs, -np.ones(n), -s]])
    f = []
    for i in range(n - 1):
        r0, r1, a0, a1, b0, b1 = i, i + 1, n + i, n + i + 1, 2 * n + i, 2 * n + i + 1
        f += [(r0, r1, a0), (r1, a1, a0), (r0, b0, r1), (r1, b0, b1)]
    return trimesh.Trimesh(v, np.array(f), process=False)


def test_crease_chains_are_measured_over_crease_edges_only():
    """The steep part of the ridge is a chain about 0.2 of the model's radius long; the
    ridge runs on straight, but not as a crease: at crease_length 0.5 nothing is drawn."""
    mesh = from_trimesh(ridge_strip())
    fe = S.feature_edges(mesh, 40.0)
    candidates = np.flatnonzero(fe.kind & F.CREASE)
    assert len(candidates) == 9 and np.abs(fe.dihedral[candidates]).max() < 70
    every = S.Creases.select(mesh, FRONT, {"crease_length": 0.1}, ALL_ON)
    assert every.edges.tolist() == candidates.tolist()
    assert len(S.Creases.select(mesh, FRONT, {"crease_length": 0.5}, ALL_ON)) == 0


# ------------------------------------------------------------------ merge


def test_merge_keeps_the_first_mesh_edge_once_too():
    seg = np.zeros((2, 2, 3))
    a = S.LineSet.of(seg, [RIDGE, RIDGE], edges=[0, 1])
    b = S.LineSet.of(seg, [SILHOUETTE, SILHOUETTE], edges=[0, 1])
    m = S.merge([a, b])
    assert sorted(zip(m.edges.tolist(), m.types.tolist())) == [(0, SILHOUETTE), (1, SILHOUETTE)]


# ------------------------------------------------------------------ LineSet


def test_lineset_of_gives_the_dtypes_of_an_empty_set_whatever_it_is_given():
    """A LineSet's arrays have one dtype each, those of ``LineSet.empty``, whatever
    dtypes its maker hands over, so that the sets of a view concatenate to the same arrays
    whichever sources produced them."""
    e = S.LineSet.empty()
    ls = S.LineSet.of(np.zeros((3, 2, 3), np.float32), np.array([RIDGE, VALLEY, RIDGE], np.uint8),
                      strength=np.ones(3, np.float64), edges=np.array([4, 5, 6], np.int32))
    for name in ("segments", "types", "strength", "edges"):
        assert getattr(ls, name).dtype == getattr(e, name).dtype, name
    assert ls.types.tolist() == [RIDGE, VALLEY, RIDGE] and ls.edges.tolist() == [4, 5, 6]
