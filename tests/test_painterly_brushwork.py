"""What the painterly images show: brush marks on grey, flat faces and spheres (well
above the shaded rendering's high-frequency energy), no paint across the border of two
parts of different colour, frames of a turn that hold still (the band-pass correlation
at the surface motion, tests/coherence.py), the same seed giving the same picture."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from coherence import band_energy, frame, gbuffer_depth, motion_correlation
from conftest import drawn_fraction, two_colour_boxes
from scipy import ndimage

from nprcli.mesh import from_trimesh
from nprcli.renderer import Renderer

SIZE = 160


def _renderer(mesh, style="painterly", sets=(), preset=None, size=SIZE, seed=0, azimuth=30.0, elevation=20.0):
    return Renderer(mesh, style, preset=[preset] if preset else None, size=(size, size), ssaa=1, seed=seed,
                    projection="orthographic", azimuth=azimuth, elevation=elevation,
                    set=['render.background="#ffffff"', "outline.enabled=false", *sets])


def _normals(r) -> np.ndarray:
    """The last frame's view normals (H, W, 3), top row first (ssaa 1)."""
    w, h = r.config.render["size"]
    tex = r.engine.targets[("gbuffer.normal", (w, h), "rgba16f")]
    return np.frombuffer(tex.read(), np.float16).astype(np.float64).reshape(h, w, 4)[::-1, :, :3]


def _faces_inside(r, erode=10) -> np.ndarray:
    """Pixels well inside the flat faces of the last frame: on the surface, ``erode``
    pixels from the silhouette and from any crease (a change of the normal), past the
    band-pass's reach of the faces' own edges."""
    depth = gbuffer_depth(r)
    n = _normals(r)
    turn = np.zeros(depth.shape, bool)
    for axis in (0, 1):
        turn |= np.linalg.norm(np.diff(n, axis=axis, append=n[-1:] if axis == 0 else n[:, -1:]), axis=-1) > 0.05
    return ndimage.binary_erosion((depth > 0) & ~turn, iterations=erode)


@pytest.fixture(scope="module")
def box():
    return from_trimesh(trimesh.creation.box(extents=(1.0, 1.0, 1.0)), name="box")


@pytest.fixture(scope="module")
def sphere():
    return from_trimesh(trimesh.creation.icosphere(subdivisions=4), name="sphere")


def _energy(mesh, style="painterly", sets=(), preset=None):
    r = _renderer(mesh, style, sets, preset)
    img = r.render_array()[..., :3].astype(np.float64)
    return band_energy(img, _faces_inside(r)), img


@pytest.mark.parametrize("preset", [None, "impressionist", "expressionist"])
def test_brush_marks_show_on_a_flat_grey_face(box, preset, engine):
    """A flat face of a grey box is one tone when shaded; painted, its strokes, their
    bristles and relief show as high-frequency energy many times the shaded one's."""
    shaded, _ = _energy(box, "shaded")
    painted, _ = _energy(box, preset=preset)
    assert painted > 8.0 and painted > 10.0 * max(shaded, 0.5), (painted, shaded)


def test_the_brush_texture_makes_the_marks(box, engine):
    """Without bristles, relief and jitter the same strokes leave a flat face nearly
    flat: the brush, not the planning, is what shows on it."""
    painted, _ = _energy(box)
    bare, _ = _energy(box, sets=["params.bristles=0.0", "params.relief=0.0", "params.dry=0.0",
                                 "params.jitter_value=0.0", "params.jitter_saturation=0.0",
                                 "params.jitter_hue=0.0"])
    assert painted > 5.0 * max(bare, 0.5), (painted, bare)


def test_strokes_vary_on_a_grey_sphere(sphere, engine):
    """The sphere's smooth shading, band-passed, is nearly empty; painted it carries the
    marks of strokes of several values."""
    shaded, _ = _energy(sphere, "shaded")
    painted, img = _energy(sphere)
    assert painted > 8.0 and painted > 10.0 * max(shaded, 0.5), (painted, shaded)
    # the reference has range: light and shadow, not one flat band
    lum = img.mean(axis=-1)[_renderer(sphere).render_array()[..., 3] > 250]
    assert np.percentile(lum, 95) - np.percentile(lum, 5) > 60


@pytest.mark.parametrize("mode", ["coherent", "planner"])
@pytest.mark.parametrize("preset", [None, "expressionist"])
def test_no_paint_crosses_from_one_part_to_the_other(mode, preset, engine):
    """Seen square on, the two front faces are one plane; only the parts' ids tell them
    apart, and no stroke of one part's colour lands on the other's -- broad brushes (8
    and 4 px at this size), so a stroke that strayed would show well past the seam."""
    r = _renderer(two_colour_boxes(), sets=[f'params.mode="{mode}"', "params.radii=[52.0, 26.0]"], preset=preset,
                  azimuth=0.0, elevation=0.0)
    img = r.render_array()[..., :3].astype(np.float64)
    inside = ndimage.binary_erosion(gbuffer_depth(r) > 0, iterations=3)
    cols = np.arange(SIZE)[None, :].repeat(SIZE, axis=0)
    ys, xs = np.nonzero(inside)
    seam = 0.5 * (xs.min() + xs.max())
    red = img[..., 0] - img[..., 2] > 40
    blue = img[..., 2] - img[..., 0] > 40
    left, right = inside & (cols < seam - 1.5), inside & (cols > seam + 1.5)
    assert red[left].mean() > 0.9 and blue[right].mean() > 0.9       # each part painted in its colour
    assert blue[left].sum() == 0 and red[right].sum() == 0, (blue[left].sum(), red[right].sum())


@pytest.mark.slow
@pytest.mark.parametrize("preset", [None, "expressionist", "pointillist"])
def test_turntable_frames_hold_still(sphere, preset, engine):
    """Frames 3 degrees apart, of a turn and as single views at successive azimuths:
    band-passed, each frame correlates with the next at the surface's motion (hatching
    measures about 0.7), where Hertzmann's planner repaints every view."""
    r = _renderer(sphere, sets=["params.jitter_value=0.3"], preset=preset, size=192)
    for over in ("turn", None):
        a, b = frame(r, 30.0, 0, over), frame(r, 33.0, 1, over)
        corr = motion_correlation(a, b)
        assert corr >= 0.6, (over, corr)
    if preset is None:
        p = _renderer(sphere, sets=["params.jitter_value=0.3", 'params.mode="planner"'], size=192)
        boil = motion_correlation(frame(p, 30.0, 0, None), frame(p, 33.0, 1, None))
        assert boil < 0.4, boil


def test_same_seed_same_painting(box, engine):
    a = _renderer(box, seed=7).render_array()
    b = _renderer(box, seed=7).render_array()
    c = _renderer(box, seed=8).render_array()
    assert np.array_equal(a, b) and drawn_fraction(a) > 0.1
    assert np.abs(a.astype(int) - c.astype(int)).mean() > 1.0


def test_the_underpainting_keeps_to_its_part(engine):
    """Between strokes the canvas shows the reference blurred at the largest brush's
    scale -- over each part's own surface: beside the seam of the two boxes it is as red
    (or blue) as far from it, not the purple a blur across the seam would give."""
    r = _renderer(two_colour_boxes(), sets=["params.density=0.05", "params.radii=[52.0, 26.0]"], azimuth=0.0,
                  elevation=0.0)
    img = r.render_array()[..., :3].astype(np.float64)
    inside = ndimage.binary_erosion(gbuffer_depth(r) > 0, iterations=3)
    ys, xs = np.nonzero(inside)
    seam = 0.5 * (xs.min() + xs.max())
    cols = np.arange(SIZE)[None, :].repeat(SIZE, axis=0)
    for sign, ch, other in ((-1, 0, 2), (1, 2, 0)):
        dist = sign * (cols - seam)
        near, far = inside & (dist > 0.5) & (dist < 4), inside & (dist > 12)
        purity = [np.median(img[m][:, ch] - img[m][:, other]) for m in (near, far)]
        assert purity[0] > 0.85 * purity[1], (sign, purity)


def _face_labels(r, inside) -> np.ndarray:
    """Each pixel of ``inside`` labelled by its face (the view normal rounded), -1 elsewhere."""
    n = _normals(r)
    key = np.round(n * 4).astype(int)
    code = (key[..., 0] + 8) * 289 + (key[..., 1] + 8) * 17 + (key[..., 2] + 8)
    labels = np.full(code.shape, -1)
    for i, c in enumerate(np.unique(code[inside])):
        sel = inside & (code == c)
        if sel.sum() > 400:
            labels[sel] = i
    return labels


def _pointillist_structure(preset_sets=(), preset="pointillist"):
    """(mean chroma of the dots, the form's contrast): on a box seen from above at a
    corner (three faces lit differently), the mean of max(rgb) - min(rgb) over the faces,
    and the smallest difference of two faces' luminance blurred over a few dots, over the
    largest spread of that blur within a face."""
    box = from_trimesh(trimesh.creation.box(extents=(1.0, 1.0, 1.0)), name="box")
    r = _renderer(box, preset=preset, sets=list(preset_sets), size=384, azimuth=35.0, elevation=30.0)
    img = r.render_array()[..., :3].astype(np.float64) / 255.0
    inside = _faces_inside(r, erode=8)
    labels = _face_labels(r, inside)
    chroma = float((img.max(axis=-1) - img.min(axis=-1))[labels >= 0].mean())
    lum = ndimage.gaussian_filter(img @ np.array([0.299, 0.587, 0.114]), 6.0)
    faces = [lum[labels == k] for k in range(labels.max() + 1)]
    means = sorted(float(f.mean()) for f in faces)
    gap = min(b - a for a, b in zip(means, means[1:]))
    spread = max(float(f.std()) for f in faces)
    return chroma, gap / max(spread, 1e-6), len(faces)


def test_pointillist_dots_are_distinct_colours_and_the_form_reads(engine):
    """Pointillism on a CAD-like part: dots of distinct colour (chroma well above the
    default painterly's on a grey box) that mix in the eye to the faces' values -- blurred
    over a few dots, the three faces of a box stand apart by several times the blur's
    spread within a face (a value jitter of 0.4, the earlier preset, read as noise)."""
    chroma, contrast, faces = _pointillist_structure()
    assert faces == 3, faces
    plain, _, _ = _pointillist_structure(preset=None)
    assert chroma >= 0.15 and chroma >= 2.2 * plain, (chroma, plain)
    assert contrast >= 9.0, contrast          # 12.7 when written; 6.8 with the earlier jitter
    noisy = _pointillist_structure(["params.divide=0", "params.jitter_value=0.4", "params.jitter_hue=0.3"])[1]
    assert noisy < 0.75 * contrast, (noisy, contrast)


@pytest.mark.slow
def test_a_scan_turntable_holds_still_at_a_large_size(engine):
    """A noisy surface (a sphere whose vertices a scanner misplaced by 0.6 %) at 1024^2,
    where the band-pass's 1-4 px are finest against the strokes: their shape follows
    the surface, not a gradient of the shading taken in the image, whose blur moved with
    the view and drew the ends of long strokes a few pixels off from frame to frame
    (0.78 so; 0.88 when written)."""
    m = trimesh.creation.icosphere(subdivisions=5)
    rng = np.random.default_rng(1)
    m.vertices = m.vertices * (1.0 + 0.006 * rng.standard_normal((len(m.vertices), 1)))
    r = Renderer(from_trimesh(m, name="scan"), "painterly", size=(1024, 1024), seed=0, azimuth=30.0, elevation=20.0)
    corr = motion_correlation(frame(r, 30.0, 0, "turn"), frame(r, 33.0, 1, "turn"))
    assert corr >= 0.84, corr
