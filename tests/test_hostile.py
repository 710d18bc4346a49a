"""Hostile inputs: planted links and devices in output folders, input files that are not
files, forged or damaged cache entries, values at the edges of what numbers hold.

Each test makes its folders, meshes and images itself, checks the exit code and the one
error line (which file or key), and that nothing written earlier was changed.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from cliutil import one_error_line, run
from conftest import SMALL_ARGS, TINY, ball, drawn_fraction, quad_obj, write_mesh


def pack(folder: Path) -> Path:
    """A downloaded model pack: a mesh and a manifest whose folder is the output root."""
    write_mesh(ball(1), folder / "ball.obj")
    (folder / "jobs.toml").write_text('[[jobs]]\nmeshes = ["ball.obj"]\nstyles = ["toon"]\n'
                                      'render = { size = [16, 16], ssaa = 1 }\n')
    return folder / "jobs.toml"


# --------------------------------------------------------------------------- files of fixed names


@pytest.mark.parametrize("kind", ["symlink", "hardlink", "fifo"])
def test_a_planted_lock_file_is_refused_and_what_it_points_to_is_kept(tmp_path, kind, engine):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious data")
    manifest = pack(tmp_path / "pack")
    lock = tmp_path / "pack" / ".npr-lock"
    if kind == "symlink":
        lock.symlink_to(Path("..") / "victim.txt")
    elif kind == "hardlink":
        os.link(victim, lock)
    else:
        os.mkfifo(lock)
    words = {"symlink": "a symbolic link", "hardlink": "2 hard links", "fifo": "a named pipe"}[kind]
    for args in (["batch", str(manifest), "-j", "0", "-q"],
                 ["render", "--style", "toon", *TINY, "-o", str(tmp_path / "pack" / "x.png"), "-q"],
                 ["turntable", "--style", "toon", *TINY, "-n", "2", "-o", str(tmp_path / "pack"), "-q"]):
        res = run(args)
        assert res.exit_code == 2, res.output
        err = one_error_line(res)
        assert f"lock file {lock}" in err and words in err, err
    assert victim.read_text() == "precious data"
    assert sorted(p.name for p in (tmp_path / "pack").iterdir()) == [".npr-lock", "ball.obj", "jobs.toml"]
    assert lock.is_symlink() or kind != "symlink"


# --------------------------------------------------------------------------- meshes that are not meshes


@pytest.mark.parametrize("ext", [".obj", ".off", ".stl"])
def test_random_bytes_as_a_text_mesh_name_the_file_and_what_is_wrong(tmp_path, ext):
    from nprcli.errors import MeshError
    from nprcli.mesh import load_mesh

    f = tmp_path / f"noise{ext}"
    f.write_bytes(np.random.default_rng(3).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(MeshError) as err:
        load_mesh(f)
    line = err.value.line()
    assert str(f) in line and "binary data at byte" in line and "charset" not in line, line


def test_a_text_mesh_in_latin_1_is_read(tmp_path):
    from nprcli.mesh import load_mesh

    f = tmp_path / "caf\u00e9.obj"
    f.write_bytes("# mod\u00e8le\no pi\u00e8ce\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".encode("latin-1"))
    assert load_mesh(f).n_faces == 1


def test_a_vertex_with_two_numbers_names_the_file(tmp_path):
    f = tmp_path / "flat.obj"
    f.write_text("v 1 0 0\nv 0 1\nv 0 0 1\nf 1 2 3\n")
    res = run(["render", str(f), *TINY, "-o", str(tmp_path / "x.png")])
    assert res.exit_code == 2 and "internal failure" not in res.output
    err = one_error_line(res)
    assert str(f) in err and "three" in err, err
    assert not (tmp_path / "x.png").exists()


def test_coordinates_near_the_largest_float_are_normalised_without_overflow(tmp_path):
    import warnings

    from nprcli.mesh import load_mesh

    for text in ("v 1e308 0 0\nv -1e308 0 0\nv 0 1e308 0\nf 1 2 3\n",          # a radius of 1.1e308
                 "v 1e308 -1e308 0\nv -1e308 1e308 1e308\nv 1.5e308 1.7e308 -1.7e308\nf 1 2 3\n"):  # past 1.8e308
        f = tmp_path / "huge.obj"
        f.write_text(text)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            md = load_mesh(f)
        r = np.linalg.norm(md.vertices, axis=1)
        assert np.all(np.isfinite(md.r_positions)) and abs(r.max() - 1.0) < 1e-6
        assert md.scale > 1e308


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_a_mesh_that_is_a_pipe_or_a_device_is_refused_without_reading(tmp_path, kind):
    f = tmp_path / "m.obj"
    if kind == "fifo":
        os.mkfifo(f)
    else:
        f.symlink_to("/dev/zero")
    res = run(["render", str(f), *TINY, "-o", str(tmp_path / "x.png")])
    assert res.exit_code == 2, res.output
    err = one_error_line(res)
    assert str(f) in err and ("named pipe" if kind == "fifo" else "character device") in err, err


def test_a_folder_link_planted_in_the_root_does_not_lead_writes_out(tmp_path, engine):
    elsewhere = tmp_path / "pictures"
    (elsewhere / "toon").mkdir(parents=True)
    (elsewhere / "toon" / "frame_0000.png").write_bytes(b"a photo")
    manifest = pack(tmp_path / "pack")
    (tmp_path / "pack" / "ball").symlink_to(elsewhere)
    res = run(["batch", str(manifest), "-j", "0", "-q"])
    assert res.exit_code == 2, res.output
    err = one_error_line(res)
    assert f"output folder {tmp_path / 'pack' / 'ball'} is a symbolic link" in err, err
    assert (elsewhere / "toon" / "frame_0000.png").read_bytes() == b"a photo"
    assert sorted(p.name for p in elsewhere.rglob("*")) == ["frame_0000.png", "toon"]
    # a turntable pattern with a folder, likewise
    out = tmp_path / "spin"
    out.mkdir()
    (out / "sub").symlink_to(elsewhere)
    res = run(["turntable", "--style", "toon", *TINY, "-n", "2", "--set", "output.pattern=sub/f{frame}.png",
               "-o", str(out), "-q"])
    assert res.exit_code == 2 and "is a symbolic link" in one_error_line(res), res.output
    assert sorted(p.name for p in elsewhere.rglob("*")) == ["frame_0000.png", "toon"]
    # a link that stays inside the root is fine
    (tmp_path / "pack" / "ball").unlink()
    (tmp_path / "pack" / "real").mkdir()
    (tmp_path / "pack" / "ball").symlink_to("real")
    assert run(["batch", str(manifest), "-j", "0", "-q"]).exit_code == 0
    assert (tmp_path / "pack" / "real" / "toon" / "frame_0000.png").is_file()


def test_a_record_that_is_a_pipe_is_not_trusted_and_does_not_block_resume(tmp_path, engine):
    manifest = pack(tmp_path / "pack")
    assert run(["batch", str(manifest), "-j", "0", "-q"]).exit_code == 0
    rec = tmp_path / "pack" / "ball" / "toon" / "frame_0000.png.json"
    rec.unlink()
    os.mkfifo(rec)
    res = run(["batch", str(manifest), "-j", "0", "-q", "--resume", "--dry-run"])
    assert res.exit_code == 0, res.output
    assert "1 to render, 0 done" in res.output, res.output


# --------------------------------------------------------------------------- presets and manifests


@pytest.mark.parametrize("kind", ["device", "fifo"])
def test_a_manifest_or_preset_that_is_a_device_or_a_pipe_is_named_not_read(tmp_path, kind):
    for name in ("jobs.toml", "look.toml"):
        f = tmp_path / name
        if kind == "fifo":
            os.mkfifo(f)
        else:
            f.symlink_to("/dev/zero")
    words = "named pipe" if kind == "fifo" else "character device"
    for args, what in ((["batch", str(tmp_path / "jobs.toml"), "-q"], "manifest file"),
                       (["render", "--preset", str(tmp_path / "look.toml"), "-o", str(tmp_path / "x.png")],
                        "preset file")):
        res = run(args)
        assert res.exit_code == 2, res.output
        err = one_error_line(res)
        assert what in err and words in err and "not found" not in err, err


def test_tables_nested_past_any_setting_are_one_line_naming_the_file_or_key(tmp_path):
    deep = "[" * 3000 + "]" * 3000
    (tmp_path / "jobs.toml").write_text(f'[[jobs]]\nmeshes = ["m.obj"]\nparams = {{ x = {deep} }}\n')
    (tmp_path / "tables.toml").write_text("[[jobs]]\nrender = " + "{a = " * 300 + "1" + "}" * 300 + "\n")
    for f in ("jobs.toml", "tables.toml"):
        res = run(["batch", str(tmp_path / f), "-q"])
        assert res.exit_code == 2 and "RecursionError" not in res.output, res.output
        assert str(tmp_path / f) in one_error_line(res) and "levels deep" in res.output
    for value in (deep, "[" * 40 + "]" * 40):
        res = run(["render", "--set", f"params.x={value}", "-o", str(tmp_path / "x.png")])
        assert res.exit_code == 2 and "RecursionError" not in res.output, res.output[:300]
        err = one_error_line(res)
        assert "'params.x'" in err and "--set" in err and "levels deep" in err, err[:300]


def test_a_preset_with_an_unknown_style_or_bad_syntax_is_named(tmp_path):
    write_mesh(ball(1), tmp_path / "m.obj")
    (tmp_path / "typo.toml").write_text('style = "tooon"\n')
    (tmp_path / "broken.toml").write_text('style = "toon"\n[camera\nfov = 30\n')
    res = run(["render", "--preset", str(tmp_path / "typo.toml"), "-o", str(tmp_path / "x.png")])
    assert res.exit_code == 2
    err = one_error_line(res)
    assert "unknown style 'tooon'" in err and str(tmp_path / "typo.toml") in err and "--style" not in err, err
    for preset, words in (("typo.toml", "unknown style 'tooon'"), ("broken.toml", "invalid TOML")):
        (tmp_path / "jobs.toml").write_text(f'[[jobs]]\nmeshes = ["m.obj"]\npreset = ["{preset}"]\n')
        res = run(["batch", str(tmp_path / "jobs.toml"), "-q"])
        assert res.exit_code == 2
        err = one_error_line(res)
        assert words in err and str(tmp_path / preset) in err and "jobs.toml" in err, err


# --------------------------------------------------------------------------- textures


@pytest.fixture
def small_pillow_limit(monkeypatch):
    """Pillow's decompression-bomb limit at 1000 pixels: a 64 x 64 image is 'too large'."""
    from PIL import Image

    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 1000)


def test_a_texture_larger_than_pillow_opens_is_one_line_naming_it(tmp_path, small_pillow_limit, engine):
    from PIL import Image

    Image.new("RGB", (64, 64), (200, 30, 30)).save(tmp_path / "big.png")
    res = run(["render", str(quad_obj(tmp_path / "m")), "--texture", str(tmp_path / "big.png"), *TINY,
               "-o", str(tmp_path / "x.png")])
    assert res.exit_code == 2, res.output
    err = one_error_line(res)
    assert str(tmp_path / "big.png") in err and "4,096 pixels, more than Pillow opens (2,000)" in err, err
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_a_texture_that_is_a_pipe_or_a_device_is_named_not_waited_on(tmp_path, kind):
    tex = tmp_path / "tex.png"
    if kind == "fifo":
        os.mkfifo(tex)
    else:
        tex.symlink_to("/dev/zero")
    res = run(["render", str(quad_obj(tmp_path / "m")), "--texture", str(tex), *TINY, "-o", str(tmp_path / "x.png")])
    assert res.exit_code == 2, res.output
    err = one_error_line(res)
    assert f"texture file {tex}" in err and ("named pipe" if kind == "fifo" else "character device") in err, err


def test_a_glb_whose_embedded_texture_pillow_refuses_says_so(tmp_path, small_pillow_limit, engine):
    import trimesh
    from PIL import Image

    m = trimesh.creation.box()
    uv = (m.vertices[:, :2] + 0.5).clip(0, 1)
    m.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.new("RGB", (64, 64), (200, 30, 30)))
    write_mesh(m, tmp_path / "box.glb")
    res = run(["render", str(tmp_path / "box.glb"), *TINY, "-o", str(tmp_path / "x.png")])
    assert res.exit_code == 0, res.output
    warned = [ln for ln in res.output.splitlines() if ln.startswith("Warning: ")]
    assert any("texture #0 (embedded in box.glb) is 4,096 pixels" in w and "drawn without it" in w
               for w in warned), res.output
    meta = json.loads((tmp_path / "x.png.json").read_text())
    assert any("embedded in box.glb" in w for w in meta.get("warnings", [])), meta.get("warnings")


@pytest.mark.parametrize("case", ["outside", "absolute", "fifo-mtl"])
def test_a_file_an_mtl_names_outside_the_mesh_folder_or_not_a_file_is_named(tmp_path, case, engine):
    from PIL import Image

    tex = tmp_path / "textures" / "red.png"
    tex.parent.mkdir()
    Image.new("RGB", (4, 4), (220, 20, 20)).save(tex)
    name = {"outside": "../textures/red.png", "absolute": str(tex), "fifo-mtl": "red.png"}[case]
    mesh = quad_obj(tmp_path / "m", texture=name)
    if case == "fifo-mtl":
        (tmp_path / "m" / "quad.mtl").unlink()
        os.mkfifo(tmp_path / "m" / "quad.mtl")
    res = run(["render", str(mesh), *TINY, "-o", str(tmp_path / "x.png")])
    assert res.exit_code == 0, res.output
    warned = " ".join(ln for ln in res.output.splitlines() if ln.startswith("Warning: "))
    if case == "fifo-mtl":
        assert "material library" in warned and "named pipe" in warned, res.output
    else:
        assert "outside the mesh's folder" in warned and "red.png" in warned and "drawn without it" in warned, \
            res.output


# --------------------------------------------------------------------------- what is written beside an image


def test_sidecars_off_over_an_earlier_render_leave_no_sidecar_describing_the_new_image(tmp_path, engine):
    out = tmp_path / "out"
    off = ["--set", "output.sidecar=false"]
    cases = [(["render", "--style", "toon", *TINY, "-o", str(out / "x.png")], out / "x.png.json"),
             (["render", "--style", "lines", *TINY, "-o", str(out / "v.svg")], out / "v.svg.json"),
             (["turntable", "--style", "toon", *TINY, "-n", "2", "-o", str(out / "t.gif")], out / "t.gif.json")]
    for args, sidecar in cases:
        assert run([*args, "-q"]).exit_code == 0
        assert sidecar.is_file()
        res = run([*args, *off, "-q", "--set", "light.ambient=0.9"])
        assert res.exit_code == 0, res.output
        assert not sidecar.exists(), sidecar
    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    args = ["batch", str(tmp_path / "m" / "ball.obj"), "--style", "toon", *TINY, "-o", str(out / "b"), "-j", "0",
            "-q"]
    frame = out / "b" / "ball" / "toon" / "frame_0000.png"
    assert run(args).exit_code == 0 and Path(f"{frame}.json").is_file()
    assert run([*args, *off]).exit_code == 0
    assert not Path(f"{frame}.json").exists() and (frame.parent / ".frame_0000.png.npr.json").is_file()
    assert run(args).exit_code == 0                                   # and back: the hidden record goes
    assert Path(f"{frame}.json").is_file() and not (frame.parent / ".frame_0000.png.npr.json").exists()


def test_a_report_folder_that_cannot_be_written_is_found_before_rendering(tmp_path, monkeypatch, engine):
    import errno

    from nprcli import fileio

    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    ro = tmp_path / "ro"
    ro.mkdir()
    real_open, real_unlink = os.open, os.unlink

    def read_only_open(path, *a, **k):
        if str(path).startswith(str(ro)) and len(a) and a[0] & os.O_CREAT:
            raise OSError(errno.EROFS, "Read-only file system")
        return real_open(path, *a, **k)

    def read_only_unlink(path, *a, **k):      # as a read-only disk answers, also for a missing file
        if str(path).startswith(str(ro)):
            raise OSError(errno.EROFS, "Read-only file system")
        return real_unlink(path, *a, **k)

    monkeypatch.setattr(fileio.os, "open", read_only_open)
    monkeypatch.setattr(fileio.os, "unlink", read_only_unlink)
    fileio.remove_file(ro / "batch-report.json")               # nothing there: nothing to remove
    res = run(["batch", str(tmp_path / "m" / "ball.obj"), "--style", "toon", *TINY, "-o", str(tmp_path / "out"),
               "-j", "0", "-q", "--report", str(ro / "report.json")])
    assert res.exit_code == 2, res.output
    err = one_error_line(res)
    assert f"report's folder {ro}" in err and "read-only file system" in err and "earlier report" not in err, err
    assert not (tmp_path / "out" / "ball").exists()                  # nothing rendered


# --------------------------------------------------------------------------- numbers at the edges


def test_a_light_direction_of_huge_numbers_is_the_direction_it_says(tmp_path, engine):
    from PIL import Image

    def image(direction):
        out = tmp_path / f"{len(direction)}.png"
        res = run(["render", "--style", "toon", *SMALL_ARGS, "-o", str(out), "-q",
                   "--set", f"light.direction={direction}"])
        assert res.exit_code == 0, res.output
        return np.asarray(Image.open(out).convert("RGB"), np.int16)

    small, huge = image("[1,1,1]"), image("[1e200,1e200,1e200]")
    assert np.abs(small - huge).max() <= 1                       # lit the same, not unlit
    tiny = image("[1e-3,1e-3,1e-3]")
    assert np.abs(small - tiny).max() <= 1


def test_a_vector_or_list_past_what_a_32_bit_float_holds_is_refused():
    from nprcli.config import Invalid, param

    vec = param("vec3", [0, 0, 0], "a vector")
    floats = param("floats", [1.0], "numbers", range=[0, 10])
    for f, v in ((vec, [1e39, 0, 0]), (vec, [0, float("nan"), 0]), (floats, [float("nan")]),
                 (floats, [1, float("inf")])):
        with pytest.raises(Invalid):
            f.convert(v)
    assert vec.convert([3e38, 0, 0]) == (3e38, 0.0, 0.0)


def test_unit_vectors_neither_overflow_nor_underflow():
    from nprcli.config import unit

    for v in ([1e200, 1e200, 1e200], [1e-200, 1e-200, 1e-200], [1.7e308, -1.7e308, 0]):
        u = np.asarray(unit(v))
        assert np.all(np.isfinite(u)) and abs(np.linalg.norm(u) - 1) < 1e-12
        assert np.allclose(u, np.sign(v) * np.abs(u).max() * (np.asarray(v) != 0))


@pytest.mark.parametrize("option", [["--scheduler-timeout", "nan"], ["--scheduler-timeout", "inf"]])
def test_a_timeout_that_is_not_a_number_is_refused(tmp_path, option):
    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    res = run(["batch", str(tmp_path / "m" / "ball.obj"), "--style", "toon", "-o", str(tmp_path / "out"),
               "--scheduler", str(tmp_path / "sched.json"), *option])
    assert res.exit_code == 2, res.output
    assert "--scheduler-timeout" in res.output and option[1] in res.output, res.output
    assert not (tmp_path / "out").exists()


def test_fps_that_is_not_a_number_is_refused(tmp_path):
    res = run(["turntable", "--style", "toon", *TINY, "-n", "2", "--fps", "nan", "-o", str(tmp_path / "t.gif")])
    assert res.exit_code == 2 and not (tmp_path / "t.gif").exists(), res.output


# --------------------------------------------------------------------------- the cache folder


def _entry(folder: Path) -> Path:
    """The one mesh entry in the cache ``folder``; the process's meshes forgotten (as a new
    run would start)."""
    from nprcli import meshcache
    from nprcli.mesh import cache

    meshcache.flush()
    cache.forget()
    [f] = list((folder / "meshes").glob("*.npz"))
    return f


def _arrays(path: Path) -> tuple[str, dict]:
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    return str(arrays.pop("__npr_key__")), {k: v for k, v in arrays.items() if not k.startswith("__npr_")}


def _warnings(res) -> list[str]:
    return [ln for ln in res.output.splitlines() if ln.startswith("Warning: ") and "cache file" in ln]


def test_a_forged_mesh_entry_is_not_drawn_and_is_rebuilt_once(tmp_path, monkeypatch, engine):
    """Someone who can write the cache folder, not as you, puts the box's arrays under the
    ball's key: the ball is drawn (the entry's signature is not yours), said once."""
    import trimesh

    from nprcli.resources import cache

    folder = tmp_path / "cache"
    monkeypatch.setenv("NPR_CACHE_DIR", str(folder))
    write_mesh(trimesh.creation.box(), tmp_path / "box.obj")
    args = [*TINY, "--style", "toon", "-q"]
    assert run(["render", str(tmp_path / "box.obj"), *args, "-o", str(tmp_path / "box.png")]).exit_code == 0
    _, box = _arrays(_entry(folder))
    _entry(folder).unlink()
    write_mesh(ball(1), tmp_path / "ball.obj")
    assert run(["render", str(tmp_path / "ball.obj"), *args, "-o", str(tmp_path / "ball.png")]).exit_code == 0
    entry = _entry(folder)
    blob, _ = _arrays(entry)
    real = getattr(cache, "secret", None)
    monkeypatch.setattr(cache, "secret", lambda: b"another user's key, or none at 32", raising=False)
    cache.write_npz(entry, blob, box)                         # a well-formed entry, someone else's
    monkeypatch.setattr(cache, "secret", real, raising=False)
    res = run(["render", str(tmp_path / "ball.obj"), *TINY, "--style", "toon", "-o", str(tmp_path / "again.png")])
    assert res.exit_code == 0, res.output
    said = _warnings(res)
    assert len(said) == 1 and str(entry) in said[0] and "signature" in said[0] and "rebuilt" in said[0], res.output
    assert (tmp_path / "again.png").read_bytes() == (tmp_path / "ball.png").read_bytes()
    assert drawn_fraction(tmp_path / "again.png") > 0.02
    assert _entry(folder) == entry
    res = run(["render", str(tmp_path / "ball.obj"), *TINY, "--style", "toon", "-o", str(tmp_path / "third.png")])
    assert res.exit_code == 0 and not _warnings(res), res.output                    # rewritten: valid again


def test_a_mesh_entry_with_indices_out_of_range_is_a_miss_not_an_index_error(tmp_path, monkeypatch, engine):
    from nprcli.resources import cache

    folder = tmp_path / "cache"
    monkeypatch.setenv("NPR_CACHE_DIR", str(folder))
    write_mesh(ball(1), tmp_path / "ball.obj")
    out = [*TINY, "--style", "toon", "-o", str(tmp_path / "x.png")]
    assert run(["render", str(tmp_path / "ball.obj"), *out, "-q"]).exit_code == 0
    before = (tmp_path / "x.png").read_bytes()
    entry = _entry(folder)
    blob, arrays = _arrays(entry)
    arrays["r_indices"] = arrays["r_indices"].copy()
    arrays["r_indices"][5, 1] = 10 ** 6
    cache.write_npz(entry, blob, arrays)                       # signed, but out of range
    res = run(["render", str(tmp_path / "ball.obj"), *out])
    assert res.exit_code == 0, res.output
    said = _warnings(res)
    assert len(said) == 1 and "r_indices reach 1000000" in said[0], res.output
    assert (tmp_path / "x.png").read_bytes() == before


def test_a_small_entry_declaring_a_huge_array_is_refused_before_reading_it(tmp_path, monkeypatch):
    import io
    import time
    import tracemalloc
    import zipfile

    from nprcli.resources import cache

    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path))
    blob = "key"

    def npy(a: np.ndarray | None, shape=None, dtype="<f8") -> bytes:
        fh = io.BytesIO()
        header = {"descr": dtype, "fortran_order": False, "shape": shape if a is None else a.shape}
        np.lib.format.write_array_header_1_0(fh, header)
        return fh.getvalue() + (b"" if a is None else a.tobytes())

    deflated, stored = tmp_path / "deflated.npz", tmp_path / "stored.npz"
    with zipfile.ZipFile(deflated, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("__npr_key__.npy", npy(np.array(blob)))
        zf.writestr("__npr_mac__.npy", npy(np.array("0" * 64)))
        with zf.open("data.npy", "w", force_zip64=True) as fh:     # 64 MB of zeros in some 64 kB
            fh.write(npy(None, (8 << 20,)))
            for _ in range(64):
                fh.write(bytes(1 << 20))
    with zipfile.ZipFile(stored, "w", zipfile.ZIP_STORED) as zf:
        zf.writestr("__npr_key__.npy", npy(np.array(blob)))
        zf.writestr("__npr_mac__.npy", npy(np.array("0" * 64)))
        zf.writestr("data.npy", npy(None, (400_000_000,)))             # 3.2 GB declared, no data
    assert deflated.stat().st_size < 1 << 20
    for path, why in ((deflated, "compressed"), (stored, "does not fit")):
        tracemalloc.start()
        t0 = time.perf_counter()
        try:
            with pytest.raises(cache.BadEntry, match=why):
                cache._read(path, blob)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < 2 << 20 and time.perf_counter() - t0 < 0.5, (path, peak)


def test_a_forged_stipple_point_entry_is_rebuilt(tmp_path, monkeypatch):
    from nprcli.resources import cache

    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path))
    builds = []

    def build():
        builds.append(1)
        return {"points": np.ones((10, 3), np.float32), "area": np.array([1.0])}

    check = cache.layout({"points": ("f", (None, 3)), "area": ("f", (1,))})
    cache.clear_memory()
    first = cache.cached_arrays("stipple-points", {"mesh": "abc"}, build, memory=False, check=check)
    [path] = list(tmp_path.glob("stipple-points-*.npz"))
    blob = cache._blob("stipple-points", {"mesh": "abc"})
    real = cache.secret
    monkeypatch.setattr(cache, "secret", lambda: b"k" * 32)
    cache.write_npz(path, blob, {"points": np.zeros((10, 3), np.float32), "area": np.array([1.0])})
    monkeypatch.setattr(cache, "secret", real)
    with pytest.warns(UserWarning, match="signature"):
        again = cache.cached_arrays("stipple-points", {"mesh": "abc"}, build, memory=False, check=check)
    assert len(builds) == 2 and np.array_equal(again["points"], first["points"])
    cache.write_npz(path, blob, {"points": np.zeros((10, 2), np.float32), "area": np.array([1.0])})
    with pytest.warns(UserWarning, match=r"points is \(10, 2\)"):
        cache.cached_arrays("stipple-points", {"mesh": "abc"}, build, memory=False, check=check)
    assert len(builds) == 3


def test_a_key_file_others_can_read_is_replaced(tmp_path, monkeypatch):
    from nprcli.resources import cache

    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(cache, "_SECRETS", {})
    key = tmp_path / f".key-{os.getuid()}"
    key.write_bytes(b"k" * 32)
    key.chmod(0o644)                                          # readable by all: anyone could sign
    got = cache.secret()
    assert got is not None and got != b"k" * 32 and key.stat().st_mode & 0o777 == 0o600
    assert key.read_bytes() == got


# --------------------------------------------------------------------------- stopped runs


@pytest.mark.slow      # a batch process and its two workers, stopped by signals
def test_sigterm_to_a_batch_of_two_workers_reports_every_finished_frame(tmp_path, engine):
    import signal
    import subprocess
    import sys
    import time

    write_mesh(ball(1), tmp_path / "m" / "ball.obj")
    root = tmp_path / "out"
    here = str(Path(__file__).resolve().parent)
    env = dict(os.environ, NPR_BATCH_RENDER="batch_faults:slow_render", NPR_TEST_RENDER_DELAY="0.03",
               PYTHONPATH=os.pathsep.join([here, *filter(None, [os.environ.get("PYTHONPATH")])]))
    proc = subprocess.Popen([sys.executable, "-m", "nprcli", "batch", str(tmp_path / "m" / "ball.obj"), "--style",
                             "toon", "--frames", "150", *TINY, "-o", str(root), "-q", "-j", "2"], env=env,
                            cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    while len(list(root.rglob("*.png"))) < 4:
        assert proc.poll() is None and time.time() < deadline, "the batch ended before it was stopped"
        time.sleep(0.01)
    proc.send_signal(signal.SIGSTOP)          # the workers go on: their results wait in the pipes
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    proc.send_signal(signal.SIGCONT)
    err = proc.communicate(timeout=60)[1].decode()
    assert proc.returncode == 130, err
    images = {p.relative_to(root).as_posix() for p in root.rglob("*.png")}
    rep = json.loads((root / "batch-report.json").read_text())
    done = {r["output"] for r in rep["results"] if r["status"] == "rendered"}
    assert rep["interrupted"] is True and 4 <= len(images) < 150
    assert done <= images and rep["pending"] == 150 - len(done), sorted(done - images)
    import hashlib

    for name in images - done:          # a worker stopped between an image and its record: not done
        record = root / f"{name}.json"
        assert not record.exists() or json.loads(record.read_text())["batch"]["image_sha256"] != \
            hashlib.sha256((root / name).read_bytes()).hexdigest(), name
    assert len(images - done) <= 2, sorted(images - done)         # at most one a worker
