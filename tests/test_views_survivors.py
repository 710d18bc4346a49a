"""The side choice's smaller rules, each one a mutant of nprcli/views.py once survived
(docs/testing.md, "Surviving mutants"): the cache key's parts, the front found from the
shape's cue, what ``best_azimuth`` passes on and bounds, the raster's half-pixel rules.
No GL; each test well under a second."""

from __future__ import annotations

import pytest
import trimesh

from nprcli.mesh import from_trimesh
from nprcli.views import auto_azimuth, front_azimuth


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
