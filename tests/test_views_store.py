"""The automatic side as stored in the resource cache folder (views._stored_side): keyed by
the geometry digest, the up axis, the front, the elevation and a digest of the choosing
code; the entry holds the choice as JSON bytes, and one that is not what build() writes is
chosen again.  The geometry digest reads the vertices, the render faces, their vertex map
and the front cues.  Fast, no GL."""

import hashlib
import json
from types import SimpleNamespace

import numpy as np
import pytest

from nprcli import digests, views
from nprcli.resources import cache
from nprcli.sample import sample_mesh


@pytest.fixture(scope="module")
def mesh():
    return sample_mesh()


@pytest.fixture
def store(tmp_path, monkeypatch):
    """The cache folder in tmp_path; every cached_arrays call recorded with what it returned."""
    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path / "cache"))
    calls = []
    real = cache.cached_arrays

    def recorded(kind, params, build, **kw):
        out = real(kind, params, build, **kw)
        calls.append(SimpleNamespace(kind=kind, params=params, kw=kw, out=out))
        return out

    monkeypatch.setattr(cache, "cached_arrays", recorded)
    return calls


def _expected(mesh, up, front, elevation):
    """What the choice is, made directly: best_azimuth towards front_azimuth's front."""
    toward, why = views.front_azimuth(mesh, up, front)
    az, info = views.best_azimuth(mesh.vertices, mesh.r_indices, None, up, front, elevation,
                                  vertex_of=mesh.r_vertex, front_azimuth=toward)
    return float(az), json.loads(json.dumps({**info, "front": why}))


@pytest.mark.parametrize("up, front, elevation", [("y", None, 20.0), ("z", "x", 35.0)])
def test_the_entry_is_keyed_by_geometry_view_and_code(mesh, store, up, front, elevation):
    got = views._stored_side(mesh, up, front, elevation)
    assert len(store) == 1
    call = store[0]
    assert call.kind == "view-side"
    assert call.params == {"geometry": views._geometry_digest(mesh), "up": up, "front": front,
                           "elevation": elevation, "code": views._code_digest()}
    # per-mesh data: the mesh keeps it, not the process-wide memory cache
    assert call.kw["memory"] is False
    check = call.kw["check"]
    assert check({"choice": (np.dtype(np.uint8), (40,))}) is None
    assert check({"choice": (np.dtype(np.float32), (40,))})            # another dtype
    assert check({"choice": (np.dtype(np.uint8), (4, 10))})            # another shape
    assert check({"choice": (np.dtype(np.uint8), (40,)), "more": (np.dtype(np.uint8), (1,))})
    assert got == _expected(mesh, up, front, elevation)
    assert type(got[0]) is float and type(got[1]) is dict


def test_the_entry_holds_the_choice_as_json_bytes(mesh, store):
    az, info = views._stored_side(mesh, "y", None, 20.0)
    stored = store[0].out
    assert set(stored) == {"choice"}
    assert stored["choice"].dtype == np.uint8 and stored["choice"].ndim == 1
    text = bytes(stored["choice"]).decode("utf-8")
    assert json.loads(text) == {"azimuth": az, "info": info}
    assert info["front"] == views.front_azimuth(mesh, "y", None)[1]


def test_a_stored_choice_is_read_back_not_chosen_again(mesh, store, monkeypatch):
    first = views._stored_side(mesh, "y", None, 20.0)
    chosen = []
    real = views.best_azimuth
    monkeypatch.setattr(views, "best_azimuth", lambda *a, **kw: chosen.append(a) or real(*a, **kw))
    again = views._stored_side(mesh, "y", None, 20.0)
    assert again == first and chosen == []
    assert type(again[0]) is float and type(again[1]) is dict


@pytest.mark.parametrize("payload", [
    b"not json",                                    # ValueError
    b"\xff\xfe",                                    # not UTF-8 (a ValueError)
    b'{"azimuth": 1.0}',                            # KeyError
    b'{"info": {}}',                                # KeyError
    b"[1, 2]",                                      # TypeError (list indices)
    b'{"azimuth": "north", "info": {}}',            # ValueError (float)
    b'{"azimuth": null, "info": {}}',               # TypeError (float)
    b'{"azimuth": 1.0, "info": 3}',                 # TypeError (dict)
])
def test_an_entry_not_what_build_writes_is_chosen_again(mesh, monkeypatch, payload):
    monkeypatch.setattr(cache, "cached_arrays",
                        lambda *a, **kw: {"choice": np.frombuffer(payload, np.uint8)})
    chosen = []
    real = views.best_azimuth
    monkeypatch.setattr(views, "best_azimuth", lambda *a, **kw: chosen.append(a) or real(*a, **kw))
    got = views._stored_side(mesh, "y", None, 20.0)
    assert len(chosen) == 1
    assert got == _expected(mesh, "y", None, 20.0)
    assert type(got[0]) is float and type(got[1]) is dict


def _fake(vertices=None, faces=None, vmap=None, cues=None):
    return SimpleNamespace(
        vertices=np.arange(12, dtype=np.float64).reshape(4, 3) if vertices is None else vertices,
        r_indices=np.array([[0, 1, 2], [0, 2, 3]], np.uint32) if faces is None else faces,
        r_vertex=np.array([0, 1, 2, 3], np.int32) if vmap is None else vmap,
        up_evidence=lambda: {"front": {"y": ("+x", "head"), "z": None} if cues is None else cues})


def test_the_geometry_digest_is_a_sha256_of_what_the_choice_reads():
    one = views._geometry_digest(_fake())
    assert one == views._geometry_digest(_fake()) and len(one) == 64
    int(one, 16)
    assert one == views._geometry_digest(_fake(vertices=np.asfortranarray(_fake().vertices)))   # the values


@pytest.mark.parametrize("change", [
    dict(vertices=np.arange(12, dtype=np.float64).reshape(4, 3) + 1e-9),
    dict(vertices=np.arange(12, dtype=np.float64).reshape(3, 4)),         # the same bytes, another shape
    dict(vertices=np.arange(12, dtype=">f8").reshape(4, 3)),              # another byte order
    dict(faces=np.array([[0, 2, 1], [0, 2, 3]], np.uint32)),
    dict(faces=np.array([[0, 1, 2], [0, 2, 3]], np.int32)),               # the same values, another dtype
    dict(faces=np.array([0, 1, 2, 0, 2, 3], np.uint32)),                  # the same bytes, another shape
    dict(vmap=np.array([0, 1, 3, 2], np.int32)),
    dict(vmap=np.array([0, 1, 2, 3], np.uint32)),
    dict(cues={"y": ("-x", "head"), "z": None}),
    dict(cues={"y": ("+x", "feet"), "z": None}),
    dict(cues={"y": ("+x", "head"), "z": ("+y", "head")}),
])
def test_the_geometry_digest_changes_with_each_thing_the_choice_reads(change):
    assert views._geometry_digest(_fake(**change)) != views._geometry_digest(_fake())


def test_the_geometry_digest_does_not_depend_on_the_cues_order():
    a = _fake(cues={"y": ("+x", "head"), "z": None})
    b = _fake(cues={"z": None, "y": ("+x", "head")})
    assert views._geometry_digest(a) == views._geometry_digest(b)


def test_the_geometry_digest_of_a_real_mesh(mesh):
    assert views._geometry_digest(mesh) == views._geometry_digest(mesh)
    moved = SimpleNamespace(vertices=mesh.vertices * np.array([1.0, 1.0, -1.0]), r_indices=mesh.r_indices,
                            r_vertex=mesh.r_vertex, up_evidence=mesh.up_evidence)
    assert views._geometry_digest(moved) != views._geometry_digest(mesh)


def test_the_code_digest_covers_the_choosing_modules(monkeypatch):
    # this module, the camera's conventions, the up evidence: each file is there and counts
    root = digests.Path(digests.__file__).resolve().parent
    files = ("views.py", "camera.py", "geometry/upright.py")
    assert all((root / f).is_file() for f in files)
    h = hashlib.sha256()
    for f in files:
        h.update((root / f).read_bytes())
    assert views._code_digest() == h.hexdigest()
