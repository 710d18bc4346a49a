"""The `lines` style: geometric feature lines, measured on the images they make."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from cliutil import run
from conftest import analytic_sphere_radius_px, box_and_cylinder, drawn_fraction, step_block
from scipy.ndimage import distance_transform_edt

from nprcli.geometry.features import extract_feature_edges
from nprcli.mesh import from_trimesh
from nprcli.renderer import Renderer
from nprcli.svg import svg_polylines, write_svg_text

pytestmark = pytest.mark.gl   # every test here renders

CAM = dict(azimuth=30.0, elevation=25.0)
LUMA = np.array([0.3, 0.59, 0.11])


@pytest.fixture(scope="module")
def cube():
    return from_trimesh(trimesh.creation.box(), name="cube")


@pytest.fixture(scope="module")
def part():
    return from_trimesh(box_and_cylinder(), name="part")


def render(mesh, style="lines", size=192, sets=(), ssaa=1, sizes="absolute", **kw):
    """Render with widths in output pixels (``sizes``: render.pixel_sizes), as these tests
    measure them."""
    cam = {**CAM, **kw}
    sets = [f"render.pixel_sizes={sizes}", *sets]
    r = Renderer(mesh, style, size=(size, size), ssaa=ssaa, background="transparent", set=sets, **cam)
    img = np.asarray(r.render().convert("RGBA")).astype(np.float64) / 255.0
    return r, img


def ink_mask(img):
    """Line pixels of a `lines` render over the white fill: dark and opaque."""
    return (img[..., 3] > 0.5) & (img[..., :3] @ LUMA < 0.5)


def ink_amount(img):
    """Darkness x opacity summed over the image (antialiasing counts fractionally)."""
    return float(((1.0 - img[..., :3] @ LUMA) * img[..., 3]).sum())


def shading_features(mesh, **kw):
    """Crease pixels (an intensity jump between neighbouring object pixels of the
    `shaded` rendering) and silhouette pixels (object pixels next to background)."""
    _, sh = render(mesh, "shaded", **kw)
    cov = sh[..., 3] > 0.5
    lum = sh[..., :3] @ LUMA
    jump = np.zeros_like(cov)
    for a, b in (((slice(0, -1),), (slice(1, None),)), ((slice(None), slice(0, -1)), (slice(None), slice(1, None)))):
        j = (np.abs(lum[a] - lum[b]) > 0.05) & cov[a] & cov[b]
        jump[a] |= j
        jump[b] |= j
    inner = cov.copy()
    inner[1:-1, 1:-1] = cov[1:-1, 1:-1] & cov[:-2, 1:-1] & cov[2:, 1:-1] & cov[1:-1, :-2] & cov[1:-1, 2:]
    return jump, cov & ~inner


def project(r, points):
    """Model-space points -> output pixel coordinates (x right, y down)."""
    cam = r.camera()
    m = cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix()
    hom = np.c_[points, np.ones(len(points))] @ m.T
    ndc = hom[:, :2] / hom[:, 3:4]
    return np.c_[(ndc[:, 0] * 0.5 + 0.5) * cam.width, (0.5 - ndc[:, 1] * 0.5) * cam.height]


def hidden_edge_samples(r, mesh):
    """Pixel positions along the middle of the cube's three edges that meet at the
    corner farthest from the eye (hidden behind the front faces)."""
    fe = extract_feature_edges(mesh.vertices, mesh.faces, crease_angle=30.0)
    eye = r.camera().eye_in_model()
    far = int(np.argmax(np.linalg.norm(mesh.vertices - eye, axis=1)))
    back = fe.edges[(fe.edges == far).any(axis=1) & (fe.kind != 0)]
    assert len(back) == 3
    t = np.linspace(0.25, 0.75, 24)[:, None]
    pts = np.concatenate([mesh.vertices[a] * (1 - t) + mesh.vertices[b] * t for a, b in back])
    return project(r, pts)


# ------------------------------------------------------------------ correctness


@pytest.mark.parametrize("which", ["cube", "part"])
def test_creases_in_the_shading_are_lines_and_nothing_else_is(which, request):
    mesh = request.getfixturevalue(which)
    jump, sil = shading_features(mesh)
    assert jump.sum() > 200  # the scene really shows creases
    _, img = render(mesh)
    ink = ink_mask(img)
    near_ink = distance_transform_edt(~ink) <= 2.0
    assert near_ink[jump].mean() >= 0.95
    far_from_features = distance_transform_edt(~(jump | sil)) > 2.0
    assert far_from_features[ink].mean() <= 0.05
    assert ink.sum() > 0.8 * (jump | sil).sum()  # lines along every feature, not specks


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_back_edges_are_not_drawn_unless_asked(cube, projection):
    r, img = render(cube, projection=projection)
    pts = np.round(hidden_edge_samples(r, cube)).astype(int)
    # where a hidden edge passes behind a visible one the visible line is expected
    jump, sil = shading_features(cube, projection=projection)
    clear = distance_transform_edt(~(jump | sil)) > 3.0
    pts = pts[clear[pts[:, 1], pts[:, 0]]]
    assert len(pts) > 40
    ink = distance_transform_edt(~ink_mask(img)) <= 1.0
    assert not ink[pts[:, 1], pts[:, 0]].any()
    # faint: drawn, light grey
    _, faint = render(cube, sets=['params.hidden="faint"', "params.hidden_alpha=0.4"], projection=projection)
    lum = faint[..., :3] @ LUMA
    vals = np.array([lum[y - 1:y + 2, x - 1:x + 2].min() for x, y in pts])
    assert (vals < 0.85).mean() > 0.9 and (vals > 0.4).all()
    # dashed: about half of the hidden edges' length inked
    _, dashed = render(cube, sets=['params.hidden="dashed"', "params.hidden_alpha=1.0",
                                   "params.dash_length=8", "params.hidden_width=1.0"], projection=projection)
    d_ink = distance_transform_edt(~ink_mask(dashed)) <= 1.0
    frac = d_ink[pts[:, 1], pts[:, 0]].mean()
    assert 0.25 <= frac <= 0.8
    # hidden lines only add ink: the visible lines are there in all three
    assert not (ink_mask(img) & ~ink_mask(dashed)).any()
    assert not (ink_mask(img) & ~(faint[..., :3] @ LUMA < 0.5)).any()


def test_per_type_colours_and_switches():
    block = from_trimesh(step_block(), name="step")
    # mesh silhouette edges (not the default smooth contours) carry their own colour
    sets = ['params.ridge_color="#ff0000"', 'params.valley_color="#0000ff"', 'params.silhouette_color="#00ff00"',
            "params.smooth_contours=false"]
    _, img = render(block, sets=sets)
    rgb = img[..., :3]
    opaque = img[..., 3] > 0.9
    red = opaque & (rgb[..., 0] > 0.7) & (rgb[..., 1] < 0.3) & (rgb[..., 2] < 0.3)
    blue = opaque & (rgb[..., 2] > 0.7) & (rgb[..., 0] < 0.3) & (rgb[..., 1] < 0.3)
    green = opaque & (rgb[..., 1] > 0.7) & (rgb[..., 0] < 0.3) & (rgb[..., 2] < 0.3)
    assert red.sum() > 100 and green.sum() > 100
    assert blue.sum() > 20  # the valley in the step
    _, no_crease = render(block, sets=[*sets, "params.crease=false"])
    assert ink_mask(no_crease).sum() < ink_mask(img).sum()
    _, no_sil = render(block, sets=[*sets, "params.silhouette=false"])
    g2 = (no_sil[..., 1] > 0.7) & (no_sil[..., 0] < 0.3) & (no_sil[..., 3] > 0.9)
    assert g2.sum() == 0


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
@pytest.mark.parametrize("smooth", [True, False])
def test_smooth_contours_follow_the_analytic_silhouette(sphere_mesh, smooth, projection):
    """The outline of a sphere -- smooth contours (the default) or mesh silhouette edges,
    in either projection -- is the analytic circle: centred on it within a fraction of a
    pixel, no ink a line's half width off it, and ink all the way round."""
    sets = [] if smooth else ["params.smooth_contours=false"]
    r, img = render(sphere_mesh, size=160, sets=sets, azimuth=17.0, elevation=12.0, projection=projection)
    assert r.config.params["smooth_contours"] is smooth and r.camera().projection == projection
    ys, xs = np.nonzero(ink_mask(img))
    d = np.hypot(xs + 0.5 - 80, ys + 0.5 - 80)
    expected = analytic_sphere_radius_px(r.camera())
    assert np.abs(d - expected).max() < 1.5
    assert abs(np.mean(d - expected)) < 0.25
    assert len(xs) > 2 * np.pi * expected  # closed, no gaps
    az = np.floor((np.arctan2(ys + 0.5 - 80, xs + 0.5 - 80) + np.pi) / (2 * np.pi) * 96) % 96
    assert len(np.unique(az)) == 96


def lidded_box():
    """A unit cube whose top is an object of its own: its four edges are creases and
    object borders at once, the other eight creases only."""
    box = trimesh.creation.box()
    lid = box.face_normals[:, 1] > 0.5
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.Trimesh(box.vertices, box.faces[lid]), node_name="lid", geom_name="lid")
    scene.add_geometry(trimesh.Trimesh(box.vertices, box.faces[~lid]), node_name="body", geom_name="body")
    return from_trimesh(scene, name="lidded")


@pytest.mark.parametrize("border", [False, True])
def test_contour_pieces_on_crease_and_border_edges_are_kept_when_creases_are_off(monkeypatch, border):
    """With creases (and borders) off, the outline of a box still runs along its edges:
    the contour's pieces on crease and border edges are drawn, whole, as contour lines
    (with borders on, an edge that is both is drawn once, as a border)."""
    import nprcli.passes.lines as PL
    from nprcli.geometry import features as F
    from nprcli.lines.sources import feature_edges, view_of
    from nprcli.lines.types import CONTOUR, MATERIAL_BORDER, OBJECT_BORDER

    seen = []
    real = PL.view_strokes
    monkeypatch.setattr(PL, "view_strokes", lambda *a, **k: seen.append(real(*a, **k)) or seen[-1])
    mesh = lidded_box()
    r, img = render(mesh, size=128, sets=["params.crease=false", f"params.border={str(border).lower()}"])
    _, lines, _ = seen[-1]
    fe = feature_edges(mesh, 40.0)
    view = view_of(r.camera())
    sil = F.silhouette_edges(fe, None, view.position, view.orthographic, view.direction)
    assert len(sil) == 6                                     # the hexagon outline
    on_border = (fe.kind[sil] & F.OBJECT) != 0
    assert np.all((fe.kind[sil] & F.CREASE) != 0) and 0 < on_border.sum() < 6
    drawn = lines.edges >= 0
    assert sorted(lines.edges[drawn & (lines.types == CONTOUR)].tolist()) == sorted(
        sil[~on_border if border else slice(None)].tolist())
    if border:
        borders = np.isin(lines.types, (MATERIAL_BORDER, OBJECT_BORDER))
        assert set(sil[on_border].tolist()) <= set(lines.edges[borders].tolist())
    # each contour piece on an edge is the whole edge
    on_edge = drawn & (lines.types == CONTOUR)
    v = np.asarray(mesh.vertices, np.float64)
    ends = v[fe.edges[lines.edges[on_edge]]]
    pieces = lines.segments[on_edge]
    np.testing.assert_allclose(np.linalg.norm(pieces[:, 0] - pieces[:, 1], axis=1),
                               np.linalg.norm(ends[:, 0] - ends[:, 1], axis=1), rtol=1e-9)
    # and in the frame: ink along the whole outline
    t = np.linspace(0.1, 0.9, 17)[:, None]
    pts = np.concatenate([v[a] * (1 - t) + v[b] * t for a, b in fe.edges[sil]])
    px = np.round(project(r, pts) - 0.5).astype(int)
    near = distance_transform_edt(~ink_mask(img)) <= 1.5
    assert near[px[:, 1], px[:, 0]].all()


# ------------------------------------------------------------------ width


def test_doubling_the_width_doubles_the_ink(part):
    _, thin = render(part, sets=["params.line_width=2"], ssaa=2)
    _, thick = render(part, sets=["params.line_width=4"], ssaa=2)
    ratio = ink_amount(thick) / ink_amount(thin)
    assert 1.7 <= ratio <= 2.2, ratio


def test_width_is_in_output_pixels_at_any_ssaa_and_relative_scales(part):
    _, a = render(part, sets=["params.line_width=3"], ssaa=1)
    _, b = render(part, sets=["params.line_width=3"], ssaa=3)
    assert 0.85 <= ink_amount(b) / ink_amount(a) <= 1.15
    # relative sizes (the default): pixels at a 1024-px height, so a 384-pixel image gets 3/8
    _, rel = render(part, size=384, sets=["params.line_width=4"], ssaa=2, sizes="relative")
    _, absw = render(part, size=384, sets=["params.line_width=1.5"], ssaa=2)
    assert 0.9 <= ink_amount(rel) / ink_amount(absw) <= 1.1


def test_line_width_settable_from_the_command_line_syntax(part):
    r, img = render(part, sets=["params.line_width=3"])
    assert r.config.params["line_width"] == 3.0


# ------------------------------------------------------------------ fill, caching


def test_no_fill_leaves_lines_over_the_background(cube):
    _, img = render(cube, sets=['params.fill="#ffffff00"'], ssaa=2)
    alpha = img[..., 3]
    lines = alpha > 0.02
    assert 0.02 < lines.mean() < 0.2  # only the lines are opaque
    assert (img[..., :3][alpha > 0.9] @ LUMA).max() < 0.05  # and they are black


def test_feature_edges_are_extracted_once_per_mesh(part, monkeypatch):
    import nprcli.lines.sources as L

    calls = []
    real = L.F.extract_feature_edges
    monkeypatch.setattr(L.F, "extract_feature_edges", lambda *a, **k: calls.append(1) or real(*a, **k))
    mesh = from_trimesh(box_and_cylinder(), name="fresh")
    r = Renderer(mesh, "lines", size=(96, 96), ssaa=1)
    for az in (0, 40, 80):
        r.render_frame(azimuth=az)
    assert len(calls) == 1
    r.restyle("lines", set=["params.crease_angle=60"], size=(96, 96), ssaa=1)
    r.render_frame()
    assert len(calls) == 2  # a new crease angle is a new extraction


# ------------------------------------------------------------------ SVG


def rasterise(polylines, size, width):
    from PIL import Image, ImageDraw

    im = Image.new("L", size, 0)
    d = ImageDraw.Draw(im)
    r = width / 2.0
    for pl in polylines:
        pts = [tuple(p) for p in pl]
        d.line(pts, fill=255, width=max(1, int(round(width))))
        for x, y in (pts[0], pts[-1]):
            d.ellipse((x - r, y - r, x + r, y + r), fill=255)
    return np.asarray(im) > 127


@pytest.mark.parametrize("ssaa", [1, 2])
def test_svg_polylines_match_the_png_lines(part, tmp_path, ssaa):
    import xml.etree.ElementTree as ET

    r = Renderer(part, "lines", size=(192, 192), ssaa=ssaa, background="white",
                 set=["params.line_width=2"], **CAM)
    frame = r.render_frame()
    path = tmp_path / "drawing.svg"
    write_svg_text(path, r.vector_lines(frame.camera).svg_text())
    root = ET.parse(path).getroot()
    assert root.tag.endswith("svg") and root.get("viewBox") == "0 0 192 192"
    groups = {g.get("id") for g in root.iter("{http://www.w3.org/2000/svg}g")}
    assert {"contour", "crease-ridge"} <= groups      # the smooth contour (default) and creases
    polylines = svg_polylines(path)
    assert polylines and all(len(p) >= 2 for p in polylines)
    # chained: far fewer polylines than segments
    assert len(polylines) < 60
    png = ink_mask(frame.image.astype(np.float64) / 255.0)
    svg = rasterise(polylines, (192, 192), 2.0)
    assert (distance_transform_edt(~svg)[png] <= 1.0).mean() >= 0.95
    assert (distance_transform_edt(~png)[svg] <= 1.0).mean() >= 0.95


def test_svg_from_the_cli_and_no_vector_output_for_raster_styles(tmp_path, engine):
    out = tmp_path / "sample.svg"
    res = run(["render", "--style", "lines", "--size", "96x96", "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    assert svg_polylines(out)
    res = run(["render", "--style", "shaded", "--size", "64x64", "-o",
                                    str(tmp_path / "x.svg"), "-q"])
    assert res.exit_code == 2 and "no vector output" in res.output


# ------------------------------------------------------------------ look-ahead


def test_turntable_strokes_computed_ahead_in_processes_draw_the_same_frames(monkeypatch):
    """``look_ahead``: the strokes of every view come from worker processes (forked from
    this one; forced here with NPR_LINE_WORKERS: a 2-core software rasteriser keeps them
    in the rendering process by default) and the frames are the very same as computed in
    the rendering process."""
    import nprcli.lines.ahead as A

    mesh = from_trimesh(trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=48,
                                               minor_sections=24))
    r = Renderer(mesh, "suggestive", size=(96, 96))
    plain = [fr.image for fr in r.turntable(6)]
    hits = []
    take = A.StrokeAhead.take

    def counted(self, *args):
        got = take(self, *args)
        hits.append(got is not None)
        return got
    monkeypatch.setattr(A.StrokeAhead, "take", counted)
    monkeypatch.setenv(A.AHEAD_ENV, "2")
    ahead = [fr.image for fr in r.turntable(6, look_ahead=True)]
    assert hits == [True] * 6
    assert all(np.array_equal(a, b) for a, b in zip(plain, ahead))
    assert plain[0].min() < 128                      # lines were drawn at all
    # by itself: on hardware rasterisers with 8 cores or more, for 24 views or more,
    # the cores less two (at most 12), within the memory budget
    import nprcli.output as O

    monkeypatch.delenv(A.AHEAD_ENV)
    monkeypatch.setattr(O, "usable_cores", lambda: 16)
    assert A.ahead_workers(360, software=False) == 12 and A.ahead_workers(24, software=False) == 12
    assert A.ahead_workers(360, software=True) == 0 and A.ahead_workers(23, software=False) == 0
    assert A.ahead_workers(360, software=False, mesh_nbytes=400 << 20) == 3
    monkeypatch.setattr(O, "usable_cores", lambda: 6)
    assert A.ahead_workers(360, software=False) == 0


def test_a_flat_fill_renders_no_light_target(cube):
    """Numbers that are 0 are compile-time constants too (PARAM_FILL_SHADING_ZERO): the
    default flat fill compiles without the light, so the geometry pass writes one target
    (a third of a 1024^2 line frame of a scan on llvmpipe)."""
    flat = Renderer(cube, "lines", size=(64, 64))
    img = np.asarray(flat.render().convert("L"))
    assert flat.pipeline.gbuffer_targets == ["gbuffer.normal"]
    shaded = Renderer(cube, "lines", size=(64, 64), set=["params.fill_shading=1"])
    img2 = np.asarray(shaded.render().convert("L"))
    assert "gbuffer.light" in shaded.pipeline.gbuffer_targets and img2.mean() < img.mean()


@pytest.mark.parametrize("ssaa", [1, 2])
@pytest.mark.parametrize("fill", ["#ffffff", "#ffffff00"])
def test_the_resolve_composites_the_line_layer_and_strokes_are_computed_once(part, monkeypatch, ssaa, fill):
    """The last lines pass of a frame leaves its layer to the final resolve instead of
    compositing it in a full-screen pass of its own: the same image (at ssaa 1 the very
    same; supersampled within 1/255, the composite no longer rounds to 8 bits before the
    box filter), over a fill and over a transparent background; and the view's strokes
    are computed once a frame, in ``begin`` while the geometry rasterises."""
    import nprcli.passes.lines as PL

    strokes, composites = [], []
    view_strokes, draw = PL.view_strokes, PL.draw_fullscreen
    monkeypatch.setattr(PL, "view_strokes", lambda *a, **k: strokes.append(1) or view_strokes(*a, **k))
    monkeypatch.setattr(PL, "draw_fullscreen", lambda *a, **k: composites.append(1) or draw(*a, **k))
    r = Renderer(part, "lines", size=(128, 128), ssaa=ssaa, background="transparent",
                 set=[f'params.fill="{fill}"', 'params.hidden="faint"'], **CAM)
    fused = r.render_array().astype(int)
    assert composites == [] and strokes == [1]
    r.pipeline.overlay_allowed = False
    plain = r.render_array().astype(int)
    assert composites == [1] and strokes == [1, 1]
    assert np.abs(fused - plain).max() <= ssaa - 1
    ink = (plain[..., 3] > 128) & (plain[..., :3].max(axis=-1) < 64)
    assert ink.sum() > 300                                   # lines were drawn


def test_view_independent_lines_are_chained_once_per_mesh(monkeypatch):
    """Creases, boundaries and borders are the same segments in every view: over a
    turntable they are chained once (remembered on the mesh by the segments' bytes), the
    contours of each view every time, and the frames are those of chaining afresh."""
    import nprcli.lines.strokes as S

    calls = []
    chain = S.chain_flat
    monkeypatch.setattr(S, "chain_flat", lambda seg, tol: calls.append(len(seg)) or chain(seg, tol))
    r = Renderer(from_trimesh(box_and_cylinder(), name="part-a"), "lines", size=(96, 96))
    remembered = [fr.image for fr in r.turntable(4)]
    per_view = len(calls)
    monkeypatch.setattr(S, "CHAIN_MEMORY", 0)            # nothing remembered: chained every view
    calls.clear()
    r = Renderer(from_trimesh(box_and_cylinder(), name="part-b"), "lines", size=(96, 96))
    fresh = [fr.image for fr in r.turntable(4)]
    assert all(np.array_equal(a, b) for a, b in zip(remembered, fresh))
    assert all(drawn_fraction(a) > 0.02 for a in remembered)
    types = len(np.unique(r.pipeline.passes[-1].last.lines.types))
    assert len(calls) == 4 * types and per_view < len(calls)  # the static types chained once
    assert min(img.min() for img in fresh) < 64


def nested_boxes() -> trimesh.Trimesh:
    """An assembly seen through its casing: three closed boxes, one inside the other."""
    return trimesh.util.concatenate([trimesh.creation.box(extents=(1.6 * s, 1.0 * s, 1.2 * s))
                                     for s in (1.0, 0.7, 0.4)])


def edge_ink(img: np.ndarray, r: Renderer, box: trimesh.Trimesh, front: bool) -> float:
    """Fraction of points along the edges of ``box`` (its front-facing edges, or its
    back ones) with ink within a pixel."""
    cam = r.camera()
    mvp = cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix()
    eye = cam.eye_in_model()
    facing = np.einsum("ij,ij->i", box.face_normals, eye - box.triangles_center) > 0
    hits = []
    for (a, b), (f0, f1) in zip(box.face_adjacency_edges, box.face_adjacency):
        if np.dot(box.face_normals[f0], box.face_normals[f1]) > 0.5:
            continue                                   # a diagonal of a face
        if (facing[f0] or facing[f1]) != front:
            continue
        for t in np.linspace(0.2, 0.8, 25):
            p = box.vertices[a] + t * (box.vertices[b] - box.vertices[a])
            clip = mvp @ np.r_[p, 1.0]
            x, y = (clip[:2] / clip[3] * 0.5 + 0.5) * np.array([cam.width, cam.height])
            i, j = int(round(cam.height - y)), int(round(x))
            hits.append(img[i - 1:i + 2, j - 1:j + 2].min() < 0.9)
    return float(np.mean(hits))


def test_hidden_lines_stop_at_one_level_of_quantitative_invisibility():
    """Dashed hidden lines show what lies behind one wall (the casing's back edges, the
    middle box's front) but not the inner parts seen through several: no speckle cloud
    of every inner part's edges."""
    md = from_trimesh(nested_boxes(), name="nested")
    whole = trimesh.Trimesh(np.asarray(md.vertices), np.asarray(md.faces), process=False)
    parts = sorted(whole.split(only_watertight=False), key=lambda p: -p.extents.prod())
    cam = dict(size=(256, 256), ssaa=1, projection="orthographic", azimuth=35.0, elevation=25.0)
    qi1 = Renderer(md, "lines", set=['params.hidden="dashed"', "params.dash_length=6"], **cam)
    every = Renderer(md, "lines", set=['params.hidden="dashed"', "params.dash_length=6",
                                       "params.hidden_layers=0"], **cam)
    img1, img0 = (np.asarray(r.render().convert("L")).astype(np.float64) / 255.0 for r in (qi1, every))
    outer, middle, inner = parts
    assert edge_ink(img1, qi1, outer, front=True) > 0.9          # visible
    assert edge_ink(img1, qi1, outer, front=False) > 0.25        # behind one wall: dashed
    assert edge_ink(img1, qi1, middle, front=True) > 0.35
    assert edge_ink(img1, qi1, middle, front=False) < 0.2        # behind two: not drawn (ink
    assert edge_ink(img1, qi1, inner, front=True) < 0.2          # near the lines they cross)
    # drawn, all of them, when every hidden line is asked for
    assert edge_ink(img0, every, inner, front=True) > 0.9
    assert edge_ink(img0, every, middle, front=False) > 0.9
