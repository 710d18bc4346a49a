"""Outputs stay inside their root, one writer per root, every write failure names its file.

Each test works in temporary folders only, on procedural meshes, and checks the exit
code, the one-line message (which file or key), that nothing was written outside the
root, that nothing written earlier was lost, and what the report says.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pytest
from cliutil import one_error_line, run
from conftest import TINY, ball, brick, write_mesh
from PIL import Image

from nprcli.errors import OutputError


def files_under(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` (relative posix path -> bytes)."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# --------------------------------------------------------------------------- containment


def test_mesh_file_names_cannot_steer_batch_outputs(tmp_path, engine):
    """A mesh named ``~.obj`` or ``...obj`` (stem ``..``) writes below -o, nowhere else."""
    models, home, root = tmp_path / "models", tmp_path / "home", tmp_path / "work" / "out"
    home.mkdir()
    write_mesh(ball(1), models / "~.obj")
    write_mesh(brick(), models / "...obj")
    res = run(["batch", str(models / "~.obj"), str(models / "...obj"), "--style", "shaded", *TINY,
               "-o", str(root), "-j", "0", "-q"], env={"HOME": str(home)})
    assert res.exit_code == 0, res.output
    assert files_under(home) == {} and sorted(p.name for p in (tmp_path / "work").iterdir()) == ["out"]
    rep = json.loads((root / "batch-report.json").read_text())
    outputs = sorted(r["output"] for r in rep["results"])
    assert outputs == ["_/shaded/frame_0000.png", "__/shaded/frame_0000.png"]
    assert rep["rendered"] == 2 and rep["failed"] == 0
    for o in outputs:
        assert (root / o).is_file()
        assert json.loads((root / (o + ".json")).read_text())["batch"]["file"] == "frame_0000.png"


ESCAPES = [
    ('output = "../victim/{style}.png"', "../victim/holiday.png"),
    ('output = "a/../../victim/{style}.png"', "a/../../victim/holiday.png"),
    ('output = "{mesh}/../../../victim/{style}.png"', "ball/../../../victim/holiday.png"),
]


@pytest.mark.parametrize("line,value", ESCAPES)
def test_a_template_that_leaves_the_root_is_refused_before_rendering(tmp_path, line, value):
    root, victim = tmp_path / "root", tmp_path / "victim" / "holiday.png"
    write_mesh(ball(1), root / "m" / "ball.obj")
    victim.parent.mkdir()
    victim.write_bytes(b"someone else's picture")
    (root / "jobs.toml").write_text(f'[[jobs]]\nmeshes = ["m/ball.obj"]\n{line}\n'
                                    'styles = [{ name = "holiday", style = "toon" }]\n')
    before = files_under(tmp_path)
    res = run(["batch", str(root / "jobs.toml"), "-j", "0", "-q"])
    assert res.exit_code == 2, res.output
    err = one_error_line(res)
    assert "outside the output root" in err and repr(value) in err and "jobs.toml" in err and "jobs[0].output" in err
    assert files_under(tmp_path) == before              # nothing written anywhere, the victim intact


@pytest.mark.parametrize("line", ['output = "/tmp/x/{mesh}.png"', 'output = "~/{mesh}.png"'])
def test_an_absolute_or_home_template_is_refused(tmp_path, line):
    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    (tmp_path / "jobs.toml").write_text(f'[[jobs]]\nmeshes = ["m/ball.obj"]\n{line}\n')
    before = files_under(tmp_path)
    res = run(["batch", str(tmp_path / "jobs.toml"), "--dry-run"])
    assert res.exit_code == 2 and "not relative to the output root" in one_error_line(res)
    assert "jobs[0].output" in one_error_line(res) and files_under(tmp_path) == before


@pytest.mark.parametrize("template,needle", [
    ("{mesh}/{frame:c}.png", "is not a format spec"),
    ("{mesh}/{frame:\\n>5}.png", "fills with '\\n'"),
    ("{mesh}/{frame:\\u0001^5d}.png", "fills with '\\x01'"),
    ("{mesh:/<9}/{frame}.png", "fills with '/'"),
    ("{mesh}/{frame:.>5}.png", "fills with '.'"),
])
def test_a_format_spec_that_makes_odd_names_is_refused(tmp_path, template, needle):
    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    (tmp_path / "jobs.toml").write_text(f'[[jobs]]\nmeshes = ["m/ball.obj"]\noutput = "{template}"\n'
                                        'styles = ["toon"]\nviews = { azimuths = [0, 90] }\n')
    before = files_under(tmp_path)
    res = run(["batch", str(tmp_path / "jobs.toml"), "--dry-run"])
    assert res.exit_code == 2, res.output
    err = one_error_line(res)
    assert needle in err and "jobs[0].output" in err, err
    assert files_under(tmp_path) == before


def test_labels_and_job_names_become_one_path_component(tmp_path):
    from nprcli import batch

    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    (tmp_path / "jobs.toml").write_text(
        '[[jobs]]\nname = "../../etc"\nmeshes = ["m/ball.obj"]\noutput = "{job}/{style}/{mesh}.png"\n'
        'styles = [{ name = "../../up", style = "toon" }, { name = "~root", style = "shaded" }]\n')
    plan = batch.make_plan(*batch.load_manifest(tmp_path / "jobs.toml"))
    rel = sorted(Path(it.output).relative_to(tmp_path).as_posix() for it in plan.items)
    assert rel == [".._.._etc/.._.._up/ball.png", ".._.._etc/_root/ball.png"]
    assert {it.style_label for it in plan.items} == {"../../up", "~root"}   # the report keeps the names


PATTERNS = [
    ("f.png", "has no {frame}"),
    ("../x{frame}.png", "outside the output root"),
    ("/tmp/x{frame}.png", "not relative"),
    ("{mesh}{frame}.png", "unknown field {mesh}"),
    ("{frame.real}.png", "attribute or index access"),
    ("{frame[0]}.png", "attribute or index access"),
    ("{frame!r}.png", "conversion"),
    ("{frame:{azimuth}}.png", "nests a field"),
    ("{frame:q}.png", "is not a format spec"),
    ("{frame:c}.png", "is not a format spec"),
    ("{frame:/>6}.png", "fills with '/'"),
    ("{frame:999999999d}.png", "wider than names are"),
    ("{frame:.0f}{azimuth:.0f}.txt", "image format"),
]


@pytest.mark.parametrize("pattern,needle", PATTERNS)
def test_turntable_patterns_are_checked_before_rendering(tmp_path, pattern, needle, engine):
    out = tmp_path / "spin"
    out.mkdir()
    (out / "frame_0000.png").write_bytes(b"an earlier frame")
    before = files_under(tmp_path)
    res = run(["turntable", "--frames", "5", *TINY, "-o", str(out), "--set", f"output.pattern={pattern!r}", "-q"])
    assert res.exit_code == 2, res.output
    err = one_error_line(res)
    assert needle in err and "output.pattern" in err and "--set" in err
    assert files_under(tmp_path) == before


def test_turntable_pattern_with_a_folder_writes_one_file_per_frame(tmp_path, engine):
    out = tmp_path / "spin"
    res = run(["turntable", "--frames", "5", *TINY, "-o", str(out), "--set", "output.pattern='a/{frame:02d}.png'",
               "-q"])
    assert res.exit_code == 0, res.output
    meta = json.loads((out / "manifest.json").read_text())
    assert [f["file"] for f in meta["frames"]] == [f"a/{k:02d}.png" for k in range(5)]
    assert sorted(files_under(out)) == ["a/00.png", "a/01.png", "a/02.png", "a/03.png", "a/04.png", "manifest.json"]
    assert len({sha(out / "a" / f"{k:02d}.png") for k in range(5)}) == 5       # five different views


# --------------------------------------------------------------------------- one writer per root


def test_a_second_writer_is_refused_and_a_lock_left_by_a_killed_run_is_taken_over(tmp_path, engine):
    from nprcli.locks import LOCK_NAME, FolderLock

    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    root = tmp_path / "out"
    args = ["batch", str(tmp_path / "m" / "ball.obj"), "--style", "toon", *TINY, "-o", str(root), "-j", "0", "-q"]
    with FolderLock(root, purpose="npr batch"):         # another run holds the root
        res = run(args)
        assert res.exit_code == 2, res.output
        err = one_error_line(res)
        assert f"output folder {root} is in use by pid {os.getpid()}" in err and "npr batch" in err
        assert sorted(files_under(root)) == [LOCK_NAME]                   # nothing rendered, no report
    assert not (root / LOCK_NAME).exists()                                # released: the file is gone
    # a killed run leaves its lock file, but no one holds it
    (root / LOCK_NAME).write_text(json.dumps({"pid": 999999, "host": "elsewhere", "purpose": "npr batch"}))
    res = run(args)
    assert res.exit_code == 0, res.output
    assert (root / "ball" / "toon" / "frame_0000.png").is_file() and not (root / LOCK_NAME).exists()
    # the shards of one batch share the root; an unsharded run does not join them
    with FolderLock(root, shared=True), FolderLock(root, shared=True):
        with pytest.raises(OutputError) as e:
            FolderLock(root).acquire()
        assert "is in use" in str(e.value)
        res = run([*args, "--shard", "1/1"])
        assert res.exit_code == 0, res.output
    assert not (root / LOCK_NAME).exists()


def test_a_root_inside_or_above_a_root_in_use_is_refused(tmp_path, engine):
    from nprcli.locks import FolderLock

    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    root = tmp_path / "n"

    def batch(out, *extra):
        return run(["batch", str(tmp_path / "m" / "ball.obj"), "--style", "toon", *TINY, "-o", str(out), "-j", "0",
                    "-q", *extra])

    with FolderLock(root, purpose="npr batch", tree=True):          # a batch writes n
        for args in (["batch", root / "ball"], ["turntable", root / "ball" / "spin"],
                     ["render", root / "ball" / "x.png"]):
            if args[0] == "batch":
                res = batch(args[1])
            elif args[0] == "turntable":
                res = run(["turntable", "--style", "toon", *TINY, "-n", "2", "-o", str(args[1]), "-q"])
            else:
                res = run(["render", "--style", "toon", *TINY, "-o", str(args[1]), "-q"])
            assert res.exit_code == 2, (args, res.output)
            err = one_error_line(res)
            assert f"lies inside {root}, which pid {os.getpid()}" in err and "npr batch" in err, err
        assert not (root / "ball" / "toon").exists() and not (root / "ball" / "x.png").exists()
    with FolderLock(root / "ball", purpose="npr batch", tree=True):  # a batch writes n/ball
        res = batch(root)
        assert res.exit_code == 2, res.output
        assert f"output folder {root} holds {root / 'ball'}" in one_error_line(res)
        assert batch(tmp_path / "elsewhere").exit_code == 0         # a folder beside it is free
    with FolderLock(root / "ball", purpose="npr render"):            # an image being written: no tree
        assert batch(root).exit_code == 0
    assert batch(root / "ball").exit_code == 0                       # all released
    assert not any(p.name.startswith(".npr-lock") for p in root.rglob("*"))


def test_shards_of_another_count_are_refused(tmp_path, engine):
    from nprcli.locks import LOCK_NAME, FolderLock

    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    root = tmp_path / "out"
    args = ["batch", str(tmp_path / "m" / "ball.obj"), "--style", "toon", *TINY, "-o", str(root), "-j", "0", "-q"]
    with FolderLock(root, shared=True, tree=True), FolderLock(root, name=f"{LOCK_NAME}.shard-1-of-2"):
        res = run([*args, "--shard", "1/3"])
        assert res.exit_code == 2, res.output
        err = one_error_line(res)
        assert "shards of another count" in err and f"{LOCK_NAME}.shard-1-of-2" in err, err
        assert not (root / "ball").exists()
        res = run([*args, "--shard", "2/2"])                          # the same split: joins it
        assert res.exit_code == 0, res.output


def test_render_sidecar_belongs_to_its_image(tmp_path, engine):
    out = tmp_path / "same.png"
    for style in ("gooch", "toon"):
        assert run(["render", "--style", style, *TINY, "-o", str(out), "-q"]).exit_code == 0
        meta = json.loads((tmp_path / "same.png.json").read_text())
        assert meta["style"] == style and meta["image_sha256"] == sha(out)
    assert sorted(files_under(tmp_path)) == ["same.png", "same.png.json"]   # no lock file, no temporaries


def test_concurrent_writers_of_one_image_never_mix_image_and_sidecar(tmp_path):
    import threading

    from nprcli.cli.render import write_image_and_sidecar

    out = tmp_path / "same.png"

    def writer(k):
        img = np.full((8, 8, 4), 255, np.uint8)
        img[..., 0] = k * 20
        for n in range(6):
            write_image_and_sidecar(img, out, {"writer": k, "n": n}, compress_level=1)

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    meta = json.loads((tmp_path / "same.png.json").read_text())
    assert meta["image_sha256"] == sha(out)
    assert int(np.asarray(Image.open(out).convert("RGB"))[0, 0, 0]) == meta["writer"] * 20
    assert sorted(files_under(tmp_path)) == ["same.png", "same.png.json"]


# --------------------------------------------------------------------------- full disk, read-only roots


def _full_disk(monkeypatch, matches):
    """A fake writer: every write of a file whose path ``matches`` fails with ENOSPC."""
    from nprcli import fileio

    real = fileio._write_all

    def write(fh, data):
        if matches(fh.name):
            raise OSError(errno.ENOSPC, "No space left on device")
        real(fh, data)

    monkeypatch.setattr(fileio, "_write_all", write)


def test_disk_full_fails_the_items_with_their_path_keeps_earlier_frames_and_the_report_is_true(
        tmp_path, monkeypatch, engine):
    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    write_mesh(brick(), tmp_path / "m" / "brick.obj")
    root = tmp_path / "out"
    args = ["batch", str(tmp_path / "m" / "ball.obj"), str(tmp_path / "m" / "brick.obj"), "--style", "toon",
            "--frames", "2", *TINY, "-o", str(root), "-j", "0", "-q"]
    assert run(args).exit_code == 0
    earlier = files_under(root)
    _full_disk(monkeypatch, lambda name: "/brick/" in name)
    res = run([*args, "--set", "params.bands=5"])
    assert res.exit_code == 1, res.output
    assert "2 rendered" in res.output and "2 failed" in res.output
    rep = json.loads((root / "batch-report.json").read_text())
    assert (rep["rendered"], rep["failed"], rep["pending"]) == (2, 2, 0)
    for f in rep["failures"]:
        assert f["mesh"].endswith("brick.obj")
        assert f"cannot write {root / f['output']}" in f["error"] and "no space left on device" in f["error"]
    now = files_under(root)
    for name in ("brick/toon/frame_0000.png", "brick/toon/frame_0001.png",
                 "brick/toon/frame_0000.png.json", "brick/toon/frame_0001.png.json"):
        assert now[name] == earlier[name], name                      # image and record kept, as a pair
    assert now["ball/toon/frame_0000.png"] != earlier["ball/toon/frame_0000.png"]
    assert not [n for n in now if n.endswith(".part")]
    # the report itself cannot be written: the run says so, and the earlier report is not left behind
    monkeypatch.undo()
    _full_disk(monkeypatch, lambda name: "batch-report" in name)
    res = run([*args, "--set", "params.bands=2"])
    assert res.exit_code == 1, res.output
    assert f"Error: the report was not written: cannot write {root / 'batch-report.json'}" in res.output
    assert "no space left on device" in res.output and "4 rendered" in res.output
    assert not (root / "batch-report.json").exists()


def test_disk_full_in_npr_render_names_the_file_and_keeps_the_previous_pair(tmp_path, monkeypatch, engine):
    out = tmp_path / "pic.png"
    assert run(["render", "--style", "toon", *TINY, "-o", str(out), "-q"]).exit_code == 0
    earlier = files_under(tmp_path)
    _full_disk(monkeypatch, lambda name: name.endswith(".part") and ".pic.png.json." in name)  # the sidecar
    res = run(["render", "--style", "gooch", *TINY, "-o", str(out), "-q"])
    assert res.exit_code == 2, res.output
    err = one_error_line(res)
    assert err.startswith(f"Error: cannot write {tmp_path / 'pic.png.json'} (no space left on device")
    assert files_under(tmp_path) == earlier                      # neither the image nor its sidecar replaced


def test_a_full_or_read_only_root_is_found_before_rendering(tmp_path, monkeypatch, engine):
    from nprcli import fileio

    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    root = tmp_path / "out"
    root.mkdir()
    (root / "batch-report.json").write_text('{"earlier": true}')
    monkeypatch.setattr(fileio, "free_bytes", lambda folder: 100)
    args = ["batch", str(tmp_path / "m" / "ball.obj"), "--style", "toon", *TINY, "-o", str(root), "-j", "0", "-q"]
    res = run(args)
    assert res.exit_code == 2 and "no space left on device" in one_error_line(res) and str(root) in res.output
    assert files_under(root) == {"batch-report.json": b'{"earlier": true}'}      # nothing rendered, nothing lost
    monkeypatch.undo()
    real_open = os.open

    def read_only(path, *a, **k):
        if str(path).startswith(str(root)) and len(a) and a[0] & os.O_CREAT:
            raise OSError(errno.EROFS, "Read-only file system")
        return real_open(path, *a, **k)

    monkeypatch.setattr(fileio.os, "open", read_only)
    for cmd in (args, ["gallery", "--styles", "toon,shaded", "--size", "16x16", "-o", str(root / "g.png"), "-q"]):
        res = run(cmd)
        assert res.exit_code == 2, res.output
        err = one_error_line(res)
        assert "read-only file system" in err and str(root) in err
    assert files_under(root) == {"batch-report.json": b'{"earlier": true}'}


# --------------------------------------------------------------------------- names, formats, modes


def test_names_longer_than_the_filesystem_allows_are_refused_before_rendering(tmp_path, engine):
    from nprcli.fileio import name_max

    limit = name_max(tmp_path)
    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    long = "x" * (limit - 8)                       # fits, but its sidecar (+5) ... and ".png" do not
    (tmp_path / "jobs.toml").write_text(f'[[jobs]]\nmeshes = ["m/ball.obj"]\noutput = "{long}{{frame}}.png"\n')
    res = run(["batch", str(tmp_path / "jobs.toml"), "-j", "0", "-q"])
    assert res.exit_code == 2 and "file name too long" in one_error_line(res) and "jobs.toml" in res.output
    res = run(["render", "--style", "toon", *TINY, "-o", str(tmp_path / (long + ".png")), "-q"])
    assert res.exit_code == 2 and f"{long}.png.json" in one_error_line(res)
    assert sorted(files_under(tmp_path)) == ["jobs.toml", "m/ball.obj"]
    # a name that leaves room for its sidecar is written with it (temporary names are cut to fit)
    ok = tmp_path / ("y" * (limit - 9) + ".png")
    res = run(["render", "--style", "toon", *TINY, "-o", str(ok), "-q"])
    assert res.exit_code == 0, res.output
    assert ok.is_file() and Path(str(ok) + ".json").is_file()


@pytest.mark.parametrize("suffix", [".png", ".webp", ".jpg", ".tif", ".bmp"])
def test_every_format_takes_a_transparent_grey_image(tmp_path, suffix, engine):
    out = tmp_path / f"g{suffix}"
    res = run(["render", "--style", "shaded", *TINY, "--background", "transparent", "--set",
               "output.grayscale='always'", "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    with Image.open(out) as im:
        a = np.asarray(im.convert("RGBA"))
    assert a.shape == (16, 16, 4)
    rgb = a[..., :3].astype(int)
    assert np.all(rgb[..., 0] == rgb[..., 1]) and np.all(rgb[..., 1] == rgb[..., 2])     # grey
    if suffix in (".png", ".webp", ".tif"):                                            # alpha kept
        assert 10 < (a[..., 3] > 0).sum() < 256


def test_svg_and_png_get_the_usual_permissions(tmp_path, engine):
    from nprcli.fileio import FILE_MODE

    for name, style in (("l.svg", "lines"), ("p.png", "toon")):
        assert run(["render", "--style", style, *TINY, "-o", str(tmp_path / name), "-q"]).exit_code == 0
        for f in (tmp_path / name, tmp_path / (name + ".json")):
            assert f.stat().st_mode & 0o777 == FILE_MODE, f
    assert b"<svg" in (tmp_path / "l.svg").read_bytes()[:200]


def test_turntable_takes_the_output_folder_lock(tmp_path, engine, monkeypatch):
    """`npr turntable` locks its frames' folder as `render` and `batch` do: one held by
    another run is refused (after a short wait, 2 s, cut short here), nothing written;
    free again, it renders."""
    from nprcli.locks import LOCK_NAME, FolderLock

    init = FolderLock.__init__
    monkeypatch.setattr(FolderLock, "__init__", lambda self, *a, **k: init(self, *a, **{**k, "wait": 0.1}))

    out = tmp_path / "spin"
    args = ["turntable", "--style", "toon", *TINY, "-n", "2", "-o", str(out), "-q"]
    with FolderLock(out, purpose="npr batch"):
        res = run(args)
        assert res.exit_code == 2, res.output
        err = one_error_line(res)
        assert f"output folder {out} is in use by pid {os.getpid()}" in err and "npr batch" in err, err
        assert sorted(files_under(out)) == [LOCK_NAME]
    res = run(args)
    assert res.exit_code == 0, res.output
    assert len(list(out.glob("*.png"))) == 2 and not (out / LOCK_NAME).exists()
