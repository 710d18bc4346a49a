"""Tests of the painterly stroke planner and CPU painter (Hertzmann 1998)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from nprcli import painterly as P
from nprcli.errors import PresetError

N = 128

BG = np.array([0.9, 0.85, 0.7], np.float32)
DISC = np.array([0.8, 0.1, 0.1], np.float32)
SQUARE = np.array([0.1, 0.2, 0.8], np.float32)


def shapes_reference(n=N):
    """A red disc and a blue square on a beige background: three flat colours."""
    y, x = np.mgrid[0:n, 0:n] + 0.5
    img = np.empty((n, n, 3), np.float32)
    img[:] = BG
    img[(x - 0.35 * n) ** 2 + (y - 0.4 * n) ** 2 < (0.22 * n) ** 2] = DISC
    img[(abs(x - 0.72 * n) < 0.16 * n) & (abs(y - 0.68 * n) < 0.16 * n)] = SQUARE
    return img


def gradient_reference(n=N):
    """Shapes over a smooth diagonal colour gradient."""
    y, x = np.mgrid[0:n, 0:n] / n
    img = np.stack([0.2 + 0.6 * x, 0.3 + 0.4 * y, 0.8 - 0.5 * x * y], axis=-1).astype(np.float32)
    yy, xx = np.mgrid[0:n, 0:n] + 0.5
    img[(xx - 0.4 * n) ** 2 + (yy - 0.45 * n) ** 2 < (0.2 * n) ** 2] = DISC
    img[(abs(xx - 0.75 * n) < 0.12 * n) & (abs(yy - 0.75 * n) < 0.12 * n)] = SQUARE
    return img


def params(**kw):
    kw.setdefault("reference_height", None)  # radii in pixels of the test images
    return P.PainterlyParams(**kw)


def assert_batches_equal(a, b):
    for f in dataclasses.fields(P.StrokeBatch):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)


# ----------------------------------------------------------------------- planner


def test_deterministic_with_seed_and_seeds_differ():
    ref = gradient_reference()
    prm = params(seed=7, jitter_value=0.3, jitter_hue=0.1)
    c1, b1 = P.paint(ref, prm)
    c2, b2 = P.paint(ref, prm)
    assert len(b1) > 0
    assert_batches_equal(b1, b2)
    np.testing.assert_array_equal(c1, c2)
    c3, b3 = P.paint(ref, dataclasses.replace(prm, seed=8))
    same = len(b3) == len(b1) and np.array_equal(b3.points, b1.points) and np.array_equal(b3.color, b1.color)
    assert not same
    assert not np.array_equal(c3, c1)


def test_stroke_count_grows_as_threshold_falls():
    ref = gradient_reference()
    counts = [len(P.plan_strokes(ref, params(threshold=t))) for t in (200.0, 100.0, 50.0)]
    assert counts[0] < counts[1] < counts[2], counts


def test_first_layer_paints_every_cell_and_covers_the_canvas():
    ref = gradient_reference()
    prm = params(radii=(8, 4, 2))
    canvas, batch = P.paint(ref, prm)
    assert int((batch.layer == 0).sum()) == (N // 8) ** 2  # grid step f_grid * R = 8
    assert canvas[..., 3].min() > 0.99
    # One stroke per cell: every cell of the first layer holds exactly one start.
    first = batch.of_layer(0)
    cells = (first.points[:, 0, 1] // 8).astype(int) * (N // 8) + (first.points[:, 0, 0] // 8).astype(int)
    assert np.unique(cells).size == (N // 8) ** 2


def test_stroke_colours_are_the_blurred_reference_at_the_start():
    ref = shapes_reference()
    prm = params(radii=(8, 4, 2))
    batch = P.plan_strokes(ref, prm)
    radii = prm.scaled_radii(N)
    for li, r in enumerate(radii):
        layer = batch.of_layer(li)
        if len(layer) == 0:
            continue
        blurred = P.blur_reference(ref, prm.f_sigma * r)
        ix = np.floor(layer.points[:, 0, 0]).astype(int)
        iy = np.floor(layer.points[:, 0, 1]).astype(int)
        np.testing.assert_allclose(layer.color[:, :3], blurred[iy, ix], atol=1e-6)
        np.testing.assert_allclose(layer.radius, r)
        np.testing.assert_allclose(layer.color[:, 3], prm.opacity)


def test_painted_colours_come_from_the_reference():
    ref = shapes_reference()
    canvas, batch = P.paint(ref, params())
    palette = np.stack([BG, DISC, SQUARE])
    dist = np.linalg.norm(canvas[..., None, :3] - palette[None, None], axis=-1).min(axis=-1)
    assert np.mean(dist < 0.02) > 0.6  # flat areas: exactly the reference's colours
    assert np.mean(dist < 0.1) > 0.8
    assert np.mean(dist < 0.35) > 0.97  # the rest: the blurred blends across the edges
    # Opaque strokes: almost every pixel is the colour of some stroke (of the blurred
    # reference, see above); only antialiased rims mix two strokes.
    colours = np.unique(batch.color[:, :3], axis=0)
    near = np.linalg.norm(canvas[..., None, :3] - colours[None, None], axis=-1).min(axis=-1)
    assert np.mean(near < 0.01) > 0.95
    # And the painting resembles the reference.
    assert np.mean(np.linalg.norm(canvas[..., :3] - ref, axis=-1)) < 0.08


def test_strokes_follow_the_normal_of_the_gradient():
    n = N
    y = (np.arange(n) + 0.5)[:, None] * np.ones((1, n))
    t = 0.5 + 0.5 * np.sin(2 * np.pi * y / 40.0)  # horizontal stripes: gradient vertical
    ref = np.stack([0.1 + 0.8 * t, 0.2 + 0.3 * t, 0.9 - 0.7 * t], axis=-1).astype(np.float32)
    batch = P.plan_strokes(ref, params(radii=(4,), min_length=4, max_length=12))
    long = batch.counts >= 4
    assert long.mean() > 0.8
    steps = []
    for p, c in zip(batch.points[long], batch.counts[long]):
        steps.append(np.diff(p[:c], axis=0))
    steps = np.concatenate(steps)
    # Each step has length R and runs horizontally.
    np.testing.assert_allclose(np.hypot(steps[:, 0], steps[:, 1]), 4.0, rtol=1e-4)
    angle = np.degrees(np.arctan2(np.abs(steps[:, 1]), np.abs(steps[:, 0])))
    assert np.median(angle) < 2.0
    assert np.mean(angle < 10.0) > 0.95


def test_vertical_stripes_give_vertical_strokes():
    x = (np.arange(N) + 0.5)[None, :] * np.ones((N, 1))
    t = 0.5 + 0.5 * np.sin(2 * np.pi * x / 40.0)
    ref = np.stack([t, 0.5 * t, 1 - t], axis=-1).astype(np.float32)
    batch = P.plan_strokes(ref, params(radii=(4,)))
    long = batch.counts >= 4
    d = batch.points[long, 3] - batch.points[long, 0]
    assert np.mean(np.abs(d[:, 1]) > 5 * np.abs(d[:, 0])) > 0.9


def test_flat_reference_uses_only_the_first_layer():
    ref = np.empty((N, N, 3), np.float32)
    ref[:] = (0.3, 0.6, 0.2)
    canvas, batch = P.paint(ref, params(radii=(8, 4, 2)))
    assert len(batch) > 0
    assert set(np.unique(batch.layer)) == {0}
    assert np.all(batch.counts == 1)  # no gradient anywhere: dabs
    np.testing.assert_allclose(canvas[..., :3], ref, atol=0.02)


def test_smaller_brushes_only_near_edges():
    ref = shapes_reference()
    batch = P.plan_strokes(ref, params(radii=(8, 4, 2)))
    later = batch.layer > 0
    assert later.any()
    # Later strokes start near a colour edge of the reference.
    edge = np.zeros(ref.shape[:2], bool)
    d = np.abs(np.diff(ref, axis=0)).sum(-1) > 0
    edge[:-1] |= d
    edge[1:] |= d
    d = np.abs(np.diff(ref, axis=1)).sum(-1) > 0
    edge[:, :-1] |= d
    edge[:, 1:] |= d
    from scipy import ndimage

    dist = ndimage.distance_transform_edt(~edge)
    for layer, r in ((1, 4), (2, 2)):
        start = np.floor(batch.points[batch.layer == layer, 0]).astype(int)
        near = dist[start[:, 1], start[:, 0]]
        # Where the first layer's blurred strokes left the edges soft: within 3 R1.
        assert near.max() <= 24
        assert len(start) < 0.25 * (N // r) ** 2  # a small part of the layer's cells
    smallest = np.floor(batch.points[batch.layer == 2, 0]).astype(int)
    assert np.percentile(dist[smallest[:, 1], smallest[:, 0]], 90) <= 4


def test_stop_rules_and_lengths():
    ref = gradient_reference()
    prm = params(radii=(8, 4), min_length=3, max_length=7)
    batch = P.plan_strokes(ref, prm)
    assert batch.points.shape[1] == 8
    assert batch.counts.min() >= 1 and batch.counts.max() <= 8
    # Points stay on the image; padding repeats the last point.
    for p, c in zip(batch.points, batch.counts):
        assert np.all((p[:c] >= 0) & (p[:c] < N))
        np.testing.assert_array_equal(p[c:], np.repeat(p[c - 1: c], len(p) - c, axis=0))
    dabs = P.plan_strokes(ref, params(radii=(4, 2), min_length=0, max_length=0))
    assert np.all(dabs.counts == 1) and dabs.points.shape[1] == 1


def test_make_stroke_single_matches_lockstep():
    ref = gradient_reference()
    blurred = P.blur_reference(ref, 2.0)
    grad = P.luminance_gradient(blurred)
    starts = np.array([[20.5, 30.5], [64.5, 64.5], [100.5, 12.5]])
    colors = blurred[starts[:, 1].astype(int), starts[:, 0].astype(int)]
    pts, counts = P.make_strokes(starts, 4.0, blurred, grad, None, colors, min_length=2, max_length=10)
    for k in range(3):
        one = P.make_stroke(starts[k], 4.0, blurred, grad, min_length=2, max_length=10)
        np.testing.assert_allclose(one, pts[k, : counts[k]])


def test_curvature_filter_straightens_strokes():
    y, x = np.mgrid[0:N, 0:N] + 0.5
    r = np.hypot(x - N / 2, y - N / 2)
    t = 0.5 + 0.5 * np.cos(2 * np.pi * r / 48)  # rings: strokes curve around the centre
    ref = np.stack([t, t * 0.5, 1 - t], -1).astype(np.float32)

    def turning(fc):
        b = P.plan_strokes(ref, params(radii=(4,), f_curvature=fc, min_length=8, max_length=8))
        b = b.select(b.counts == 9)
        d = np.diff(b.points, axis=1)
        a = np.arctan2(d[..., 1], d[..., 0])
        turn = np.abs((np.diff(a, axis=1) + np.pi) % (2 * np.pi) - np.pi)
        return turn.mean()

    assert turning(0.25) < turning(1.0)


def test_mask_confines_strokes():
    ref = shapes_reference()
    y, x = np.mgrid[0:N, 0:N] + 0.5
    mask = (x - 0.35 * N) ** 2 + (y - 0.4 * N) ** 2 < (0.22 * N) ** 2
    batch = P.plan_strokes(ref, params(), mask=mask)
    assert len(batch) > 0
    for p, c in zip(batch.points, batch.counts):
        ij = np.floor(p[:c]).astype(int)
        assert mask[ij[:, 1], ij[:, 0]].all()
    # Colours inside the mask are the disc's, with no background bleeding in.
    np.testing.assert_allclose(batch.color[:, :3], np.broadcast_to(DISC, (len(batch), 3)), atol=1e-4)
    # An RGBA reference carries its own mask.
    rgba = np.concatenate([ref, mask[..., None].astype(np.float32)], axis=-1)
    assert_batches_equal(P.plan_strokes(rgba, params()), batch)


def test_painter_called_between_layers_with_rgba_canvas():
    ref = gradient_reference()
    calls = []

    def painter(canvas, layer):
        calls.append((canvas.shape, set(np.unique(layer.layer))))
        return P.paint_strokes(canvas, layer)

    batch = P.plan_strokes(ref, params(radii=(8, 4, 2)), painter=painter)
    assert [c[0] for c in calls] == [(N, N, 4)] * 2  # not after the last layer
    assert [c[1] for c in calls] == [{0}, {1}]
    assert_batches_equal(batch, P.plan_strokes(ref, params(radii=(8, 4, 2))))


def test_colour_jitter():
    ref = shapes_reference()
    plain = P.plan_strokes(ref, params())
    jit = P.plan_strokes(ref, params(jitter_value=0.5, jitter_r=0.2))
    assert jit.color.min() >= 0 and jit.color.max() <= 1
    first_plain, first_jit = plain.of_layer(0), jit.of_layer(0)
    np.testing.assert_array_equal(first_plain.points[:, 0], first_jit.points[:, 0])  # same starts
    assert np.abs(first_jit.color - first_plain.color).max() > 0.1
    rng = np.random.default_rng(0)
    c = rng.random((500, 3)).astype(np.float32)
    hue = P.jitter_colors(c, params(jitter_hue=0.2), np.random.default_rng(1))
    assert np.abs(hue - c).max() > 0.05
    # Hue jitter keeps value (max channel).
    np.testing.assert_allclose(hue.max(axis=1), c.max(axis=1), atol=1e-5)
    np.testing.assert_array_equal(P.jitter_colors(c, params(), rng), c)


# ------------------------------------------------------------------------ styles


PAPER_STYLES = ("impressionist", "expressionist", "colorist-wash", "pointillist")


def paper_style(name: str, **overrides) -> "P.PainterlyParams":
    """The shipped preset of one of the paper's styles as planner parameters."""
    from nprcli.passes.painterly import _COHERENT_ONLY
    from nprcli.registry import find_preset

    values = {k: v for k, v in find_preset(name).data["params"].items() if k not in _COHERENT_ONLY}
    values.update(overrides)
    return P.PainterlyParams.from_mapping(values)


def test_paper_styles():
    from nprcli.registry import find_preset

    assert all(find_preset(n).style == "painterly" for n in PAPER_STYLES)
    imp = paper_style("impressionist")
    assert (imp.threshold, tuple(imp.radii), imp.f_curvature, imp.f_sigma, imp.opacity, imp.f_grid,
            imp.min_length, imp.max_length) == (100, (16, 8, 4), 1, 0.5, 1, 1, 4, 16)   # R at 1024 px
    ex = paper_style("expressionist")
    assert (ex.threshold, ex.f_curvature, ex.opacity, ex.min_length, ex.max_length, ex.jitter_value) == \
        (50, 0.25, 0.7, 10, 16, 0.5)
    cw = paper_style("colorist-wash")
    assert (cw.threshold, cw.opacity, cw.jitter_r, cw.jitter_g, cw.jitter_b) == (200, 0.5, 0.3, 0.3, 0.3)
    pt = paper_style("pointillist")
    assert (pt.threshold, tuple(pt.radii), pt.f_grid, pt.min_length, pt.max_length, pt.jitter_value,
            pt.jitter_hue) == (100, (8, 4), 0.5, 0, 0, 0.1, 0.04)   # the hues come from `divide`: see the preset
    assert paper_style("pointillist", seed=3).seed == 3
    with pytest.raises(PresetError):
        find_preset("cubist")


@pytest.mark.parametrize("style", sorted(PAPER_STYLES))
def test_every_style_paints(style):
    ref = gradient_reference(96)
    canvas, batch = P.paint(ref, paper_style(style, reference_height=192))
    assert len(batch) > 0 and canvas.shape == (96, 96, 4)
    assert np.isfinite(canvas).all() and canvas.min() >= 0 and canvas.max() <= 1
    if style == "pointillist":
        assert np.all(batch.counts == 1)


def test_validation():
    with pytest.raises(PresetError):
        P.PainterlyParams(radii=()).validated()
    with pytest.raises(PresetError):
        P.PainterlyParams(opacity=0).validated()
    with pytest.raises(PresetError):
        P.PainterlyParams(f_curvature=1.5).validated()
    with pytest.raises(PresetError):
        P.PainterlyParams.from_mapping({"radii": [8, 4], "brush": 3})
    prm = P.PainterlyParams.from_mapping({"radii": [8, 4], "threshold": 60})
    assert prm.radii == (8, 4) and prm.threshold == 60


def test_resolution_scaling():
    prm = P.PainterlyParams()
    assert prm.scaled_radii(512) == (8.0, 4.0, 2.0)
    assert prm.scaled_radii(1024) == (16.0, 8.0, 4.0)
    assert params(radii=(2, 8, 4)).scaled_radii(1024) == (8.0, 4.0, 2.0)  # sorted, unscaled
    # The same preset gives the same number of strokes in the first layer at any size.
    small = P.plan_strokes(gradient_reference(64), P.PainterlyParams(reference_height=64))
    large = P.plan_strokes(gradient_reference(128), P.PainterlyParams(reference_height=64))
    assert (small.layer == 0).sum() == (large.layer == 0).sum()
    np.testing.assert_allclose(large.radius[large.layer == 0], 2 * small.radius[small.layer == 0])


def test_flat_gradient_extension_lengthens_strokes_in_flat_areas():
    ref = shapes_reference()
    plain = P.plan_strokes(ref, params())
    steer = P.plan_strokes(ref, params(flat_gradient=4.0))
    assert steer.counts.mean() > plain.counts.mean() + 2


# ---------------------------------------------------------------------- painting


def test_spline_samples_single_and_batched():
    pts = np.array([[10, 10], [20, 12], [30, 20], [35, 32]], np.float32)
    s = P.spline_samples(pts, 4, 0.5)
    np.testing.assert_allclose(s[0], pts[0], atol=1e-5)
    np.testing.assert_allclose(s[-1], pts[-1], atol=1e-5)
    step = np.hypot(*np.diff(s, axis=0).T)
    assert step.max() <= 0.5 and step.mean() > 0.3
    # The curve stays within the control polygon's hull (a B-spline property).
    assert s[:, 0].min() >= 10 - 1e-4 and s[:, 0].max() <= 35 + 1e-4
    assert P.spline_samples(pts, 1, 0.5).shape == (1, 2)  # a dab
    two = P.spline_samples(pts, 2, 1.0)  # two points: the straight segment
    np.testing.assert_allclose(two[[0, -1]], pts[:2], atol=1e-5)
    u, v = two - pts[0], pts[1] - pts[0]
    assert np.allclose(u[:, 0] * v[1] - u[:, 1] * v[0], 0, atol=1e-3)
    batch = np.stack([pts, pts[::-1], pts])
    counts = np.array([4, 3, 1])
    samples, sid = P.spline_samples(batch, counts, np.array([0.5, 1.0, 1.0]))
    for k in range(3):
        np.testing.assert_allclose(samples[sid == k], P.spline_samples(batch[k], counts[k], [0.5, 1.0, 1.0][k]))
    assert np.all(np.diff(sid) >= 0)


def one_stroke(points, radius, color, opacity=1.0):
    points = np.asarray(points, np.float32)
    return P.StrokeBatch(points[None], np.array([len(points)], np.int32), np.array([radius], np.float32),
                         np.array([list(color) + [opacity]], np.float32), np.zeros(1, np.int32))


def test_paint_dab_antialiased_disc():
    canvas = P.new_canvas(32, 32, (1, 1, 1))
    out = P.paint_strokes(canvas, one_stroke([[16.0, 16.0]], 5.0, (0, 0, 0)))
    assert canvas[..., 3].max() == 0  # the input is not modified
    y, x = np.mgrid[0:32, 0:32] + 0.5
    d = np.hypot(x - 16, y - 16)
    expect = np.clip(5.5 - d, 0, 1)
    np.testing.assert_allclose(out[..., 3], expect, atol=1e-5)
    np.testing.assert_allclose(out[..., 0], 1 - expect, atol=1e-5)
    partial = (expect > 0) & (expect < 1)
    assert partial.sum() > 20  # an antialiased rim


def test_paint_stroke_composited_once_with_opacity():
    canvas = P.new_canvas(40, 80, (1, 1, 1))
    stroke = one_stroke([[10.5, 20.5], [30.5, 20.5], [50.5, 22.5], [70.5, 20.5]], 6.0, (0.0, 0.0, 1.0), 0.5)
    out = P.paint_strokes(canvas, stroke)
    inner = out[18:23, 15:65]
    # The stroke's many overlapping discs blend once: exactly half-way to blue.
    np.testing.assert_allclose(inner[..., 0], 0.5, atol=1e-5)
    np.testing.assert_allclose(inner[..., 2], 1.0, atol=1e-5)
    np.testing.assert_allclose(inner[..., 3], 0.5, atol=1e-5)
    assert out[0, 0, 3] == 0 and out[39, 79, 3] == 0
    # Painting it twice builds up: over operator.
    twice = P.paint_strokes(out, stroke)
    np.testing.assert_allclose(twice[20, 40, 0], 0.25, atol=1e-5)
    np.testing.assert_allclose(twice[20, 40, 3], 0.75, atol=1e-5)


def test_paint_order_and_rgb_canvas():
    a = one_stroke([[10.0, 10.0]], 4.0, (1, 0, 0))
    b = one_stroke([[12.0, 10.0]], 4.0, (0, 1, 0))
    ab = P.StrokeBatch.concatenate([a, b])
    ba = P.StrokeBatch.concatenate([b, a])
    canvas = np.zeros((20, 24, 3), np.float32)
    out_ab, out_ba = P.paint_strokes(canvas, ab), P.paint_strokes(canvas, ba)
    assert out_ab.shape == (20, 24, 3)
    np.testing.assert_allclose(out_ab[10, 11], (0, 1, 0), atol=1e-6)  # last painted on top
    np.testing.assert_allclose(out_ba[10, 11], (1, 0, 0), atol=1e-6)


def test_paint_clips_at_the_canvas_edges():
    canvas = P.new_canvas(16, 16)
    out = P.paint_strokes(canvas, one_stroke([[-3.0, 8.0], [8.0, -2.0], [19.0, 8.0]], 3.0, (0, 0, 0)))
    assert np.isfinite(out).all() and out[..., 3].max() == 1.0


def test_batched_compositing_equals_one_by_one(monkeypatch):
    ref = gradient_reference()
    canvas, batch = P.paint(ref, params(radii=(3, 2), f_grid=0.5, min_length=0, max_length=0,
                                        jitter_value=0.5, opacity=0.8))
    from nprcli.painterly import canvas as C

    assert len(batch) > C._BATCH_MIN
    base = P.new_canvas(N, N, (0.5, 0.5, 0.5))
    fast = P.paint_strokes(base, batch)
    fast_small_budget = P.paint_strokes(base, batch, budget=5000)
    monkeypatch.setattr(C, "_BATCH_MIN", 10**9)
    slow = P.paint_strokes(base, batch)
    np.testing.assert_allclose(fast, slow, atol=1e-6)
    np.testing.assert_allclose(fast_small_budget, slow, atol=1e-6)


def test_empty_batch_and_empty_mask():
    canvas = P.new_canvas(8, 8)
    np.testing.assert_array_equal(P.paint_strokes(canvas, P.StrokeBatch.empty()), canvas)
    ref = shapes_reference(32)
    b = P.plan_strokes(ref, params(), mask=np.zeros((32, 32), bool))
    assert len(b) == 0


def test_paint_ignores_far_off_canvas_points():
    canvas = P.new_canvas(16, 16)
    far = one_stroke([[8.0, 8.0], [1e6, 8.0]], 2.0, (0, 0, 0))  # runs off to the far right
    out = P.paint_strokes(canvas, far)
    assert out[8, 8, 3] == 1.0 and out[8, 15, 3] == 1.0 and out[0, 0, 3] == 0.0
    gone = one_stroke([[-500.0, -500.0]], 2.0, (0, 0, 0))
    np.testing.assert_array_equal(P.paint_strokes(canvas, gone), canvas)
