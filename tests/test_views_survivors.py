"""The side choice's smaller rules, each one a mutant of nprcli/views.py once survived
(docs/testing.md, "Surviving mutants"): the cache key's parts, the front found from the
shape's cue, what ``best_azimuth`` passes on and bounds, the raster's half-pixel rules.
No GL; each test well under a second."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from nprcli import views
from nprcli.mesh import from_trimesh
from nprcli.views import CANDIDATES, auto_azimuth, best_azimuth, face_buffer, front_azimuth, side_scores


def _box_mesh():
    return from_trimesh(trimesh.creation.box(extents=(1.0, 0.6, 0.3)), name="box")


# auto_azimuth: one answer per (up, front, elevation), never another's


@pytest.mark.parametrize("first, second", [(("y", None, 20.0), ("z", None, 20.0)),
                                           (("y", None, 20.0), ("y", None, 60.0)),
                                           (("y", None, 20.0), ("y", "x", 20.0))])
def test_auto_azimuth_is_not_served_another_views_answer(first, second):
    """A second call with another up axis, elevation or front on the same mesh gets what
    that view alone gets, not the first call's cached answer."""
    m = _box_mesh()
    auto_azimuth(m, *first)
    assert auto_azimuth(m, *second) == auto_azimuth(_box_mesh(), *second)
    assert auto_azimuth(m, *second) != auto_azimuth(m, *first)


def test_auto_azimuth_keeps_a_set_front():
    """A front that is set is the front the choice uses and reports."""
    az, info = auto_azimuth(_box_mesh(), "y", "x", 20.0)
    assert info["front"] == "+X, as set"


def test_auto_azimuth_scores_the_model_turned_to_a_set_front():
    """With a front set, the side is chosen with the model turned to it: the choice and
    scores are best_azimuth's for that front."""
    m = _box_mesh()
    az, info = auto_azimuth(m, "y", "x", 20.0)
    want, scores = best_azimuth(m.vertices, m.r_indices, None, "y", "x", 20.0, vertex_of=m.r_vertex)
    assert (az, {k: v for k, v in info.items() if k != "front"}) == (want, scores)


# front_azimuth: the front the shape shows, in the orbit's azimuths


class _Cued:
    """A mesh whose up evidence shows ``cue`` ([front axis, what shows it]) with up 'y'."""

    def __init__(self, cue):
        self.cue = cue

    def up_evidence(self):
        return {"front": {"y": self.cue}}


def test_front_azimuth_of_a_set_front_is_zero():
    assert front_azimuth(_Cued(["x", "feet"]), "y", "x") == (0.0, "+X, as set")


def test_front_azimuth_without_a_cue_is_the_usual_front():
    assert front_azimuth(_Cued(None), "y", None) == (0.0, "+Z, the usual front with this up axis")


def test_front_azimuth_of_the_natural_front_cue_is_zero():
    assert front_azimuth(_Cued(["z", "feet"]), "y", None) == (0.0, "+Z, by its feet")


@pytest.mark.parametrize("axis, azimuth, label", [("x", 90.0, "+X"), ("-x", 270.0, "-X"), ("-z", 180.0, "-Z")])
def test_front_azimuth_follows_the_shapes_cue(axis, azimuth, label):
    """With +Y up, azimuth 0 looks at +Z and the orbit turns toward +X: a front the shape
    shows at +X is azimuth 90, at -X 270 (never negative, never past 360)."""
    az, why = front_azimuth(_Cued([axis, "head"]), "y", None)
    assert az == pytest.approx(azimuth) and 0.0 <= az < 360.0
    assert why == f"{label}, by its head"


# best_azimuth: what it passes on, which sides are candidates, what it reports


def _scores(area, surface):
    """A stand-in for side_scores: these silhouette and surface areas, whatever the view."""
    return lambda *args, **kw: np.column_stack([np.asarray(area, float), np.asarray(surface, float)])


def test_best_azimuth_keeps_a_side_exactly_near_the_largest(monkeypatch):
    """A side whose silhouette is exactly 25 % (:data:`NEAR`) under the largest is still a
    candidate, and wins here on surface seen and preference."""
    monkeypatch.setattr(views, "side_scores", _scores([1.0, 0.75], [0.1, 1.0]))
    az, info = best_azimuth(None, None, None, "y", None, 20.0, azimuths=(180.0, 40.0))
    assert az == 40.0 and info["silhouette_area"] == 0.75


@pytest.mark.parametrize("largest", [0.5, 2.0])
def test_best_azimuth_scores_relative_to_the_largest(monkeypatch, largest):
    """The score is silhouette / the largest x surface / the largest x preference, to four
    places, whatever the areas' scale (no floor under a small one)."""
    from nprcli.views import preference

    monkeypatch.setattr(views, "side_scores", _scores(np.array([1.0, 0.87654321]) * largest,
                                                      np.array([0.1, 1.0]) * largest * 0.7))
    az, info = best_azimuth(None, None, None, "y", None, 20.0, azimuths=(180.0, 40.0))
    assert az == 40.0
    assert info["score"] == round(0.87654321 * float(preference(np.array([40.0]))[0]), 4)


def test_best_azimuth_prefers_around_the_convention_front_by_default(monkeypatch):
    monkeypatch.setattr(views, "side_scores", _scores([1.0, 1.0, 1.0], [1.0, 1.0, 1.0]))
    assert best_azimuth(None, None, None, "y", None, 20.0, azimuths=(0.0, 30.0, 40.0)) == \
        best_azimuth(None, None, None, "y", None, 20.0, azimuths=(0.0, 30.0, 40.0), front_azimuth=0.0)


def _part():
    """An L of two boxes: no two sides alike."""
    a = trimesh.creation.box(extents=(0.9, 0.3, 0.3))
    b = trimesh.creation.box(extents=(0.3, 0.6, 0.3))
    b.apply_translation((0.3, 0.45, 0.0))
    return trimesh.util.concatenate([a, b])


def test_best_azimuth_scores_the_normals_and_front_it_is_given():
    """Given face normals are the ones the surface seen is measured with, and a set front
    turns the model before the sides are scored."""
    part = _part()
    tilted = np.tile([0.0, 1.0, 0.0], (len(part.faces), 1))
    for normals, front in ((None, "x"), (tilted, None), (tilted, "-x")):
        az, info = best_azimuth(part.vertices, part.faces, normals, "y", front, 20.0)
        k = CANDIDATES.index(az)
        want = side_scores(part.vertices, part.faces, normals, "y", front, 20.0)
        assert info["silhouette_area"] == round(float(want[k, 0]), 5)
        assert info["visible_surface"] == round(float(want[k, 1]), 5)
    assert best_azimuth(part.vertices, part.faces, tilted, "y", None, 20.0)[1] != \
        best_azimuth(part.vertices, part.faces, None, "y", None, 20.0)[1]


def test_best_azimuth_scores_only_the_azimuths_it_is_given():
    part = _part()
    az, info = best_azimuth(part.vertices, part.faces, None, "y", None, 20.0, azimuths=(0.0, 90.0))
    assert az in (0.0, 90.0) and info["candidates"] == 2
    want = side_scores(part.vertices, part.faces, None, "y", None, 20.0, [az])
    assert info["silhouette_area"] == round(float(want[0, 0]), 5)


# face_buffer: a pixel is a triangle's when its centre is in the closed triangle


def _exact_cover(corners, res):
    """The pixels (row * res + column) whose centres lie in the closed triangle, in exact
    arithmetic."""
    from fractions import Fraction

    p = [(Fraction(float(x)), Fraction(float(y))) for x, y in corners]
    out = set()
    for row in range(res):
        for col in range(res):
            c = (Fraction(2 * col + 1, 2), Fraction(2 * row + 1, 2))
            s = [(b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
                 for a, b in ((p[0], p[1]), (p[1], p[2]), (p[2], p[0]))]
            if all(v >= 0 for v in s) or all(v <= 0 for v in s):
                out.add(row * res + col)
    return out


def _drawn(corners, res=12):
    ids = face_buffer(np.asarray(corners, np.float64), np.zeros(3), np.array([[0, 1, 2]]), res)
    assert set(np.unique(ids)) <= {-1, 0}
    return set(np.flatnonzero(ids == 0).tolist())


@pytest.mark.parametrize("corners", [
    [(5.5, 2.5 + 1e-12), (2.0, 7.0), (9.0, 7.3)],      # lowest corner a hair above row 2's centre
    [(5.5, 8.5 - 1e-12), (2.0, 3.0), (9.0, 3.4)],      # highest corner a hair below row 8's centre
    [(5.5, 0.5 - 1e-12), (1.0, -3.0), (10.0, -2.5)],   # wholly below row 0's centre
    [(4.0, 2.0), (3.0, 6.0), (3.0, 2.0)],              # a barycentric plane of slope exactly 1
    [(4.1, 6.3), (1.2, 2.5), (8.7, 2.5)],              # a horizontal edge on row 2's centres
    [(3.5, 1.2), (3.5, 8.7), (9.1, 5.3)],              # a vertical left edge on column 3's centres
    [(8.5, 1.2), (8.5, 8.7), (2.1, 5.3)],              # a vertical right edge on column 8's centres
])
def test_face_buffer_covers_exactly_the_centres_in_the_triangle(corners):
    """Corners a hair past a pixel's centre do not reach it; edges through centres take them."""
    assert _drawn(corners) == _exact_cover(corners, 12)


def test_face_buffer_draws_no_centre_outside_a_triangle_and_warns_of_nothing():
    """A horizontal edge on a row of centres, where rounding puts the row just outside:
    the row may lose its edge pixels, never gain pixels past the triangle's end."""
    import warnings

    corners = [(0.4, 4.5), (8.76, 4.5), (2.108, 1.334)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        drawn = _drawn(corners)
    exact = _exact_cover(corners, 12)
    assert drawn <= exact and len(drawn) >= len(exact) - 9


def test_face_buffer_draws_no_triangle_of_next_to_no_area():
    """A triangle whose doubled area is 1e-12 pixels squared, along a row of centres."""
    height = 2.0 ** -40
    corners = [(1e-12 / height, 0.5), (0.0, 0.5 + height), (0.0, 0.5)]
    assert _drawn(corners) == set()
