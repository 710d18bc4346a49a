"""Painterly strokes that respect edges and hold still: paint stays on the object, the
outline is drawn over the painting, dark stays dark, strokes are anchored to the
surface in a turn (Meier 1996), sizes follow the 1024-px convention."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import drawn_fraction
from scipy import ndimage

from nprcli.mesh import from_trimesh
from nprcli.painterly.particles import COVERAGE, layer_counts, quantised_density, sample_surface
from nprcli.passes.painterly_coherent import RECORD_FLOATS
from nprcli.renderer import Renderer

SIZE = 160


def _renderer(mesh, sets=(), preset=None, size=SIZE, seed=0):
    return Renderer(mesh, "painterly", preset=preset, size=(size, size), ssaa=1, seed=seed,
                    projection="orthographic", elevation=10.0,
                    set=['render.background="#ffffff"', *sets])


def _gbuffer(r, size=SIZE):
    """The last frame's view normals and linear depth (H, W, 4), top row first."""
    tex = r.engine.targets[("gbuffer.normal", (size, size), "rgba16f")]
    return np.frombuffer(tex.read(), np.float16).astype(np.float64).reshape(size, size, 4)[::-1]


def _frame(r, azimuth, turn=True):
    """A frame of a turn, or a single view (``turn=False``)."""
    fr = r.render_frame(azimuth, None, 0, over="turn" if turn else None)
    return fr.image[..., :3].astype(np.float64), fr.camera, _gbuffer(r)


def _ink_outside(img, depth, dilate=2):
    """Fraction of the background (outside the object dilated by ``dilate`` px) that is
    not paper white."""
    outside = ~ndimage.binary_dilation(depth > 0, iterations=dilate)
    ink = (img < 250).any(axis=-1)
    return float((ink & outside).sum()) / max(int(outside.sum()), 1)


@pytest.fixture(scope="module")
def sphere():
    return from_trimesh(trimesh.creation.icosphere(subdivisions=4), name="sphere")


@pytest.mark.parametrize("mode", ["coherent", "planner"])
@pytest.mark.parametrize("preset", [None, "expressionist", "pointillist"])
def test_paint_stays_on_the_object_and_the_outline_is_drawn(sphere, mode, preset, engine):
    # a 2-px line at this size (12 px at a 1024-px height), so it is solid black
    r = _renderer(sphere, ["outline.width=12.0", f'params.mode="{mode}"'], preset=[preset] if preset else None)
    img, cam, g = _frame(r, 30.0, False)
    assert r.pipeline.passes[0].last_mode == mode
    assert _ink_outside(img, g[..., 3]) <= 0.002
    # the outline: dark pixels all around the silhouette
    edge = (g[..., 3] > 0) & ~ndimage.binary_erosion(g[..., 3] > 0, iterations=1)
    ys, xs = np.nonzero(edge)
    cy, cx = ys.mean(), xs.mean()
    ang = ((np.degrees(np.arctan2(ys - cy, xs - cx)) + 360) % 360).astype(int)
    dark = ndimage.minimum_filter(img.mean(axis=-1), size=3)[ys, xs] < 40
    assert len(np.unique(ang[dark])) / 360 >= 0.95


def test_bleed_lets_paint_past_the_silhouette(sphere, engine):
    r = _renderer(sphere, ["params.bleed=24.0", "outline.enabled=false", "params.jitter_value=0.6"])
    img, _, g = _frame(r, 30.0)
    assert _ink_outside(img, g[..., 3]) > 0.002


def _two_tone_box():
    """A cube whose faces have very different tones under the default light."""
    return from_trimesh(trimesh.creation.box(extents=(1.0, 1.0, 1.0)), name="box")


@pytest.mark.parametrize("mode", ["coherent", "planner"])
def test_dark_faces_stay_dark(mode, engine):
    box = _two_tone_box()
    r = _renderer(box, ['params.reference="shaded"', "outline.enabled=false", f'params.mode="{mode}"'])
    img, cam, g = _frame(r, 35.0, False)
    ref = r.pipeline.passes[0].reference.render(r.mesh, cam, 0)[..., :3].astype(np.float64)
    lum, ref_lum = img.mean(axis=-1), ref.mean(axis=-1)
    inside = ndimage.binary_erosion(g[..., 3] > 0, iterations=3)
    # faces by their view normal
    n = np.round(g[..., :3] * 4).astype(int)
    keys, inv = np.unique(n[inside], axis=0, return_inverse=True)
    means = []
    for k in range(len(keys)):
        sel = inv.ravel() == k
        if sel.sum() > 200:
            means.append((ref_lum[inside][sel].mean(), lum[inside][sel].mean()))
    means = np.array(means)
    assert len(means) >= 2 and np.ptp(means[:, 0]) > 40       # a light face and a dark one
    assert np.abs(means[:, 1] - means[:, 0]).max() < 20, means  # every face keeps its tone


def _reproject(cam_a, cam_b, depth_a, size=SIZE):
    """Pixels of frame A's surface (rows, cols) and where they land in frame B, from A's
    depth buffer and the two cameras (orthographic)."""
    ys, xs = np.nonzero(depth_a > 0)
    d = depth_a[ys, xs]
    xn = (xs + 0.5) / size * 2 - 1
    yn = 1 - (ys + 0.5) / size * 2
    pa = cam_a.projection_matrix()
    xv = (xn - pa[0, 3] - pa[0, 2] * -d) / pa[0, 0]
    yv = (yn - pa[1, 3] - pa[1, 2] * -d) / pa[1, 1]
    view = np.stack([xv, yv, -d, np.ones_like(d)])
    model = np.linalg.inv(cam_a.view_matrix() @ cam_a.model_matrix()) @ view
    clip = cam_b.projection_matrix() @ cam_b.view_matrix() @ cam_b.model_matrix() @ model
    xb = ((clip[0] / clip[3]) + 1) / 2 * size - 0.5
    yb = (1 - clip[1] / clip[3]) / 2 * size - 0.5
    depth_b = -(cam_b.view_matrix() @ cam_b.model_matrix() @ model)[2]
    return ys, xs, xb, yb, depth_b


def _warped_difference(a, b):
    """Mean |B - A warped to B| over the surface both frames see (A: image, camera,
    G-buffer of the first frame)."""
    img_a, cam_a, g_a = a
    img_b, cam_b, g_b = b
    ys, xs, xb, yb, db = _reproject(cam_a, cam_b, g_a[..., 3])
    ib, jb = np.round(yb).astype(int), np.round(xb).astype(int)
    ok = (ib >= 0) & (ib < SIZE) & (jb >= 0) & (jb < SIZE)
    ys, xs, ib, jb, db = ys[ok], xs[ok], ib[ok], jb[ok], db[ok]
    seen = np.abs(g_b[ib, jb, 3] - db) < 0.02                   # not hidden in B
    inner = ndimage.binary_erosion(g_a[..., 3] > 0, iterations=3)[ys, xs]
    keep = seen & inner
    return float(np.abs(img_b[ib[keep], jb[keep]] - img_a[ys[keep], xs[keep]]).mean())


@pytest.mark.parametrize("preset", [None, "expressionist"])
def test_turntable_strokes_move_with_the_surface(sphere, preset, engine):
    """Frames 2 degrees apart: warped by the surface's motion, frame A matches frame B
    three times better than two independently seeded paintings do."""
    sets = ['params.reference="shaded"', "params.jitter_value=0.5", "outline.enabled=false"]
    pr = [preset] if preset else None
    same = _renderer(sphere, sets, preset=pr, seed=0)
    a = _frame(same, 30.0)
    b = _frame(same, 32.0)
    other = _renderer(sphere, sets, preset=pr, seed=1)
    b_other = _frame(other, 32.0)
    coherent = _warped_difference(a, b)
    independent = _warped_difference(a, b_other)
    assert independent > 4.0                                     # the strokes are there to see
    assert coherent <= independent / 3.0, (coherent, independent)


def test_coherent_painting_is_deterministic(sphere, engine):
    sets = ["params.jitter_value=0.5"]
    a = _renderer(sphere, sets, seed=5).render_frame(30.0, None, 0, over="turn").image
    b = _renderer(sphere, sets, seed=5).render_frame(30.0, None, 0, over="turn").image
    c = _renderer(sphere, sets, seed=6).render_frame(30.0, None, 0, over="turn").image
    assert np.array_equal(a, b) and drawn_fraction(a) > 0.1
    assert not np.array_equal(a, c)


def _coherent_records(r):
    """The strokes the coherent painter drew in the last frame: (points (S, 17, 2), counts, radius)."""
    c = r.pipeline.passes[0].coherent
    n = c.strokes_drawn
    rec = np.frombuffer(c.records.read(n * RECORD_FLOATS * 4), np.float32).reshape(n, RECORD_FLOATS // 4, 4)
    return rec[:, :9].reshape(n, 18, 2)[:, :17], rec[:, 10, 1].astype(int), rec[:, 10, 0]


def _turns(points, counts):
    """Turning angle (degrees) between consecutive steps of every stroke."""
    out = []
    for p, n in zip(points, counts):
        if n >= 3:
            d = np.diff(p[:n], axis=0)
            a = np.arctan2(d[:, 1], d[:, 0])
            out.append(np.degrees(np.abs((np.diff(a) + np.pi) % (2 * np.pi) - np.pi)))
    return np.concatenate(out) if out else np.zeros(0)


@pytest.mark.parametrize("preset", ["expressionist", "colorist-wash"])
def test_long_fairly_straight_strokes(sphere, preset, engine):
    r = _renderer(sphere, preset=[preset], size=256)
    r.render_frame(30.0, None, 0, over="turn")
    pts, counts, _ = _coherent_records(r)
    assert np.median(counts) >= 5                                # long strokes
    turns = _turns(pts, counts)
    assert turns.max() <= r.config.params["max_turn"] + 0.5     # curvature limited per step
    r = _renderer(sphere, ['params.mode="planner"'], preset=[preset], size=256)
    r.render_frame(30.0, None, 0)
    s = r.pipeline.passes[0].strokes
    ptsp, cnt = s.points.astype(np.float64), s.counts
    assert _turns(ptsp, cnt).max() <= r.config.params["max_turn"] + 0.5


def test_radii_are_pixels_at_1024(sphere, engine):
    # the largest radius, 16 px at a 1024-px height: 2 px at 128 and 4 at 256 (twice the
    # height, twice the radius), 16 at 128 with output-pixel sizes
    for size, absolute, expect in ((128, False, 2.0), (256, False, 4.0), (128, True, 16.0)):
        sets = ['render.pixel_sizes="absolute"'] if absolute else []
        r = _renderer(sphere, sets, size=size)
        r.render_frame(30.0, None, 0, over="turn")
        _, _, radius = _coherent_records(r)
        assert radius.max() == pytest.approx(expect), (size, absolute)
        r = _renderer(sphere, [*sets, 'params.mode="planner"'], size=size)
        r.render_frame(30.0, None, 0)
        assert r.pipeline.passes[0].strokes.radius.max() == pytest.approx(expect), (size, absolute)


def test_particles_are_seeded_area_weighted_and_shared_by_nearby_framings():
    box = trimesh.creation.box(extents=(2.0, 1.0, 1.0))
    counts = layer_counts(float(box.area), 100.0, (16.0, 8.0), 1.0, 1.0, 0, 0)
    assert counts[1] == pytest.approx(0.625 * 4 * counts[0], rel=0.01)   # dabs a quarter of the area
    # dabs of radius 16 px at 100 px per unit cover the surface COVERAGE times
    assert counts[0] * np.pi * 0.16 ** 2 == pytest.approx(COVERAGE * box.area, rel=0.01)
    longer = layer_counts(float(box.area), 100.0, (16.0,), 1.0, 1.0, 4, 16)
    assert longer[0] < counts[0] / 3                             # long strokes: fewer
    a = sample_surface(box.vertices, box.vertex_normals, box.faces, counts, seed=3)
    b = sample_surface(box.vertices, box.vertex_normals, box.faces, counts, seed=3)
    np.testing.assert_array_equal(a.data, b.data)
    assert a.layer_counts == tuple(counts)
    # on the surface, spread by area: the two end faces (1 x 1) hold 2 of the 10 units
    p = a.data[:, :3]
    np.testing.assert_allclose(np.abs(p / [1.0, 0.5, 0.5]).max(axis=1), 1.0, atol=1e-5)
    ends = np.isclose(np.abs(p[:, 0]), 1.0)
    assert abs(ends.mean() - 2.0 / box.area) < 0.03
    assert quantised_density(100.0) == quantised_density(102.0) != quantised_density(115.0)
    # a denser set holds the sparser one, in the same paint order: single views framed
    # a density step apart share most strokes instead of painting anew
    small = sample_surface(box.vertices, box.vertex_normals, box.faces, [200], seed=3).data
    large = sample_surface(box.vertices, box.vertex_normals, box.faces, [220], seed=3).data
    rows = {tuple(r): i for i, r in enumerate(large.tolist())}
    where = [rows.get(tuple(r)) for r in small.tolist()]
    assert None not in where and where == sorted(where)


def test_normal_smoothing_is_scipys_sparse_product_bit_for_bit():
    """The normals' smoothing (normal_gradients) without scipy's import gives the bits of
    the CSR product it replaced: per row the neighbours in increasing index, each term
    added in turn; on a random triangle soup (vertex degrees from 0 to a dozen and more),
    with tiny and signed-zero terms."""
    from scipy import sparse

    from nprcli.painterly.particles import _smoothed

    rng = np.random.default_rng(5)
    nv = 80
    tri = np.array([rng.choice(nv - 1, 3, replace=False) for _ in range(220)], np.int64)   # vertex 79: on no edge
    nrm = rng.standard_normal((nv, 3))
    nrm[::7] *= 1e-300
    nrm[3] = -0.0
    a = np.concatenate([tri[:, 0], tri[:, 1], tri[:, 2]])
    b = np.concatenate([tri[:, 1], tri[:, 2], tri[:, 0]])
    key = np.unique(np.minimum(a, b) * nv + np.maximum(a, b))
    lo, hi = key // nv, key % nv
    rows, cols = np.concatenate([lo, hi]), np.concatenate([hi, lo])
    deg = np.bincount(rows, minlength=nv).astype(np.float64)
    assert deg.min() == 0 and deg.max() >= 12 and len(np.unique(deg)) >= 8
    step = sparse.csr_matrix((0.5 / np.maximum(deg, 1.0)[rows], (rows, cols)), shape=(nv, nv))
    keep = np.where(deg > 0, 0.5, 1.0)[:, None]
    want = nrm.copy()
    for _ in range(9):
        want = keep * want + step @ want
    import sys
    from unittest import mock

    with mock.patch.dict(sys.modules, {"scipy.sparse": None}):       # the numpy form
        del sys.modules["scipy.sparse"]
        got = _smoothed(nrm, tri, 9)
    np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))
    np.testing.assert_array_equal(_smoothed(nrm, tri, 9, sparse_from=0).view(np.int64), want.view(np.int64))


def test_hidden_surface_does_not_thin_the_strokes(engine):
    """Particles are spread over the whole surface; a mesh with much of it hidden (a box
    inside a box, an engine's inner parts) gets more of them, measured on its first
    frame, so about as many strokes show as on the visible surface alone."""
    outer = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    inner = trimesh.creation.box(extents=(0.8, 0.8, 0.8))
    alone = _renderer(from_trimesh(outer, name="alone"))
    alone.render_frame(30.0, None, 0, over="turn")
    nested = _renderer(from_trimesh(trimesh.util.concatenate([outer, inner]), name="nested"))
    nested.render_frame(30.0, None, 0, over="turn")
    a, n = (r.pipeline.passes[0].coherent for r in (alone, nested))
    assert a.boost == 1.0 and n.boost > 1.0
    assert 0.7 < n.strokes_drawn / a.strokes_drawn < 1.5, (n.strokes_drawn, a.strokes_drawn)
    nested.render_frame(33.0, None, 1, over="turn")                 # fixed for the turn
    assert n.boost > 1.0
