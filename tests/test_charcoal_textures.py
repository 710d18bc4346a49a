"""Charcoal textures: the contrast-enhanced texture (CET) and the paper grain."""

from __future__ import annotations

import numpy as np
import pytest

from nprcli.resources import cache
from nprcli.resources.charcoal import charcoal_streaks, contrast_enhanced_texture, paper_grain


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "npr-cache"))


def seam_ratio(t: np.ndarray, axis: int) -> float:
    """Mean |difference| across the wrap-around seam / mean |difference| of neighbours."""
    t = t.astype(np.float64)
    interior = np.abs(np.diff(t, axis=axis)).mean()
    if axis == 1:
        seam = np.abs(t[:, 0] - t[:, -1]).mean()
    else:
        seam = np.abs(t[0, :] - t[-1, :]).mean()
    return float(seam / interior)


def correlation(t: np.ndarray, lag: int, axis: int) -> float:
    """Correlation coefficient at ``lag`` along ``axis`` after removing row means.

    Along x (axis 1) the lag wraps around (the texture tiles there); along y it does not.
    """
    x = t.astype(np.float64)
    x = x - x.mean(axis=1, keepdims=True)
    if axis == 1:
        a, b = x, np.roll(x, lag, axis=1)
    else:
        a, b = x[:-lag], x[lag:]
    return float((a * b).mean() / np.sqrt((a * a).mean() * (b * b).mean()))


def correlation_length(t: np.ndarray, axis: int) -> int:
    for lag in range(1, t.shape[axis] // 2):
        if correlation(t, lag, axis) < 0.5:
            return lag
    return t.shape[axis] // 2


# ---------------------------------------------------------------------------
# CET
# ---------------------------------------------------------------------------


def test_cet_shape_dtype_range():
    c = contrast_enhanced_texture(256, seed=0)
    assert c.shape == (256, 256)
    assert c.dtype == np.float32
    assert c.min() >= 0.0 and c.max() <= 1.0
    # it really spans the range: black charcoal and white paper both occur
    assert c.min() < 0.02 and c.max() > 0.98
    assert not c.flags.writeable


@pytest.mark.parametrize("kwargs", [{}, {"stroke_angle": 30.0}, {"grain": 0.0}, {"grain": 1.0}])
def test_cet_tiles_along_x(kwargs):
    c = contrast_enhanced_texture(256, seed=1, **kwargs)
    assert 0.6 < seam_ratio(c, axis=1) < 1.5
    # per row too, away from the all-black / all-white extremes
    mid = c[64:192]
    assert 0.6 < seam_ratio(mid, axis=1) < 1.5


def test_cet_x_seam_is_a_real_test():
    # a texture that does not wrap (a ramp along x) has a seam far above its neighbours
    ramp = np.tile(np.linspace(0.0, 1.0, 256, dtype=np.float32), (8, 1))
    ramp = ramp + 0.001 * np.random.default_rng(0).standard_normal(ramp.shape).astype(np.float32)
    assert seam_ratio(ramp, axis=1) > 10


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_cet_row_mean_grows_with_intensity(seed):
    c = contrast_enhanced_texture(256, seed=seed)
    means = c.mean(axis=1, dtype=np.float64)
    # dark grainy charcoal at the bottom, nearly white paper with sparse grain at the top
    assert means[:16].mean() < 0.12
    assert means[-16:].mean() > 0.88
    assert np.all(np.diff(means) > -0.01)  # monotone up to small noise
    assert np.all(np.diff(means[::16]) > 0.02)  # and rising steadily
    # sparse grain near the top: a few darker specks, not a flat white
    top = c[-24:]
    assert 0.0 < np.mean(top < 0.5) < 0.15
    # and a few specks of paper in the dark rows
    bottom = c[:24]
    assert 0.0 < np.mean(bottom > 0.5) < 0.15


def test_cet_strokes_run_along_x():
    c = contrast_enhanced_texture(256, seed=0)
    lx = correlation_length(c, axis=1)
    ly = correlation_length(c, axis=0)
    assert lx >= 3 * ly, (lx, ly)
    assert correlation(c, 8, axis=1) > 0.4
    assert correlation(c, 8, axis=0) < 0.15
    # without grain the strokes are longer still
    smooth = contrast_enhanced_texture(256, seed=0, grain=0.0)
    assert correlation_length(smooth, axis=1) > lx


def test_cet_stroke_angle_turns_the_strokes():
    c = contrast_enhanced_texture(256, seed=0, stroke_angle=90.0)
    assert correlation_length(c, axis=0) >= 3 * correlation_length(c, axis=1)


def test_cet_contrast_hardens_the_strokes():
    soft = contrast_enhanced_texture(256, seed=0, contrast=3.0)
    hard = contrast_enhanced_texture(256, seed=0, contrast=30.0)
    mid_soft = np.mean((soft > 0.1) & (soft < 0.9))
    mid_hard = np.mean((hard > 0.1) & (hard < 0.9))
    assert mid_hard < 0.5 * mid_soft


def test_cet_is_deterministic_per_seed():
    a = np.array(contrast_enhanced_texture(128, seed=4))
    cache.clear_memory()
    b = contrast_enhanced_texture(128, seed=4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, contrast_enhanced_texture(128, seed=5))
    assert not np.array_equal(a, contrast_enhanced_texture(128, seed=4, grain=0.5))


def test_cet_disk_cache_round_trip(tmp_path, monkeypatch):
    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path))
    cache.clear_memory()
    a = np.array(contrast_enhanced_texture(64, seed=9))
    assert list(tmp_path.glob("charcoal-cet-*.npz"))
    cache.clear_memory()
    from nprcli.resources import charcoal

    def not_again(*a, **k):
        raise AssertionError("the generator ran although its result is on disk")

    monkeypatch.setattr(charcoal, "_build_cet", not_again)
    b = contrast_enhanced_texture(64, seed=9)
    np.testing.assert_array_equal(a, b)
    assert not b.flags.writeable


@pytest.mark.parametrize(
    "kwargs",
    [
        {"size": 8},
        {"size": 100.0},
        {"contrast": 0.0},
        {"contrast": float("nan")},
        {"grain": -0.1},
        {"grain": 1.5},
        {"stroke_angle": float("inf")},
        {"stroke_angle": "steep"},
    ],
)
def test_cet_rejects_bad_parameters(kwargs):
    with pytest.raises(ValueError):
        contrast_enhanced_texture(**kwargs)


# ---------------------------------------------------------------------------
# Paper grain
# ---------------------------------------------------------------------------


def test_paper_grain_range_and_tiling():
    g = paper_grain(256, seed=0)
    assert g.shape == (256, 256) and g.dtype == np.float32
    assert g.min() >= 0.0 and g.max() <= 1.0
    assert abs(float(g.mean()) - 0.5) < 0.02
    assert 0.1 < float(g.std()) < 0.25
    assert 0.7 < seam_ratio(g, axis=1) < 1.4
    assert 0.7 < seam_ratio(g, axis=0) < 1.4
    assert not g.flags.writeable


def test_paper_grain_is_fine_and_slightly_anisotropic():
    g = paper_grain(256, seed=0)
    # fine: decorrelated within a few pixels
    assert correlation(g, 4, axis=1) < 0.3
    assert correlation(g, 4, axis=0) < 0.3
    # slightly fibrous along x
    assert correlation(g, 1, axis=1) > correlation(g, 1, axis=0) + 0.03
    # coarser with a larger scale
    assert correlation(paper_grain(256, seed=0, scale=2.0), 2, axis=1) > correlation(g, 2, axis=1)


def test_paper_grain_is_deterministic_per_seed():
    a = np.array(paper_grain(128, seed=2))
    cache.clear_memory()
    np.testing.assert_array_equal(paper_grain(128, seed=2), a)
    assert not np.array_equal(paper_grain(128, seed=3), a)


def test_paper_grain_rejects_bad_parameters():
    with pytest.raises(ValueError):
        paper_grain(256, scale=0.0)
    with pytest.raises(ValueError):
        paper_grain(256, scale=100.0)
    with pytest.raises(ValueError):
        paper_grain(3)


def test_uniform_paper_grain_holds_every_height_once():
    g = paper_grain(128, seed=1, uniform=True)
    n = g.size
    np.testing.assert_allclose(np.sort(g.ravel()), (np.arange(n) + 0.5) / n, atol=1e-6)
    assert 0.6 < seam_ratio(g, axis=1) < 1.5 and 0.6 < seam_ratio(g, axis=0) < 1.5
    # no mottle: 16x16 patches all hold nearly the whole range (a threshold at t covers
    # about 1 - t of every patch, so nothing blotchy appears)
    patches = g.reshape(8, 16, 8, 16).swapaxes(1, 2).reshape(64, 256)
    assert np.abs((patches > 0.5).mean(axis=1) - 0.5).max() < 0.2
    assert not np.array_equal(g, paper_grain(128, seed=1))


def test_streaks_run_along_x_tile_and_stay_uniform_when_minified():
    levels = charcoal_streaks(256, seed=0)
    assert [a.shape[0] for a in levels] == [256, 128, 64, 32, 16, 8]
    for a in levels:
        n = a.size
        np.testing.assert_allclose(np.sort(a.ravel()), (np.arange(n) + 0.5) / n, atol=1e-6)
        assert not a.flags.writeable
    s = levels[0]
    assert 0.6 < seam_ratio(s, axis=1) < 1.5 and 0.6 < seam_ratio(s, axis=0) < 1.5
    assert correlation_length(s, axis=1) >= 4 * correlation_length(s, axis=0)
    # no bands across many streaks: the mean of each column (a cut across the streaks)
    # stays near 1/2
    assert np.abs(s.mean(axis=0) - 0.5).max() < 0.06
    np.testing.assert_array_equal(charcoal_streaks(256, seed=0)[0], s)
    assert not np.array_equal(charcoal_streaks(256, seed=1)[0], s)


@pytest.mark.parametrize("kwargs", [{"size": 100}, {"length": 0.0}, {"width": 0.2, "length": 0.1}, {"levels": 0}])
def test_streaks_reject_bad_parameters(kwargs):
    with pytest.raises(ValueError):
        charcoal_streaks(**kwargs)
