"""What npr reads, and what --resume trusts: every input hashed, textures never dropped in
silence, batch inputs checked (globs, shards, schedulers), trusted files kept in bounds.

Temporary folders, procedural meshes and images; Dask on 127.0.0.1 only.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from cliutil import one_error_line, run
from conftest import TINY, ball, quad_obj, write_mesh
from PIL import Image

HERE = Path(__file__).resolve().parent
FRONT = ["--azimuth", "0", "--elevation", "0", "--set", "light.direction=[0, 0, 1]", "--set", "light.ambient=1.0"]


def solid(path: Path, rgb, size=(4, 4)) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.new("RGB", size, tuple(rgb)).save(path)
    return path


def centre(path: Path) -> np.ndarray:
    a = np.asarray(Image.open(path).convert("RGB")).astype(int)
    h, w = a.shape[:2]
    return a[h // 2, w // 2]


def close(path: Path, rgb, tol: int = 16) -> bool:
    """The centre pixel of ``path`` is ``rgb`` within ``tol`` per channel."""
    return bool(np.all(np.abs(centre(path) - np.asarray(rgb)) <= tol))


def report(root: Path) -> dict:
    return json.loads((root / "batch-report.json").read_text())


def rendered(root: Path) -> list[str]:
    return sorted(r["output"] for r in report(root)["results"] if r["status"] == "rendered")


# --------------------------------------------------------------------------- resume trusts only what is true


def test_resume_rerenders_when_the_image_is_not_the_one_its_record_describes(tmp_path, engine):
    import trimesh

    (tmp_path / "m").mkdir()
    write_mesh(trimesh.creation.box(extents=(1.0, 0.5, 0.3)), tmp_path / "m" / "brick.obj")
    root = tmp_path / "out"
    args = ["batch", str(tmp_path / "m" / "brick.obj"), "--style", "toon", "--frames", "3", *TINY, "-o", str(root),
            "-j", "0", "-q"]
    assert run(args).exit_code == 0
    f = [root / "brick" / "toon" / f"frame_{k:04d}.png" for k in range(3)]
    a, b = f[0].read_bytes(), f[1].read_bytes()
    assert a != b
    f[0].write_bytes(b)               # valid images of the right size, each with the other's record
    f[1].write_bytes(a)
    kept = f[2].stat().st_mtime_ns
    res = run([*args, "--resume"])
    assert res.exit_code == 0, res.output
    assert rendered(root) == ["brick/toon/frame_0000.png", "brick/toon/frame_0001.png"]
    assert (f[0].read_bytes(), f[1].read_bytes()) == (a, b) and f[2].stat().st_mtime_ns == kept
    for p in f:
        assert json.loads(Path(str(p) + ".json").read_text())["batch"]["image_sha256"] == \
            __import__("hashlib").sha256(p.read_bytes()).hexdigest()


STYLE_TOML = '''description = "Flat colour from an included function."
[[passes]]
shader = "flat.glsl"
inputs = ["gbuffer.normal"]
'''
FLAT = '''#include "common.glsl"
#include "tint.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;
out vec4 o_color;
void main() {
    float c = fetch(gbuffer_normal, pixel()).w;
    o_color = c > 0.0 ? vec4(tint(), 1.0) : vec4(0.0);
}
#endif
'''


def test_resume_rerenders_when_a_texture_screen_or_style_file_changes(tmp_path, engine):
    quad_obj(tmp_path / "m", "quad", texture="skin.png")
    solid(tmp_path / "m" / "skin.png", (255, 0, 0))
    quad_obj(tmp_path / "m", "plain")
    solid(tmp_path / "tex.png", (0, 255, 0))
    style = tmp_path / "styles" / "flat"
    style.mkdir(parents=True)
    (style / "style.toml").write_text(STYLE_TOML)
    (style / "flat.glsl").write_text(FLAT)
    (style / "tint.glsl").write_text("vec3 tint() { return vec3(1.0, 0.0, 1.0); }\n")
    manifest = tmp_path / "jobs.toml"
    manifest.write_text('''[defaults]
render = { size = [16, 16], ssaa = 1 }
camera = { azimuth = 0.0, elevation = 0.0 }
light = { direction = [0, 0, 1], ambient = 1.0 }
[[jobs]]
name = "mtl"
meshes = ["m/quad.obj"]
styles = ["shaded"]
[[jobs]]
name = "tex"
meshes = ["m/plain.obj"]
styles = [{ name = "t", style = "shaded", render = { texture = "tex.png" } }]
[[jobs]]
name = "scr"
meshes = ["m/plain.obj"]
styles = [{ name = "d", style = "dither", params = { screen = "scr.png" }, light = { ambient = 0.0, intensity = 0.5 } }]
[[jobs]]
name = "own"
meshes = ["m/plain.obj"]
styles = ["flat"]
output = "own/{mesh}.png"
''')
    Image.fromarray(np.random.default_rng(1).integers(0, 256, (8, 8), dtype=np.uint8)).save(tmp_path / "scr.png")
    args = ["batch", str(manifest), "--style-path", str(tmp_path / "styles"), "-j", "0", "-q"]
    assert run(args).exit_code == 0
    resume = [*args, "--resume"]
    assert run(resume).exit_code == 0 and rendered(tmp_path) == []
    assert close(tmp_path / "quad" / "shaded" / "frame_0000.png", [255, 0, 0])
    assert close(tmp_path / "plain" / "t" / "frame_0000.png", [0, 255, 0])
    assert close(tmp_path / "own" / "plain.png", [255, 0, 255])
    dither = (tmp_path / "plain" / "d" / "frame_0000.png").read_bytes()
    # each changed input re-renders exactly its frames, with the new contents
    solid(tmp_path / "m" / "skin.png", (0, 0, 255))                              # an MTL texture
    assert run(resume).exit_code == 0 and rendered(tmp_path) == ["quad/shaded/frame_0000.png"]
    assert close(tmp_path / "quad" / "shaded" / "frame_0000.png", [0, 0, 255])
    solid(tmp_path / "tex.png", (255, 255, 0))                                  # render.texture
    assert run(resume).exit_code == 0 and rendered(tmp_path) == ["plain/t/frame_0000.png"]
    assert close(tmp_path / "plain" / "t" / "frame_0000.png", [255, 255, 0])
    Image.fromarray(np.random.default_rng(2).integers(0, 256, (8, 8), dtype=np.uint8)).save(tmp_path / "scr.png")
    assert run(resume).exit_code == 0 and rendered(tmp_path) == ["plain/d/frame_0000.png"]   # an image screen
    assert (tmp_path / "plain" / "d" / "frame_0000.png").read_bytes() != dither
    (style / "tint.glsl").write_text("vec3 tint() { return vec3(0.0, 1.0, 1.0); }\n")         # an include
    assert run(resume).exit_code == 0 and rendered(tmp_path) == ["own/plain.png"]
    assert close(tmp_path / "own" / "plain.png", [0, 255, 255])
    (style / "style.toml").write_text(STYLE_TOML + "# edited\n")                                # the TOML
    assert run(resume).exit_code == 0 and rendered(tmp_path) == ["own/plain.png"]
    assert run(resume).exit_code == 0 and rendered(tmp_path) == []


# --------------------------------------------------------------------------- textures


def test_texture_problems_are_named_and_a_pbr_texture_without_factor_is_drawn(tmp_path, engine):
    import trimesh

    from nprcli.renderer import gl_size_limit

    # an MTL naming a missing image: a one-line warning naming it, recorded in the sidecar and the report
    quad = quad_obj(tmp_path / "m", "quad", texture="gone.png")
    res = run(["render", str(quad), "--style", "shaded", *TINY, "-o", str(tmp_path / "a.png")])
    assert res.exit_code == 0, res.output
    warn = [ln for ln in res.output.splitlines() if ln.startswith("Warning: ")]
    assert len(warn) == 1 and "gone.png" in warn[0] and "not found" in warn[0] and "quad.mtl" in warn[0]
    assert json.loads((tmp_path / "a.png.json").read_text())["warnings"] == [warn[0][len("Warning: "):]]
    res = run(["batch", str(quad), "--style", "shaded", *TINY, "-o", str(tmp_path / "b"), "-j", "0"])
    assert res.exit_code == 0 and "1 with warnings" in res.output
    assert "gone.png" in report(tmp_path / "b")["results"][0]["warnings"][0]
    # an MTL texture wider than the GL allows: downscaled with a warning, drawn in its colour (not black)
    limit = gl_size_limit()
    wide = quad_obj(tmp_path / "w", "wide", texture="wide.png")
    solid(tmp_path / "w" / "wide.png", (255, 0, 0), size=(limit + 16, 2))
    res = run(["render", str(wide), "--style", "shaded", *TINY, *FRONT, "-o", str(tmp_path / "w.png")])
    assert res.exit_code == 0, res.output
    assert f"is {limit + 16}x2, larger than this OpenGL allows ({limit}); downscaled" in res.output
    assert close(tmp_path / "w.png", [255, 0, 0])
    # a glTF base-colour texture without the (optional) baseColorFactor
    box = trimesh.creation.box()
    uv = np.random.default_rng(0).random((len(box.vertices), 2))
    box.visual = trimesh.visual.TextureVisuals(uv=uv, material=trimesh.visual.material.PBRMaterial(
        baseColorTexture=Image.new("RGB", (4, 4), (0, 0, 255))))
    write_mesh(box, tmp_path / "box.glb")
    res = run(["render", str(tmp_path / "box.glb"), "--style", "shaded", *TINY, *FRONT, "-o", str(tmp_path / "g.png")])
    assert res.exit_code == 0 and "Warning" not in res.output
    assert close(tmp_path / "g.png", [0, 0, 255])


def test_preset_paths_are_relative_to_the_preset_folder(tmp_path, engine):
    quad = quad_obj(tmp_path / "m", "quad")
    looks = tmp_path / "looks"
    solid(looks / "skin.png", (0, 255, 0))
    (looks / "green.toml").write_text('style = "shaded"\n[render]\ntexture = "skin.png"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    res = run(["render", str(quad), "--preset", str(looks / "green.toml"), *TINY, *FRONT, "-o", "x.png", "-q"],
              cwd=elsewhere)
    assert res.exit_code == 0, res.output
    assert close(elsewhere / "x.png", [0, 255, 0])
    meta = json.loads((elsewhere / "x.png.json").read_text())
    assert meta["config"]["render"]["texture"] == str(looks / "skin.png")


# --------------------------------------------------------------------------- batch inputs


def test_mesh_globs_survive_symlink_loops_and_count_a_file_once(tmp_path):
    from nprcli import batch

    m = tmp_path / "models"
    (m / "deep").mkdir(parents=True)
    write_mesh(ball(1), m / "ball.obj")
    (m / "loop").symlink_to("..")                 # models/loop -> the folder above models
    (m / "deep" / "back").symlink_to("../..")     # a second loop
    (m / "deep" / "alias.obj").symlink_to("../ball.obj")
    data = batch.shortcut_manifest(["models/**/*.obj"], ["toon"], None)
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as ex:      # a glob that follows the loops would not come back
        plan = ex.submit(batch.make_plan, data, "the command line", tmp_path, tmp_path / "out").result(timeout=60)
    assert [Path(it.mesh).relative_to(tmp_path).as_posix() for it in plan.items] == ["models/ball.obj"]


@pytest.mark.parametrize("value", ["", " "])
def test_an_empty_shard_is_an_error(tmp_path, value):
    quad = quad_obj(tmp_path / "m")
    res = run(["batch", str(quad), "--style", "toon", "--shard", value, "-o", str(tmp_path / "out")])
    assert res.exit_code == 2 and "--shard is empty" in one_error_line(res) and "K/N" in res.output
    assert not (tmp_path / "out").exists()


def _server(handler):
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)

    def loop():
        while True:
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            handler(conn)

    threading.Thread(target=loop, daemon=True).start()
    return srv, f"tcp://127.0.0.1:{srv.getsockname()[1]}"


def test_the_scheduler_argument_is_checked_before_anything_is_sent(tmp_path):
    pytest.importorskip("distributed")
    quad = quad_obj(tmp_path / "m")
    base = ["batch", str(quad), "--style", "toon", "-o", str(tmp_path / "out"), "-q"]
    ssh, ssh_addr = _server(lambda c: (c.sendall(b"SSH-2.0-OpenSSH_9.6\r\n"), time.sleep(0.5), c.close()))
    silent, silent_addr = _server(lambda c: threading.Timer(3.0, c.close).start())
    try:
        for scheduler, needle in [("http://127.0.0.1:80", "is not a Dask scheduler address"),
                                  ("127.0.0.1", "is not a Dask scheduler address"),
                                  (str(tmp_path / "nothing.json"), "did not appear within 0.5 s"),
                                  (ssh_addr, "is not a Dask scheduler (it answers with another protocol)"),
                                  (silent_addr, "does not answer like a Dask scheduler")]:
            res = run([*base, "--scheduler", scheduler, "--scheduler-timeout", "0.5"])
            assert res.exit_code == 2, (scheduler, res.output)
            err = one_error_line(res)
            assert needle in err and "--scheduler" in err, (scheduler, err)
        assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("*.png"))
    finally:
        ssh.close()
        silent.close()


def _images(folder: Path) -> dict[str, int]:
    return {p.relative_to(folder).as_posix(): p.stat().st_mtime_ns for p in folder.rglob("*.png")}


@pytest.mark.slow
def test_ctrl_c_on_a_dask_batch_stops_the_tasks_on_the_workers(tmp_path, monkeypatch, engine):
    distributed = pytest.importorskip("distributed")
    n_frames = 400

    (tmp_path / "m").mkdir()
    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    root = tmp_path / "out"
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE), *filter(None, [os.environ.get("PYTHONPATH")])]))
    monkeypatch.setenv("NPR_TEST_RENDER_DELAY", "0.15")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        env = dict(os.environ, NPR_BATCH_RENDER="batch_faults:slow_render")
        # 400 frames of at least 0.15 s: a minute of work, so the batch cannot end before
        # the signal however loaded the machine is; the signal goes once the worker has
        # written its first frame (it is rendering), not after some count of frames
        proc = subprocess.Popen([sys.executable, "-m", "nprcli", "batch", str(tmp_path / "m" / "ball.obj"),
                                 "--style", "toon", "--frames", str(n_frames), *TINY, "-o", str(root), "-q",
                                 "--scheduler", cluster.scheduler_address], env=env, cwd=tmp_path,
                                # Ctrl-C's default action in the batch, whatever this process
                                # inherited: a suite started in the background by a
                                # non-interactive shell runs with SIGINT ignored, and so would
                                # the batch (it would render all 400 frames)
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            deadline = time.time() + 120
            while not _images(root):
                assert proc.poll() is None, "the batch ended before it was interrupted"
                assert time.time() < deadline, "no frame was written within 120 s"
                time.sleep(0.02)
            proc.send_signal(signal.SIGINT)
            err = proc.communicate(timeout=60)[1].decode()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert proc.returncode == 130, err
        after = _images(root)
        time.sleep(1.0)                                   # several frame times: a running task would write on
        assert _images(root) == after
    assert "Warning: the connection to the Dask scheduler" in err and "neither authenticated nor encrypted" in err
    rep = report(root)
    assert rep["interrupted"] is True and 1 <= len(after) < n_frames
    done = {r["output"] for r in rep["results"] if r["status"] == "rendered"}
    assert done == set(after) and rep["rendered"] == len(after) and rep["pending"] == n_frames - len(after)


# --------------------------------------------------------------------------- options checked early


def test_sizes_past_the_gl_limits_are_refused_before_rendering(tmp_path, engine):
    from nprcli.renderer import gl_size_limit

    limit = gl_size_limit()
    # a side the schema allows (<= 16384) that does not fit at some ssaa (the limit is
    # 16384 on Mesa, 32768 on NVIDIA)
    ssaa = next(s for s in (2, 3, 4) if limit // s + 8 <= 16384)
    side = limit // ssaa + 8
    res = run(["render", "--size", f"{side}x{side}", "--ssaa", str(ssaa), "-o", str(tmp_path / "big.png")])
    assert res.exit_code == 2 and f"render.size {side}x{side} at render.ssaa {ssaa}" in one_error_line(res)
    assert f"allows {limit}" in res.output and "command line" in res.output
    quad = quad_obj(tmp_path / "m")
    for workers in ("0", "1"):
        root = tmp_path / f"out{workers}"
        res = run(["batch", str(quad), "--style", "toon", "--size", f"{side}x{side}", "--ssaa", str(ssaa),
                   "-o", str(root), "-j", workers, "-q"])
        assert res.exit_code == 2, res.output
        assert f"render.size {side}x{side} at render.ssaa {ssaa}" in one_error_line(res)
        assert not list(root.rglob("*.png"))
    res = run(["gallery", "--styles", "toon,shaded", "--size", f"{side}x{side}", "--ssaa", str(ssaa),
               "-o", str(tmp_path / "g.png")])
    assert res.exit_code == 2 and f"render.size {side}x{side}" in one_error_line(res) and "tile" not in res.output
    assert not (tmp_path / "big.png").exists() and not (tmp_path / "g.png").exists()


@pytest.mark.parametrize("value", ["[0, 0, 0]", "[nan, 0, 1]", "[0, inf, 1]"])
def test_a_light_direction_must_be_a_direction(tmp_path, value):
    res = run(["render", "--set", f"light.direction={value}", "-o", str(tmp_path / "x.png")])
    assert res.exit_code == 2 and "light.direction" in one_error_line(res) and "not all zero" in res.output
    assert not (tmp_path / "x.png").exists()


def test_a_wrong_but_valid_cache_file_is_rebuilt(tmp_path, monkeypatch):
    from nprcli.resources import cache

    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path))
    builds = []

    def build():
        builds.append(1)
        return {"a": np.arange(6, dtype=np.float32)}

    cache.clear_memory()
    first = cache.cached_arrays("t", {"n": 6}, build)
    [path] = list(tmp_path.glob("t-*.npz"))
    np.savez(path, a=np.zeros(6, np.float32))                  # a valid file holding other data
    cache.clear_memory()
    with pytest.warns(UserWarning, match="not a valid entry"):
        again = cache.cached_arrays("t", {"n": 6}, build)
    assert len(builds) == 2 and np.array_equal(again["a"], first["a"])
    cache.clear_memory()
    assert np.array_equal(cache.cached_arrays("t", {"n": 6}, build)["a"], first["a"]) and len(builds) == 2


def test_a_cache_file_is_an_npz_written_from_the_arrays_own_bytes(tmp_path):
    """``write_npz`` writes what ``np.load`` reads back exactly (0-d, empty, one-row
    views, Fortran order, strings), and streams a large array from its own bytes: no copy
    of it (``np.savez`` copies 16 MB at a time) beside the frame a mesh's entry is written
    under."""
    import tracemalloc

    from nprcli.resources import cache

    arrays = {"big": np.arange(3_000_000, dtype=np.float64).reshape(-1, 3),
              "row": np.broadcast_to(np.float32([1, 2, 3]), (1000, 3)), "text": np.array('{"name": "é"}'),
              "none": np.zeros((0, 3), np.int32), "fortran": np.asfortranarray(np.arange(12).reshape(3, 4)),
              "scalar": np.float64(0.25)}
    path = tmp_path / "x.npz"
    tracemalloc.start()
    try:
        cache.write_npz(path, "key", arrays)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 * 2**20, peak                               # the 24 MB array is not copied
    got = cache._read(path, "key")
    with np.load(path) as z:
        assert sorted(z.files) == sorted([*arrays, "__npr_key__", "__npr_mac__"])
    for k, a in arrays.items():
        assert got[k].dtype == a.dtype and got[k].shape == np.shape(a) and np.array_equal(got[k], a), k


# --------------------------------------------------------------------------- trusted files stay in bounds


def test_includes_stay_inside_the_style_and_shared_folders_unless_allowed(tmp_path, monkeypatch, engine):
    secret = tmp_path / "private" / "tint.glsl"
    secret.parent.mkdir()
    secret.write_text("vec3 tint() { return vec3(1.0, 0.0, 0.0); }\n")
    style = tmp_path / "styles" / "flat"
    style.mkdir(parents=True)
    (style / "style.toml").write_text(STYLE_TOML)
    (style / "flat.glsl").write_text(FLAT.replace('"tint.glsl"', '"../../private/tint.glsl"'))
    args = ["render", "--style-path", str(tmp_path / "styles"), "--style", "flat", *TINY, "-o",
            str(tmp_path / "x.png"), "-q"]
    res = run(args)
    assert res.exit_code == 2 and "outside the style's folder" in one_error_line(res)
    assert "flat.glsl:2" in res.output and "NPR_INCLUDE_PATH" in res.output and not (tmp_path / "x.png").exists()
    monkeypatch.setenv("NPR_INCLUDE_PATH", str(secret.parent))
    assert run(args).exit_code == 0
    a = np.asarray(Image.open(tmp_path / "x.png").convert("RGB")).astype(int)
    assert ((a[..., 0] == 255) & (a[..., 1] == 0) & (a[..., 2] == 0)).sum() > 10     # the allowed include drew
    # a pass shader outside its style folder breaks the style
    (style / "style.toml").write_text(STYLE_TOML.replace('"flat.glsl"', '"../../private/tint.glsl"'))
    from nprcli.registry import load_style

    assert "outside the style folder" in load_style(style).error


@pytest.mark.parametrize("name,value", [("NPR_LINE_WORKERS", "four"), ("NPR_LINE_WORKERS", "-1"),
                                        ("NPR_COMPUTE_PASSES", "yes"), ("NPR_MESH_CACHE_MB", "lots"),
                                        ("NPR_MESH_CACHE_MB", "inf")])
def test_a_setting_npr_cannot_use_stops_the_command_with_one_line(tmp_path, name, value):
    """A numeric or on/off NPR_* variable set to something else is an error naming it
    and what it takes (it used to mean a silent default), before anything is written."""
    out = tmp_path / "x.png"
    res = run(["render", "--style", "toon", "--size", "32x32", "-o", str(out)], env={name: value})
    assert res.exit_code == 2, res.output
    line = one_error_line(res)
    assert name in line and repr(value) in line and "unset it" in line
    assert "Traceback" not in res.output and not out.exists()


def test_settings_read_as_numbers_and_switches(monkeypatch):
    from nprcli import environment as E

    for value, want in [("", None), (" 3 ", 3), ("0", 0)]:
        monkeypatch.setenv("NPR_LINE_WORKERS", value)
        assert E.count("NPR_LINE_WORKERS") == want
    monkeypatch.setenv("NPR_COMPUTE_PASSES", "0")
    assert E.switch("NPR_COMPUTE_PASSES") is False
    monkeypatch.setenv("NPR_MESH_CACHE_MB", "12.5")
    assert E.size("NPR_MESH_CACHE_MB") == 12.5
    monkeypatch.setenv("NPR_MESH_CACHE_MB", "nope")        # pruning on a thread keeps its default
    from nprcli import meshcache

    assert meshcache.budget_bytes() == meshcache.DEFAULT_BUDGET_MB * 2**20
