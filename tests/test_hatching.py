"""Hatching and stippling rendered: tone reproduction, dots, UVs, surface-attached strokes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import darkness
from scipy import ndimage
from styles_helpers import binned, sphere_ndotl, sphere_render

from nprcli.mesh import from_trimesh
from nprcli.renderer import Renderer


@pytest.mark.parametrize("style", ["hatching", "stipple"])
def test_tone_reproduction_on_sphere(sphere_mesh, style, engine):
    # stipple's tone is the shaded reference's luminance: exposure 1.25 makes the grey
    # default material (0.8) paper white where it is lit face-on
    sets = ["outline.enabled=false"] + (["params.exposure=1.25"] if style == "stipple" else [])
    r, img = sphere_render(sphere_mesh, style, size=256, sets=sets)
    ndl, inside = sphere_ndotl(r)
    edges = np.linspace(0.0, 1.0, 7)
    d = binned(darkness(img), ndl, inside, edges)
    assert np.all(np.isfinite(d))
    # monotonically lighter as N.L grows (small tolerance for stroke noise)
    assert np.all(np.diff(d) < 0.02), d
    # stipple dots stay separate, so its darkest tone is lighter (dot_ink = 0.4), and
    # lighter still towards the limb, where the dots would otherwise crowd together
    span, shadow = (0.3, 0.45) if style == "hatching" else (0.2, 0.12)
    assert d[0] - d[-1] > span, d
    # fully lit side: paper, above the grey threshold
    lit = inside & (ndl > 0.93)
    assert darkness(img)[lit].mean() < 0.05
    # shadow side (N.L < 0) is dark
    assert darkness(img)[inside & (ndl < -0.3)].mean() > shadow


def _components(img, inside, ndl, lo, hi):
    ink = (darkness(img) > 0.5) & inside & (ndl > lo) & (ndl < hi)
    labels, n = ndimage.label(ink)
    sizes = np.bincount(labels.ravel())[1:]
    aspect = []
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sizes[k - 1] < 6:
            continue
        ys, xs = np.nonzero(labels[sl] == k)
        cov = np.cov(np.stack([xs, ys]).astype(float)) + np.eye(2) * 1e-3
        ev = np.linalg.eigvalsh(cov)
        aspect.append(np.sqrt(ev[1] / ev[0]))
    return n, sizes, np.array(aspect)


def test_tam_stipple_is_separate_dots(sphere_mesh, engine):
    r, img = sphere_render(sphere_mesh, "stipple", size=320, sets=["outline.enabled=false", "params.method=tam"])
    ndl, inside = sphere_ndotl(r)
    n, sizes, aspect = _components(img, inside, ndl, 0.35, 0.8)
    assert n > 150                       # many dots
    assert np.median(sizes) <= 12        # small
    assert np.median(aspect) < 1.8       # round, not lines


def test_hatching_is_strokes_not_dots(sphere_mesh, engine):
    r, img = sphere_render(sphere_mesh, "hatching", size=320, ssaa=2, sets=["outline.enabled=false"])
    ndl, inside = sphere_ndotl(r)
    n, sizes, aspect = _components(img, inside, ndl, 0.3, 0.8)
    assert n > 10
    assert np.median(aspect) > 3.0       # elongated strokes


def _uv_tube():
    """A torus with real (u, v) texture coordinates."""
    R, rr, nu, nv = 1.0, 0.4, 64, 24
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, nu + 1), np.linspace(0, 2 * np.pi, nv + 1), indexing="ij")
    pts = np.stack([(R + rr * np.cos(v)) * np.cos(u), rr * np.sin(v), (R + rr * np.cos(v)) * np.sin(u)], -1)
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    uv = np.stack([u / (2 * np.pi) * 8, v / (2 * np.pi)], -1).reshape(-1, 2)
    m = trimesh.Trimesh(pts.reshape(-1, 3), faces, process=False)
    m.visual = trimesh.visual.TextureVisuals(uv=uv)
    return m


def test_mesh_with_and_without_uvs_render(engine):
    with_uv = from_trimesh(_uv_tube(), name="tube")
    assert with_uv.has_uv
    plain = from_trimesh(trimesh.creation.torus(1.0, 0.4) if hasattr(trimesh.creation, "torus")
                         else trimesh.creation.icosphere(3), name="plain")
    assert not plain.has_uv
    imgs = {}
    for name, m in (("uv", with_uv), ("plain", plain)):
        r = Renderer(m, "hatching", size=(160, 160), ssaa=1)
        img = np.asarray(r.render().convert("L")).astype(float)
        assert (img < 100).sum() > 300, name   # strokes are drawn
        imgs[name] = img
    # the UV path really is used: object axes instead of the UVs change the strokes
    uv, axes = (np.asarray(Renderer(with_uv, "hatching", size=(160, 160), ssaa=1,
                                    set=[f"params.direction={d}"]).render().convert("L")).astype(float)
                for d in ("uv", "axes"))
    assert (uv < 100).sum() > 300
    assert np.mean(np.abs(axes - uv) > 100) > 0.02


def test_strokes_stick_to_the_surface(sphere_mesh, engine):
    """Camera-space light: a sphere's shading is the same from every azimuth, so screen-space
    strokes would give the same image; surface-attached strokes move."""
    r = Renderer(sphere_mesh, "hatching", size=(192, 192), ssaa=1, set=["outline.enabled=false"])
    a = np.asarray(r.render(azimuth=0).convert("L")).astype(float)
    b = np.asarray(r.render(azimuth=25).convert("L")).astype(float)
    assert abs(a.mean() - b.mean()) < 4          # same tone
    assert np.mean(np.abs(a - b) > 100) > 0.03   # different strokes


def test_tam_second_render_is_served_from_the_disk_cache(engine, sphere_mesh, monkeypatch):
    from nprcli.resources import cache
    from nprcli.resources import tam as T

    Renderer(sphere_mesh, "hatching", size=(64, 64), ssaa=1,
             set=["params.tam_size=128", "params.direction=axes"]).render()
    cache.clear_memory()

    def not_again(*a, **k):
        raise AssertionError("the TAM was generated again although it is on disk")

    monkeypatch.setattr(T, "_build", not_again)
    t = T.tam(tones=6, size=128, levels=4, kind="hatch", seed=0, stroke_width=1.6, max_darkness=0.9,
              cross_from=0.5, angle=0.0)
    assert t.tones == 6 and t.size == 128


@pytest.mark.parametrize("direction, made", [("curvature", []), ("axes", ["u_tam_a", "u_tam_b"])])
def test_a_texture_no_pass_samples_is_never_made(sphere_mesh, engine, monkeypatch, direction, made):
    """Hatching along the curvature draws its strokes from the phase stream: its tonal art
    maps (seconds of CPU on a cold cache) are made only where ``direction`` samples them."""
    from nprcli.resources import tam as T

    built = []
    real = T._build
    monkeypatch.setattr(T, "_build", lambda *a, **k: built.append(1) or real(*a, **k))
    r = Renderer(sphere_mesh, "hatching", size=(64, 64), ssaa=1,
                 set=["params.tam_size=64", "render.seed=7731", f"params.direction={direction}"])
    r.render()
    assert sorted(r.pipeline.style_textures.made()) == made
    assert list(r.pipeline.style_textures) == ["u_tam_a", "u_tam_b"]     # named, made or not
    assert (len(built) > 0) == bool(made)     # (a seed no other test uses: not on disk already)


@pytest.mark.parametrize("preset", [None, "crosshatch"])
def test_dark_tones_from_width_and_layers_not_packed_lines(sphere_mesh, preset, engine):
    """The shadow side of a sphere at 256^2: dark (ink over 0.55) from two layers of
    wider strokes, with lines never closer than ~3 stroke widths or 4 pixels: the white
    between them is holes of several pixels, not a flecked grey of 1-3 px specks (lines
    packed 2 px apart left 93-100 % of the white in such specks; now about half)."""
    kw = {"preset": preset} if preset else {}
    r, img = sphere_render(sphere_mesh, "hatching", size=256, ssaa=2, sets=["outline.enabled=false"], **kw)
    ndl, inside = sphere_ndotl(r, erode=0.93)
    d = darkness(img)
    dark = inside & (ndl < -0.1)
    assert d[dark].mean() > 0.55, d[dark].mean()
    white = d < 0.5
    lab, n = ndimage.label(white)
    area = np.bincount(lab.ravel())
    specks = (area[lab] <= 3) & white & dark
    assert specks.sum() / max((white & dark).sum(), 1) < 0.7, specks.sum() / max((white & dark).sum(), 1)
