"""Lines on noisy scans, an even silhouette, widths that scale with the image, strokes with
weight, and the same strokes in SVG -- measured on procedural meshes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import box_and_cylinder
from scipy import ndimage

from nprcli.mesh import from_trimesh
from nprcli.renderer import Renderer
from nprcli.svg import svg_polylines, svg_stroke_widths, write_svg_text

pytestmark = pytest.mark.gl


def noisy(mesh: trimesh.Trimesh, sigma: float = 0.003, seed: int = 7) -> trimesh.Trimesh:
    """Gaussian vertex noise of ``sigma`` x the bounding radius (a scan's roughness)."""
    m = mesh.copy()
    radius = np.linalg.norm(m.vertices - m.bounds.mean(axis=0), axis=1).max()
    m.vertices = m.vertices + np.random.default_rng(seed).normal(0.0, sigma * radius, m.vertices.shape)
    return m


def gray(r: Renderer, **kw) -> np.ndarray:
    return np.asarray(r.render(**kw).convert("L")).astype(np.float64) / 255.0


def coverage(mesh, size=256, **kw) -> np.ndarray:
    r = Renderer(mesh, "shaded", size=(size, size), ssaa=1, background="transparent", **kw)
    return r.render_array()[..., 3] > 127


def inner_ink_fraction(img: np.ndarray, mask: np.ndarray, margin: int = 6) -> float:
    """Ink in small components well inside the figure, as a fraction of its interior."""
    interior = ndimage.binary_erosion(mask, iterations=margin)
    lab, n = ndimage.label(img < 0.5, structure=np.ones((3, 3)))
    if n == 0:
        return 0.0
    idx = np.arange(1, n + 1)
    size = ndimage.sum(np.ones_like(lab), lab, idx)
    inside = ndimage.sum(interior, lab, idx)
    small_inside = (inside >= 0.9 * size) & (size < 0.01 * interior.sum())
    return float(size[small_inside].sum() / max(interior.sum(), 1))


@pytest.fixture(scope="module")
def noisy_meshes():
    return {"sphere": from_trimesh(noisy(trimesh.creation.icosphere(subdivisions=5)), name="noisy-sphere"),
            "torus": from_trimesh(noisy(trimesh.creation.torus(1.0, 0.4, major_sections=96, minor_sections=48)),
                                  name="noisy-torus")}


@pytest.mark.parametrize("which", ["sphere", "torus"])
@pytest.mark.parametrize("style", ["lines", "toon"])
def test_noisy_scans_draw_their_outline_and_nothing_inside(noisy_meshes, which, style):
    mesh = noisy_meshes[which]
    r = Renderer(mesh, style, size=(256, 256), ssaa=1, elevation=30.0, azimuth=20.0)
    img = gray(r)
    mask = coverage(mesh, elevation=30.0, azimuth=20.0)
    assert inner_ink_fraction(img, mask) <= 0.005
    # the outline is there: ink on most of the silhouette
    rim = mask & ~ndimage.binary_erosion(mask, iterations=2)
    near_ink = ndimage.binary_dilation(img < 0.5, iterations=2)
    assert near_ink[rim].mean() > 0.9


def _crease_ink(mesh, sets=()):
    """The lines frame of ``mesh`` with ridges red and valleys blue: (those pixels, the frame)."""
    r = Renderer(mesh, "lines", size=(256, 256), ssaa=1, elevation=30.0, azimuth=20.0,
                 set=['params.ridge_color="#ff0000"', 'params.valley_color="#0000ff"', *sets])
    img = r.render_array()
    rgb = img[..., :3].astype(int)
    return np.abs(rgb[..., 0] - rgb[..., 2]) > 100, img


def test_the_crease_length_filter_leaves_a_scan_no_creases_and_keeps_a_long_shallow_one():
    """In a rendered lines frame: a noisy sphere -- dozens of edges sharper than the crease
    angle, in short zig-zag chains -- draws no ridge or valley (they are drawn when the
    length filter is off), while the side edges of a hexagonal prism -- 60 degrees,
    under the sharp angle, so creases for their length -- are drawn, and go with a
    filter longer than they are."""
    scan = from_trimesh(noisy(trimesh.creation.icosphere(subdivisions=5), 0.0035), name="noisy-sphere-35")
    from nprcli.geometry import features as F

    fe = F.extract_feature_edges(scan.vertices, scan.faces, crease_angle=40.0)
    assert ((fe.kind & F.CREASE) != 0).sum() > 30                # candidates the filter must drop
    ink, img = _crease_ink(scan)
    assert ink.sum() == 0
    assert (img[..., :3].min(axis=-1) < 128).sum() > 500          # the outline is drawn
    unfiltered, _ = _crease_ink(scan, ["params.crease_length=0"])
    assert unfiltered.sum() > 30
    prism = from_trimesh(trimesh.creation.cylinder(0.5, 1.0, sections=6), name="hex-prism")

    def side_edges(sets=()):
        ink, _ = _crease_ink(prism, sets)
        # red runs across each row between the caps, where only side edges pass
        return int(np.median([ndimage.label(row)[1] for row in ink[100:156]]))

    assert side_edges() == 3                          # the visible side edges (two on the outline)
    assert side_edges(["params.crease_length=2"]) == 0


def test_noise_free_creases_are_all_found():
    """The crease decision keeps every edge of a box and the steps of a part."""
    from nprcli.geometry import features as F
    from nprcli.geometry.creases import crease_chains

    for mesh, expected in ((trimesh.creation.box(), 12),
                           (trimesh.creation.cylinder(0.5, 1.0, sections=48), 96)):
        md = from_trimesh(mesh)
        fe = F.extract_feature_edges(md.vertices, md.faces, crease_angle=40.0)
        cand = np.flatnonzero((fe.kind & F.CREASE) != 0)
        assert crease_chains(md.vertices, fe.edges[cand], fe.dihedral[cand]).sum() == expected
    # and no normal is split on a noisy sphere: its shading stays smooth
    md = from_trimesh(noisy(trimesh.creation.icosphere(subdivisions=5)))
    assert len(md.r_positions) == len(md.vertices)


# ------------------------------------------------------------------ the silhouette style


@pytest.mark.parametrize("make", [trimesh.creation.box, box_and_cylinder])
def test_silhouette_outlines_flat_faces_continuously(make):
    mesh = from_trimesh(make())
    cam = dict(elevation=25.0, azimuth=35.0)
    img = gray(Renderer(mesh, "silhouette", size=(256, 256), ssaa=2, **cam))
    mask = coverage(mesh, **cam)
    outline = mask & ~ndimage.binary_erosion(mask)
    ink = img < 0.75                      # a one-pixel antialiased line at this size
    near = ndimage.binary_dilation(ink, iterations=2)
    assert near[outline].mean() >= 0.95


def sphere_pair() -> trimesh.Trimesh:
    """A scan-like pair: a small noisy sphere just in front of a big one, so its
    outline over the big one is an inner silhouette with a small depth step (a scan's
    leg over its body)."""
    a = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    b = trimesh.creation.icosphere(subdivisions=4, radius=0.6)
    b.apply_translation((0.8, -0.5, 1.35))
    return noisy(trimesh.util.concatenate([a, b]))


def test_silhouette_links_its_marks_into_lines():
    """No specks or dashes along a noisy scan's outer and inner silhouettes, in any frame
    of a turn: the marks are linked into lines and fragments shorter than a stroke go."""
    r = Renderer(from_trimesh(sphere_pair(), name="pair"), "silhouette", size=(256, 256), elevation=10.0)
    small = []
    for az in (-20, -10, 0, 10, 20):
        img = gray(r, azimuth=az)
        lab, n = ndimage.label(img < 0.5, np.ones((3, 3)))
        size = np.bincount(lab.ravel())[1:]
        small.append(int((size < 8).sum()))             # under 30 px at 1024
        assert n <= 3
    assert sum(small) <= 3, small


def test_silhouette_width_is_even_around_a_sphere(sphere_mesh):
    img = gray(Renderer(sphere_mesh, "silhouette", size=(512, 512), ssaa=2, set=["params.radius=2"]))
    widths = outline_widths(img)
    assert len(widths) == 72 and widths.min() > 0
    assert widths.max() <= 2.0 * widths.min()


def test_threshold_mode_is_the_tutorial_test(sphere_mesh):
    wide = gray(Renderer(sphere_mesh, "silhouette", size=(128, 128), ssaa=1,
                         set=['params.mode="threshold"', "params.threshold=0.4", "params.smooth=0"]))
    thin = gray(Renderer(sphere_mesh, "silhouette", size=(128, 128), ssaa=1,
                         set=['params.mode="threshold"', "params.threshold=0.1", "params.smooth=0"]))
    assert (wide < 0.5).sum() > 2.5 * (thin < 0.5).sum()     # the band grows with the threshold


# ------------------------------------------------------------------ widths scale with the image


def outline_widths(img: np.ndarray, ink_below: float = 1.0, rays: int = 72) -> np.ndarray:
    """Widths of a disc's outline: the darkness (below ``ink_below``, scaled to 0..1)
    integrated along ``rays`` rays from the image centre, across the outermost ink."""
    h, w = img.shape
    dark = np.clip((ink_below - img) / ink_below, 0.0, 1.0)
    c = np.array([h / 2.0, w / 2.0])
    r = np.arange(0.0, 0.5 * min(h, w), 0.25)
    out = []
    for a in np.linspace(0, 2 * np.pi, rays, endpoint=False):
        pts = c[:, None] + np.array([np.sin(a), np.cos(a)])[:, None] * r[None]
        d = ndimage.map_coordinates(dark, pts, order=1)
        ink = np.flatnonzero(d > 0.5)
        if not len(ink):
            continue
        edge = r[ink[-1]]                                  # the outermost ink along the ray
        near = np.abs(r - edge) < 0.05 * min(h, w)
        out.append(d[near].sum() * 0.25)
    return np.array(out)


def outline_width_px(img: np.ndarray, ink_below: float = 1.0) -> float:
    """Along the four axis directions, where an aliased line's width reads exactly."""
    return float(np.median(outline_widths(img, ink_below, rays=4)))


@pytest.mark.parametrize("style", ["lines", "toon", "silhouette"])
def test_widths_are_a_share_of_the_image_height(style):
    mesh = from_trimesh(trimesh.creation.icosphere(subdivisions=4))
    w = {}
    for size, ssaa in ((512, 2), (2048, 1)):     # antialiased where lines are thin; widths are output px
        # toon: one band, so only the outline is dark (the grey material is 0.8)
        sets = ["params.bands=2", "params.shades=[1.0, 1.0]"] if style == "toon" else []
        img = gray(Renderer(mesh, style, size=(size, size), ssaa=ssaa, set=sets))
        w[size] = outline_width_px(img, 0.8 if style == "toon" else 1.0) / size
    assert w[2048] == pytest.approx(w[512], rel=0.15)


# ------------------------------------------------------------------ strokes with weight


def stroke_widths(r: Renderer):
    r.render_frame()
    return r.pipeline.passes[-1].last.strokes


def test_taper_thins_the_ends():
    mesh = from_trimesh(box_and_cylinder())
    r = Renderer(mesh, "lines", size=(512, 512), ssaa=1, elevation=25.0, azimuth=35.0,
                 set=["params.taper=40", "params.line_width=6"])
    s = stroke_widths(r)
    first, last = s.offsets[:-1], s.offsets[1:] - 1
    ends = np.r_[first, last]
    gap = np.linalg.norm(s.points[ends][:, None] - s.points[ends][None], axis=2)
    alone = (gap < 0.5).sum(axis=1) == 1               # no other stroke ends there: a free end
    joint = ~alone
    assert alone.any() and joint.any()
    mids = np.array([s.width[a:b + 1].max() for a, b in zip(first, last)])
    stroke = np.r_[np.arange(len(s)), np.arange(len(s))]
    assert np.mean(s.width[ends[alone]]) < 0.5 * np.mean(mids[stroke[alone]])
    # where strokes meet (the corners of the box) they keep their width
    assert np.mean(s.width[ends[joint]]) > 0.9 * np.mean(mids[stroke[joint]])


def test_light_weight_is_heavier_on_the_shadow_side(sphere_mesh):
    # light from the left: the right half of the outline is in shadow
    r = Renderer(sphere_mesh, "lines", size=(512, 512), ssaa=1, azimuth=0.0, elevation=0.0,
                 set=["params.weight_light=0.6", "params.line_width=6", "light.direction=[-1, 0, 0.2]"])
    s = stroke_widths(r)
    x = s.points[:, 0]
    centre = 0.5 * (x.min() + x.max())
    lit, shadow = s.width[x < centre - 20].mean(), s.width[x > centre + 20].mean()
    assert shadow >= 1.3 * lit
    # and in the image: the ink is thicker on the shadow side
    img = gray(r)
    left, right = (img[:, :256] < 0.5).sum(), (img[:, 256:] < 0.5).sum()
    assert right >= 1.2 * left


def test_svg_has_the_widths_of_the_raster(sphere_mesh, tmp_path):
    r = Renderer(sphere_mesh, "lines", size=(400, 400), ssaa=2, azimuth=0.0, elevation=0.0,
                 set=["params.weight_light=0.6", "params.line_width=8", "light.direction=[-1, 0, 0.2]"])
    frame = r.render_frame()
    path = tmp_path / "w.svg"
    write_svg_text(path, r.vector_lines(frame.camera).svg_text())
    assert "<path" in path.read_text()                  # varying width: filled outlines
    lines, widths = svg_polylines(path), svg_stroke_widths(path)
    assert len(lines) == len(widths) and lines
    img = np.asarray(frame.image[..., :3].mean(axis=2)) / 255.0
    ink_dist = ndimage.distance_transform_edt(img >= 0.5)
    inside = ndimage.distance_transform_edt(img < 0.5)
    checked = 0
    for pts, w in zip(lines, widths):
        for (x, y), wi in zip(pts[::7], w[::7]):
            xi, yi = int(round(x)), int(round(y))
            if not (8 <= xi < 392 and 8 <= yi < 392) or ink_dist[yi, xi] > 1.0:
                continue
            # raster width at that point: twice the largest inscribed distance nearby
            raster = 2.0 * inside[yi - 3:yi + 4, xi - 3:xi + 4].max()
            assert raster == pytest.approx(wi, abs=1.6)
            checked += 1
    assert checked > 30


def box_edge_ink(r: Renderer, md, img: np.ndarray, ts=(0.15, 0.3, 0.5, 0.7, 0.85)) -> np.ndarray:
    """(edges drawn, len(ts) + 2): the darkest grey within a pixel of points along each
    of a box's drawn edges (a face front-facing; not the diagonals), then of its ends."""
    cam = r.camera()
    mvp = cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix()

    def darkest(p):
        clip = mvp @ np.r_[p, 1.0]
        x, y = (clip[:2] / clip[3] * 0.5 + 0.5) * np.array([cam.width, cam.height])
        i, j = int(round(cam.height - y)), int(round(x))
        return img[i - 1:i + 2, j - 1:j + 2].min()

    v = np.asarray(md.vertices, np.float64)
    mesh = trimesh.Trimesh(v, np.asarray(md.faces), process=False)
    front = np.einsum("ij,ij->i", mesh.face_normals, cam.eye_in_model() - mesh.triangles_center) > 0
    rows = []
    for (a, b), (f0, f1) in zip(mesh.face_adjacency_edges, mesh.face_adjacency):
        if np.dot(mesh.face_normals[f0], mesh.face_normals[f1]) > 0.5 or not (front[f0] or front[f1]):
            continue                                   # a diagonal, or a hidden edge
        rows.append([darkest(v[a] + t * (v[b] - v[a])) for t in ts] + [darkest(v[a]), darkest(v[b])])
    return np.array(rows)


def test_taper_leaves_long_straight_edges_full_black():
    """A box edge is one stroke of two points: the taper thins its ends, not the whole of
    it (the width is interpolated between the points), and box corners, where three
    strokes meet, are joints, not ends."""
    md = from_trimesh(trimesh.creation.box(extents=(1.6, 0.5, 1.0)))
    r = Renderer(md, "lines", size=(256, 256), ssaa=1, elevation=25.0, azimuth=35.0,
                 set=["params.taper=12", "params.line_width=8"])
    ink = box_edge_ink(r, md, gray(r))
    assert len(ink) == 9
    assert ink[:, :5].max() < 0.25, ink                # ink all along every edge
    assert ink[:, 5:].max() < 0.35                     # and at the corners


def interior_widths(s, lo=0.25, hi=0.75):
    """Per stroke, the widths of its middle half (away from the taper), by arc length."""
    arc = s.arc_length()
    out = []
    for k in range(len(s)):
        a, b = s.offsets[k], s.offsets[k + 1]
        ss = arc[a:b]
        inner = (ss > lo * ss[-1]) & (ss < hi * ss[-1])
        if inner.sum() >= 5:
            out.append(s.width[a:b][inner])
    return out


def test_ink_curvature_weight_does_not_swell_jitter_into_bulbs():
    """The curvature weight reads a curvature smoothed along the stroke: a scan's jittery
    contour keeps an even width (without, every stroke has bulbs 1.4x its width)."""
    mesh = from_trimesh(noisy(trimesh.creation.icosphere(subdivisions=5), 0.004), name="noisy-sphere")
    r = Renderer(mesh, preset="ink", size=(256, 256), azimuth=20.0, elevation=35.0,
                 set=["params.weight_light=0", "params.weight_depth=0"])
    spikes = [w.max() / np.median(w) for w in interior_widths(stroke_widths(r))]
    assert len(spikes) >= 5
    assert np.median(spikes) < 1.1, np.round(spikes, 2)


def test_ink_lit_creases_stay_full_black():
    """The light weight thins the lit side, but never below min_width (at least an output
    pixel): a box's lit creases are black lines, not grey hairlines."""
    md = from_trimesh(trimesh.creation.box(extents=(1.6, 0.5, 1.0)))
    r = Renderer(md, preset="ink", size=(256, 256), ssaa=1, elevation=25.0, azimuth=35.0,
                 set=["light.direction=[0.3, 0.8, 0.5]"])
    ink = box_edge_ink(r, md, gray(r), ts=(0.3, 0.4, 0.5, 0.6, 0.7))
    assert len(ink) == 9
    assert ink[:, :5].max() < 0.4, ink                # a one-pixel line: grey 0.5 and more without


def _outline_strokes(monkeypatch, md, sets):
    """A 128-px lines frame of ``md`` (default smoothing) with its strokes, in output pixels
    (x right, y down), and the mesh's vertices projected the same way."""
    import nprcli.passes.lines as PL

    seen = []
    real = PL.view_strokes
    monkeypatch.setattr(PL, "view_strokes", lambda *a, **k: seen.append(real(*a, **k)) or seen[-1])
    r = Renderer(md, "lines", size=(128, 128), ssaa=1, elevation=25.0, azimuth=30.0, set=list(sets))
    img = gray(r)
    strokes = seen[-1][2]
    assert r.config.params["smoothing"] == 2 and len(strokes)
    cam = r.camera()
    mvp = cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix()
    clip = np.c_[md.vertices, np.ones(len(md.vertices))] @ mvp.T
    win = (clip[:, :2] / clip[:, 3:4] * 0.5 + 0.5) * np.array([cam.width, cam.height])
    flip = np.array([1.0, -1.0]), np.array([0.0, cam.height])
    return r, img, strokes.points * flip[0] + flip[1], win * flip[0] + flip[1]


@pytest.mark.parametrize("shape", ["cube", "hex-prism"])
def test_smoothing_keeps_the_corners_of_long_straight_edges(monkeypatch, shape):
    """The stroke smoothing is for the jaggies of a dense contour: the outline of a box
    with creases off (a hexagon whose corners turn under 60 degrees) and the cap of a
    hexagonal prism whose side edges are no creases (crease_length=2) keep every point
    on a corner of the mesh, within a pixel -- the smoothing once rounded them off by 12
    pixels, and shrank the prism's cap behind its body."""
    if shape == "cube":
        md, sets = from_trimesh(trimesh.creation.box(), name="cube"), ["params.crease=false"]
    else:
        md = from_trimesh(trimesh.creation.cylinder(0.5, 1.0, sections=6), name="hex-prism")
        sets = ["params.crease_length=2"]
    r, img, pts, corners = _outline_strokes(monkeypatch, md, sets)
    d = np.linalg.norm(pts[:, None] - corners[None], axis=-1).min(axis=1)
    assert d.max() < 1.0, d.round(2)
    if shape == "hex-prism":
        # ink along all six edges of the cap that faces the eye
        v = np.asarray(md.vertices, np.float64)
        cap_z = v[:, 2].max() if r.camera().eye_in_model()[2] > 0 else v[:, 2].min()
        ring = np.flatnonzero(np.isclose(v[:, 2], cap_z) & (np.linalg.norm(v[:, :2], axis=1) > 0.1))
        assert len(ring) == 6
        order = ring[np.argsort(np.arctan2(v[ring, 1], v[ring, 0]))]
        t = np.linspace(0.1, 0.9, 9)[:, None]
        c = corners[order]
        samples = np.concatenate([c[k] * (1 - t) + c[(k + 1) % 6] * t for k in range(6)])
        near = ndimage.distance_transform_edt(img >= 0.5) <= 1.5
        ij = np.round(samples - 0.5).astype(int)
        assert near[ij[:, 1], ij[:, 0]].all()


def _rounded_square(start: int) -> np.ndarray:
    """A closed 40-px square outline of 4-px segments whose corners are fillets of three
    30-degree turns (no turn reaches strokes.CORNER), starting at point ``start``."""
    pts, p, heading = [], np.zeros(2), 0.0
    for _ in range(4):
        for _ in range(10):
            pts.append(p.copy())
            p = p + 4.0 * np.array([np.cos(heading), np.sin(heading)])
        for _ in range(3):
            heading += np.pi / 6
            pts.append(p.copy())
            p = p + 4.0 * np.array([np.cos(heading), np.sin(heading)])
    pts = np.roll(np.array(pts), -start, axis=0)
    return np.vstack([pts, pts[:1]])


@pytest.mark.parametrize("start", [0, 11, 12])
def test_smoothing_keeps_fillets_between_straight_runs_and_smooths_jaggies(start):
    """A part's fillet between straight runs is its geometry, wherever the closed chain
    starts (11, 12: inside one); the zig-zag of a tessellated contour is smoothed as a
    plain Laplacian does."""
    from nprcli.lines.strokes import _smooth

    p = _rounded_square(start)
    closed, offsets = np.array([True]), np.array([0, len(p)])
    q, _ = _smooth(p, np.zeros(len(p)), offsets, closed, 3)
    np.testing.assert_allclose(q, p, atol=1e-9)
    # a noisy circle of 3-px segments: every point moves as in a plain Laplacian, and the
    # jaggies go
    t = np.linspace(0.0, 2 * np.pi, 210)[:-1]
    r = 100.0 + np.random.default_rng(3).normal(0.0, 0.3, len(t))
    c = np.c_[r * np.cos(t), r * np.sin(t)]
    plain = c.copy()
    for _ in range(2):
        plain = 0.5 * plain + 0.25 * (np.roll(plain, 1, axis=0) + np.roll(plain, -1, axis=0))
    c = np.vstack([c, c[:1]])
    q, _ = _smooth(c, np.zeros(len(c)), np.array([0, len(c)]), closed, 2)
    np.testing.assert_allclose(q[:-1], plain, atol=1e-9)
    assert np.std(np.linalg.norm(q, axis=1)) < 0.6 * np.std(r)
