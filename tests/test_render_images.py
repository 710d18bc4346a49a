"""What the images show: silhouettes, tones, alpha, determinism, lighting."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import analytic_sphere_radius_px, drawn_fraction, rgba

from nprcli.renderer import Renderer


def _mask_boundary(mask: np.ndarray) -> np.ndarray:
    inner = mask.copy()
    inner[1:-1, 1:-1] = mask[1:-1, 1:-1] & mask[:-2, 1:-1] & mask[2:, 1:-1] & mask[1:-1, :-2] & mask[1:-1, 2:]
    return mask & ~inner


def test_sphere_silhouette_matches_analytic_circle(engine, sphere_mesh):
    r = Renderer(sphere_mesh, "shaded", size=(256, 256), ssaa=1, background="transparent",
                 azimuth=17.0, elevation=12.0)
    a = rgba(r.render())[..., 3]
    mask = a == 255
    assert set(np.unique(a)) <= {0, 255}
    cam = r.camera()
    expected = analytic_sphere_radius_px(cam)
    ys, xs = np.nonzero(_mask_boundary(mask))
    cx = cy = 128.0
    dist = np.hypot(xs + 0.5 - cx, ys + 0.5 - cy)
    assert np.abs(dist - expected).max() <= 2.0, (dist.min(), dist.max(), expected)
    area_r = np.sqrt(mask.sum() / np.pi)
    assert abs(area_r - expected) < 1.0


@pytest.mark.parametrize("bands", [2, 3, 5])
def test_toon_has_no_more_tones_than_bands(engine, sphere_mesh, bands):
    r = Renderer(sphere_mesh, "toon", size=(192, 192), ssaa=1,
                 set=[f"params.bands={bands}", "outline.enabled=false"])
    img = rgba(r.render())
    inside = img[..., 3] == 255
    bg = np.all(img[..., :3] == 255, axis=-1)
    tones = np.unique(img[inside & ~bg][:, :3], axis=0)
    assert 2 <= len(tones) <= bands
    # and the bands really are there: as many as asked on a sphere lit over its whole range
    assert len(tones) == bands


def test_toon_outline_is_black_and_on_the_silhouette(engine, sphere_mesh):
    r = Renderer(sphere_mesh, "toon", size=(192, 192), ssaa=1, background="transparent")
    img = rgba(r.render())
    black = np.all(img[..., :3] < 40, axis=-1) & (img[..., 3] > 0)
    cam = r.camera()
    ys, xs = np.nonzero(black)
    dist = np.hypot(xs + 0.5 - 96, ys + 0.5 - 96)
    expected = analytic_sphere_radius_px(cam)
    assert black.sum() > 2 * np.pi * expected  # a closed ring at least a pixel wide
    assert np.abs(dist - expected).max() < 3.0


def test_transparent_background_alpha(engine, sphere_mesh):
    r = Renderer(sphere_mesh, "toon", size=(128, 128), ssaa=1, background="transparent",
                 set=["outline.enabled=false"])
    a = rgba(r.render())[..., 3]
    assert set(np.unique(a)) == {0, 255}
    assert a[0, 0] == 0 and a[64, 64] == 255
    # with supersampling the edge is antialiased, but outside stays 0 and inside 255
    r2 = Renderer(sphere_mesh, "toon", size=(128, 128), ssaa=2, background="transparent",
                  set=["outline.enabled=false"])
    a2 = rgba(r2.render())[..., 3]
    assert a2[0, 0] == 0 and a2[64, 64] == 255
    assert ((a2 > 0) & (a2 < 255)).sum() > 50


def test_identical_renders_are_identical(engine):
    r = Renderer(None, "toon", size=(160, 120))
    a = r.render_array()
    b = r.render_array()
    assert np.array_equal(a, b) and drawn_fraction(a) > 0.1
    r2 = Renderer(None, "toon", size=(160, 120))
    assert np.array_equal(a, r2.render_array())


def test_shaded_darkness_follows_light(engine, sphere_mesh):
    """Lit side brighter than the shadow side; lighting follows the camera in turntables."""
    r = Renderer(sphere_mesh, "shaded", size=(128, 128), ssaa=1, set=["light.direction=[1.0, 0.0, 0.3]"])
    img = rgba(r.render())[..., 0].astype(float)
    assert img[64, 100] > img[64, 28] + 80
    img2 = rgba(r.render(azimuth=123.0))[..., 0].astype(float)
    # camera-space light: the sphere looks the same from anywhere (rim pixels aside)
    assert np.percentile(np.abs(img2 - img), 99) <= 3


def test_non_square_frame_fits_sphere(engine, sphere_mesh):
    """In a wide or a tall frame the sphere is a disk, centred, whose diameter is
    ``1 - margin`` of the frame's shorter side (the fit's promise), inside the frame."""
    for size in [(200, 100), (100, 200)]:
        r = Renderer(sphere_mesh, "shaded", size=size, ssaa=1, background="transparent")
        a = rgba(r.render())[..., 3]
        assert a[0, :].max() == 0 and a[-1, :].max() == 0 and a[:, 0].max() == 0 and a[:, -1].max() == 0
        ys, xs = np.nonzero(a > 0)
        span = (1.0 - r.camera().margin) * min(size)
        for lo, hi, n in ((xs.min(), xs.max(), size[0]), (ys.min(), ys.max(), size[1])):
            assert abs(hi + 1 - lo - span) <= 1.0                 # fills the shorter side as promised
            assert abs((lo + hi + 1) / 2 - n / 2) <= 1.0          # centred
        assert abs(len(xs) / (np.pi * span**2 / 4) - 1) < 0.03    # a disk, filled


def test_orthographic_and_z_up(engine):
    import trimesh

    from nprcli.mesh import from_trimesh

    # a tall box along z: with up=z it stands upright (taller than wide on screen)
    m = from_trimesh(trimesh.creation.box(extents=(0.4, 0.4, 2.0)), name="post")
    r = Renderer(m, "shaded", size=(128, 128), ssaa=1, background="transparent", up="z",
                 projection="orthographic", elevation=0.0, azimuth=0.0)
    a = rgba(r.render())[..., 3] > 0
    ys, xs = np.nonzero(a)
    assert (ys.max() - ys.min()) > 3 * (xs.max() - xs.min())


def test_sample_scene_has_three_objects_and_colours(engine):
    r = Renderer(None, "shaded", size=(160, 160), ssaa=1)
    assert len(r.mesh.objects) == 3
    img = rgba(r.render())[..., :3].reshape(-1, 3).astype(int)
    orange = (img[:, 0] > img[:, 2] + 60).sum()
    blue = (img[:, 2] > img[:, 0] + 20).sum()
    assert orange > 500 and blue > 200


def test_silhouette_style_marks_grazing_normals(engine, sphere_mesh):
    r = Renderer(sphere_mesh, "silhouette", size=(192, 192), ssaa=1, set=["params.smooth=0.0"])
    img = rgba(r.render())[..., 0]
    cam = r.camera()
    expected = analytic_sphere_radius_px(cam)
    ys, xs = np.nonzero(img < 128)
    dist = np.hypot(xs + 0.5 - 96, ys + 0.5 - 96)
    assert len(dist) > 100
    assert dist.min() > expected * 0.9  # only a rim, where N.V is small
    assert img[96, 96] == 255
