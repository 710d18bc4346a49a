"""Stippling with dots on the surface: separate round black dots at every slant, density
following tone, dots that move with the surface; the point hierarchy itself."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy import ndimage, stats
from scipy.spatial import cKDTree
from styles_helpers import LIGHT, sphere_ndotl

from nprcli.geometry.samples import point_hierarchy
from nprcli.renderer import Renderer

SIZE = 512
DOT = 5.0                                   # the style's default dot_size (1024-px pixels)
DOT_AREA = np.pi * (0.5 * DOT * SIZE / 1024) ** 2   # expected dot area, output pixels


def darkness(img):
    return 1.0 - img[..., :3].mean(axis=-1) / 255.0


def _renderer(mesh, **kw):
    return Renderer(mesh, "stipple", size=(SIZE, SIZE), ssaa=2, projection="orthographic",
                    set=[f"light.direction=[{LIGHT[0]}, {LIGHT[1]}, {LIGHT[2]}]", "light.ambient=0.0",
                         "outline.enabled=false", "camera.fit=turn"], **kw)


@pytest.fixture(scope="module")
def dots(sphere_mesh, engine):
    r = _renderer(sphere_mesh)
    img = np.asarray(r.render(azimuth=30).convert("RGBA")).astype(np.float64)
    ndl, inside = sphere_ndotl(r, erode=1.0)
    return r, darkness(img), ndl, inside


def _components(d, inside):
    """Dots as connected components of ink (darkness > 0.5), 8-connected."""
    labels, n = ndimage.label((d > 0.5) & inside, structure=np.ones((3, 3)))
    return labels, n


def test_ink_is_separate_round_dots(dots):
    r, d, ndl, inside = dots
    labels, n = _components(d, inside)
    assert n > 500
    area = np.bincount(labels.ravel())[1:]
    ink = area.sum()
    assert area[area <= 4 * DOT_AREA].sum() >= 0.9 * ink, (np.percentile(area, [50, 90, 99]), DOT_AREA)


def _eccentricity(d, labels, n):
    """Darkness-weighted second-moment eccentricity of each component (n,)."""
    grown = ndimage.grey_dilation(labels, size=(3, 3))          # the antialiased rims too
    lab = np.where(labels > 0, labels, grown) * (d > 0.05)
    ys, xs = np.nonzero(lab)
    k = lab[ys, xs] - 1
    w = d[ys, xs]
    sw = np.bincount(k, w, n)
    mx, my = np.bincount(k, w * xs, n) / sw, np.bincount(k, w * ys, n) / sw
    dx, dy = xs - mx[k], ys - my[k]
    cxx, cyy, cxy = (np.bincount(k, w * a, n) / sw for a in (dx * dx, dy * dy, dx * dy))
    tr, det = cxx + cyy, cxx * cyy - cxy * cxy
    disc = np.sqrt(np.maximum(tr * tr / 4 - det, 0.0))
    lmax, lmin = tr / 2 + disc, np.maximum(tr / 2 - disc, 1e-9)
    return np.sqrt(1.0 - lmin / lmax), mx, my


def test_dots_near_the_limb_are_as_round_as_in_the_centre(dots):
    r, d, ndl, inside = dots
    labels, n = _components(d, inside)
    ecc, mx, my = _eccentricity(d, labels, n)
    cam = r.camera(30)
    h = cam.height
    rad = cam.half_height
    xn = ((mx + 0.5) / h * 2 - 1 - cam.shift[0]) * rad
    yn = (1 - (my + 0.5) / h * 2 - cam.shift[1]) * rad
    rr = np.hypot(xn, yn)
    limb, centre = ecc[(rr > 0.85) & (rr < 0.98)], ecc[rr < 0.5]
    assert len(limb) > 30 and len(centre) > 30
    assert limb.mean() <= 1.5 * centre.mean(), (limb.mean(), centre.mean())


def test_dots_have_black_cores(dots):
    r, d, ndl, inside = dots
    labels, n = _components(d, inside)
    darkest = ndimage.maximum(d, labels, np.arange(1, n + 1))
    assert np.mean(darkest > 0.8) >= 0.9, np.percentile(darkest, [5, 10, 50])


def test_ink_follows_darkness(dots):
    r, d, ndl, inside = dots
    tone = 1.0 - np.clip(ndl, 0.0, 1.0)          # lit intensity with no ambient
    edges = np.linspace(0.0, 1.0, 11)
    ink = [d[inside & (tone >= lo) & (tone < hi)].mean() for lo, hi in zip(edges[:-1], edges[1:])]
    rho = stats.spearmanr(0.5 * (edges[:-1] + edges[1:]), ink)[0]    # no .statistic in SciPy 1.9
    assert rho >= 0.9, ink
    assert ink[-1] > 0.2 and ink[0] < 0.02, ink


def _centroids(d, inside):
    """Dot centres (x, y) in pixels: local maxima of the slightly blurred ink, refined
    to the ink-weighted mean of their 3x3 neighbourhood (touching dots stay two)."""
    b = ndimage.gaussian_filter(d, 0.7)
    peak = (b == ndimage.maximum_filter(b, size=3)) & (b > 0.3) & inside
    ys, xs = np.nonzero(peak)
    off = np.arange(-1, 2)
    w = np.stack([[b[np.clip(ys + j, 0, b.shape[0] - 1), np.clip(xs + i, 0, b.shape[1] - 1)]
                   for i in off] for j in off])                                      # (3, 3, n)
    sw = w.sum(axis=(0, 1))
    cx = xs + np.einsum("jin,i->n", w, off) / sw
    cy = ys + np.einsum("jin,j->n", w, off) / sw
    return np.stack([cx, cy], -1)


def _to_model(cam, xy):
    """Pixels (x, y) of an orthographic view -> points on the unit sphere (model frame)."""
    h = cam.height
    m = np.linalg.inv(cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix())
    ndc = np.stack([(xy[:, 0] + 0.5) / h * 2 - 1, 1 - (xy[:, 1] + 0.5) / h * 2], -1)
    a = np.c_[ndc, -np.ones(len(xy)), np.ones(len(xy))] @ m.T
    b = np.c_[ndc, np.ones(len(xy)), np.ones(len(xy))] @ m.T
    a, b = a[:, :3] / a[:, 3:], b[:, :3] / b[:, 3:]
    u = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    pb = np.einsum("ij,ij->i", a, u)
    disc = pb * pb - (np.einsum("ij,ij->i", a, a) - 1.0)
    t = -pb - np.sqrt(np.maximum(disc, 0.0))
    return a + t[:, None] * u, disc > 0


def _to_pixels(cam, p):
    m = cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix()
    c = np.c_[p, np.ones(len(p))] @ m.T
    ndc = c[:, :2] / c[:, 3:]
    h = cam.height
    return np.stack([(ndc[:, 0] + 1) / 2 * h - 0.5, (1 - ndc[:, 1]) / 2 * h - 0.5], -1)


def test_dots_move_with_the_surface(dots, sphere_mesh):
    r, d0, ndl, inside = dots
    img = np.asarray(r.render(azimuth=33).convert("RGBA")).astype(np.float64)
    d1 = darkness(img)
    ca, cb = r.camera(30), r.camera(33)
    a, b = _centroids(d0, inside), _centroids(d1, inside)
    p, hit = _to_model(ca, a)
    eye_b = cb.eye_in_model()
    keep = hit & (np.einsum("ij,ij->i", p, eye_b[None, :] - p) > 0.2)   # still well in view in b
    pred = _to_pixels(cb, p[keep])
    dist, _ = cKDTree(b).query(pred)
    assert len(pred) > 500
    assert np.mean(dist <= 1.0) >= 0.8, np.percentile(dist, [50, 80, 90])


# --------------------------------------------------------------------------- the hierarchy


def test_every_prefix_of_the_hierarchy_is_blue_noise_and_area_uniform():
    m = trimesh.creation.box((2.0, 1.0, 0.5))
    h = point_hierarchy(m.vertices, m.faces, 6000, seed=3)
    n = len(h.points)
    assert 3000 < n <= 6000 and abs(h.area - m.area) < 1e-9
    assert np.all(np.diff(h.rank) > 0)
    for q in (0.1, 0.4, 1.0):
        pts = h.points[: int(q * n)]
        dist, _ = cKDTree(pts).query(pts, k=2)
        r = np.sqrt(0.68 * h.area / len(pts))
        assert np.percentile(dist[:, 1], 1) > 0.5 * r, q       # no clumps at any density
        # area-uniform: each face of the box holds its share of the points
        big = np.abs(pts[:, 2]) > 0.2499                        # the two 2 x 1 faces
        assert abs(big.mean() - 4.0 / m.area) < 0.05, q
    again = point_hierarchy(m.vertices, m.faces, 6000, seed=3)
    assert np.array_equal(again.points, h.points)


def test_density_does_not_run_out_for_small_dots(sphere_mesh, engine):
    """Dots 1.7x smaller need 2.8x the points for the same tone: the hierarchy grows with
    what the view needs, so the shadow's ink stays what the tone asks for."""
    ink = {}
    for size in (5.0, 3.0):
        r = _renderer(sphere_mesh, params={"dot_size": size})
        img = np.asarray(r.render(azimuth=30).convert("RGBA")).astype(np.float64)
        ndl, inside = sphere_ndotl(r, erode=0.97)
        ink[size] = darkness(img)[inside & (ndl < 0.0)].mean()
    assert ink[5.0] > 0.15, ink
    assert abs(ink[3.0] - ink[5.0]) < 0.2 * ink[5.0], ink
