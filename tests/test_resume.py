"""`--resume`'s record check (nprcli.batch.resume): a frame is skipped only when its record
matches the configuration, the view, the mesh, the other inputs and the image itself; each
part changed alone makes it render again (docs/batch.md, Resume). No rendering here: the
records are written as a worker writes them."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import replace
from pathlib import Path

import pytest

from nprcli.batch import resume
from nprcli.batch.plan import Item, Plan, Spec


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def done(tmp_path):
    """A finished frame: mesh, image, svg, a layer and the record that describes them."""
    mesh = tmp_path / "ball.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    out = tmp_path / "out" / "frame_0003.png"
    out.parent.mkdir()
    out.write_bytes(b"\x89PNG not really, but hashed all the same")
    out.with_suffix(".svg").write_text("<svg/>")
    (out.parent / "frame_0003.lines.png").write_bytes(b"layer")
    st = mesh.stat()
    spec = Spec(label="toon", style="toon", presets=[], sets={}, options={}, config_hash="c" * 64,
                size=(32, 32), sidecar=True)
    item = Item(id=0, job="j", mesh=str(mesh), mesh_label="ball", mesh_display="ball.obj", style_label="toon",
                spec=0, frame=3, azimuth=135.0, elevation=20.0, output=str(out))
    rec = {"config_sha256": spec.config_hash, "frame": 3, "azimuth": 135.0, "elevation": 20.0, "zoom": 1.0,
           "file": out.name, "inputs_sha256": "i" * 64, "mesh_sha256": _sha(mesh), "mesh_size": st.st_size,
           "mesh_mtime_ns": st.st_mtime_ns, "image_sha256": _sha(out), "svg_sha256": _sha(out.with_suffix(".svg"))}
    full = {resume.RECORD_KEY: rec, "layers": {"lines": "frame_0003.lines.png"}}

    def write(record=None, sidecar=True, **changes):
        body = dict(full, **({resume.RECORD_KEY: dict(rec, **changes)} if record is None else record))
        resume.record_path(out, sidecar).write_text(json.dumps(body))

    write()
    return item, spec, write


def test_a_matching_record_is_done(done):
    item, spec, _ = done
    assert resume.item_done(item, spec)
    assert resume.item_done(item, spec, inputs="i" * 64)


@pytest.mark.parametrize("field, value", [
    ("config_sha256", "d" * 64),         # another configuration (a --set, a preset, a style edit)
    ("frame", 4),                         # another frame number
    ("azimuth", 135.01),                  # another view: --frames changes the azimuths
    ("elevation", 20.5),                  # --elevation
    ("zoom", 1.01),                       # a random view's distance
    ("file", "frame_0004.png"),           # a record copied from (or written for) another image
    ("image_sha256", "0" * 64),           # the image is not the one recorded
    ("svg_sha256", "0" * 64),             # nor its vector lines
])
def test_each_changed_field_makes_the_frame_render_again(done, field, value):
    item, spec, write = done
    write(**{field: value})
    assert not resume.item_done(item, spec)


def test_view_and_frame_of_the_item_are_compared_not_just_read(done):
    item, spec, _ = done
    assert not resume.item_done(replace(item, frame=2), spec)
    assert not resume.item_done(replace(item, azimuth=134.9), spec)
    assert not resume.item_done(replace(item, elevation=-20.0), spec)
    assert not resume.item_done(replace(item, zoom=0.9), spec)
    assert not resume.item_done(item, replace(spec, config_hash="e" * 64))


def test_a_record_without_a_file_field_is_still_trusted(done):
    item, spec, write = done
    write(file=None)
    assert resume.item_done(item, spec)


def test_other_inputs_changed(done):
    item, spec, _ = done
    assert not resume.item_done(item, spec, inputs="j" * 64)


def test_a_missing_layer_svg_or_image_makes_it_render_again(done, tmp_path):
    item, spec, _ = done
    out = Path(item.output)
    (out.parent / "frame_0003.lines.png").unlink()
    assert not resume.item_done(item, spec)
    (out.parent / "frame_0003.lines.png").write_bytes(b"layer")
    assert resume.item_done(item, spec)
    out.with_suffix(".svg").unlink()
    assert not resume.item_done(item, spec)


def test_a_touched_mesh_is_hashed_an_edited_one_redone(done):
    item, spec, _ = done
    mesh = Path(item.mesh)
    st = mesh.stat()
    os.utime(mesh, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))   # same bytes, new time
    assert resume.item_done(item, spec)
    mesh.write_text(mesh.read_text() + "# edited\n")
    assert not resume.item_done(item, spec)


def test_an_edited_mesh_of_the_same_size_and_time_is_trusted_by_its_stamp(done):
    """Size and mtime unchanged: the record's stamp is trusted without hashing (the cheap path)."""
    item, spec, write = done
    write(mesh_sha256="0" * 64)
    assert resume.item_done(item, spec)
    write(mesh_sha256="0" * 64, mesh_size=1)
    assert not resume.item_done(item, spec)


@pytest.mark.parametrize("body", ["not json", "[]", '{"other": {}}', '{"batch": {"frame": "x"}}'])
def test_a_broken_record_is_not_done(done, body):
    item, spec, _ = done
    resume.record_path(item.output, spec.sidecar).write_text(body)
    assert not resume.item_done(item, spec)


def test_hidden_records_when_sidecars_are_off(done):
    item, spec, write = done
    hidden = replace(spec, sidecar=False)
    assert not resume.item_done(item, hidden)
    write(sidecar=False)
    assert resume.record_path(item.output, False).name == ".frame_0003.png.npr.json"
    assert resume.item_done(item, hidden)


def test_record_and_svg_paths():
    assert resume.record_path("/a/f.png", True) == Path("/a/f.png.json")
    assert resume.record_path("/a/f.png", False) == Path("/a/.f.png.npr.json")
    assert resume.svg_path("/a/f.png") == Path("/a/f.svg")


def test_config_hash_is_of_every_section_in_key_order():
    class C:
        def __init__(self, d):
            self.d = d

        def as_dict(self):
            return self.d

    a = resume.config_hash(C({"params": {"a": 1, "b": 2}, "output": {"x": 1}}))
    assert a == resume.config_hash(C({"output": {"x": 1}, "params": {"b": 2, "a": 1}}))
    assert a != resume.config_hash(C({"params": {"a": 1, "b": 3}, "output": {"x": 1}}))
    assert len(a) == 64 and int(a, 16) >= 0


def test_completed_items_uses_the_inputs_fingerprint(done, monkeypatch):
    item, spec, _ = done
    plan = Plan(source="m.toml", base=Path("."), root=Path("."), items=[item], specs=[spec], jobs=["j"])
    monkeypatch.setattr(resume._Inputs, "get", lambda self, s, m: "i" * 64)
    other = replace(item, id=1, frame=4)
    assert resume.completed_items(plan, [item, other], threads=2) == {0}
    assert resume.completed_items(plan, []) == set()
    monkeypatch.setattr(resume._Inputs, "get", lambda self, s, m: None)
    assert resume.completed_items(plan, [item]) == set()


def test_clean_partials_removes_only_this_runs_temporary_files(done, tmp_path):
    item, spec, _ = done
    out = Path(item.output)
    plan = Plan(source="m.toml", base=tmp_path, root=tmp_path, items=[item], specs=[spec], jobs=["j"])
    ours = [out.parent / f".{n}.abcd1234.part" for n in (out.name, "frame_0003.svg", "frame_0003.png.json")]
    theirs = [out.parent / ".frame_0004.png.abcd1234.part", out.parent / ".frame_0003.png.part"]
    for p in ours + theirs:
        p.write_bytes(b"half")
    assert resume.clean_partials(plan, [item]) == 3
    assert not any(p.exists() for p in ours) and all(p.exists() for p in theirs)
    assert resume.clean_partials(plan, [item]) == 0
    assert resume.clean_partials(plan, [replace(item, output=str(tmp_path / "gone" / "f.png"))]) == 0


def test_the_inputs_fingerprint_is_the_one_a_render_records(tmp_path):
    """``completed_items`` compares the fingerprint a worker records (``inputs_fingerprint``):
    the same for the same style and mesh, another for another style (its files), another when a
    file the mesh names (its MTL) changes; a style that cannot be resolved has none."""
    from nprcli.registry import registry
    from nprcli.renderer import resolve_config
    from nprcli.stylefiles import inputs_fingerprint

    mesh = tmp_path / "ball.obj"
    mesh.write_text("mtllib ball.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "ball.mtl").write_text("newmtl a\nKd 1 0 0\n")
    base = Spec(label="toon", style="toon", presets=[], sets={}, options={}, config_hash="c", size=(8, 8),
                sidecar=True)
    specs = [base, replace(base, style="hatching"), replace(base, style="no-such-style")]
    plan = Plan(source="m.toml", base=tmp_path, root=tmp_path, items=[], specs=specs, jobs=["j"])
    inputs = resume._Inputs(plan)
    first = inputs.get(0, str(mesh))
    style, config, _ = resolve_config("toon", [], {}, {}, ())
    assert first == inputs_fingerprint(style, config, str(mesh), registry(()).get)
    assert inputs.get(0, str(mesh)) == first
    assert inputs.get(1, str(mesh)) not in (None, first)
    assert inputs.get(2, str(mesh)) is None
    (tmp_path / "ball.mtl").write_text("newmtl a\nKd 0 1 0\n")
    assert inputs.get(0, str(mesh)) == first                  # one batch hashes each mesh's files once
    assert resume._Inputs(plan).get(0, str(mesh)) != first    # the next one sees the edit


def test_mesh_hashes_are_remembered_and_a_missing_mesh_has_none(tmp_path):
    mesh = tmp_path / "m.obj"
    mesh.write_text("v 0 0 0\n")
    hashes = resume._MeshHashes()
    first = _sha(mesh)
    assert hashes.get(str(mesh)) == first
    mesh.write_text("v 1 1 1\n")
    assert hashes.get(str(mesh)) == first                     # hashed once per batch
    assert hashes.get(str(tmp_path / "gone.obj")) is None


def test_a_record_reached_through_a_link_is_not_trusted(done, tmp_path):
    """Records have fixed names in the output folder: one that is a symbolic link (to a
    record that would match) is not read, so the frame renders again."""
    item, spec, _ = done
    rec = resume.record_path(item.output, spec.sidecar)
    elsewhere = tmp_path / "elsewhere.json"
    rec.rename(elsewhere)
    rec.symlink_to(elsewhere)
    assert not resume.item_done(item, spec)


def test_completed_items_compares_each_items_real_inputs(done):
    """Through the inputs fingerprint ``completed_items`` computes itself: a record with
    the right one is done, one with a stale one is not, per item and per spec."""
    from nprcli.registry import registry
    from nprcli.renderer import resolve_config
    from nprcli.stylefiles import inputs_fingerprint

    item, spec, write = done
    style, config, _ = resolve_config("toon", [], {}, {}, ())
    fp = inputs_fingerprint(style, config, item.mesh, registry(()).get)
    plan = Plan(source="m.toml", base=Path("."), root=Path("."), items=[item], specs=[spec], jobs=["j"])
    write(inputs_sha256=fp)
    assert resume.completed_items(plan, [item]) == {0}
    write(inputs_sha256="i" * 64)
    assert resume.completed_items(plan, [item]) == set()
    write(inputs_sha256=fp)
    other = replace(spec, style="hatching")
    plan2 = Plan(source="m.toml", base=Path("."), root=Path("."), items=[item], specs=[other, spec], jobs=["j"])
    assert resume.completed_items(plan2, [replace(item, spec=1)]) == {0}
    assert resume.completed_items(plan2, [replace(item, spec=0)]) == set()


@pytest.mark.parametrize("how", ["sets", "options", "preset"])
def test_a_texture_named_by_a_set_an_option_or_a_preset_is_an_input(tmp_path, how):
    """The image ``render.texture`` names is one of the frame's inputs however the
    configuration names it: editing it makes the fingerprint (so the frame) another."""
    from PIL import Image

    mesh = tmp_path / "ball.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    tex = tmp_path / "paper.png"
    Image.new("RGB", (4, 4), (200, 10, 10)).save(tex)
    base = Spec(label="toon", style="toon", presets=[], sets={}, options={}, config_hash="c", size=(8, 8),
                sidecar=True)
    if how == "sets":
        spec = replace(base, sets={"render": {"texture": str(tex)}})
    elif how == "options":
        spec = replace(base, options={"texture": str(tex)})
    else:
        preset = tmp_path / "paper.toml"
        preset.write_text(f'[render]\ntexture = "{tex}"\n')
        spec = replace(base, presets=[str(preset)])
    plan = Plan(source="m.toml", base=tmp_path, root=tmp_path, items=[], specs=[base, spec], jobs=["j"])
    plain, textured = resume._Inputs(plan).get(0, str(mesh)), resume._Inputs(plan).get(1, str(mesh))
    assert None not in (plain, textured) and plain != textured
    Image.new("RGB", (4, 4), (10, 200, 10)).save(tex)
    assert resume._Inputs(plan).get(1, str(mesh)) not in (None, textured)


def test_a_style_found_on_the_style_path_is_fingerprinted_with_its_files(tmp_path):
    import shutil

    from nprcli.paths import styles_dir

    mesh = tmp_path / "ball.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    shutil.copytree(styles_dir() / "toon", tmp_path / "mine" / "mytoon")
    spec = Spec(label="mytoon", style="mytoon", presets=[], sets={}, options={}, config_hash="c", size=(8, 8),
                sidecar=True)
    plan = Plan(source="m.toml", base=tmp_path, root=tmp_path, items=[], specs=[spec], jobs=["j"],
                style_path=(str(tmp_path / "mine"),))
    # and so is the style a painterly spec paints from (its params.reference), found there too
    painterly = replace(spec, label="painterly", style="painterly", sets={"params": {"reference": "mytoon"}})
    plan = replace(plan, specs=[spec, painterly])
    first = [resume._Inputs(plan).get(k, str(mesh)) for k in (0, 1)]
    assert None not in first
    toml = tmp_path / "mine" / "mytoon" / "style.toml"
    toml.write_text(toml.read_text() + "\n# edited\n")
    again = [resume._Inputs(plan).get(k, str(mesh)) for k in (0, 1)]
    assert None not in again and again[0] != first[0] and again[1] != first[1]


def test_config_hash_takes_numpy_values_and_paths():
    """A resolved configuration may hold numpy numbers and arrays, sets and paths: they hash
    as the plain values they are."""
    import numpy as np

    class C:
        def __init__(self, d):
            self.d = d

        def as_dict(self):
            return self.d

    plain = resume.config_hash(C({"render": {"size": [64, 48], "seed": 3, "texture": "/t.png"}}))
    numpy = resume.config_hash(C({"render": {"size": np.array([64, 48]), "seed": np.int64(3),
                                             "texture": Path("/t.png")}}))
    assert numpy == plain


def test_a_record_from_before_random_views_has_zoom_one(done):
    """Records written before the zoom was recorded describe an unzoomed view."""
    item, spec, write = done
    full = json.loads(resume.record_path(item.output, spec.sidecar).read_text())
    del full[resume.RECORD_KEY]["zoom"]
    resume.record_path(item.output, spec.sidecar).write_text(json.dumps(full))
    assert resume.item_done(item, spec)
    assert not resume.item_done(replace(item, zoom=1.5), spec)


def test_clean_partials_goes_on_past_a_folder_that_is_gone(done, tmp_path):
    item, spec, _ = done
    out = Path(item.output)
    gone = replace(item, id=1, output=str(tmp_path / "gone" / "frame_0000.png"))
    plan = Plan(source="m.toml", base=tmp_path, root=tmp_path, items=[gone, item], specs=[spec], jobs=["j"])
    part = out.parent / f".{out.name}.abcd1234.part"
    part.write_bytes(b"half")
    assert resume.clean_partials(plan, [gone, item]) == 1 and not part.exists()
