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
from nprcli.lines.types import LINE_TYPES, MATERIAL_BORDER, OBJECT_BORDER
from nprcli.mesh import from_trimesh

ALL_ON = (True,) * len(LINE_TYPES)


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
