"""The command line: outputs, metadata, exit codes and one-line errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cliutil import run
from conftest import drawn_fraction, size_args
from PIL import Image

SMALL = [*size_args(96, ssaa=None), "--quiet"]


def test_version_and_help():
    assert run(["--version"]).output.startswith("npr")
    for cmd in ([], ["render"], ["turntable"], ["styles"], ["styles", "show"], ["presets"], ["doctor"]):
        res = run([*cmd, "--help"])
        assert res.exit_code == 0 and "Usage" in res.output


def test_shared_options_are_declared_once():
    """An option the rendering commands share reads the same in each (the gallery's --size
    names its tiles' default), and every shortcut option is one the API takes."""
    import click

    from nprcli.cli.batch import batch_cmd, gallery_cmd
    from nprcli.cli.render import render_cmd
    from nprcli.cli.turntable import turntable_cmd
    from nprcli.registry import OPTION_KEYS

    def helps(cmd):
        return {p.name: (tuple(p.opts), p.help) for p in cmd.params if isinstance(p, click.Option)}
    render = helps(render_cmd)
    for cmd in (turntable_cmd, batch_cmd, gallery_cmd):
        other = helps(cmd)
        for name in set(render) & set(other) - {"size", "presets", "output"}:
            assert other[name] == render[name], (cmd.name, name)
    assert {"size", "ssaa", "background", "azimuth", "elevation", "up", "front", "seed"} <= set(helps(gallery_cmd))
    shortcuts = {n for n in render if n in OPTION_KEYS}
    assert shortcuts == {"size", "ssaa", "background", "azimuth", "elevation", "up", "front", "fov", "projection",
                         "seed", "texture", "layers"}


def test_render_default_sample_to_npr_out(tmp_path, engine):
    res = run(["render", "--style", "toon", *SMALL], cwd=tmp_path)
    assert res.exit_code == 0, res.output
    out = tmp_path / "npr-out" / "sample-toon.png"
    img = np.asarray(Image.open(out).convert("RGBA"))
    assert img.shape == (96, 96, 4)
    assert (img[..., :3] < 250).any(axis=-1).sum() > 1000  # something was drawn
    meta = json.loads((tmp_path / "npr-out" / "sample-toon.png.json").read_text())
    assert meta["style"] == "toon" and meta["config"]["render"]["size"] == [96, 96]
    assert meta["gl"]["renderer"] and meta["npr_version"]
    assert meta["config"]["params"]["bands"] == 3


def test_render_json_summary_and_sidecar(tmp_path, sphere_path, engine):
    out = tmp_path / "s.png"
    res = run(["render", str(sphere_path), "-o", str(out), "--json", "--size", "64x64"])
    assert res.exit_code == 0
    summary = json.loads(res.output)
    assert summary["files"][0] == str(out)
    assert {"render", "total", "load"} <= set(summary["seconds"])
    meta = json.loads(Path(str(out) + ".json").read_text())
    import hashlib

    assert meta["mesh"]["sha256"] == hashlib.sha256(sphere_path.read_bytes()).hexdigest()
    # the side was chosen (no azimuth given): recorded in the sidecar and the summary
    assert meta["camera"]["chosen"]["azimuth"]["auto"] is True
    assert summary["camera"]["azimuth"] == meta["camera"]["azimuth"]
    assert summary["camera"]["up"] == meta["camera"]["up"] == "y"
    assert summary["camera"]["distance"] == meta["camera"]["distance"] > 1.0


def test_same_inputs_give_identical_bytes(tmp_path, sphere_path, engine):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    for out in (a, b):
        assert run(["render", str(sphere_path), "-o", str(out), *SMALL]).exit_code == 0
    assert a.read_bytes() == b.read_bytes() and drawn_fraction(a) > 0.1


def test_turntable_frames_and_frame0_equals_render(tmp_path, sphere_path, engine):
    d = tmp_path / "spin"
    res = run(["turntable", str(sphere_path), "--frames", "4", "--azimuth", "10", "-o", str(d), *SMALL,
               "--style", "toon"])
    assert res.exit_code == 0, res.output
    frames = sorted(d.glob("frame_*.png"))
    assert [f.name for f in frames] == [f"frame_{k:04d}.png" for k in range(4)]
    manifest = json.loads((d / "manifest.json").read_text())
    assert [f["azimuth"] for f in manifest["frames"]] == [10.0, 100.0, 190.0, 280.0]
    single = tmp_path / "single.png"
    # a turntable frames the whole turn: a single view with the same framing is frame 0
    run(["render", str(sphere_path), "--azimuth", "10", "--set", "camera.fit=turn", "-o", str(single), *SMALL,
         "--style", "toon"])
    assert np.array_equal(np.asarray(Image.open(single)), np.asarray(Image.open(frames[0])))
    assert drawn_fraction(single) > 0.1


def test_turntable_frames_differ_for_asymmetric_mesh(tmp_path, engine):
    d = tmp_path / "spin"
    assert run(["turntable", "--frames", "3", "-o", str(d), *SMALL]).exit_code == 0
    imgs = [np.asarray(Image.open(f)) for f in sorted(d.glob("*.png"))]
    assert not np.array_equal(imgs[0], imgs[1])


def _bad_files(tmp: Path) -> dict[str, tuple[Path, str]]:
    garbage = tmp / "garbage.obj"
    garbage.write_bytes(bytes(range(256)) * 40)
    empty = tmp / "empty.stl"
    empty.write_bytes(b"")
    points = tmp / "points.ply"
    points.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                      "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n")
    nan = tmp / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    flat = tmp / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    noface = tmp / "noface.obj"
    noface.write_text("# nothing\n")
    badglb = tmp / "broken.glb"
    badglb.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    return {
        "garbage": (garbage, "garbage.obj"),
        "empty": (empty, "empty"),
        "points": (points, "point cloud"),
        "nan": (nan, "NaN"),
        "flat": (flat, "zero-area"),
        "noface": (noface, "noface.obj"),
        "badglb": (badglb, "broken.glb"),
        "missing": (tmp / "nope.obj", "not found"),
        "format": (tmp / "model.xyz", "unsupported"),
    }


def test_bad_meshes_exit_2_with_one_line(tmp_path):
    (tmp_path / "model.xyz").write_text("1 2 3\n")
    for name, (path, needle) in _bad_files(tmp_path).items():
        res = run(["render", str(path), "-o", str(tmp_path / f"{name}.png"), *SMALL])
        assert res.exit_code == 2, (name, res.output)
        lines = [ln for ln in res.output.strip().splitlines() if ln]
        assert len(lines) == 1 and lines[0].startswith("Error: "), (name, res.output)
        assert needle.lower() in lines[0].lower(), (name, lines[0])
        assert "Traceback" not in res.output
        assert not (tmp_path / f"{name}.png").exists()


@pytest.mark.parametrize("args,needle", [
    (["--style", "hatchnig"], "unknown style"),
    (["--preset", "nonexistent"], "unknown preset"),
    (["--set", "params.bands=99"], "params.bands"),
    (["--set", "params.nope=1"], "params.nope"),
    (["--set", "camera.fov"], "KEY=VALUE"),
    (["--set", "bogus.key=1"], "bogus"),
    (["--size", "12xq"], "--size"),
    (["--background", "notacolour"], "background"),
    (["--ssaa", "9"], "ssaa"),
    (["-o", "out.xyz"], "unsupported output format"),
    (["-o", "."], "output path is a folder: ."),
])
def test_bad_options_exit_2(tmp_path, args, needle, engine):
    res = run(["render", *args, "--size", "32x32", "--quiet"] if "--size" not in args else ["render", *args],
              cwd=tmp_path)
    assert res.exit_code == 2, res.output
    assert res.output.startswith("Error: ") and needle in res.output
    assert len(res.output.strip().splitlines()) == 1


def test_bad_preset_file_names_file_and_key(tmp_path, engine):
    p = tmp_path / "mine.toml"
    p.write_text('style = "toon"\n[params]\nbandz = 3\n')
    res = run(["render", "--preset", str(p), "--size", "32x32"], cwd=tmp_path)
    assert res.exit_code == 2
    assert str(p) in res.output and "params.bandz" in res.output and "bands" in res.output
    p.write_text('style = "toon"\n[camera]\nfov = "wide"\n')
    res = run(["render", "--preset", str(p), "--size", "32x32"], cwd=tmp_path)
    assert res.exit_code == 2 and "camera.fov" in res.output and "number" in res.output
    p.write_text('style = "toon"\n[camera\n')
    res = run(["render", "--preset", str(p)], cwd=tmp_path)
    assert res.exit_code == 2 and "TOML" in res.output


@pytest.mark.slow
def test_subprocess_exit_codes_and_no_traceback(tmp_path):
    env = dict(os.environ)
    res = subprocess.run([sys.executable, "-m", "nprcli", "render", str(tmp_path / "missing.obj")],
                         capture_output=True, text=True, env=env, cwd=tmp_path)
    assert res.returncode == 2
    assert res.stderr.startswith("Error: ") and "Traceback" not in res.stderr
    res = subprocess.run([sys.executable, "-m", "nprcli", "--debug", "render", str(tmp_path / "missing.obj")],
                         capture_output=True, text=True, env=env, cwd=tmp_path)
    assert res.returncode == 2 and "Traceback" in res.stderr


def test_backend_error_is_actionable(tmp_path):
    env = dict(os.environ, NPR_BACKEND="vulkan")
    res = subprocess.run([sys.executable, "-m", "nprcli", "doctor"], capture_output=True, text=True, env=env)
    assert res.returncode == 2 and "unknown backend" in res.stderr


def test_existing_output_is_replaced_atomically(tmp_path, sphere_path, engine):
    out = tmp_path / "x.png"
    out.write_bytes(b"old")
    assert run(["render", str(sphere_path), "-o", str(out), *SMALL]).exit_code == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


def test_failed_render_keeps_previous_output(tmp_path, engine):
    out = tmp_path / "keep.png"
    out.write_bytes(b"precious")
    res = run(["render", str(tmp_path / "missing.obj"), "-o", str(out)])
    assert res.exit_code == 2 and out.read_bytes() == b"precious"


def test_styles_presets_doctor(engine):
    res = run(["styles"])
    assert res.exit_code == 0 and "toon" in res.output and "shaded" in res.output
    res = run(["styles", "show", "toon"])
    assert res.exit_code == 0 and "bands" in res.output and "int" in res.output and "2..8" in res.output
    res = run(["presets"])
    assert res.exit_code == 0 and "cartoon" in res.output
    res = run(["doctor"])
    assert res.exit_code == 0 and "GL renderer" in res.output and "max samples" in res.output
    res = run(["doctor", "--json"])
    data = json.loads(res.output)
    assert data["gl"]["version"] and "software" in data["gl"]


def test_errors_are_also_the_builtins_they_mean():
    """Python callers catch npr's errors as they would any library's."""
    from nprcli.errors import BackendError, MeshError, NprError, OutputError, PresetError, StyleError

    for cls, builtin in ((MeshError, ValueError), (PresetError, ValueError), (StyleError, ValueError),
                         (BackendError, RuntimeError), (OutputError, OSError)):
        err = cls("what", "where", "hint")
        assert isinstance(err, NprError) and isinstance(err, builtin)
        assert str(err) == "what, in where (hint)" and err.exit_code == 2
    with pytest.raises(ValueError, match="unknown style"):
        from nprcli.renderer import Renderer

        Renderer(None, "no-such-style")
