"""The automatic side is chosen once per geometry and elevation: a later process (here, a
mesh whose in-memory choices are forgotten) reads it from the cache folder, and another
up axis, front or elevation is never served the first one's answer."""

import numpy as np
import pytest

from nprcli import views
from nprcli.sample import sample_mesh


def _forget(mesh) -> None:
    mesh._cache.pop("views", None)


def test_the_side_choice_is_stored_and_keyed_by_what_it_depends_on(tmp_path, monkeypatch):
    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path / "cache"))
    calls = []
    real = views.best_azimuth

    def counted(*args, **kw):
        calls.append(args[3:6])         # up, front, elevation
        return real(*args, **kw)

    monkeypatch.setattr(views, "best_azimuth", counted)
    mesh = sample_mesh()
    first = views.auto_azimuth(mesh, "y", None, 20.0)
    _forget(mesh)
    again = views.auto_azimuth(mesh, "y", None, 20.0)
    assert again == first and len(calls) == 1                  # read back, not chosen again
    assert isinstance(again[0], float) and again[1]["front"]
    for up, front, el in (("y", None, 45.0), ("z", None, 20.0), ("y", "x", 20.0)):
        _forget(mesh)
        views.auto_azimuth(mesh, up, front, el)
        assert calls[-1] == (up, front, el)                    # a new choice for each
    assert len(calls) == 4
    # another geometry: its own choice
    moved = sample_mesh()
    moved.vertices = np.ascontiguousarray(moved.vertices * np.array([1.0, 1.0, -1.0]))
    _forget(moved)
    views.auto_azimuth(moved, "y", None, 20.0)
    assert len(calls) == 5


def test_a_damaged_entry_is_chosen_again(tmp_path, monkeypatch):
    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path / "cache"))
    mesh = sample_mesh()
    first = views.auto_azimuth(mesh, "y", None, 20.0)
    for f in (tmp_path / "cache").glob("view-side-*.npz"):
        f.write_bytes(b"not an npz")
    _forget(mesh)
    with pytest.warns(Warning, match="not a valid entry"):
        assert views.auto_azimuth(mesh, "y", None, 20.0) == first
