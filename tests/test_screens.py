"""Dither threshold screens: Bayer, void-and-cluster blue noise, white noise, images."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from nprcli.errors import NprError
from nprcli.resources import cache, screens
from nprcli.resources.screens import (
    SCREEN_NAMES,
    ScreenError,
    bayer,
    bayer_ranks,
    blue_noise,
    image_screen,
    screen,
    white_noise,
)


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    # keep the disk cache out of the user's home; the memory cache is shared
    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "npr-cache"))


def ranks_of(t: np.ndarray) -> np.ndarray:
    """Recover integer ranks from thresholds (rank + 0.5) / N."""
    return np.rint(t.astype(np.float64) * t.size - 0.5).astype(np.int64)


def assert_uniform_thresholds(t: np.ndarray) -> None:
    assert t.dtype == np.float32
    assert t.ndim == 2
    assert 0.0 < t.min() and t.max() < 1.0
    n = t.size
    expected = ((np.arange(n) + 0.5) / n).astype(np.float32)
    np.testing.assert_array_equal(np.sort(t.ravel()), expected)


def ink_fraction(t: np.ndarray, intensity: float) -> float:
    return float(np.mean(intensity < t))


def radial_power(t: np.ndarray, f_lo: float, f_hi: float) -> float:
    """Mean power of the (mean-removed) screen in the radial frequency band [f_lo, f_hi)."""
    x = t.astype(np.float64) - t.mean()
    power = np.abs(np.fft.fft2(x)) ** 2 / x.size
    fy = np.fft.fftfreq(t.shape[0])[:, None]
    fx = np.fft.fftfreq(t.shape[1])[None, :]
    fr = np.hypot(fy, fx)
    band = (fr >= f_lo) & (fr < f_hi) & (fr > 0)
    return float(power[band].mean())


def autocorrelation(t: np.ndarray, dy: int, dx: int) -> float:
    """Circular autocorrelation coefficient of a screen tiled over the plane."""
    x = t.astype(np.float64) - t.mean()
    return float((x * np.roll(x, (dy, dx), axis=(0, 1))).mean() / x.var())


# ---------------------------------------------------------------------------
# Bayer
# ---------------------------------------------------------------------------


def test_bayer2_order_is_0_2_3_1():
    # The rank order of the 2x2 matrix is [[0, 2], [3, 1]]: the first ink cell (highest
    # threshold) is bottom-left, the last one top-left.
    np.testing.assert_array_equal(bayer_ranks(2), [[0, 2], [3, 1]])
    np.testing.assert_array_equal(bayer(2), np.float32([[0.125, 0.625], [0.875, 0.375]]))


def test_bayer4_is_the_classic_matrix():
    np.testing.assert_array_equal(
        bayer_ranks(4),
        [[0, 8, 2, 10], [12, 4, 14, 6], [3, 11, 1, 9], [15, 7, 13, 5]],
    )


@pytest.mark.parametrize("n", [2, 4, 8, 16])
def test_bayer_is_a_permutation_of_ranks(n):
    t = bayer(n)
    assert t.shape == (n, n)
    assert_uniform_thresholds(t)
    assert sorted(ranks_of(t).ravel().tolist()) == list(range(n * n))


@pytest.mark.parametrize("n", [4, 8, 16])
def test_bayer_is_recursive(n):
    # the even-even sub-lattice holds the lowest quarter of ranks, in bayer(n/2)'s order
    sub = bayer_ranks(n)[::2, ::2]
    assert sub.max() < (n * n) // 4
    half = bayer_ranks(n // 2)
    np.testing.assert_array_equal(np.argsort(sub, axis=None), np.argsort(half, axis=None))


@pytest.mark.parametrize("n", [2, 4, 8, 16])
def test_bayer_period_is_n(n):
    tiled = np.tile(bayer(n), (64 // n, 64 // n))
    # exactly periodic with period n ...
    for shift in (n, 2 * n):
        np.testing.assert_array_equal(np.roll(tiled, shift, axis=1), tiled)
        np.testing.assert_array_equal(np.roll(tiled, shift, axis=0), tiled)
        assert autocorrelation(tiled, 0, shift) == pytest.approx(1.0)
    # ... and with no shorter period
    for shift in range(1, n):
        assert not np.array_equal(np.roll(tiled, shift, axis=1), tiled)
        assert not np.array_equal(np.roll(tiled, shift, axis=0), tiled)


@pytest.mark.parametrize("n", [2, 4, 8, 16])
def test_bayer_ink_fraction_tracks_one_minus_intensity(n):
    t = bayer(n)
    for intensity in np.linspace(0.0, 1.0, 97):
        assert abs(ink_fraction(t, intensity) - (1.0 - intensity)) <= 1.0 / n**2


@pytest.mark.parametrize("bad", [0, 1, 3, 32, 2.0, "8", True])
def test_bayer_rejects_other_sizes(bad):
    with pytest.raises(ValueError):
        bayer(bad)


# ---------------------------------------------------------------------------
# White noise
# ---------------------------------------------------------------------------


def test_white_noise_is_a_seeded_permutation():
    w = white_noise(64, seed=3)
    assert w.shape == (64, 64)
    assert_uniform_thresholds(w)
    np.testing.assert_array_equal(w, white_noise(64, seed=3))
    assert not np.array_equal(w, white_noise(64, seed=4))


# ---------------------------------------------------------------------------
# Blue noise (void-and-cluster)
# ---------------------------------------------------------------------------


def test_blue_noise_thresholds_are_uniform():
    b = blue_noise(128, seed=0)
    assert b.shape == (128, 128)
    assert_uniform_thresholds(b)
    for intensity in np.linspace(0.0, 1.0, 41):
        assert abs(ink_fraction(b, intensity) - (1.0 - intensity)) <= 1.0 / b.size


def test_blue_noise_has_little_low_frequency_energy():
    b = blue_noise(128, seed=0)
    w = white_noise(128, seed=0)
    # the thresholds themselves: low band almost empty, energy pushed to high frequencies
    assert radial_power(b, 0.0, 0.15) < 0.05 * radial_power(w, 0.0, 0.15)
    assert radial_power(b, 0.35, 0.5) > 1.2 * radial_power(w, 0.35, 0.5)
    assert radial_power(b, 0.0, 0.1) < 0.02 * radial_power(b, 0.35, 0.5)
    # and the binary dot patterns at several grey levels, which is what gets rendered
    for level in (0.05, 0.25, 0.5, 0.75, 0.95):
        bb = (level < b).astype(np.float64)
        ww = (level < w).astype(np.float64)
        assert radial_power(bb, 0.0, 0.1) < 0.15 * radial_power(ww, 0.0, 0.1), level


def test_blue_noise_has_no_short_period():
    b = blue_noise(128, seed=0)
    bay = np.tile(bayer(16), (8, 8))
    for shift in (2, 4, 8, 16, 32):
        for dy, dx in ((0, shift), (shift, 0), (shift, shift)):
            assert abs(autocorrelation(b, dy, dx)) < 0.08, (dy, dx)
    # unlike Bayer, exactly periodic at its size
    assert autocorrelation(bay, 0, 16) == pytest.approx(1.0)
    assert autocorrelation(bay, 16, 0) == pytest.approx(1.0)


def test_blue_noise_is_deterministic_and_seeded():
    a = blue_noise(64, seed=5)
    cache.clear_memory()
    b = screens._thresholds_from_ranks(screens._void_and_cluster_ranks(64, 5, 1.5))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(blue_noise(64, seed=5), a)
    c = blue_noise(64, seed=6)
    assert not np.array_equal(a, c)
    assert_uniform_thresholds(c)


def test_blue_noise_disk_cache_round_trip(tmp_path, monkeypatch):
    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path))
    cache.clear_memory()
    a = np.array(blue_noise(32, seed=1))
    assert list(tmp_path.glob("screen-blue-noise-*.npz"))
    cache.clear_memory()

    def not_again(*a, **k):
        raise AssertionError("the generator ran although its result is on disk")

    monkeypatch.setattr(screens, "_void_and_cluster_ranks", not_again)
    b = blue_noise(32, seed=1)  # read back from disk
    np.testing.assert_array_equal(a, b)
    assert not b.flags.writeable


def test_blue_noise_sizes_and_sigma():
    for size in (16, 48, 100):
        assert_uniform_thresholds(blue_noise(size, seed=0))
    assert_uniform_thresholds(blue_noise(64, seed=0, sigma=2.0))
    with pytest.raises(ValueError):
        blue_noise(4)
    with pytest.raises(ValueError):
        blue_noise(64, sigma=0.0)
    with pytest.raises(ValueError):
        blue_noise(64.0)


# ---------------------------------------------------------------------------
# Image screens
# ---------------------------------------------------------------------------


def gradient(width=256, height=40) -> np.ndarray:
    return np.tile(np.arange(width, dtype=np.uint8), (height, 1))


@pytest.mark.parametrize("mode", ["L", "RGB", "RGBA", "P", "I;16", "I", "F", "LA", "1", "CMYK"])
def test_image_screen_of_a_gradient_is_uniform(tmp_path, mode):
    g = gradient()
    if mode == "I;16":
        img = Image.fromarray(g.astype(np.uint16) * 257)
    elif mode == "I":
        img = Image.fromarray(g.astype(np.int32) * 1000)
    elif mode == "F":
        img = Image.fromarray(g.astype(np.float32) / 255)
    else:
        img = Image.fromarray(g).convert(mode)
    ext = "tiff" if mode in ("I", "F", "CMYK") else "png"
    path = tmp_path / f"gradient.{ext}"
    img.save(path)
    t = image_screen(path)
    assert t.shape == (40, 256)
    assert_uniform_thresholds(t)
    if mode != "1":
        # darker image columns ink first: thresholds fall from left (dark) to right
        cols = t.mean(axis=0)
        assert np.all(np.diff(cols[::8]) < 0)
        assert ink_fraction(t[:, :128], 0.5) == pytest.approx(1.0)
        assert ink_fraction(t[:, 128:], 0.5) == pytest.approx(0.0)


def test_image_screen_accepts_str_paths_and_is_deterministic(tmp_path):
    path = tmp_path / "flat.png"
    Image.fromarray(np.full((16, 16), 100, np.uint8)).save(path)
    a = image_screen(str(path))
    assert_uniform_thresholds(a)  # ties broken, so still exactly uniform
    np.testing.assert_array_equal(a, image_screen(path))
    np.testing.assert_array_equal(a, screen(str(path)))


def test_image_screen_missing_file(tmp_path):
    missing = tmp_path / "no-such-screen.png"
    with pytest.raises(ValueError, match="no-such-screen.png"):
        image_screen(missing)
    with pytest.raises(ScreenError) as info:
        screen(str(missing))
    assert isinstance(info.value, NprError)
    assert "not found" in str(info.value)
    assert "blue-noise" in str(info.value)  # hints at the built-in names


def test_image_screen_unreadable_file(tmp_path):
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"this is not an image")
    with pytest.raises(ValueError, match="junk.png"):
        image_screen(junk)
    truncated = tmp_path / "cut.png"
    Image.fromarray(gradient()).save(truncated)
    truncated.write_bytes(truncated.read_bytes()[:60])
    with pytest.raises(ValueError, match="cut.png"):
        image_screen(truncated)
    with pytest.raises(ValueError, match=str(tmp_path.name)):
        image_screen(tmp_path)  # a directory


# ---------------------------------------------------------------------------
# Dispatch
# ---------------------------------------------------------------------------


def test_screen_names():
    assert SCREEN_NAMES == ("bayer2", "bayer4", "bayer8", "bayer16", "blue-noise", "white-noise")
    for name in SCREEN_NAMES:
        assert_uniform_thresholds(screen(name))


def test_screen_dispatch():
    np.testing.assert_array_equal(screen("bayer8"), bayer(8))
    np.testing.assert_array_equal(screen("Bayer_16"), bayer(16))
    np.testing.assert_array_equal(screen("blue-noise"), blue_noise(128, seed=0))
    np.testing.assert_array_equal(screen("blue_noise", seed=2), blue_noise(128, seed=2))
    np.testing.assert_array_equal(screen("white-noise", seed=7), white_noise(256, seed=7))
    assert screen("blue-noise").shape == (128, 128)
    assert screen("white-noise").shape == (256, 256)


def test_screen_unknown_name_is_a_clear_error():
    with pytest.raises(ValueError, match="bayer3"):
        screen("bayer3")
    with pytest.raises(ValueError):
        screen(42)  # type: ignore[arg-type]
