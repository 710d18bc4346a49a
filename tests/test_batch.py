"""`npr batch`: manifests, bad items, kill -9 and resume, shards, crashed workers, Dask.

Every test measures the outputs: which files exist, that they decode, what they
show, what the report and the records say, and modification times.
"""

from __future__ import annotations

import glob
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cliutil import run
from conftest import SMALL_ARGS, SMALL_PX, ball, brick, drawn_fraction, ring, write_mesh
from PIL import Image

from nprcli import batch

HERE = Path(__file__).resolve().parent     # batch_faults.py: render functions workers import
SMALL = f'[defaults]\nrender = {{ size = [{SMALL_PX}, {SMALL_PX}], ssaa = 1 }}\n'


def make_meshes(folder: Path, bad: bool = True) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    write_mesh(ball(2), folder / "ball.obj")
    write_mesh(brick(), folder / "brick.obj")
    (folder / "sub").mkdir(exist_ok=True)
    write_mesh(ring(), folder / "sub" / "ring.obj")
    if bad:
        (folder / "broken.obj").write_bytes(b"v 0 0 0\nthis is not a mesh\x00\x01\x02")
    return folder


def manifest(tmp: Path, body: str, name: str = "jobs.toml") -> Path:
    p = tmp / name
    p.write_text(body)
    return p


def images(folder: Path) -> list[Path]:
    return sorted(Path(p) for p in glob.glob(str(folder / "**" / "*.png"), recursive=True))


def drawn(path: Path) -> int:
    a = np.asarray(Image.open(path).convert("RGB")).astype(int)
    return int((a.min(axis=-1) < 240).sum())


def report(path: Path) -> dict:
    return json.loads(path.read_text())


# --------------------------------------------------------------------------- validation

BAD_MANIFESTS = [
    ('[[jbos]]\nmeshes = ["m/ball.obj"]\n', ["unknown key 'jbos'", "did you mean 'jobs'"]),
    ('[[jobs]]\nmehses = ["m/ball.obj"]\n', ["jobs[0].mehses", "did you mean 'meshes'"]),
    ('[[jobs]]\nmeshes = ["nothing/**/*.obj"]\n', ["matches no mesh files", "nothing/**/*.obj"]),
    ('[[jobs]]\nmeshes = ["m/nope.obj"]\n', ["mesh file not found", "m/nope.obj"]),
    ('[[jobs]]\nmeshes = ["m/ball.obj"]\noutput = "o/{meshh}.png"\n', ["{meshh}", "did you mean {mesh}"]),
    ('[[jobs]]\nmeshes = ["m/ball.obj"]\noutput = "o/{azimuth:03d}.png"\n', ["bad output template", "azimuth"]),
    ('[[jobs]]\nmeshes = ["m/ball.obj"]\noutput = "o/{mesh}"\n', ["image format"]),
    ('[[jobs]]\nmeshes = ["m/*.obj"]\nviews = { frames = 2 }\noutput = "o/{mesh}.png"\n', ["same file", "{frame}"]),
    ('[[jobs]]\nmeshes = ["m/ball.obj"]\nstyles = ["toonn"]\n', ["unknown style 'toonn'", "styles[0]"]),
    ('[defaults]\nparams = { bandz = 3 }\n[[jobs]]\nmeshes = ["m/ball.obj"]\nstyles = ["toon"]\n',
     ["params.bandz", "[defaults]", "bands"]),
    ('[[jobs]]\nmeshes = ["m/ball.obj"]\nrender = { ssaa = 9 }\n', ["render.ssaa", "[[jobs]] #1"]),
    ('[[jobs]]\nmeshes = ["m/ball.obj"]\nviews = { frames = 2, azimuths = [0] }\n', ["both frames and azimuths"]),
    ('[[jobs]]\nmeshes = ["m/ball.obj"]\nviews = { frame = 2 }\n', ["jobs[0].views.frame", "frames"]),
    ('[[jobs]]\nmeshes = ["m/ball.obj"\n', ["TOML"]),
    ('description = "nothing"\n', ["no [[jobs]]"]),
    ('[[jobs]]\nname = "a"\nmeshes = ["m/ball.obj"]\n[[jobs]]\nname = "a"\nmeshes = ["m/brick.obj"]\n',
     ["two jobs are named 'a'"]),
]


@pytest.mark.parametrize("body,needles", BAD_MANIFESTS)
def test_bad_manifest_is_one_line_exit_2_before_rendering(tmp_path, body, needles):
    make_meshes(tmp_path / "m")
    m = manifest(tmp_path, body)
    res = run(["batch", str(m), "-q"])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: "), res.output
    assert str(m) in lines[0], lines[0]
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert not (tmp_path / "o").exists() and not (tmp_path / "batch-report.json").exists()


def test_bad_command_lines(tmp_path):
    make_meshes(tmp_path / "m", bad=False)
    m = manifest(tmp_path, '[[jobs]]\nmeshes = ["m/ball.obj"]\n')
    for args, needle in [(["--shard", "4/3"], "--shard"), (["--shard", "x"], "--shard"),
                         (["--style", "toon"], "MESHES form"), (["--frames", "3"], "MESHES form")]:
        res = run(["batch", str(m), *args])
        assert res.exit_code == 2 and needle in res.output, (args, res.output)
    res = run(["batch", str(tmp_path / "m" / "ball.obj"), "--set", "params.nope=1", "--dry-run"])
    assert res.exit_code == 2 and "params.nope" in res.output
    res = run(["batch"])
    assert res.exit_code == 2 and "manifest" in res.output


# --------------------------------------------------------------------------- expansion


def test_plan_expands_globs_labels_views_and_templates(tmp_path):
    make_meshes(tmp_path / "m", bad=False)
    import trimesh

    (tmp_path / "m2").mkdir()
    write_mesh(trimesh.creation.box(), tmp_path / "m2" / "ball.obj")   # same stem as m/ball.obj
    preset = tmp_path / "looks" / "mine.toml"
    preset.parent.mkdir()
    preset.write_text('style = "toon"\n[params]\nbands = 4\n')
    m = manifest(tmp_path, SMALL + """
views = { elevation = 10 }

[[jobs]]
name = "rings"
meshes = ["m/**/*.obj", "m2/ball.obj", "m/ball.obj"]
styles = ["shaded", { name = "mine", preset = "looks/mine.toml", params = { min_shade = 0.3 } }]
views = { azimuths = [0, 90], elevation = [0, 30] }
output = "out/{job}/{mesh}-{style}-{frame}-{azimuth:.0f}-{elevation:.0f}.png"

[[jobs]]
meshes = "m/brick.obj"
style = "toon"
views = { frames = 3, start = 15 }
""")
    data, src, base = batch.load_manifest(m)
    plan = batch.make_plan(data, src, base)
    labels = {Path(it.mesh).relative_to(tmp_path).as_posix(): it.mesh_label for it in plan.items}
    assert labels == {"m/ball.obj": "m_ball", "m2/ball.obj": "m2_ball", "m/brick.obj": "brick",
                      "m/sub/ring.obj": "ring"}
    rings = [it for it in plan.items if it.job == "rings"]
    assert len(rings) == 4 * 2 * 4           # 4 meshes (deduplicated), 2 styles, 2x2 views
    one = [it for it in rings if it.mesh_label == "ring" and it.style_label == "mine"]
    assert [(it.frame, it.azimuth, it.elevation) for it in one] == [
        (0, 0.0, 0.0), (1, 90.0, 0.0), (2, 0.0, 30.0), (3, 90.0, 30.0)]
    assert Path(one[3].output) == tmp_path / "out" / "rings" / "ring-mine-3-90-30.png"
    spec = plan.specs[one[0].spec]
    assert spec.style == "toon" and spec.sets["params"]["min_shade"] == 0.3 and spec.presets == [str(preset)]
    job2 = [it for it in plan.items if it.job == "job2"]
    assert [(it.frame, it.azimuth, it.elevation) for it in job2] == [(0, 15.0, 10.0), (1, 135.0, 10.0),
                                                                      (2, 255.0, 10.0)]
    assert Path(job2[0].output) == tmp_path / "brick" / "toon" / "frame_0000.png"
    # items of one mesh are contiguous (one load per mesh), ids are the order
    order = [it.mesh for it in plan.items]
    assert [it.id for it in plan.items] == list(range(len(plan.items)))
    assert len([k for k, _ in itertools.groupby(order)]) == len(set(order))
    # the resolved configuration differs per style, and the shared [defaults] apply to both
    assert plan.specs[rings[0].spec].config_hash != spec.config_hash
    assert all(s.size == (32, 32) for s in plan.specs)


def test_shards_cover_every_item_exactly_once(tmp_path, engine):
    make_meshes(tmp_path / "m", bad=False)
    m = manifest(tmp_path, SMALL + '[[jobs]]\nmeshes = ["m/**/*.obj"]\nstyles = ["toon", "shaded"]\n'
                                   'views = { frames = 3 }\noutput = "o/{mesh}/{style}/{frame}.png"\n')
    data, src, base = batch.load_manifest(m)
    plan = batch.make_plan(data, src, base)
    total = len(plan.items)
    assert total == 3 * 2 * 3
    parts = [batch.select_shard(plan.items, k, 3) for k in (1, 2, 3)]
    ids = [it.id for p in parts for it in p]
    assert sorted(ids) == list(range(total)) and len(set(ids)) == total
    assert max(map(len, parts)) - min(map(len, parts)) <= 1
    # the partition is deterministic: a new plan of the same manifest gives the same shards
    again = batch.make_plan(*batch.load_manifest(m))
    assert [it.output for it in batch.select_shard(again.items, 2, 3)] == [it.output for it in parts[1]]
    # rendering the three shards writes every frame exactly once, each shard its own report
    seen = []
    for k in (1, 2, 3):
        res = run(["batch", str(m), "--shard", f"{k}/3", "-j", "0", "-q"])
        assert res.exit_code == 0, res.output
        rep = report(tmp_path / f"batch-report.shard-{k}-of-3.json")
        assert rep["shard"] == f"{k}/3" and rep["failed"] == 0
        seen += [r["output"] for r in rep["results"] if r["status"] == "rendered"]
    assert len(seen) == total and len(set(seen)) == total
    assert len(images(tmp_path / "o")) == total
    # shards in a dry run list the same partition
    res = run(["batch", str(m), "--shard", "2/3", "--dry-run", "--json"])
    listed = [r["output"] for r in json.loads(res.stdout)["items"]]
    assert listed == [it.output for it in parts[1]]


# --------------------------------------------------------------------------- rendering


def test_good_items_render_and_the_bad_mesh_is_reported(tmp_path, engine):
    make_meshes(tmp_path / "m")
    m = manifest(tmp_path, SMALL + '[[jobs]]\nmeshes = ["m/**/*.obj"]\nstyles = ["toon", "shaded"]\n'
                                   'views = { azimuths = [0, 90] }\noutput = "out/{mesh}/{style}/f{frame}.png"\n')
    res = run(["batch", str(m), "--workers", "2", "-q"])
    assert res.exit_code == 1, res.output
    assert "4 failed" in res.stderr and "12 rendered" in res.stderr
    rep = report(tmp_path / "batch-report.json")
    assert (rep["items"], rep["rendered"], rep["failed"], rep["skipped"]) == (16, 12, 4, 0)
    assert {f["mesh"] for f in rep["failures"]} == {"m/broken.obj"}
    assert all("broken.obj" in f["error"] for f in rep["failures"])
    assert {(f["style"], f["frame"]) for f in rep["failures"]} == {(s, k) for s in ("toon", "shaded") for k in (0, 1)}
    files = images(tmp_path / "out")
    assert len(files) == 12 and not (tmp_path / "out" / "broken").exists()
    for f in files:
        assert Image.open(f).size == (32, 32) and drawn(f) > 40, f
        rec = json.loads(Path(str(f) + ".json").read_text())["batch"]
        assert rec["file"] == f.name and len(rec["config_sha256"]) == 64
    ring, brick = tmp_path / "out" / "ring", tmp_path / "out" / "brick"
    b0, b1 = (np.asarray(Image.open(brick / "toon" / f"f{k}.png")) for k in (0, 1))
    assert not np.array_equal(b0, b1)                                   # the views differ (the ring lies flat)
    a0 = np.asarray(Image.open(ring / "toon" / "f0.png"))
    assert not np.array_equal(a0, np.asarray(Image.open(ring / "shaded" / "f0.png")))  # the styles differ
    # a batch frame is the same image as rendering that view directly
    from nprcli.renderer import Renderer

    r = Renderer(str(tmp_path / "m" / "sub" / "ring.obj"), "toon", options={"size": (32, 32), "ssaa": 1})
    direct = r.render(azimuth=90).convert("RGBA")
    assert np.array_equal(np.asarray(direct), np.asarray(Image.open(ring / "toon" / "f1.png").convert("RGBA")))


def test_shortcut_form_matches_turntable_frames(tmp_path, engine):
    make_meshes(tmp_path / "m", bad=False)
    out = tmp_path / "o"
    res = run(["batch", str(tmp_path / "m" / "ball.obj"), str(tmp_path / "m" / "sub" / "ring.obj"),
               "--style", "toon,shaded", "--frames", "3", *SMALL_ARGS, "-o", str(out),
               "-j", "0", "-q"])
    assert res.exit_code == 0, res.output
    names = sorted(p.relative_to(out).as_posix() for p in images(out))
    assert names == sorted(f"{m}/{s}/frame_{k:04d}.png" for m in ("ball", "ring") for s in ("toon", "shaded")
                           for k in range(3))
    tt = tmp_path / "tt"
    assert run(["turntable", str(tmp_path / "m" / "sub" / "ring.obj"), "--frames", "3", "--style", "shaded",
                *SMALL_ARGS, "-o", str(tt), "-q"]).exit_code == 0
    for k in range(3):
        assert drawn_fraction(tt / f"frame_{k:04d}.png") > 0.03
        assert np.array_equal(np.asarray(Image.open(tt / f"frame_{k:04d}.png")),
                              np.asarray(Image.open(out / "ring" / "shaded" / f"frame_{k:04d}.png")))
    # a worker process renders frames in flight across a change of style, with the next
    # mesh loading meanwhile: the same pixels, each frame under its own style's record
    out1 = tmp_path / "o1"
    res = run(["batch", str(tmp_path / "m" / "ball.obj"), str(tmp_path / "m" / "sub" / "ring.obj"),
               "--style", "toon,shaded", "--frames", "3", *SMALL_ARGS, "-o", str(out1),
               "-j", "1", "-q"])
    assert res.exit_code == 0, res.output
    for name in names:
        assert drawn_fraction(out / name) > 0.03, name
        assert np.array_equal(np.asarray(Image.open(out / name)), np.asarray(Image.open(out1 / name))), name
        rec = json.loads(Path(str(out1 / name) + ".json").read_text())
        assert rec["style"] == name.split("/")[1] and rec["file"] == name.split("/")[2]


def _records_complete(folder: Path) -> dict[Path, int]:
    """Frames whose image and record are both there: path -> mtime_ns."""
    out = {}
    for f in images(folder):
        if Path(str(f) + ".json").exists():
            out[f] = f.stat().st_mtime_ns
    return out


@pytest.mark.slow
def test_killed_batch_resumes_without_redoing_finished_frames(tmp_path, engine):
    make_meshes(tmp_path / "m", bad=False)
    m = manifest(tmp_path, SMALL + '[[jobs]]\nmeshes = ["m/**/*.obj"]\nstyles = ["toon", "shaded"]\n'
                                   'views = { frames = 4 }\n')
    total = 3 * 2 * 4
    env = dict(os.environ, NPR_BATCH_RENDER="batch_faults:slow_render", NPR_TEST_RENDER_DELAY="0.12",
               PYTHONPATH=os.pathsep.join([str(HERE), *filter(None, [os.environ.get("PYTHONPATH")])]))
    proc = subprocess.Popen([sys.executable, "-m", "nprcli", "batch", str(m), "-j", "2", "-q"], cwd=tmp_path,
                            env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    try:
        while len(_records_complete(tmp_path)) < 5:
            assert proc.poll() is None, "the batch ended before it could be killed"
            assert time.time() < deadline
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)     # parent and workers, mid-flight
        proc.wait()
    time.sleep(0.2)
    finished = _records_complete(tmp_path)
    assert 5 <= len(finished) < total
    # what a kill can leave: a temp file; and a frame corrupted behind npr's back
    victim = sorted(finished)[0]
    (victim.parent / f".{victim.name}.zz9k.part").write_bytes(b"half")
    victim.write_bytes(victim.read_bytes()[:40])
    kept = {f: t for f, t in finished.items() if f != victim}
    res = run(["batch", str(m), "--resume", "-j", "2", "-q"])
    assert res.exit_code == 0, res.output
    rep = report(tmp_path / "batch-report.json")
    assert rep["skipped"] == len(kept) and rep["rendered"] == total - len(kept) and rep["failed"] == 0
    files = images(tmp_path)
    assert len(files) == total
    for f in files:
        with Image.open(f) as im:
            im.load()
            assert im.size == (32, 32)
    for f, t in kept.items():
        assert f.stat().st_mtime_ns == t, f"{f} was rendered again"
    assert victim.stat().st_mtime_ns != finished[victim] and drawn(victim) > 40
    assert not glob.glob(str(tmp_path / "**" / ".*.part"), recursive=True)
    # everything done: a second resume renders nothing
    res = run(["batch", str(m), "--resume", "-j", "0", "-q"])
    assert res.exit_code == 0 and report(tmp_path / "batch-report.json")["rendered"] == 0


def test_resume_redoes_only_what_changed(tmp_path, engine):
    make_meshes(tmp_path / "m", bad=False)
    m = manifest(tmp_path, SMALL + '[[jobs]]\nmeshes = ["m/ball.obj", "m/brick.obj"]\n'
                                   'styles = ["toon", "shaded"]\nviews = { frames = 2 }\n')
    assert run(["batch", str(m), "-j", "0", "-q"]).exit_code == 0
    before = {f: f.stat().st_mtime_ns for f in images(tmp_path)}
    assert len(before) == 8

    def rendered(*args):
        res = run(["batch", str(m), "--resume", "-j", "0", "-q", *args])
        assert res.exit_code == 0, res.output
        rep = report(tmp_path / "batch-report.json")
        return sorted(r["output"] for r in rep["results"] if r["status"] == "rendered")

    assert rendered() == []
    # a parameter only toon has: only the toon frames change
    assert rendered("--set", "params.bands=4") == sorted(f"{mm}/toon/frame_{k:04d}.png" for mm in ("ball", "brick")
                                                         for k in range(2))
    # a touched but identical mesh is still done; an edited one is redone
    brick = tmp_path / "m" / "brick.obj"
    os.utime(brick, ns=(time.time_ns(), time.time_ns() + 10**9))
    assert rendered("--set", "params.bands=4") == []
    brick.write_text(brick.read_text() + "\n# edited\n")
    assert rendered("--set", "params.bands=4") == sorted(f"brick/{s}/frame_{k:04d}.png" for s in ("toon", "shaded")
                                                         for k in range(2))
    # records can live in hidden files when sidecars are off
    assert rendered("--set", "output.sidecar=false", "--set", "params.bands=4") == sorted(
        f"{mm}/{s}/frame_{k:04d}.png" for mm in ("ball", "brick") for s in ("toon", "shaded") for k in range(2))
    assert (tmp_path / "ball" / "toon" / ".frame_0000.png.npr.json").exists()
    assert rendered("--set", "output.sidecar=false", "--set", "params.bands=4") == []


@pytest.mark.slow
def test_crashed_worker_is_replaced_and_its_task_retried(tmp_path, engine, monkeypatch):
    make_meshes(tmp_path / "m", bad=False)
    m = manifest(tmp_path, SMALL + '[[jobs]]\nmeshes = ["m/**/*.obj"]\nstyles = ["toon"]\nviews = { frames = 2 }\n')
    marker = tmp_path / "crashed-once"
    monkeypatch.setenv("NPR_BATCH_RENDER", "batch_faults:crash_render")   # tests/batch_faults.py
    monkeypatch.setenv("NPR_TEST_CRASH", "brick")
    monkeypatch.setenv("NPR_TEST_CRASH_ONCE", str(marker))
    res = run(["batch", str(m), "-j", "2", "-q"])
    assert res.exit_code == 0, res.output
    assert marker.exists()                                  # the worker did die once
    rep = report(tmp_path / "batch-report.json")
    assert rep["worker_crashes"] >= 1 and rep["rendered"] == 6 and rep["failed"] == 0
    assert all(drawn(tmp_path / mm / "toon" / f"frame_{k:04d}.png") > 40 for mm in ("ball", "brick", "ring")
               for k in range(2))
    # a mesh that kills its worker every time: retried once, then recorded; the rest completes
    monkeypatch.delenv("NPR_TEST_CRASH_ONCE")
    res = run(["batch", str(m), "-j", "2", "-q"])
    assert res.exit_code == 1
    rep = report(tmp_path / "batch-report.json")
    assert rep["rendered"] == 4 and rep["failed"] == 2
    assert {f["mesh"] for f in rep["failures"]} == {"m/brick.obj"}
    assert all("crashed" in f["error"] and "retry" in f["error"] for f in rep["failures"])


def test_worker_messages_pickle_and_one_dispatcher_routes_them():
    import pickle

    from nprcli.batch import protocol as p
    from nprcli.errors import BackendError

    msgs = [p.Ready(7), p.FrameDone(1, 3, {"render": 0.5, "encode": 0.1}), p.ItemFailed(1, 4, "boom"), p.TaskDone(1)]
    assert [pickle.loads(pickle.dumps(m)) for m in msgs] == msgs      # they cross process boundaries

    class Hooks(p.WorkerHooks):
        def __init__(self):
            self.events = []

        def started(self, pid):
            self.events.append(("started", pid))

        def answered(self, item_id):
            self.events.append(("answered", item_id))

        def task_done(self, task_id):
            self.events.append(("task_done", task_id))

    results, hooks = [], Hooks()
    dispatch = p.Dispatcher(lambda *r: results.append(r))
    for m in msgs:
        dispatch(m, hooks)
    assert results == [(3, "rendered", {"render": 0.5, "encode": 0.1}), (4, "failed", "boom")]
    assert hooks.events == [("started", 7), ("answered", 3), ("answered", 4), ("task_done", 1)]
    fatal = pickle.loads(pickle.dumps(p.WorkerFatal.of(BackendError("no EGL display", "worker 0", "see npr doctor"))))
    with pytest.raises(BackendError) as e:
        dispatch(fatal)
    assert e.value.line() == "no EGL display, in worker 0 (see npr doctor)"
    with pytest.raises(TypeError):
        dispatch(("done", 1, 3, {}))                                   # a bare tuple is not a message
    assert len(results) == 2


def test_a_render_function_that_cannot_be_loaded_is_one_line_exit_2(tmp_path, monkeypatch):
    make_meshes(tmp_path / "m", bad=False)
    monkeypatch.setenv("NPR_BATCH_RENDER", "batch_faults:no_such_function")
    res = run(["batch", str(tmp_path / "m" / "ball.obj"), "-o", str(tmp_path / "o"), "-j", "2"])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: cannot load the render function "
                                                   "'batch_faults:no_such_function'"), res.output
    assert "NPR_BATCH_RENDER" in lines[0]
    assert not (tmp_path / "o").exists()                    # nothing rendered, no report


@pytest.mark.slow
def test_dask_cluster_renders_the_same_images_as_local_workers(tmp_path, engine):
    distributed = pytest.importorskip("distributed")
    make_meshes(tmp_path / "m")
    m = manifest(tmp_path, SMALL + '[[jobs]]\nmeshes = ["m/**/*.obj"]\nstyles = ["toon", "shaded"]\n'
                                   'views = { frames = 2 }\n')
    assert run(["batch", str(m), "-j", "0", "-q", "-o", str(tmp_path / "local")]).exit_code == 1
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        res = run(["batch", str(m), "--scheduler", cluster.scheduler_address, "-q", "-o", str(tmp_path / "dask")])
    assert res.exit_code == 1, res.output
    rep = report(tmp_path / "dask" / "batch-report.json")
    assert rep["scheduler"] == cluster.scheduler_address
    assert rep["rendered"] == 12 and rep["failed"] == 4
    assert {f["mesh"] for f in rep["failures"]} == {"m/broken.obj"}
    local = [p.relative_to(tmp_path / "local") for p in images(tmp_path / "local")]
    remote = [p.relative_to(tmp_path / "dask") for p in images(tmp_path / "dask")]
    assert local == remote and len(local) == 12
    for p in local:
        assert drawn_fraction(tmp_path / "local" / p) > 0.03, p
        assert np.array_equal(np.asarray(Image.open(tmp_path / "local" / p)),
                              np.asarray(Image.open(tmp_path / "dask" / p))), p


def test_a_task_is_answered_after_its_last_frame_is_written_while_the_next_renders(tmp_path, engine, monkeypatch):
    """A worker starts rendering its next task as soon as the frames of this one are
    submitted; the task's ``TaskDone`` follows its last written frame."""
    import threading

    from nprcli import output
    from nprcli.batch.plan import make_plan, make_tasks
    from nprcli.batch.protocol import FrameDone, TaskDone
    from nprcli.batch.worker import RenderState
    from nprcli.config import tomllib  # tomli before Python 3.11

    make_meshes(tmp_path / "m", bad=False)
    m = manifest(tmp_path, SMALL + '[[jobs]]\nmeshes = ["m/ball.obj", "m/brick.obj"]\nstyles = ["toon"]\n'
                 'views = { frames = 3 }\n')
    plan = make_plan(tomllib.loads(m.read_text()), str(m), tmp_path)
    tasks = make_tasks(plan.items, 1)
    assert len(tasks) == 2 and tasks[0].mesh != tasks[1].mesh
    gate = threading.Event()
    real = output.image_bytes
    monkeypatch.setattr(output, "image_bytes", lambda *a, **k: gate.wait(30) and real(*a, **k))
    events, lock = [], threading.Lock()

    def emit(msg):
        with lock:
            events.append(msg)

    state = RenderState(encode_threads=4)          # room for all six frames in the writer
    try:
        state.run(tasks[0].payload(plan), emit, done=lambda: emit(TaskDone(tasks[0].id)))
        assert events == []                    # every frame of task 0 waits to be encoded ...
        state.run(tasks[1].payload(plan), emit, done=lambda: emit(TaskDone(tasks[1].id)))  # ... and task 1 ran
        gate.set()
    finally:
        gate.set()
        state.close()
    for t in tasks:
        mine = [i for i, e in enumerate(events) if getattr(e, "task", None) == t.id]
        done = [i for i in mine if isinstance(events[i], TaskDone)]
        frames = [i for i in mine if isinstance(events[i], FrameDone)]
        assert len(done) == 1 and len(frames) == len(t.items) and max(frames) < done[0]
    assert all(drawn(Path(it.output)) > 40 for it in plan.items)


def test_the_next_tasks_mesh_and_its_turn_framing_are_prepared_beforehand(tmp_path, engine, monkeypatch):
    """``prefetch`` loads the next task's mesh, its analysis and the framing of the whole
    turn at each of its elevations on a thread: its task then fits no camera, and draws
    what a worker without the prefetch draws."""
    from nprcli import camera
    from nprcli.batch.plan import make_plan, make_tasks
    from nprcli.batch.worker import RenderState
    from nprcli.config import tomllib  # tomli before Python 3.11
    from nprcli.mesh import cache as mesh_cache

    make_meshes(tmp_path / "m", bad=False)
    m = manifest(tmp_path, SMALL + '[[jobs]]\nmeshes = ["m/ball.obj", "m/brick.obj"]\nstyles = ["toon"]\n'
                 'views = { azimuths = [0, 120], elevation = [0, 35] }\n')
    plan = make_plan(tomllib.loads(m.read_text()), str(m), tmp_path)
    task = make_tasks(plan.items, 1)[1]
    assert len({it.elevation for it in task.items}) == 2

    def render(state):
        state.run(task.payload(plan), lambda msg: None)
        return [np.asarray(Image.open(it.output)) for it in task.items]

    plain = RenderState()
    try:
        want = render(plain)
    finally:
        plain.close()
    mesh_cache.forget()                          # the mesh (and its framings) afresh
    state = RenderState()
    try:
        state.prefetch(task.payload(plan))
        state._wait_prefetch(task.mesh)
        monkeypatch.setattr(camera, "fit_camera", lambda *a, **k: pytest.fail("fitted during the task"))
        got = render(state)
    finally:
        state.close()
    assert all(np.array_equal(a, b) for a, b in zip(want, got)) and len(got) == 4
    assert all(drawn_fraction(a) > 0.03 for a in want)


@pytest.mark.slow
def test_workers_start_before_the_plan_and_none_outlive_the_command(tmp_path, engine, monkeypatch):
    """``npr batch`` starts its worker processes before it plans the batch (they wait for
    their slot); the pool takes those and starts no others, and a batch that fails to plan
    (or needs fewer) ends them with the command."""
    import multiprocessing

    from nprcli.batch import pool

    started = []
    real = pool._start_process
    monkeypatch.setattr(pool, "_start_process", lambda: started.append(1) or real())
    make_meshes(tmp_path / "m", bad=False)
    m = manifest(tmp_path, SMALL + '[[jobs]]\nmeshes = ["m/ball.obj", "m/brick.obj"]\nstyles = ["toon"]\n'
                                   'views = { frames = 2 }\noutput = "out/{mesh}/f{frame}.png"\n')
    res = run(["batch", str(m), "--workers", "2", "-q"])
    assert res.exit_code == 0, res.output
    assert len(started) == 2 and pool._WARM == []
    assert len(images(tmp_path / "out")) == 4 and all(drawn(f) > 40 for f in images(tmp_path / "out"))
    bad = manifest(tmp_path, SMALL + '[[jobs]]\nmeshes = ["m/none.obj"]\nstyles = ["toon"]\n', "bad.toml")
    res = run(["batch", str(bad), "--workers", "3", "-q"])
    assert res.exit_code == 2 and len(started) == 5
    assert pool._WARM == [] and not [p for p in multiprocessing.active_children() if p.name == "npr-batch-worker"]


@pytest.mark.slow
def test_meshes_are_analysed_ahead_in_a_pool_and_draw_the_same(tmp_path, engine, monkeypatch):
    """With cores to spare, the meshes after the first are loaded and analysed (hatch
    fields included) in a process pool ahead of the render worker, which then reads the
    results from the cache folder; the frames are those of a batch without the pool."""
    from nprcli.batch.analysis import procs_for

    assert procs_for(16, 2, 11) == 9 and procs_for(2, 1, 40) == 1 and procs_for(2, 2, 40) == 0
    assert procs_for(16, 2, 2) == 0          # the workers take the first meshes themselves
    make_meshes(tmp_path / "m", bad=False)
    import trimesh

    write_mesh(trimesh.creation.capsule(height=1.0, radius=0.4), tmp_path / "m" / "pill.obj")
    body = SMALL + ('[[jobs]]\nmeshes = ["m/**/*.obj"]\nstyles = ["hatching"]\n'
                    'views = { azimuths = [30] }\noutput = "{out}/{mesh}/{style}/f{frame}.png"\n')
    frames = {}
    for procs in ("1", "0"):
        monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path / f"cache{procs}"))     # cold each time
        monkeypatch.setenv("NPR_ANALYSIS_PROCS", procs)
        m = manifest(tmp_path, body.replace("{out}", f"out{procs}"), name=f"jobs{procs}.toml")
        res = run(["batch", str(m), "--workers", "1", "-q", "--report", str(tmp_path / f"r{procs}.json")])
        assert res.exit_code == 0, res.output
        rep = report(tmp_path / f"r{procs}.json")
        assert rep["rendered"] == 4
        ahead = rep["meshes_analysed_ahead"]     # how many of the 3 depends on the timing
        assert (1 <= ahead <= 3) if procs == "1" else ahead == 0, ahead
        frames[procs] = {p.relative_to(tmp_path / f"out{procs}"): np.asarray(Image.open(p))
                         for p in images(tmp_path / f"out{procs}")}
    assert frames["1"].keys() == frames["0"].keys() and len(frames["1"]) == 4
    for k, a in frames["1"].items():
        assert np.array_equal(a, frames["0"][k]) and drawn_fraction(a) > 0.03, k
