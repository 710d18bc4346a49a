"""Stippling with dots on the surface: separate round black dots at every slant, density
following tone, dots that move with the surface; the point hierarchy itself."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import darkness
from scipy import ndimage, stats
from scipy.spatial import cKDTree
from styles_helpers import LIGHT, sphere_ndotl

from nprcli.geometry.samples import point_hierarchy
from nprcli.mesh import from_trimesh
from nprcli.renderer import Renderer

SIZE = 512
DOT = 5.0                                   # the style's default dot_size (1024-px pixels)
DOT_AREA = np.pi * (0.5 * DOT * SIZE / 1024) ** 2   # expected dot area, output pixels


def _renderer(mesh, **kw):
    # exposure 1.25: the grey default material (0.8) lit face-on is paper white, so that the
    # tone is 1 - N.L as these tests measure it
    return Renderer(mesh, "stipple", size=(SIZE, SIZE), ssaa=2, projection="orthographic",
                    set=[f"light.direction=[{LIGHT[0]}, {LIGHT[1]}, {LIGHT[2]}]", "light.ambient=0.0",
                         "outline.enabled=false", "camera.fit=turn", "params.exposure=1.25"], **kw)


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
    """Where the tone leaves the dots apart (coverage up to about 0.25); darker, they grow
    until they merge."""
    r, d, ndl, inside = dots
    labels, n = _components(d, inside & (ndl > 0.75))
    assert n > 150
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
    assert ink[-1] > 0.6 and ink[0] < 0.08, ink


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


# --------------------------------------------------------------------------- tone and spacing


BIG = 10.0          # dots 2.5 px wide at 256^2, so that a touching pair shows


def _pair(mesh, style, size=256, **kw):
    r = Renderer(mesh, style, size=(size, size), ssaa=2, projection="orthographic", params=kw.pop("params", None),
                 set=[f"light.direction=[{LIGHT[0]}, {LIGHT[1]}, {LIGHT[2]}]", "outline.enabled=false",
                      "camera.fit=turn"], **kw)
    return np.asarray(r.render(azimuth=30).convert("RGB")).astype(np.float64) / 255.0


@pytest.fixture(scope="module")
def toned(sphere_mesh, engine):
    """(stipple darkness, 1 - luminance of `shaded`, mask well inside) on a sphere, 256^2."""
    st = _pair(sphere_mesh, "stipple", params={"dot_size": BIG})
    sh = _pair(sphere_mesh, "shaded")
    inside = ndimage.binary_erosion(np.abs(sh - 1.0).sum(-1) > 1e-3, iterations=4)
    tone = 1.0 - sh @ np.array([0.2126, 0.7152, 0.0722])
    return 1.0 - st.mean(-1), tone, inside


def test_ink_tracks_the_tone_of_shaded_over_the_whole_range(toned):
    """The ink covers 1 - luminance of the shaded reference: within 0.1 in each of 8 tone
    bins, from the lit side (about 0.2) to the shadow (about 0.85)."""
    d, tone, inside = toned
    edges = np.linspace(0.0, 1.0, 9)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = inside & (tone >= lo) & (tone < hi)
        if sel.sum() > 300:
            rows.append((tone[sel].mean(), d[sel].mean()))
    rows = np.array(rows)
    assert len(rows) >= 4 and rows[:, 0].max() > 0.7, rows
    assert np.all(np.abs(rows[:, 1] - rows[:, 0]) < 0.1), rows


def test_separate_dots_keep_a_minimum_distance(toned):
    """Where the tone leaves the dots apart (coverage below about 0.3), they keep their
    size and do not clump into touching pairs: at most 5 % of the dots are closer than a
    diameter to their nearest neighbour, none closer than 0.7 of one."""
    d, tone, inside = toned
    light = inside & (tone < 0.28)
    xy = _centroids(d, inside)
    xi, yi = np.round(xy).astype(int).T
    keep = light[np.clip(yi, 0, d.shape[0] - 1), np.clip(xi, 0, d.shape[1] - 1)]
    dist, _ = cKDTree(xy).query(xy[keep], k=2)
    nn = dist[:, 1]
    diameter = BIG * 256 / 1024
    assert keep.sum() > 150
    assert np.mean(nn < diameter) <= 0.05 and nn.min() >= 0.7 * diameter, (np.percentile(nn, [0, 1, 5, 50]), diameter)


def test_union_coverage_model_matches_the_hierarchy():
    """Discs on a prefix of the hierarchy cover 1 - exp(-x - 0.8 x^2) of the plane at
    nominal coverage x (the model the shader inverts to give a tone its dot size)."""
    from nprcli.passes.points import nominal_coverage, union_coverage

    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    h = point_hierarchy(v, np.array([[0, 1, 2], [0, 2, 3]]), 6000, seed=2)
    g = (np.arange(300) + 0.5) / 300 * 0.8 + 0.1
    grid = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    for frac in (0.4, 1.0):
        pts = h.points[: int(frac * len(h.points)), :2].astype(float)
        dist, _ = cKDTree(pts).query(grid)
        for x in (0.3, 0.8, 1.5):
            measured = np.mean(dist < np.sqrt(x / (np.pi * len(pts))))
            assert abs(measured - union_coverage(x)) < 0.03, (frac, x, measured, float(union_coverage(x)))
            assert abs(nominal_coverage(float(union_coverage(x))) - x) < 1e-6


def _merged_marks(d, mask):
    """(x, y, area, merged) of the ink marks (darkness > 0.5, 8-connected) inside mask:
    merged = elongated (second-moment eccentricity over 0.6: two touching equal discs give
    0.89, one disc about 0) and larger than 1.4x the median mark."""
    labels, n = ndimage.label((d > 0.5) & mask, structure=np.ones((3, 3)))
    ys, xs = np.nonzero(labels)
    k = labels[ys, xs] - 1
    cnt = np.bincount(k, minlength=n).astype(float)
    mx, my = np.bincount(k, xs, n) / cnt, np.bincount(k, ys, n) / cnt
    dx, dy = xs - mx[k], ys - my[k]
    cxx, cyy = (np.bincount(k, a, n) / cnt + 1.0 / 12.0 for a in (dx * dx, dy * dy))
    cxy = np.bincount(k, dx * dy, n) / cnt
    tr, det = cxx + cyy, cxx * cyy - cxy * cxy
    disc = np.sqrt(np.maximum(tr * tr / 4 - det, 0.0))
    ecc = np.sqrt(1.0 - (tr / 2 - disc) / (tr / 2 + disc))
    return mx, my, cnt, (ecc > 0.6) & (cnt > 1.4 * np.median(cnt))


def _marks_by_tone(mesh, size: int, dot_size: float):
    """The stipple marks of ``mesh`` at ``size``: (the tone of ``shaded`` under each mark,
    its area, whether it is dots run together)."""
    st = _pair(mesh, "stipple", size=size, params={"dot_size": dot_size})
    sh = _pair(mesh, "shaded", size=size)
    inside = ndimage.binary_erosion(np.abs(sh - 1.0).sum(-1) > 1e-3, iterations=4)
    tone = 1.0 - sh @ np.array([0.2126, 0.7152, 0.0722])
    mx, my, area, merged = _merged_marks(1.0 - st.mean(-1), inside)
    return tone[np.round(my).astype(int), np.round(mx).astype(int)], area, merged


def test_dots_do_not_touch_at_middle_tones(sphere_mesh, engine):
    """Coverage 0.2-0.3, where the dots have grown past their light-tone size: no two
    touch (a least distance on screen of 1.1x the sum of their radii and a pixel; the
    dots of higher rank give way).  Before that rule, 9 % of the marks there were two or
    more dots run together."""
    t, area, merged = _marks_by_tone(sphere_mesh, 384, 12.0)
    mid = (t >= 0.2) & (t < 0.3)
    assert mid.sum() > 100
    assert merged[mid].sum() <= 0.02 * mid.sum(), (merged[mid].sum(), mid.sum(), np.percentile(area[mid], [50, 90]))


def test_dots_do_not_touch_up_to_half_ink(sphere_mesh, engine):
    """Coverage 0.3-0.5, where the dots have grown to half again their size: still no two
    touch.  The hierarchy's prefixes keep their points far enough apart for the least
    distance to hold there (a relaxed hierarchy); on the dart-thrown one it lapsed by a
    coverage of 0.45, and 40-50 % of the marks from 0.375 to 0.5 were dots run together.
    A few marks out of some 70 a bin are allowed: rasterisers differ in the dots' edge
    pixels (1 of 71 merged on llvmpipe, 4 of 77 on an NVIDIA GPU; 15 of 34 before)."""
    t, _, merged = _marks_by_tone(sphere_mesh, 256, 16.0)
    rows = []
    for lo, hi in ((0.3, 0.375), (0.375, 0.5)):
        sel = (t >= lo) & (t < hi)
        rows.append((lo, int(merged[sel].sum()), int(sel.sum())))
    assert all(n > 40 and m <= 0.08 * n for _, m, n in rows), rows


# --------------------------------------------------------------------------- dark tones


def _slab(style: str, angle: float, ndl: float, size: int = 256) -> np.ndarray:
    """A 2 x 2 slab turned ``angle`` degrees about the vertical, seen from the front
    (orthographic), lit so that its front face has N.L = ``ndl``: the image (floats)."""
    m = trimesh.creation.box((2.0, 2.0, 0.3))
    m.apply_transform(trimesh.transformations.rotation_matrix(np.radians(angle), [0, 1, 0]))
    a = np.radians(angle) + np.arccos(ndl)
    r = Renderer(from_trimesh(m, name="slab"), style, size=(size, size), ssaa=2, projection="orthographic",
                 set=[f"light.direction=[{np.sin(a):.6f}, 0.0, {np.cos(a):.6f}]", "light.ambient=0.0",
                      "outline.enabled=false", "camera.fit=turn", "camera.elevation=0"])
    return np.asarray(r.render(azimuth=0).convert("RGB")).astype(np.float64) / 255.0


def _coherence(d: np.ndarray, mask: np.ndarray) -> float:
    """The coherence of the ink's structure tensor over mask, (l1 - l2) / (l1 + l2) of
    the summed outer products of its gradients (slightly blurred): 0 where the marks
    have no common direction (round dots, dots merged alike in every direction), towards
    1 for rows of merged dots."""
    gy, gx = np.gradient(ndimage.gaussian_filter(d, 1.0))
    jxx, jyy, jxy = (gx * gx)[mask].sum(), (gy * gy)[mask].sum(), (gx * gy)[mask].sum()
    return float(np.hypot(jxx - jyy, 2.0 * jxy) / (jxx + jyy))


@pytest.mark.parametrize("ndl", [0.45, 0.3])
def test_dark_dots_on_a_slanted_face_form_no_rows(engine, ndl):
    """A face at 70 degrees to the view in a dark tone (0.64, 0.76): its dots merge into
    a dark mass alike in every direction, not into rows along the slant.  A prefix of the
    hierarchy there is about 3x closer along the slant than across it on screen; when the
    least distance lapsed past a coverage of 0.6, the merged dots ran as rows across the
    face (the ink's coherence 0.34 and 0.24 at 256 px; 0.07 and 0.06 since, and about
    0.01 on a face seen face-on)."""
    st, sh = _slab("stipple", 70.0, ndl), _slab("shaded", 70.0, ndl)
    tone = 1.0 - sh @ np.array([0.2126, 0.7152, 0.0722])
    surface = np.abs(sh - 1.0).sum(-1) > 1e-3
    front = np.bincount(np.round(tone[surface] * 100).astype(int)).argmax() / 100    # the larger face's tone
    face = ndimage.binary_erosion(surface & (np.abs(tone - front) < 0.01), iterations=6)
    d = 1.0 - st.mean(-1)
    assert face.sum() > 8000
    assert abs(d[face].mean() - tone[face].mean()) < 0.1, (d[face].mean(), tone[face].mean())
    assert _coherence(d, face) < 0.15, _coherence(d, face)
