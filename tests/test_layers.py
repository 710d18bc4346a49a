"""``--layers``: a mask per line type and the G-buffer maps (depth in the file's units,
camera-space normals, ids, N.V) beside each frame, listed in its sidecar."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cliutil import one_error_line, run
from conftest import write_mesh
from PIL import Image

pytestmark = pytest.mark.gl


def tilted_plane(tmp_path, n: int = 6):
    """A square grid on the plane through (40, -7, 12) with normal (1, 2, 5)/|.|, 30 units
    wide (Z up, far from the origin): (path, point on the plane, unit normal)."""
    import trimesh

    c = np.array([40.0, -7.0, 12.0])
    nrm = np.array([1.0, 2.0, 5.0]) / np.linalg.norm([1.0, 2.0, 5.0])
    a = np.cross(nrm, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(nrm, a)
    s = np.linspace(-15, 15, n)
    uu, vv = np.meshgrid(s, s)
    verts = c + uu.reshape(-1, 1) * a + vv.reshape(-1, 1) * b
    faces = []
    for i in range(n - 1):
        for j in range(n - 1):
            k = i * n + j
            faces += [[k, k + 1, k + n + 1], [k, k + n + 1, k + n]]
    path = tmp_path / "plane.obj"
    write_mesh(trimesh.Trimesh(verts, faces, process=False), path)
    return path, c, nrm


@pytest.mark.parametrize("ssaa", [1, 2])
@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_depth_is_camera_z_in_the_files_units(tmp_path, ssaa, projection):
    from nprcli import Renderer
    from nprcli.camera import project_points

    path, c, nrm = tilted_plane(tmp_path)
    r = Renderer(path, style="shaded", size=(120, 90), ssaa=ssaa, up="z", azimuth=20, elevation=35,
                 projection=projection, layers=True)
    fr = r.render_frame()
    cam = r.metadata(fr.camera)["camera"]
    depth = fr.layers["depth"]
    assert depth.shape == (90, 120) and depth.dtype == np.float32
    w2c, k = np.asarray(cam["world_to_camera"]), np.asarray(cam["K"])
    # every vertex: the depth at its pixel is the plane's depth along that pixel's centre ray
    import trimesh

    verts = trimesh.load(str(path), force="mesh", process=False).vertices
    uvz = project_points(cam, verts)
    i, j = np.divmod(np.arange(len(verts)), 6)
    inside = (i > 0) & (i < 5) & (j > 0) & (j < 5)          # off the plane's rim
    assert inside.sum() == 16
    col, row = np.floor(uvz[inside, 0]).astype(int), np.floor(uvz[inside, 1]).astype(int)
    pix = np.c_[col + 0.5, row + 0.5]
    # the plane in camera space: n.x = d
    n_cam = w2c[:3, :3] @ nrm
    d_cam = n_cam @ (w2c[:3, :3] @ c + w2c[:3, 3])
    xy = (pix - k[:2, 2]) / k[0, 0]
    if projection == "perspective":     # x = z * xy: z (n.(xy, 1)) = d
        z = d_cam / (xy @ n_cam[:2] + n_cam[2])
    else:                               # x = xy: z = (d - n.xy) / n_z
        z = (d_cam - xy @ n_cam[:2]) / n_cam[2]
    got = depth[row, col]
    # perspective depth comes from the hyperbolic depth buffer: 4e-5 relative on an NVIDIA
    # driver's (within 2e-5 on llvmpipe's); orthographic depth is linear
    assert np.allclose(got, z, rtol=1e-4 if projection == "perspective" else 2e-5), np.abs(got / z - 1).max()
    # and the vertex's own depth within the plane's change over half a pixel's diagonal
    assert np.allclose(got, uvz[inside, 2], rtol=0.02)
    # the normal map: the plane's normal in camera axes, facing the viewer
    normal = fr.layers["normal"].astype(np.float64)
    fg = depth > 0
    facing = n_cam if n_cam[2] < 0 else -n_cam
    assert np.abs(normal[fg] - facing).max() < 2e-3
    assert not normal[~fg].any() and not fr.layers["ndotv"][~fg].any()
    assert fr.layers["ids"].dtype == np.uint16 and (fr.layers["ids"][fg] == 1).all()
    assert not fr.layers["ids"][~fg].any()
    assert fr.layers["ndotv"][fg].min() > 0


def test_line_masks_cover_the_drawn_lines(tmp_path):
    import trimesh

    box = tmp_path / "box.obj"
    write_mesh(trimesh.creation.box((2.0, 1.0, 1.5)), box)
    out = tmp_path / "o" / "box.png"
    res = run(["render", str(box), "--style", "lines", "--size", "128x96", "--layers", "--quiet", "-o", str(out)])
    assert res.exit_code == 0, res.output
    meta = json.loads((out.parent / "box.png.json").read_text())
    names = meta["layers"]
    assert {"depth", "normal", "ids", "ndotv", "line-ridge", "line-contour"} <= set(names)
    for name, file in names.items():
        assert (out.parent / file).exists() and name in file
    frame = np.asarray(Image.open(out).convert("L")).astype(int)
    masks = np.stack([np.asarray(Image.open(out.parent / f)) for n, f in names.items() if n.startswith("line-")])
    ink = frame < 100
    assert ink.sum() > 100
    cover = masks.max(axis=0)
    assert (cover[ink] > 0).mean() > 0.99          # every inked pixel is in some mask
    assert (frame[cover > 200] < 128).mean() > 0.95  # and the masks' cores are ink
    ridge = np.asarray(Image.open(out.parent / names["line-ridge"]))
    assert ridge.max() == 255 and ridge.dtype == np.uint8
    # the maps: depth is float32 in the file's units
    depth = np.load(out.parent / names["depth"])
    assert depth.dtype == np.float32 and depth.shape == (96, 128) and depth.max() > 0


def test_line_layers_by_name_and_unknown_names(tmp_path):
    import trimesh

    box = tmp_path / "box.obj"
    write_mesh(trimesh.creation.box((2.0, 1.0, 1.5)), box)
    out = tmp_path / "box.png"
    res = run(["render", str(box), "--style", "lines", "--size", "64x64", "--layers", "--quiet", "-o", str(out),
               "--set", "output.line_layers=ridge,suggestive"])
    assert res.exit_code == 0, res.output
    meta = json.loads((tmp_path / "box.png.json").read_text())
    assert [n for n in meta["layers"] if n.startswith("line-")] == ["line-ridge"]
    assert "suggestive" in meta["layer_notes"][0]
    res = run(["render", str(box), "--style", "lines", "--size", "64x64", "--layers", "--quiet", "-o", str(out),
               "--set", "output.line_layers=ridge,contuor"])
    assert res.exit_code == 2
    line = one_error_line(res)
    assert "contuor" in line and "did you mean 'contour'" in line and "silhouette" in line
    assert "Traceback" not in res.output


def test_a_style_without_lines_writes_the_maps_and_says_so(tmp_path, sphere_path):
    out = tmp_path / "s.png"
    res = run(["render", str(sphere_path), "--style", "toon", "--size", "64x64", "--layers", "-o", str(out)])
    assert res.exit_code == 0, res.output
    notes = [ln for ln in res.output.splitlines() if ln.startswith("note:")]
    assert len(notes) == 1 and "draws no lines" in notes[0]
    meta = json.loads((tmp_path / "s.png.json").read_text())
    assert sorted(meta["layers"]) == ["depth", "ids", "ndotv", "normal"]
    assert "draws no lines" in meta["layer_notes"][0]
    assert np.load(tmp_path / "s.depth.npy").max() > 0


def test_no_layers_by_default(tmp_path, sphere_path):
    from nprcli import Renderer

    r = Renderer(sphere_path, style="lines", size=(48, 48))
    fr = r.render_frame()
    assert fr.layers is None and "layers" not in r.metadata(fr.camera)


def test_batch_manifest_layers_and_resume(tmp_path):
    import trimesh

    (tmp_path / "m").mkdir()
    write_mesh(trimesh.creation.box((2.0, 1.0, 1.5)), tmp_path / "m" / "box.obj")
    m = tmp_path / "m.toml"
    m.write_text('[defaults]\nlayers = true\nrender = { size = [48, 48] }\n'
                 '[[jobs]]\nmeshes = ["m/*.obj"]\nstyles = ["lines", "toon"]\nviews = { frames = 2 }\n')
    res = run(["batch", str(m), "-j", "0", "-q"], cwd=tmp_path)
    assert res.exit_code == 0, res.output
    out = tmp_path / "npr-out" if (tmp_path / "npr-out").exists() else tmp_path
    side = sorted(out.rglob("frame_0001.png.json"))
    assert len(side) == 2
    for s in side:
        meta = json.loads(s.read_text())
        lines = [n for n in meta["layers"] if n.startswith("line-")]
        assert bool(lines) == (meta["style"] == "lines"), meta["layers"]
        assert bool(meta.get("layer_notes")) == (meta["style"] == "toon")
        for f in meta["layers"].values():
            assert (s.parent / f).is_file()
        assert np.asarray(meta["camera"]["K"]).shape == (3, 3)
    # resume: nothing to do; a layer file gone: that frame again
    res = run(["batch", str(m), "-j", "0", "-q", "--resume"], cwd=tmp_path)
    rep = json.loads(next(tmp_path.rglob("batch-report.json")).read_text())
    assert not [r for r in rep["results"] if r["status"] == "rendered"]
    victim = side[0].parent / json.loads(side[0].read_text())["layers"]["depth"]
    victim.unlink()
    res = run(["batch", str(m), "-j", "0", "-q", "--resume"], cwd=tmp_path)
    rep = json.loads(next(tmp_path.rglob("batch-report.json")).read_text())
    assert len([r for r in rep["results"] if r["status"] == "rendered"]) == 1
    assert victim.is_file()
    # not a bool
    m.write_text('[defaults]\nlayers = "yes"\n[[jobs]]\nmeshes = ["m/*.obj"]\n')
    res = run(["batch", str(m), "-j", "0", "-q"], cwd=tmp_path)
    assert res.exit_code == 2 and "layers must be true or false" in one_error_line(res)


def test_turntable_layers_and_per_frame_cameras(tmp_path, sphere_path):
    out = tmp_path / "spin"
    res = run(["turntable", str(sphere_path), "--style", "lines", "--frames", "2", "--size", "48x48", "--layers",
               "--quiet", "-o", str(out)])
    assert res.exit_code == 0, res.output
    man = json.loads((out / "manifest.json").read_text())
    for v in man["frames"]:
        assert {"depth", "line-contour"} <= set(v["layers"])
        assert all((out / f).is_file() for f in v["layers"].values())
        assert np.asarray(v["camera"]["world_to_camera"]).shape == (4, 4)
    assert man["frames"][0]["camera"] != man["frames"][1]["camera"]
    res = run(["turntable", str(sphere_path), "--frames", "2", "--layers", "--quiet", "-o", str(tmp_path / "a.gif")])
    assert res.exit_code == 2 and "--layers" in one_error_line(res)


def test_ids_map_of_a_mesh_of_several_materials(tmp_path):
    """The sample has three materials: their ids come from the G-buffer, not from the
    coverage (the one-id shortcut)."""
    from nprcli import Renderer

    r = Renderer(None, style="lines", size=(96, 96), layers=True)
    ids = r.render_frame(30, 20).layers["ids"]
    assert ids.dtype == np.uint16 and ids.shape == (96, 96, 2)
    assert set(np.unique(ids[..., 1])) - {0} == {1, 2, 3}
    assert ((ids[..., 0] > 0) == (r.render_frame(30, 20).layers["depth"] > 0)).all()


def test_masks_of_a_supersampled_frame_and_an_svg(tmp_path):
    import trimesh

    box = tmp_path / "box.obj"
    write_mesh(trimesh.creation.box((2.0, 1.0, 1.5)), box)
    out = tmp_path / "box.png"
    res = run(["render", str(box), "--style", "lines", "--size", "80x60", "--ssaa", "2", "--layers", "--quiet",
               "-o", str(out)])
    assert res.exit_code == 0, res.output
    meta = json.loads((tmp_path / "box.png.json").read_text())
    frame = np.asarray(Image.open(out).convert("L")).astype(int)
    masks = np.stack([np.asarray(Image.open(tmp_path / f)) for n, f in meta["layers"].items() if n.startswith("line-")])
    assert masks.shape[1:] == (60, 80)
    assert (masks.max(axis=0)[frame < 100] > 0).mean() > 0.99
    assert np.load(tmp_path / meta["layers"]["depth"]).shape == (60, 80)
    svg = tmp_path / "box.svg"
    res = run(["render", str(box), "--style", "lines", "--size", "80x60", "--layers", "--quiet", "-o", str(svg)])
    assert res.exit_code == 0, res.output
    meta = json.loads((tmp_path / "box.svg.json").read_text())
    assert all((tmp_path / f).is_file() for f in meta["layers"].values())
    assert "box.line-ridge.png" in meta["layers"].values()


@pytest.mark.parametrize("mesh", ["box", "open", "sample"])
@pytest.mark.parametrize("ssaa", [1, 2])
def test_masks_of_types_without_a_segment_are_blank_without_being_drawn(tmp_path, monkeypatch, mesh, ssaa):
    """A line type the style draws but the view has no segment of gets a blank mask that
    is neither drawn nor read back; every mask is the same as when all are drawn."""
    import trimesh

    from nprcli import Renderer
    from nprcli.lines.types import LINE_TYPES
    from nprcli.passes.lines import LinesPass

    path = None
    if mesh == "box":
        path = write_mesh(trimesh.creation.box((2.0, 1.0, 1.5)), tmp_path / "box.obj")
    elif mesh == "open":                    # a cylinder without caps: boundaries
        tube = trimesh.creation.cylinder(0.5, 1.5, sections=24)
        side = np.abs(tube.face_normals[:, 2]) < 0.5
        path = write_mesh(trimesh.Trimesh(tube.vertices, tube.faces[side]), tmp_path / "open.obj")

    def frame():
        r = Renderer(path, style="lines", size=(96, 80), ssaa=ssaa, layers=True, azimuth=30, elevation=25)
        # the CPU's conversion, on any GL: its raw layers are the mask attachments themselves
        r.pipeline.maps_on_gpu = False
        ticket = r.pipeline.submit(r.mesh, r.camera(), 0)
        ticket.result()
        raw = dict(ticket.layers())
        ticket._layers = None
        ticket.layer_reads = None
        return raw, r.render_frame().layers

    raw, layers = frame()
    blank = [c for key, arr in raw.items() if isinstance(key, tuple) and arr is None for c in key[1]]
    drawn = [c for key, arr in raw.items() if isinstance(key, tuple) and arr is not None for c in key[1]]
    names = {code: f"line-{t.name}" for code, t in enumerate(LINE_TYPES)}
    assert blank and drawn and not set(blank) & set(drawn)
    assert len([k for k in raw if isinstance(k, tuple) and raw[k] is not None]) == -(-len(drawn) // 4)
    for c in blank:
        m = layers[names[c]]
        assert m.dtype == np.uint8 and m.shape == (80, 96) and not m.any()
    assert any(layers[names[c]].any() for c in drawn)
    if mesh == "open":
        assert layers["line-boundary"].any()

    # every type drawn, even those the style does not draw, the ridges in the fourth
    # attachment (codes backwards): the same masks
    monkeypatch.setattr(LinesPass, "mask_types", staticmethod(lambda s, t: (list(range(len(LINE_TYPES)))[::-1], ())))
    raw_all, layers_all = frame()
    assert not [k for k, arr in raw_all.items() if arr is None]
    assert [k[1] for k in raw_all if isinstance(k, tuple)][3] == (1, 0)
    assert list(layers_all) == list(layers)
    for name in layers:
        assert layers_all[name].tobytes() == layers[name].tobytes(), name


def test_the_files_of_blank_masks_are_written_and_listed(tmp_path):
    """A type the style draws but the view does not show still has its file: a blank
    mask, listed in the sidecar with the others."""
    import trimesh

    box = tmp_path / "box.obj"
    write_mesh(trimesh.creation.box((2.0, 1.0, 1.5)), box)
    out = tmp_path / "box.png"
    res = run(["render", str(box), "--style", "lines", "--size", "64x48", "--layers", "--quiet", "-o", str(out)])
    assert res.exit_code == 0, res.output
    names = json.loads((tmp_path / "box.png.json").read_text())["layers"]
    lines = [n for n in names if n.startswith("line-")]
    assert {"line-boundary", "line-material", "line-object", "line-ridge", "line-contour"} <= set(lines)
    for n in ("line-boundary", "line-material", "line-object"):
        mask = np.asarray(Image.open(tmp_path / names[n]))
        assert mask.shape == (48, 64) and mask.dtype == np.uint8 and not mask.any()
    assert np.asarray(Image.open(tmp_path / names["line-ridge"])).any()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "box.obj") == sorted(
        ["box.png", "box.png.json", *names.values()])
