"""Orientation, framing and the choice of side: measured on the images."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from cliutil import run
from conftest import alpha_mask, drawn_fraction, size_args, write_mesh
from PIL import Image

from nprcli.camera import AXES, axis_vector
from nprcli.mesh import from_trimesh
from nprcli.renderer import Renderer
from nprcli.views import auto_azimuth

TINY = [*size_args(96), "--background", "transparent", "--style", "shaded"]


def extent(mask: np.ndarray) -> tuple[int, int]:
    """(width, height) in pixels of the drawn pixels' bounding box."""
    ys, xs = np.nonzero(mask)
    return int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)


def box_along(axis: str, length=2.0, side=0.4) -> trimesh.Trimesh:
    ext = [side, side * 1.25, side * 0.8]
    ext["xyz".index(axis)] = length
    return trimesh.creation.box(extents=ext)


def marked_column(axis: str) -> trimesh.Trimesh:
    """A column along ``axis`` (e.g. '-x') with a wide cap at that signed end."""
    d = axis_vector(axis)
    column = box_along(axis[-1], 2.0, 0.3)
    cap = trimesh.creation.box(extents=np.where(d != 0, 0.3, 1.0))
    cap.apply_translation(d * 1.0)
    return trimesh.util.concatenate([column, cap])


def L_part() -> trimesh.Trimesh:
    """An L-shaped bracket (y up): two walls 2 long, 0.8 high, 0.2 thick, meeting at a corner."""
    a = trimesh.creation.box(extents=(2.0, 0.8, 0.2))
    a.apply_translation((0.0, 0.0, -0.9))
    b = trimesh.creation.box(extents=(0.2, 0.8, 2.0))
    b.apply_translation((-0.9, 0.0, 0.0))
    return trimesh.util.concatenate([a, b])


# --------------------------------------------------------------------------- orientation

@pytest.mark.parametrize("suffix, axis, up", [(".stl", "z", "z"), (".obj", "y", "y"), (".glb", "y", "y")])
def test_auto_up_follows_the_file_format(tmp_path, engine, suffix, axis, up):
    path = tmp_path / f"post{suffix}"
    write_mesh(box_along(axis), path)
    out = tmp_path / "post.png"
    res = run(["render", str(path), "-o", str(out), *TINY, "--elevation", "0"])
    assert res.exit_code == 0, res.output
    w, h = extent(alpha_mask(Image.open(out)))
    assert h > 3 * w, (w, h)                       # the tallest extent is vertical in the image
    meta = json.loads((tmp_path / "post.png.json").read_text())
    assert meta["camera"]["up"] == up and meta["config"]["camera"]["up"] == "auto"
    assert meta["mesh"]["format"] == suffix[1:]
    # one line says so when the axis is not +Y; none otherwise; -q silences it
    said = [ln for ln in res.stderr.splitlines() if not ln.startswith("wrote ")]
    if up == "z":
        assert said == ["post.stl: +Z taken as up (STL files are +Z up by the 3D-printing and CAD convention; "
                        "it stands on a flat base); --up y keeps +Y up"]
        assert "STL" in meta["camera"]["chosen"]["up"]
    else:
        assert said == []
    quiet = run(["render", str(path), "-o", str(out), *TINY, "-q"])
    assert quiet.exit_code == 0 and quiet.stderr == ""


@pytest.mark.parametrize("up", AXES)
def test_every_up_value_turns_the_marked_end_to_the_top(engine, up):
    m = from_trimesh(marked_column(up), name=f"column{up}")
    r = Renderer(m, "shaded", size=(96, 96), ssaa=1, background="transparent", up=up, elevation=0.0,
                 azimuth=30.0, projection="orthographic")
    a = alpha_mask(r.render())
    w, h = extent(a)
    assert h > 1.5 * w
    rows = np.nonzero(a.any(axis=1))[0]
    top, bottom = a[rows[:5]].sum(axis=1).mean(), a[rows[-5:]].sum(axis=1).mean()
    assert top > 2 * bottom, (top, bottom)         # the cap is up


@pytest.mark.parametrize("up, front", [("z", None), ("z", "x"), ("y", None), ("-x", "-y")])
def test_front_faces_azimuth_zero(engine, up, front):
    """A nose along the front axis: seen from azimuth 90 it points to the image's left."""
    front_axis = {"z": "-y", "y": "z"}[up] if front is None else front
    body = trimesh.creation.box(extents=np.where(axis_vector(up) != 0, 1.6, 0.6))
    nose = trimesh.creation.box(extents=np.where(axis_vector(front_axis) != 0, 0.8, 0.3))
    nose.apply_translation(axis_vector(front_axis) * 0.7)
    m = from_trimesh(trimesh.util.concatenate([body, nose]), name="nosed")
    r = Renderer(m, "shaded", size=(96, 96), ssaa=1, background="transparent", up=up, front=front,
                 elevation=0.0, projection="orthographic")
    a = alpha_mask(r.render(azimuth=90.0))
    cols = np.nonzero(a.any(axis=0))[0]
    left, right = a[:, cols[:4]].sum(), a[:, cols[-4:]].sum()
    assert left < right / 2, (left, right)         # the thin nose is on the left, the body's side on the right
    assert r.camera().front == front and r.camera().as_dict()["front"] == front_axis


@pytest.mark.parametrize("args, words", [
    (["--up", "w"], ["camera.up", "'w'", "'-z'"]),
    (["--up", "z", "--front", "-z"], ["parallel", "+Z", "--front"]),
    (["--front", "y"], ["parallel", "+Y"]),          # up auto = +Y for an OBJ
    (["--azimuth", "north"], ["camera.azimuth", "'auto'"]),
    (["--set", "camera.margin=1.08"], ["camera.margin", "[0, 0.9]"]),
])
def test_bad_view_values_exit_2_with_one_line(tmp_path, sphere_path, engine, args, words):
    res = run(["render", str(sphere_path), "-o", str(tmp_path / "x.png"), *TINY, *args])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: "), res.output
    assert all(w in lines[0] for w in words), lines[0]
    assert not (tmp_path / "x.png").exists()


# --------------------------------------------------------------------------- framing

@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_turntable_keeps_one_distance_and_fills_the_frame(engine, projection):
    m = from_trimesh(box_along("y", 2.0, 0.5), name="tall")
    r = Renderer(m, "shaded", size=(96, 96), ssaa=1, background="transparent", projection=projection)
    frames = list(r.turntable(8))
    dists = {(f.camera.distance, f.camera.half_height, f.camera.shift) for f in frames}
    assert len(dists) == 1                          # one framing for the whole turn: no breathing
    for f in frames:
        a = f.image[..., 3] > 0
        assert not (a[0].any() or a[-1].any() or a[:, 0].any() or a[:, -1].any())   # nothing clipped
        assert extent(a)[1] >= 0.8 * 96, (f.camera.azimuth, extent(a))            # the long side fills
    # the same framing for any number of frames: a turn is fitted, not the frames
    assert next(iter(r.turntable(3))).camera.distance == frames[0].camera.distance


def test_turntable_of_a_lying_box_never_clips(engine):
    m = from_trimesh(box_along("x", 2.0, 0.4), name="bar")
    r = Renderer(m, "shaded", size=(128, 96), ssaa=1, background="transparent")
    widths = []
    for f in r.turntable(12):
        a = f.image[..., 3] > 0
        assert not (a[0].any() or a[-1].any() or a[:, 0].any() or a[:, -1].any())
        widths.append(extent(a)[0])
    assert max(widths) >= 0.8 * 128


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_single_view_fits_the_silhouette_with_the_margin(engine, projection):
    m = from_trimesh(box_along("x", 2.0, 0.4), name="bar")
    for margin in (0.1, 0.3):
        r = Renderer(m, "shaded", size=(120, 120), ssaa=1, background="transparent", projection=projection,
                     margin=margin, azimuth=20.0)
        a = alpha_mask(r.render())
        w, h = extent(a)
        assert abs(w - (1 - margin) * 120) <= 2, (margin, w)      # the long side spans 1 - margin
        ys, xs = np.nonzero(a)
        assert abs((xs.min() + xs.max() + 1) / 2 - 60) <= 1.5     # centred by the lens shift
        assert abs((ys.min() + ys.max() + 1) / 2 - 60) <= 1.5


def test_lines_follow_the_raster_under_a_lens_shift(engine):
    """Per-view geometry (silhouette lines, projected on the CPU) stays on the GPU silhouette."""
    m = from_trimesh(L_part(), name="L")
    opts = dict(size=(128, 128), ssaa=1, azimuth=35.0)
    shaded = Renderer(m, "shaded", background="transparent", **opts)
    assert max(abs(s) for s in shaded.camera().shift) > 0.02    # off-centre: the shift matters here
    mask = alpha_mask(shaded.render())
    lines = np.asarray(Renderer(m, "lines", **opts).render().convert("L")) < 128
    from scipy.ndimage import binary_dilation, binary_erosion

    boundary = mask & ~binary_erosion(mask)
    near = binary_dilation(boundary, iterations=2)
    ys, xs = np.nonzero(lines & ~mask)
    assert lines.sum() > 200
    assert near[ys, xs].all()                      # no line pixel off the object but next to its edge


# --------------------------------------------------------------------------- the side shown

def test_auto_azimuth_shows_nearly_the_largest_silhouette(engine):
    m = from_trimesh(L_part(), name="L")
    kw = dict(size=(128, 128), ssaa=1, background="transparent", projection="orthographic")
    fixed = Renderer(m, "shaded", set=["camera.fit=turn"], **kw)   # one scale at every azimuth
    areas = {az: alpha_mask(fixed.render(azimuth=az)).sum() for az in range(0, 360, 10)}
    auto = Renderer(m, "shaded", **kw).camera()
    assert auto.notes["azimuth"]["auto"] is True
    chosen = alpha_mask(fixed.render(azimuth=auto.azimuth)).sum()
    assert chosen >= 0.95 * max(areas.values()), (auto.azimuth, chosen, max(areas.values()))
    assert chosen > 1.2 * min(areas.values())      # not an end-on view of an arm


def test_render_json_reports_the_view_and_turntables_start_at_zero(tmp_path, engine):
    path = tmp_path / "part.stl"
    write_mesh(trimesh.util.concatenate([box_along("z"), trimesh.creation.box(extents=(1.0, 0.2, 0.2))]), path)
    res = run(["render", str(path), "-o", str(tmp_path / "p.png"), *TINY, "--json", "-q"])
    cam = json.loads(res.stdout)["camera"]
    assert cam["up"] == "z" and cam["front"] == "-y" and cam["chosen"]["azimuth"]["auto"] is True
    assert 0 <= cam["azimuth"] < 360 and cam["distance"] > 1.0 and cam["fit"] == "view"
    res = run(["turntable", str(path), "--frames", "4", "-o", str(tmp_path / "spin"), *TINY, "--json", "-q"])
    summary = json.loads(res.stdout)
    assert summary["camera"]["azimuth"] == 0.0 and summary["camera"]["fit"] == "turn"
    manifest = json.loads((tmp_path / "spin" / "manifest.json").read_text())
    assert [f["azimuth"] for f in manifest["frames"]] == [0.0, 90.0, 180.0, 270.0]
    assert manifest["camera"]["distance"] == summary["camera"]["distance"]
    # --azimuth auto starts the turn at the side a single render shows
    res = run(["turntable", str(path), "--frames", "2", "--azimuth", "auto", "-o", str(tmp_path / "s2"), *TINY,
               "--json", "-q"])
    assert json.loads(res.stdout)["camera"]["azimuth"] == cam["azimuth"]


# --------------------------------------------------------------------------- Python API

def test_renderer_is_a_context_manager_and_close_is_idempotent(engine, sphere_mesh):
    with Renderer(sphere_mesh, "shaded", size=(48, 48), ssaa=1) as r:
        img = r.render(azimuth=0.0)
        assert r._pipeline is not None
    assert r.mesh is None and r._pipeline is None
    r.close()
    with pytest.raises(RuntimeError, match="closed"):
        r.render()
    assert img.size == (48, 48)


def test_render_result_displays_in_a_notebook(engine, sphere_mesh):
    import io

    import nprcli

    img = nprcli.render(sphere_mesh, "shaded", size=(40, 40), ssaa=1)
    png = img._repr_png_()                       # what Jupyter calls to show it
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(png))), np.asarray(img)) and drawn_fraction(img) > 0.1


def _around(a: float, b: float) -> float:
    """The angle between two azimuths, 0..180."""
    return abs((a - b + 180.0) % 360.0 - 180.0)


@pytest.mark.parametrize("turn", [0.0, 90.0, 180.0, 270.0])
def test_auto_azimuth_shows_a_figure_from_its_front_half(turn):
    """A person turned to face any way is shown from the side its feet point to, never
    from behind: the front comes from the shape, not from the file's axes."""
    from figures import FIGURES

    body = FIGURES["figure"]()                       # feet toward +z
    body.apply_transform(trimesh.transformations.rotation_matrix(np.radians(turn), (0, 1, 0)))
    m = from_trimesh(body, name="figure")
    az, info = auto_azimuth(m, "y", None, 20.0)
    facing = turn % 360.0                              # a +z front turned by `turn` about +y
    assert _around(az, facing) < 60.0, (turn, az, info)
    assert "by its feet" in info["front"]


def test_auto_azimuth_shows_an_animal_three_quarter():
    """A four-legged animal is shown three-quarter from the front (Blanz et al. 1999's
    preferred view), not side-on and not straight at its face."""
    from figures import FIGURES

    m = from_trimesh(FIGURES["animal"](), name="animal")    # head toward +z
    az, info = auto_azimuth(m, "y", None, 20.0)
    assert 20.0 <= _around(az, 0.0) <= 70.0, (az, info)


def test_auto_azimuth_shows_a_parts_detailed_face_over_its_flat_back():
    """A plate with tall bosses on one face: the camera sees the bosses, not the bare
    back, whichever way the plate faces (both sides have nearly the same silhouette; the
    bosses' sides are the surface a flat back lacks)."""
    for sign in (1.0, -1.0):
        plate = trimesh.creation.box((1.6, 1.0, 0.12))
        bosses = []
        for x in (-0.5, 0.0, 0.5):
            for y in (-0.25, 0.25):
                c = trimesh.creation.cylinder(0.12, 0.6, sections=24)
                c.apply_translation((x, y, sign * 0.36))
                bosses.append(c)
        m = from_trimesh(trimesh.util.concatenate([plate, *bosses]), name="plate")
        az, info = auto_azimuth(m, "y", None, 20.0)
        seen = 0.0 if sign > 0 else 180.0              # azimuth 0 looks at the +z face
        assert _around(az, seen) < 90.0, (sign, az, info)


def _reference_face_buffer(xy, depth, faces, res):
    """Pixel by pixel: the nearest triangle containing the pixel's centre, -1 for none."""
    out = np.full(res * res, -1)
    best = np.full(res * res, np.inf)
    cy, cx = np.mgrid[0:res, 0:res] + 0.5
    p = np.stack([cx.ravel(), cy.ravel()], axis=1)
    for f, (i, j, k) in enumerate(faces):
        a, b, c = xy[i], xy[j], xy[k]
        m = np.array([[a[0] - c[0], b[0] - c[0]], [a[1] - c[1], b[1] - c[1]]])
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        l0, l1 = np.linalg.solve(m, (p - c).T)
        inside = (l0 >= 0) & (l1 >= 0) & (l0 + l1 <= 1)
        z = l0 * depth[i] + l1 * depth[j] + (1 - l0 - l1) * depth[k]
        take = inside & (z < best)
        best[take], out[take] = z[take], f
    return out


@pytest.mark.parametrize("seed", range(4))
def test_face_buffer_is_the_nearest_triangle_over_each_pixel_centre(seed):
    """The auto view's raster, against a brute-force one: large and tiny triangles, thin
    one-row slivers, triangles reaching past every edge of the image, overlapping ones."""
    from nprcli.views import face_buffer

    rng = np.random.default_rng(seed)
    res = 24
    big = rng.uniform(-8, res + 8, (30, 3, 2))                   # past the edges too
    small = rng.uniform(0, res, (40, 1, 2)) + rng.uniform(-1.2, 1.2, (40, 3, 2))   # under a pixel or two
    flat = rng.uniform(0, res, (20, 1, 2)) + np.stack([rng.uniform(-9, 9, (20, 3)),
                                                      rng.uniform(-0.6, 0.6, (20, 3))], axis=-1)
    tris = np.concatenate([big, small, flat])
    xy = tris.reshape(-1, 2)
    depth = rng.uniform(0, 1, len(xy))
    faces = np.arange(len(xy)).reshape(-1, 3)
    got = face_buffer(xy, depth, faces, res)
    want = _reference_face_buffer(xy, depth, faces, res)
    assert got.shape == (res * res,) and (want >= 0).mean() > 0.5 and (want < 0).any()
    assert (got == want).mean() > 0.999, np.flatnonzero(got != want)


@pytest.mark.parametrize("given_normals", [False, True])
def test_side_scores_measure_silhouette_and_visible_surface(given_normals):
    """Of a 1.0 x 0.6 x 0.4 box (x, y, z), seen level: straight on, a silhouette of
    1.0 x 0.6 and that much surface; from 90 degrees, 0.4 x 0.6 (and so on round the back); from 45 degrees, the
    silhouette of the diagonal and the front and side faces' areas together.  With
    ``front="x"`` the box is turned, so its end is what azimuth 0 shows."""
    from nprcli.views import side_scores

    box = trimesh.creation.box(extents=(1.0, 0.6, 0.4))
    normals = box.face_normals if given_normals else None
    az = [0.0, 45.0, 90.0, 180.0, 270.0]
    scores = side_scores(box.vertices, box.faces, normals, "y", "z", 0.0, az, res=256)
    (a0, s0), (a45, s45), (a90, s90) = scores[:3]
    assert np.allclose(scores[3:], scores[[0, 2]], rtol=0.02)          # the back and the other end alike
    assert a0 == pytest.approx(0.6, rel=0.03) and s0 == pytest.approx(0.6, rel=0.03)
    assert a90 == pytest.approx(0.24, rel=0.03) and s90 == pytest.approx(0.24, rel=0.03)
    assert a45 == pytest.approx((1.0 + 0.4) / np.sqrt(2) * 0.6, rel=0.03)
    assert s45 == pytest.approx(0.6 + 0.24, rel=0.03)
    (t0, _), = side_scores(box.vertices, box.faces, normals, "y", "x", 0.0, [0.0], res=256)
    assert t0 == pytest.approx(0.24, rel=0.03)


def test_preference_peaks_at_three_quarters_either_way_round():
    """A three-quarter view is liked most, straight on less, the back least; the same
    either side of the front and for any turn of 360 degrees."""
    from nprcli.views import PREFERENCE, preference

    knots, values = np.asarray(PREFERENCE[0]), np.asarray(PREFERENCE[1])
    assert np.allclose(preference(knots), values)
    d = np.arange(0.0, 181.0, 7.5)
    assert np.allclose(preference(d), preference(-d)) and np.allclose(preference(d), preference(d + 360.0))
    assert np.allclose(preference(d), preference(d - 720.0))
    assert preference(np.array([35.0]))[0] == values.max() and preference(np.array([180.0]))[0] == values.min()
    assert preference(np.array([0.0]))[0] < preference(np.array([35.0]))[0]


def test_best_azimuth_reports_the_scores_of_the_side_it_chose():
    from nprcli.views import CANDIDATES, best_azimuth, side_scores

    part = L_part()
    az, info = best_azimuth(part.vertices * 0.4, part.faces, None, "y", "z", 20.0)
    scores = side_scores(part.vertices * 0.4, part.faces, None, "y", "z", 20.0)
    k = CANDIDATES.index(az)
    assert info["candidates"] == len(CANDIDATES)
    assert info["silhouette_area"] == round(float(scores[k, 0]), 5) > 0
    assert info["largest_silhouette_area"] == round(float(scores[:, 0].max()), 5) >= info["silhouette_area"]
    assert info["visible_surface"] == round(float(scores[k, 1]), 5) > 0
    assert 0 < info["score"] <= 1.0
    # where the model faces shifts the choice with it
    turned, _ = best_azimuth(part.vertices * 0.4, part.faces, None, "y", "z", 20.0, front_azimuth=180.0)
    assert turned != az
