"""Dither, Gooch and charcoal rendered: what the images show."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import drawn_fraction
from scipy import ndimage, stats
from styles_helpers import binned, sphere_ndotl, sphere_render

from nprcli.mesh import from_trimesh
from nprcli.renderer import Renderer


def lum(img):
    return img[..., :3].mean(axis=-1) / 255.0


# ----------------------------------------------------------------------------- dither

@pytest.mark.parametrize("screen", ["bayer4", "bayer8", "blue-noise", "white-noise"])
def test_dither_is_binary_and_ink_tracks_intensity(sphere_mesh, screen, engine):
    r, img = sphere_render(sphere_mesh, "dither", size=256, sets=[f"params.screen={screen!r}".replace("'", '"')])
    ndl, inside = sphere_ndotl(r)
    values = np.unique(img[inside][:, :3], axis=0)
    assert len(values) == 2                                # ink and paper only, at ssaa 1
    ink = (lum(img) < 0.5).astype(float)
    intensity = np.clip(ndl, 0, 1)                         # ambient 0, intensity 1
    edges = np.linspace(0.05, 0.95, 7)
    frac = binned(ink, intensity, inside, edges)
    centres = (edges[:-1] + edges[1:]) / 2
    assert np.nanmax(np.abs(frac - (1 - centres))) < 0.08, frac


def _flat_face_render(screen, space="screen", azimuth=0.0, size=160, intensity=0.5):
    box = from_trimesh(trimesh.creation.box(extents=(1.6, 1.6, 0.2)), name="slab")
    r = Renderer(box, "dither", size=(size, size), ssaa=1, projection="orthographic", azimuth=azimuth,
                 elevation=0.0, set=["camera.fit=\"turn\"", f'params.screen="{screen}"', f'params.space="{space}"',
                                     "light.direction=[0.0, 0.0, 1.0]", f"light.ambient={intensity}",
                                     "light.intensity=0.0"])
    return r, (lum(np.asarray(r.render().convert("RGB")).astype(float)) < 0.5)


def test_bayer_repeats_with_its_period_blue_noise_does_not(engine):
    _, bay = _flat_face_render("bayer8", intensity=0.3)
    _, blue = _flat_face_render("blue-noise", intensity=0.3)
    c = slice(40, 120)
    region = lambda a, dx: a[c, 40 + dx:120 + dx]  # noqa: E731
    assert abs(bay[c, c].mean() - 0.7) < 0.03               # intensity 0.3 -> 70 % ink
    assert np.array_equal(region(bay, 0), region(bay, 8))   # period 8
    for dx in range(1, 8):
        assert not np.array_equal(region(bay, 0), region(bay, dx))
    for dx in (4, 8, 16, 32):
        agree = (region(blue, 0) == region(blue, dx)).mean()
        assert agree < 0.75, (dx, agree)                    # ~0.5 = uncorrelated


def test_object_space_screen_moves_with_the_surface(engine):
    """Map frame-1 pixels of the front face to frame 2 through the known rotation: an
    object-space screen agrees there, a screen-space one does not."""
    theta = 6.0
    results = {}
    for space in ("object", "screen"):
        r1, a = _flat_face_render("white-noise", space, 0.0, size=200)
        r2, b = _flat_face_render("white-noise", space, theta, size=200)
        cam = r1.camera()
        half = cam.half_height  # orthographic half-height in model units, the same at both azimuths
        assert cam.shift == r2.camera().shift == (0.0, 0.0) and half == r2.camera().half_height
        px = 200 / (2 * half)
        # front face at z = 0.1 (normalised units); the camera's right axis at azimuth t is (cos t, 0, -sin t)
        z = 0.1 / np.linalg.norm([0.8, 0.8, 0.1])
        ys, xs = np.mgrid[60:140, 60:140]
        x_model = (xs + 0.5 - 100) / px
        t = np.radians(theta)
        x2 = (x_model * np.cos(t) - z * np.sin(t)) * px + 100 - 0.5
        b_warp = b[ys, np.clip(np.round(x2).astype(int), 0, 199)]
        results[space] = (a[ys, xs] == b_warp).mean()
    assert results["object"] > 0.8, results
    assert results["screen"] < 0.7, results


def _slab_ink(size, sets=(), fit="view"):
    """Ink mask of a front-facing slab at a constant intensity of 0.3 (ssaa 1)."""
    box = from_trimesh(trimesh.creation.box(extents=(1.6, 1.6, 0.2)), name="slab")
    r = Renderer(box, "dither", size=(size, size), ssaa=1, projection="orthographic", azimuth=0.0, elevation=0.0,
                 set=[f'camera.fit="{fit}"', 'params.screen="bayer8"', "light.direction=[0.0, 0.0, 1.0]",
                      "light.ambient=0.3", "light.intensity=0.0", "outline.enabled=false", *sets])
    return lum(np.asarray(r.render().convert("RGB")).astype(float)) < 0.5


def _period(ink, max_lag=200):
    """The smallest horizontal shift that maps the central part of ``ink`` onto itself."""
    h, w = ink.shape
    c = ink[h // 2 - h // 8: h // 2 + h // 8, w // 2 - w // 8: w // 2 + w // 8 + max_lag]
    n = c.shape[1] - max_lag
    for lag in range(1, max_lag):
        if (c[:, :n] == c[:, lag:lag + n]).mean() > 0.995:
            return lag
    return None


def test_screen_cell_scales_with_the_image(engine):
    """One cell is `scale` pixels at a 1024-px height: the period of a Bayer-8 screen is
    the same fraction of the image at 512 and 2048 px; with absolute sizes it is the same
    number of pixels."""
    p512 = _period(_slab_ink(512))
    p2048 = _period(_slab_ink(2048))
    assert p512 is not None and p2048 is not None, (p512, p2048)
    assert p512 == 8                                       # 2 px cells at 1024 -> 1 px at 512
    assert abs((p2048 / 2048) / (p512 / 512) - 1) <= 0.15, (p512, p2048)
    a512 = _period(_slab_ink(512, ['render.pixel_sizes="absolute"', "params.scale=3.0"]))
    a1024 = _period(_slab_ink(1024, ['render.pixel_sizes="absolute"', "params.scale=3.0"]))
    assert a512 == a1024 == 24, (a512, a1024)


def test_space_auto_is_object_in_a_turn_and_screen_in_a_still(engine):
    for fit, space in (("turn", "object"), ("view", "screen")):
        auto = _slab_ink(160, ['params.screen="white-noise"'], fit=fit)
        explicit = _slab_ink(160, ['params.screen="white-noise"', f'params.space="{space}"'], fit=fit)
        other = _slab_ink(160, ['params.screen="white-noise"',
                                f'params.space="{"screen" if space == "object" else "object"}"'], fit=fit)
        assert np.array_equal(auto, explicit) and drawn_fraction(auto) > 0.05, fit
        assert not np.array_equal(auto, other), fit


def _rim_coverage(img, r, band=1.5):
    """Fraction of 360 directions around the sphere's outline with an ink pixel within
    ``band`` px of the analytic silhouette."""
    cam = r.camera()
    h, w = img.shape[:2]
    rad = h / 2 / cam.half_height                          # unit sphere radius in pixels
    cx = (1 + cam.shift[0]) * w / 2                        # the lens shift moves the centre (NDC)
    cy = (1 - cam.shift[1]) * h / 2
    ys, xs = np.mgrid[0:h, 0:w]
    dx, dy = xs + 0.5 - cx, ys + 0.5 - cy
    d = np.hypot(dx, dy) - rad
    ang = ((np.degrees(np.arctan2(dy, dx)) + 360) % 360).astype(int)
    sel = (np.abs(d) <= band) & (lum(img) < 0.5)
    return len(np.unique(ang[sel])) / 360.0


def test_lit_silhouette_has_an_outline(sphere_mesh, engine):
    """A brightly lit sphere on white: the default outline covers its whole silhouette;
    without it, the light rim dissolves into the background."""
    sets = ["light.ambient=0.75", 'render.background="#ffffff"']
    r, img = sphere_render(sphere_mesh, "dither", size=256, sets=sets)
    assert _rim_coverage(img, r) >= 0.95
    r, bare = sphere_render(sphere_mesh, "dither", size=256, sets=[*sets, "outline.enabled=false"])
    assert _rim_coverage(bare, r) < 0.9


def test_user_image_screen(tmp_path, sphere_mesh, engine):
    from PIL import Image

    g = np.tile(np.linspace(0, 255, 16).astype(np.uint8), (16, 1))
    p = tmp_path / "lines.png"
    Image.fromarray(g).save(p)
    r, img = sphere_render(sphere_mesh, "dither", size=128, sets=[f'params.screen="{p}"'])
    ndl, inside = sphere_ndotl(r)
    assert len(np.unique(img[inside][:, :3], axis=0)) == 2


@pytest.mark.gl
def test_missing_screen_image_is_a_clear_error(tmp_path, sphere_mesh):
    from nprcli.errors import NprError

    with pytest.raises(NprError) as e:
        Renderer(sphere_mesh, "dither", size=(32, 32), set=[f'params.screen="{tmp_path / "nope.png"}"']).render()
    assert "nope.png" in e.value.line()


# ----------------------------------------------------------------------------- gooch

def test_gooch_warm_to_cool(sphere_mesh, engine):
    r, img = sphere_render(sphere_mesh, "gooch", size=192,
                           sets=["outline.enabled=false", "params.highlight=0.0"])
    ndl, inside = sphere_ndotl(r)
    warmth = (img[..., 0] - img[..., 2]) / 255.0
    edges = np.linspace(-1, 1, 9)
    w = binned(warmth, ndl, inside, edges)
    w = w[np.isfinite(w)]
    assert len(w) >= 6
    assert np.all(np.diff(w) > 0), w                         # redder towards the light
    assert w[0] < 0 < w[-1]                                  # blue in shadow, warm in light


def test_technical_balances_warm_and_cool_over_the_object(sphere_mesh, engine):
    """A key light from near the camera lights nearly all that is seen: Gooch's blend by
    (1 + N.L) / 2 then turned the whole sphere warm, cool only at the rim (under 15 % of
    it).  The technical preset's balance puts the split across the middle."""
    r, img = sphere_render(sphere_mesh, "gooch", size=128, preset="technical",
                           sets=["light.direction=[0.2, 0.3, 1.0]", "outline.enabled=false", "params.highlight=0.0"])
    ndl, inside = sphere_ndotl(r, erode=0.95)
    cool = img[..., 2] > img[..., 0]
    share = float(np.mean(cool[inside]))
    assert 0.25 < share < 0.75, share


def test_gooch_uses_material_colour(engine):
    m = trimesh.creation.icosphere(subdivisions=3)
    green = trimesh.visual.material.PBRMaterial(baseColorFactor=[0, 200, 0, 255])
    m.visual = trimesh.visual.TextureVisuals(material=green)
    md = from_trimesh(m)
    r, img = sphere_render(md, "gooch", size=96, sets=["outline.enabled=false"])
    ndl, inside = sphere_ndotl(r)
    assert img[..., 1][inside].mean() > img[..., 0][inside].mean()


# ----------------------------------------------------------------------------- charcoal

def _michelson(values) -> float:
    v = np.asarray(values)[np.isfinite(values)]
    return float((v.max() - v.min()) / (v.max() + v.min()))


# black ink on white paper: the luminance is the tone
_BW = ['params.ink="#000000"', 'params.paper="#ffffff"']


def test_charcoal_contrast_and_grain(sphere_mesh, engine):
    sets = ["light.ambient=0.2", *_BW]
    r, img = sphere_render(sphere_mesh, "charcoal", size=256, sets=sets)
    ndl, inside = sphere_ndotl(r, erode=0.9)
    tone = lum(img)
    edges = np.linspace(0.0, 1.0, 6)
    t = binned(tone, ndl, inside, edges)
    assert np.all(np.diff(t) > 0), t                          # lighter with N.L
    _, shaded = sphere_render(sphere_mesh, "shaded", size=256, sets=["light.ambient=0.2"])
    ts = binned(lum(shaded), ndl, inside, edges)
    # the contrast operator t = I^p widens the range of the binned means
    assert _michelson(t) >= _michelson(ts) + 0.1, (t, ts)
    # tone follows the light pixel by pixel (a 3-px box evens out the tooth)
    rho = stats.spearmanr(ndimage.uniform_filter(tone, 3)[inside], ndl[inside]).correlation
    assert rho >= 0.85, rho
    # grain: high-frequency energy well above the smooth shaded rendering
    def hf(a):
        lap = np.abs(4 * a[1:-1, 1:-1] - a[:-2, 1:-1] - a[2:, 1:-1] - a[1:-1, :-2] - a[1:-1, 2:])
        return lap[inside[1:-1, 1:-1]].mean()
    assert hf(lum(img)) > 5 * hf(lum(shaded))


def test_charcoal_paper_has_grain_around_the_object(sphere_mesh, engine):
    r, img = sphere_render(sphere_mesh, "charcoal", size=256, ssaa=2)
    _, near = sphere_ndotl(r, erode=1.05)
    background = lum(img)[~near]
    assert background.std() > 0.004, background.std()         # not a flat colour
    assert abs(background.mean() - lum(np.array([[[0xF3, 0xEF, 0xE4]]], float))[0, 0]) < 0.02
    _, flat = sphere_render(sphere_mesh, "charcoal", size=256, ssaa=2, sets=["params.grain=0.0"])
    assert lum(flat)[~near].std() < 1e-3


def test_charcoal_has_no_rings(sphere_mesh, engine):
    """Head-on light: the tone falls from the centre to the rim.  Box-blurred at the size
    of the charcoal's coarsest grain (a streak's length on screen), the tone along a
    radial path is monotone: no iso-contour rings (a CET looked up over smooth noise
    put 4-5 sign changes on such paths)."""
    from nprcli.resources.charcoal import STREAK_LENGTH

    size = 256
    r = Renderer(sphere_mesh, "charcoal", size=(size, size), ssaa=2, projection="orthographic", azimuth=30.0,
                 set=["light.direction=[0.0, 0.0, 1.0]", "light.ambient=0.1", "params.white=1.0", *_BW])
    tone = lum(np.asarray(r.render().convert("RGB")).astype(float))
    cam = r.camera()
    rad = size / 2 / cam.half_height                          # the unit sphere's radius in pixels
    # a streak: 4 standard deviations of the texture's length filter (a fraction of a
    # tile) at stroke_scale tiles per model unit
    streak_px = 4 * STREAK_LENGTH / r.config.params["stroke_scale"] * rad
    box = int(np.ceil(streak_px))
    assert 6 <= box <= 14, box
    blurred = ndimage.uniform_filter(tone, box)
    centre = np.array([(1 + cam.shift[0]) * size / 2, (1 - cam.shift[1]) * size / 2])
    for angle in (0, 60, 135, 225):
        d = np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle))])
        pts = centre + np.arange(0, rad - 2, box)[:, None] * d      # one sample per box
        profile = ndimage.map_coordinates(blurred, [pts[:, 1] - 0.5, pts[:, 0] - 0.5], order=1)
        assert profile[0] - profile[-1] > 0.5                       # light centre, dark rim
        signs = np.sign(np.diff(profile))
        signs = signs[signs != 0]
        assert int((signs[1:] != signs[:-1]).sum()) <= 2, (angle, np.round(profile, 3))


def test_charcoal_strokes_stick_to_the_surface_paper_to_the_page(engine):
    """A slab turned by 6 degrees: the streaks move with the surface, the paper's tooth
    stays where it was on the page.  The slab stands turned by 30 degrees in its plane:
    its streaks follow its edges, and along the turn's motion they would not tell."""
    slab = trimesh.creation.box(extents=(1.6, 1.6, 0.2))
    slab.apply_transform(trimesh.transformations.rotation_matrix(np.radians(30.0), [0.0, 0.0, 1.0]))
    box = from_trimesh(slab, name="slab")

    def frame(azimuth, strokes):
        r = Renderer(box, "charcoal", size=(200, 200), ssaa=1, projection="orthographic", azimuth=azimuth,
                     elevation=0.0, set=['camera.fit="turn"', "light.direction=[0.0, 0.0, 1.0]", "light.ambient=0.0",
                                         "light.intensity=0.5", f"params.strokes={strokes}", "params.smudge=0.0",
                                         "params.grain_scale=3.0", *_BW])
        return r, lum(np.asarray(r.render().convert("RGB")).astype(float))

    theta = 6.0
    agree = {}
    for strokes in (1.0, 0.0):
        r1, a = frame(0.0, strokes)
        _, b = frame(theta, strokes)
        half = r1.camera().half_height
        px = 200 / (2 * half)
        z = 0.1 / np.linalg.norm([0.8, 0.8, 0.1])               # the front face, normalised units
        ys, xs = np.mgrid[70:130, 70:130]
        x_model = (xs + 0.5 - 100) / px
        t = np.radians(theta)
        x2 = np.round((x_model * np.cos(t) - z * np.sin(t)) * px + 100 - 0.5).astype(int)
        ca, cb, cw = a[ys, xs] - a[ys, xs].mean(), b[ys, xs] - b[ys, xs].mean(), b[ys, x2] - b[ys, x2].mean()
        corr = lambda u, v: float((u * v).mean() / np.sqrt((u * u).mean() * (v * v).mean()))  # noqa: E731
        agree[strokes] = (corr(ca, cw), corr(ca, cb))        # (moved with the surface, same pixel)
    assert agree[1.0][0] > 0.6 and agree[1.0][0] > agree[1.0][1] + 0.3, agree
    assert agree[0.0][1] > 0.6 and agree[0.0][1] > agree[0.0][0] + 0.3, agree


def test_charcoal_contrast_parameter(sphere_mesh, engine):
    out = []
    for p in (1.0, 3.0):
        r, img = sphere_render(sphere_mesh, "charcoal", size=128, sets=[f"params.contrast={p}"])
        ndl, inside = sphere_ndotl(r, erode=0.9)
        out.append((1 - lum(img))[inside & (ndl > 0.3) & (ndl < 0.7)].mean())
    assert out[1] > out[0] + 0.1


def test_charcoal_flat_faces_are_grainy(engine):
    """A big, evenly lit polygon (the tutorial's failure case) still shows strokes."""
    box = from_trimesh(trimesh.creation.box(extents=(1.6, 1.6, 0.2)), name="slab")
    r = Renderer(box, "charcoal", size=(160, 160), ssaa=1, projection="orthographic", elevation=0.0,
                 azimuth=0.0, set=["light.direction=[0.3, 0.3, 1.0]"])
    a = np.asarray(r.render().convert("L")).astype(float)[50:110, 50:110]
    assert a.std() > 12


def _streak_angle(img):
    """The dominant orientation of the fine texture (degrees in [0, 180), image x right,
    y up) from the structure tensor of the high-passed image, and its coherence."""
    hp = img - ndimage.gaussian_filter(img, 3.0)
    gx, gy = ndimage.sobel(hp, 1), -ndimage.sobel(hp, 0)
    jxx, jyy, jxy = (gx * gx).mean(), (gy * gy).mean(), (gx * gy).mean()
    grad = 0.5 * np.degrees(np.arctan2(2 * jxy, jxx - jyy))          # across the streaks
    coh = np.hypot(jxx - jyy, 2 * jxy) / (jxx + jyy)
    return (grad + 90.0) % 180.0, coh


def _cylinder():
    """A vertical cylinder (z up) with triangles small enough for its curvature (17 k faces)."""
    return from_trimesh(trimesh.creation.cylinder(radius=0.6, height=2.4, sections=96).subdivide_to_size(0.16),
                        name="cylinder")


def test_charcoal_streaks_follow_the_form(engine):
    """A vertical cylinder seen from the side: its curvature runs round it, so the
    streaks are horizontal on screen, with both camera azimuths (an object-space angle
    of 35 degrees gave 35 degrees on one side and the mirror on the other)."""
    cyl = _cylinder()
    for az in (0.0, 50.0):
        r = Renderer(cyl, "charcoal", size=(256, 256), ssaa=2, projection="orthographic", azimuth=az,
                     elevation=0.0, set=['camera.up="z"', "light.direction=[0.0, 0.0, 1.0]", "light.ambient=0.0",
                                         "light.intensity=0.6", "params.strokes=1.0", "params.smudge=0.0",
                                         "params.grain=0.0", *_BW])
        img = lum(np.asarray(r.render().convert("RGB")).astype(float))
        ang, coh = _streak_angle(img[70:186, 100:156])
        assert min(ang, 180.0 - ang) < 12.0 and coh > 0.3, (az, ang, coh)


def _spacing(img, rows, cols):
    """Pixels between streaks across them (rows): the peak of the power spectrum of the
    columns of ``rows`` x ``cols``, averaged."""
    a = img[rows, cols]
    a = (a - a.mean(axis=0)) * np.hanning(a.shape[0])[:, None]
    power = (np.abs(np.fft.rfft(a, axis=0)) ** 2).mean(axis=1)
    k = 2 + int(np.argmax(power[2:]))
    return a.shape[0] / k


def test_charcoal_streak_spacing_scales_with_the_image(engine):
    """The streaks' spacing in pixels (the peak of the spectrum across them) doubles with
    the image size."""
    cyl = _cylinder()
    spacing = {}
    for size in (128, 256):
        r = Renderer(cyl, "charcoal", size=(size, size), ssaa=2, projection="orthographic", elevation=0.0,
                     azimuth=0.0,
                     set=['camera.up="z"', "light.direction=[0.0, 0.0, 1.0]", "light.ambient=0.0",
                          "light.intensity=0.6", "params.strokes=1.0", "params.smudge=0.0", "params.grain=0.0",
                          "params.stroke_width=40.0", *_BW])
        img = lum(np.asarray(r.render().convert("RGB")).astype(float))
        c, w = size // 2, max(size // 32, 2)
        spacing[size] = _spacing(img, slice(int(0.35 * size), int(0.65 * size)), slice(c - w, c + w))
    assert 1.6 < spacing[256] / spacing[128] < 2.5, spacing


def test_charcoal_sketch_keeps_whites_and_shadow_detail(sphere_mesh, engine):
    """The charcoal-sketch preset on a sphere: the lit cap is bare paper, and the shadow
    side keeps its shape instead of going solid black (contrast 2.2 with a contrast
    operator of 3.5 put most of it under 0.2)."""
    r, img = sphere_render(sphere_mesh, "charcoal", size=192, ssaa=2, preset="charcoal-sketch",
                           sets=["light.ambient=0.25"])
    ndl, inside = sphere_ndotl(r, erode=0.9)
    m = ndimage.uniform_filter(lum(img), 7)
    paper = lum(np.array([[[0xF3, 0xEF, 0xE4]]], float))[0, 0]
    assert np.mean(m[inside & (ndl > 0.92)] > 0.85 * paper) > 0.8
    shadow = m[inside & (ndl < 0.0)]
    assert np.mean(shadow < 0.2) < 0.05, np.mean(shadow < 0.2)
