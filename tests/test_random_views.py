"""Random views in a batch (``views = { random = N, seed, elevation_range,
distance_jitter }``): seeded per mesh, reproducible, uniform on the view sphere; views
from straight above or below; a camera jittered into the object is refused."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from cliutil import one_error_line, run
from conftest import ball, brick, write_mesh

from nprcli import batch


def meshes(folder: Path, names=("ball", "brick")) -> None:
    for n in names:
        write_mesh(ball(2) if n == "ball" else brick(), folder / f"{n}.obj")


def plan_of(tmp_path: Path, views: str, globs: str = '"m/*.obj"'):
    m = tmp_path / "jobs.toml"
    m.write_text(f'[[jobs]]\nmeshes = [{globs}]\nstyle = "lines"\nviews = {{ {views} }}\n')
    return batch.make_plan(*batch.load_manifest(m))


def poses(plan, label):
    return [(it.elevation, it.azimuth, it.zoom) for it in plan.items if it.mesh_label == label]


def test_random_views_are_seeded_per_mesh_and_reproducible(tmp_path):
    meshes(tmp_path / "m")
    a = plan_of(tmp_path, "random = 50, seed = 3, elevation_range = [-10, 40], distance_jitter = 0.2")
    b = plan_of(tmp_path, "random = 50, seed = 3, elevation_range = [-10, 40], distance_jitter = 0.2")
    assert poses(a, "ball") == poses(b, "ball") and len(poses(a, "ball")) == 50
    assert poses(a, "ball") != poses(a, "brick")                  # each mesh its own views
    c = plan_of(tmp_path, "random = 50, seed = 4, elevation_range = [-10, 40], distance_jitter = 0.2")
    assert poses(c, "ball") != poses(a, "ball")
    # a mesh's views do not depend on the others in the batch
    one = plan_of(tmp_path, "random = 50, seed = 3, elevation_range = [-10, 40], distance_jitter = 0.2",
                  '"m/ball.obj"')
    assert poses(one, "ball") == poses(a, "ball")
    p = np.array(poses(a, "ball") + poses(a, "brick"))
    assert p[:, 0].min() >= -10 and p[:, 0].max() <= 40
    assert p[:, 1].min() >= 0 and p[:, 1].max() < 360
    assert p[:, 2].min() >= 0.8 and p[:, 2].max() <= 1.2
    assert all(it.framing == "view" for it in a.items)
    assert [it.frame for it in a.items if it.mesh_label == "ball"] == list(range(50))


def test_random_views_are_uniform_on_the_sphere(tmp_path):
    meshes(tmp_path / "m", ("ball",))
    p = np.array(poses(plan_of(tmp_path, "random = 4000, seed = 1"), "ball"))
    z = np.sin(np.radians(p[:, 0]))
    counts = np.histogram(z, bins=8, range=(-1, 1))[0]          # equal areas: equal counts
    assert counts.min() > 0.8 * 500 and counts.max() < 1.2 * 500
    assert np.all(p[:, 2] == 1.0)


@pytest.mark.parametrize("views, message", [
    ("random = 4, frames = 3", "both random and frames"),
    ("random = 4, elevation = 30", "both random and elevation"),
    ("seed = 4", "only applies to random views"),
    ("frames = 4, distance_jitter = 0.1", "only applies to random views"),
    ("random = 0", "random must be an integer"),
    ("random = 4, elevation_range = [40, 10]", "upside down"),
    ("random = 4, elevation_range = [-100, 10]", "outside"),
    ("random = 4, distance_jitter = 0.9", "outside"),
])
def test_bad_random_views(tmp_path, views, message):
    from nprcli.errors import PresetError

    meshes(tmp_path / "m", ("ball",))
    with pytest.raises(PresetError, match=message):
        plan_of(tmp_path, views)


def test_job_views_replace_the_defaults_kind(tmp_path):
    meshes(tmp_path / "m", ("ball",))
    m = tmp_path / "jobs.toml"
    m.write_text('[defaults]\nviews = { random = 5, seed = 2 }\n'
                 '[[jobs]]\nmeshes = ["m/*.obj"]\nstyle = "lines"\nviews = { frames = 3 }\n'
                 '[[jobs]]\nname = "r"\nmeshes = ["m/*.obj"]\nstyle = "lines"\noutput = "r/{mesh}_{frame}.png"\n')
    plan = batch.make_plan(*batch.load_manifest(m))
    turn = [it for it in plan.items if it.job != "r"]
    assert [it.azimuth for it in turn] == [0.0, 120.0, 240.0] and all(it.framing == "turn" for it in turn)
    assert len([it for it in plan.items if it.job == "r" and it.framing == "view"]) == 5


@pytest.mark.gl
def test_a_random_batch_renders_its_views_and_refuses_a_camera_inside(tmp_path):
    meshes(tmp_path / "m", ("brick",))
    m = tmp_path / "jobs.toml"
    m.write_text('[defaults]\nrender = { size = [40, 40] }\n'
                 '[[jobs]]\nmeshes = ["m/*.obj"]\nstyle = "lines"\n'
                 'views = { random = 3, seed = 5, elevation_range = [90, 90], distance_jitter = 0.3 }\n')
    res = run(["batch", str(m), "-j", "0", "-q"], cwd=tmp_path)
    assert res.exit_code == 0, res.output
    plan = batch.make_plan(*batch.load_manifest(m))
    sides = []
    for it in plan.items:
        meta = json.loads(Path(it.output + ".json").read_text())
        assert meta["camera"]["elevation"] == pytest.approx(90.0)
        assert meta["camera"]["azimuth"] == pytest.approx(it.azimuth)
        assert meta["batch"]["zoom"] == pytest.approx(it.zoom)
        sides.append(np.asarray(meta["camera"]["world_to_camera"])[0, :3])
    # straight above, the image still turns with the azimuth (its limit from below)
    assert not np.allclose(sides[0], sides[1])
    # fov 150 at down to 0.5 x the distance: the eye inside the bounding sphere: refused
    m.write_text('[defaults]\nrender = { size = [40, 40] }\ncamera = { fov = 150 }\n'
                 '[[jobs]]\nmeshes = ["m/*.obj"]\nstyle = "lines"\noutput = "in/{frame}.png"\n'
                 'views = { random = 6, seed = 5, distance_jitter = 0.5 }\n')
    res = run(["batch", str(m), "-j", "0", "-q"], cwd=tmp_path)
    assert res.exit_code != 0
    rep = json.loads((tmp_path / "batch-report.json").read_text())
    failed = [r for r in rep["results"] if r["status"] == "failed"]
    assert failed and all("inside the object's bounding sphere" in r["error"] for r in failed)


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_the_poles_are_the_limit_of_the_views_below(projection):
    from nprcli.camera import Camera, camera_matrices

    for el in (90.0, -90.0):
        for az in (0.0, 30.0, 200.0):
            at = Camera(azimuth=az, elevation=el, projection=projection, distance=3.0, half_height=1.2)
            near = Camera(azimuth=az, elevation=math.copysign(90.0 - 1e-7, el), projection=projection,
                          distance=3.0, half_height=1.2)
            a, b = camera_matrices(at), camera_matrices(near)
            assert np.allclose(a["world_to_camera"], b["world_to_camera"], atol=1e-6)


def test_an_unknown_views_key_is_listed(tmp_path):
    meshes(tmp_path / "m", ("ball",))
    m = tmp_path / "jobs.toml"
    m.write_text('[[jobs]]\nmeshes = ["m/*.obj"]\nstyle = "lines"\nviews = { randoms = 4 }\n')
    res = run(["batch", str(m), "-q"], cwd=tmp_path)
    assert res.exit_code == 2 and "random" in one_error_line(res)
