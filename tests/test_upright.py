"""`--up auto` from the geometry: objects written lying on their side, upside down or Z-up
stand upright; the file format's convention is a prior; explicit axes win."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from cliutil import run
from conftest import size_args, write_mesh
from figures import FIGURES, TURNS, turned
from PIL import Image

from nprcli.geometry import upright
from nprcli.mesh import from_trimesh, load_mesh

TINY = [*size_args(64), "--style", "shaded", "--background", "transparent"]


def up_of(path) -> str:
    return load_mesh(path).up_auto()[0]


@pytest.mark.parametrize("name", ["figure", "animal", "bust", "vase", "lamp", "car"])
@pytest.mark.parametrize("fmt", ["ply", "obj", "off"])
def test_objects_stand_upright_whichever_axis_their_file_has_up(tmp_path, name, fmt):
    mesh = FIGURES[name]()
    for up in TURNS:
        path = tmp_path / f"{name}_{up.replace('-', 'n')}.{fmt}"
        write_mesh(turned(mesh, up), path)
        assert up_of(path) == up, (name, up, fmt, load_mesh(path).up_auto()[1])


@pytest.mark.parametrize("name", ["table", "chair", "mug", "tower"])
def test_furniture_and_vessels_stand_on_their_legs_and_feet(tmp_path, name):
    """They rest as surely on a flat top, back or rim: legs and flat feet win over those."""
    for up in ("y", "z", "x", "-y"):
        path = tmp_path / f"{name}_{up.replace('-', 'n')}.ply"
        write_mesh(turned(FIGURES[name](), up), path)
        assert up_of(path) == up, (name, up)


def test_stl_keeps_its_z_convention_unless_the_geometry_clearly_disagrees(tmp_path):
    z_up = tmp_path / "bust_z.stl"
    write_mesh(turned(FIGURES["bust"](), "z"), z_up)
    assert load_mesh(z_up).up_auto() == ("z", "STL files are +Z up by the 3D-printing and CAD convention; "
                                              "it stands on a flat base")
    y_up = tmp_path / "bust_y.stl"
    write_mesh(FIGURES["bust"](), y_up)
    axis, why = load_mesh(y_up).up_auto()
    assert axis == "y" and "+Z up" in why and "tips over" in why


def test_gltf_keeps_its_specified_y_unless_turned_a_quarter_onto_a_clear_base(tmp_path):
    # a Z-up bust exported as glTF stands up: its cut base is unmistakable
    bust = tmp_path / "bust_z.glb"
    write_mesh(turned(FIGURES["bust"](), "z"), bust)
    assert up_of(bust) == "z"
    # an upside-down one is never turned over: glTF says +Y
    flipped = tmp_path / "bust_ny.glb"
    write_mesh(turned(FIGURES["bust"](), "-y"), flipped)
    assert up_of(flipped) == "y"
    # an asymmetric finned block with a gear below tips over on +Y, and could stand on the
    # end of its block: as a glTF it keeps +Y, as an OBJ it stands
    block = trimesh.creation.cylinder(radius=0.25, height=1.6, sections=24)
    block.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    parts = [block]
    for x in np.linspace(-0.7, 0.5, 9):
        fin = trimesh.creation.cylinder(radius=0.45, height=0.03, sections=24)
        fin.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
        fin.apply_translation((x, 0, 0))
        parts.append(fin)
    gear = trimesh.creation.cylinder(radius=0.3, height=0.08, sections=24)
    gear.apply_translation((0.62, -0.5, 0.25))
    parts.append(gear)
    engine = trimesh.util.concatenate(parts)
    write_mesh(engine, tmp_path / "engine.glb")
    assert up_of(tmp_path / "engine.glb") == "y"


def test_shapes_with_no_base_keep_the_convention(tmp_path):
    sphere = from_trimesh(trimesh.creation.icosphere(subdivisions=3), name="ball")
    assert sphere.up_auto() == ("y", "no side gives it a clear base")
    # a box rests on every side equally: the prior stays
    box = from_trimesh(trimesh.creation.box(extents=(1.0, 0.6, 0.8)), name="box")
    assert box.up_auto()[0] == "y"


@pytest.mark.parametrize("make", [
    lambda: trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]], [[0, 2, 1], [0, 3, 2]]),  # a flat quad
    lambda: trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]),                          # one triangle
    lambda: trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 0, 1], [0, 1e-9, 0.5]], [[0, 1, 2], [0, 2, 3]]),  # a sliver
    lambda: trimesh.util.concatenate([trimesh.creation.box(extents=(0.2, 0.2, 0.2)),                 # two apart
                                      trimesh.creation.icosphere(radius=0.3).apply_translation((3, 1, 0))]),
])
def test_degenerate_meshes_keep_the_convention_and_never_fail(make):
    m = from_trimesh(make(), name="odd")
    axis, why = m.up_auto()
    assert axis in upright.AXES and why
    ev = upright.evidence(np.zeros((2, 3)), np.zeros((0, 3), np.int64))
    assert upright.choose(ev, "y") == ("y", "no side gives it a clear base")


def test_flat_and_single_triangle_meshes_stay_as_they_are():
    quad = from_trimesh(trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]], [[0, 2, 1], [0, 3, 2]]),
                        name="quad")
    assert quad.up_auto()[0] == "y"


def _figure(path):
    """The object's pixels: opaque ones, whatever the image's mode."""
    return np.asarray(Image.open(path).convert("RGBA"))[..., 3] > 0


def test_render_says_what_it_chose_and_why_and_an_explicit_axis_wins(tmp_path, engine):
    path = tmp_path / "statue.ply"
    write_mesh(turned(FIGURES["figure"](), "z"), path)
    out = tmp_path / "s.png"
    res = run(["render", str(path), "-o", str(out), *TINY, "--elevation", "0", "--azimuth", "0"])
    assert res.exit_code == 0, res.output
    said = [ln for ln in res.stderr.splitlines() if not ln.startswith("wrote ")]
    assert said == ["statue.ply: +Z taken as up (it stands on a flat base with +Z up, and tips over with +Y up); "
                    "--up y keeps +Y up"]
    meta = json.loads((tmp_path / "s.png.json").read_text())
    assert meta["camera"]["up"] == "z" and "tips over with +Y up" in meta["camera"]["chosen"]["up"]
    ys, xs = np.nonzero(_figure(out))
    assert np.ptp(ys) > 2 * np.ptp(xs)                         # standing: taller than wide
    # --up y keeps it lying, and says nothing
    res = run(["render", str(path), "-o", str(out), *TINY, "--elevation", "0", "--azimuth", "0", "--up", "y"])
    assert res.exit_code == 0 and [ln for ln in res.stderr.splitlines() if not ln.startswith("wrote ")] == []
    ys, xs = np.nonzero(_figure(out))
    assert np.ptp(ys) < np.ptp(xs)
    assert json.loads((tmp_path / "s.png.json").read_text())["camera"]["up"] == "y"


def test_stl_read_as_y_up_says_so(tmp_path, engine):
    path = tmp_path / "bust.stl"
    write_mesh(FIGURES["bust"](), path)
    res = run(["render", str(path), "-o", str(tmp_path / "b.png"), *TINY])
    said = [ln for ln in res.stderr.splitlines() if not ln.startswith("wrote ")]
    assert len(said) == 1 and said[0].startswith("bust.stl: +Y taken as up (") and "--up z keeps +Z up" in said[0]


def test_the_choice_is_stored_with_the_mesh_in_the_disk_cache(tmp_path, monkeypatch):
    path = tmp_path / "lamp.obj"
    write_mesh(turned(FIGURES["lamp"](), "z"), path)
    first = load_mesh(path)
    assert first.up_auto()[0] == "z"
    from nprcli import meshcache

    meshcache.flush()
    monkeypatch.setattr(upright, "evidence", lambda *a, **k: pytest.fail("measured again"))
    again = load_mesh(path)
    assert again.up_auto() == first.up_auto()


def test_batch_and_the_python_api_take_the_same_auto(tmp_path, engine):
    from nprcli.renderer import Renderer

    path = tmp_path / "vase.off"
    write_mesh(turned(FIGURES["vase"](), "x"), path)
    assert Renderer(str(path), "shaded", size=(32, 32)).camera().up == "x"
    manifest = tmp_path / "jobs.toml"
    manifest.write_text('[[jobs]]\nmeshes = ["vase.off"]\nstyles = ["shaded"]\nrender = {size = [32, 32]}\n')
    res = run(["batch", str(manifest), "-q", "-o", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    sidecars = list((tmp_path / "out").rglob("*.png.json"))
    assert sidecars and all(json.loads(p.read_text())["camera"]["up"] == "x" for p in sidecars)


@pytest.mark.parametrize("name, up", [("chair", "x"), ("mug", "z")])
def test_gltf_of_a_symmetric_object_lying_on_its_side_stands_up(tmp_path, name, up):
    """A chair or a mug exported lying down: the side it lies on is across its mirror
    plane (left to right, a chair is symmetric), so that side is never its up, and the
    quarter turn onto its legs or foot is taken even in a glTF."""
    path = tmp_path / f"{name}.glb"
    write_mesh(turned(FIGURES[name](), up), path)
    assert up_of(path) == up, load_mesh(path).up_auto()


def test_a_box_symmetric_every_way_keeps_its_axis_and_a_panel_is_seen_face_on():
    """Sampling makes a box's mirror planes a little unequal: none of them rules out its up.
    A plaque standing thin front to back (a relief, a sign) keeps +Y: lying it would be
    seen edge on."""
    pair = trimesh.util.concatenate([trimesh.creation.box((1, 1, 1)).apply_translation((x, 0, 0))
                                     for x in (-0.5, 0.5)])
    assert from_trimesh(pair, name="pair").up_auto() == ("y", "it stands on a flat base")
    plaque = trimesh.util.concatenate([trimesh.creation.box((1.6, 1.2, 0.1)),
                                       trimesh.creation.box((0.4, 0.3, 0.1)).apply_translation((0.2, 0.1, 0.1))])
    assert from_trimesh(plaque, name="plaque").up_auto() == ("y", "it is a panel, seen face on")
    # the same plaque lying in a Y-up file (thin along Y) is no panel across +Z: it lies
    lying = plaque.copy().apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    assert from_trimesh(lying, name="lying").up_auto()[0] in ("y", "-y")
