"""Charcoal textures: the paper grain, the surface streaks, and the contrast-enhanced
texture (CET).

After Majumder & Gopi, "Hardware accelerated real time charcoal rendering" (NPAR
2002).  The renderer lights the model, enhances the contrast of the intensity
(``I' = I**p``) and looks up ``CET(u, I')``: the texture's x axis runs along a surface
texture coordinate ``u`` and its y axis along the enhanced intensity; the fragment is
``CET(u, I') * I'``.

The paper does not spell out how its CET is made.  :func:`contrast_enhanced_texture`
is our reading of it: a noise texture of broad, grainy, directional strokes, pushed
through a contrast-enhancement operator so that it is nearly black where the intensity
is low and nearly white, with sparse grain, where it is high.  See its docstring for
the exact construction.  The ``charcoal`` style reads it the other way round (see
docs/styles.md): the noise is the paper itself (:func:`paper_grain` with
``uniform=True``, fixed to the page) dragged along a stroke direction on the surface
(:func:`charcoal_streaks`), and the contrast operator acts on the tone per pixel, so no
smooth field is ever thresholded into iso-contours.

Array layout: ``texture[row, col]`` with ``row`` along y and ``col`` along x.  Row 0 is
``y = 0`` (``I' = 0``, the first row uploaded to OpenGL, i.e. texture coordinate
``t = 0``).  Returned arrays come from the resource cache and are read-only.
"""

from __future__ import annotations

import math

import numpy as np

from .cache import cached_array, cached_arrays

__all__ = ["contrast_enhanced_texture", "paper_grain", "charcoal_streaks", "STROKE_LENGTH", "STROKE_WIDTH",
           "STREAK_LENGTH", "STREAK_WIDTH"]

#: Standard deviation of the stroke filter along the strokes, as a fraction of the
#: texture width (so the look does not depend on the texture size).
STROKE_LENGTH = 0.10
#: Standard deviation of the stroke filter across the strokes, fraction of the height.
STROKE_WIDTH = 0.010
#: The surface streaks' filter (:func:`charcoal_streaks`): standard deviations along and
#: across, as fractions of the texture size.
STREAK_LENGTH = 0.04
STREAK_WIDTH = 0.004

_VERSION = 1
_STREAK_VERSION = 1


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)  # also when it was read back from the disk cache
    return a


def _check_size(size) -> int:
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)):
        raise ValueError(f"texture size must be an integer, got {size!r}")
    size = int(size)
    if not 16 <= size <= 4096:
        raise ValueError(f"texture size must be between 16 and 4096, got {size}")
    return size


def _finite(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _gaussian_filtered(noise: np.ndarray, along: float, across: float, angle: float) -> np.ndarray:
    """Filter ``noise`` with an oriented Gaussian, circularly (so the result tiles).

    ``along`` / ``across`` are the spatial standard deviations in pixels along the
    direction ``angle`` (radians from the +x axis, towards +y) and across it.  The
    filter is applied in the frequency domain; the frequency grid of the DFT is
    periodic, so the result wraps seamlessly in both axes.  Returned zero-mean with unit
    standard deviation.
    """
    h, w = noise.shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.fftfreq(w)[None, :]
    c, s = math.cos(angle), math.sin(angle)
    f_along = fx * c + fy * s
    f_across = -fx * s + fy * c
    two_pi2 = 2.0 * math.pi * math.pi
    transfer = np.exp(-two_pi2 * ((f_along * along) ** 2 + (f_across * across) ** 2))
    out = np.real(np.fft.ifft2(np.fft.fft2(noise) * transfer))
    out -= out.mean()
    std = out.std()
    return out / std if std > 0 else out


def _row_uniform_ranks(field: np.ndarray) -> np.ndarray:
    """Histogram-equalise every row of ``field`` on its own to ``(rank + 0.5) / width``."""
    h, w = field.shape
    order = np.argsort(field, axis=1, kind="stable")
    ranks = np.empty((h, w), dtype=np.float64)
    np.put_along_axis(ranks, order, np.broadcast_to(np.arange(w, dtype=np.float64), (h, w)), axis=1)
    return (ranks + 0.5) / w


def _grain_field(size: int, rng: np.random.Generator, scale: float) -> np.ndarray:
    """Zero-mean, unit-std paper tooth: fine noise, slightly elongated along x, plus a
    faint coarser mottle."""
    fine = _gaussian_filtered(rng.standard_normal((size, size)), 1.6 * scale, 1.0 * scale, 0.0)
    mottle = _gaussian_filtered(rng.standard_normal((size, size)), 6.0 * scale, 4.0 * scale, 0.0)
    field = fine + 0.35 * mottle
    return field / field.std()


def _build_paper_grain(size: int, seed: int, scale: float, uniform: bool = False) -> np.ndarray:
    rng = np.random.default_rng([seed, 0x9A9E])
    field = _grain_field(size, rng, scale)
    if uniform:
        # the fine tooth alone, band-passed: no mottle or clumps, which a threshold would
        # turn into blotches; every patch a few teeth wide holds the whole range of heights
        rng = np.random.default_rng([seed, 0x9A9E])
        return _uniform_ranks(_band_passed(rng.standard_normal((size, size)), 0.7 * scale, 0.5 * scale, 3.0, 4.0))
    return np.clip(0.5 + field / 6.0, 0.0, 1.0).astype(np.float32)


def _uniform_ranks(field: np.ndarray) -> np.ndarray:
    """``field`` histogram-equalised as a whole to ``(rank + 0.5) / N`` (float32)."""
    flat = field.ravel()
    ranks = np.empty(flat.size, np.float64)
    ranks[np.argsort(flat, kind="stable")] = np.arange(flat.size)
    return ((ranks + 0.5) / flat.size).reshape(field.shape).astype(np.float32)


def paper_grain(size: int = 256, seed: int = 0, scale: float = 1.0, uniform: bool = False) -> np.ndarray:
    """A tileable paper-tooth texture: float32 ``(size, size)`` in [0, 1], mean 0.5.

    Fine noise (a circular Gaussian filter of ``scale`` pixels across and ``1.6 * scale``
    along x, so the tooth is slightly fibrous horizontally) plus a faint mottle four to
    six times coarser, mapped to ``0.5 + field / 6`` (three standard deviations to each
    end) and clipped.  With ``uniform`` the same field is histogram-equalised instead:
    every value ``(rank + 0.5) / size**2`` occurs once, so a threshold at ``t`` covers
    exactly the fraction ``1 - t`` (the tooth heights a contrast operator acts on).
    Tiles in both axes.  Cached; read-only.
    """
    size = _check_size(size)
    seed = int(seed)
    scale = _finite(scale, "paper grain scale")
    if not 0.25 <= scale <= size / 16:
        raise ValueError(f"paper grain scale must be between 0.25 and size/16, got {scale!r}")
    uniform = bool(uniform)
    params = {"size": size, "seed": seed, "scale": scale, "v": _VERSION}
    if uniform:
        params["uniform"] = True
    build = lambda: _build_paper_grain(size, seed, scale, uniform)  # noqa: E731
    return _frozen(cached_array("paper-grain", params, build))


def _band_passed(noise: np.ndarray, along: float, across: float, wide_along: float,
                 wide_across: float) -> np.ndarray:
    """``noise`` through an elongated Gaussian (standard deviations ``along`` x and
    ``across`` it, pixels) less one ``wide_along`` / ``wide_across`` times wider: the
    fine structure without the large blotches a plain low-pass leaves.  Circular
    (tiles); zero mean, unit standard deviation."""
    h, w = noise.shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.fftfreq(w)[None, :]
    two_pi2 = 2.0 * math.pi * math.pi
    transfer = (np.exp(-two_pi2 * ((fx * along) ** 2 + (fy * across) ** 2))
                - np.exp(-two_pi2 * ((fx * wide_along * along) ** 2 + (fy * wide_across * across) ** 2)))
    out = np.real(np.fft.ifft2(np.fft.fft2(noise) * transfer))
    out -= out.mean()
    return out / out.std()


def _build_streaks(size: int, seed: int, length: float, width: float, levels: int) -> dict:
    rng = np.random.default_rng([seed, 0x5EA4])
    field = _band_passed(rng.standard_normal((size, size)), length * size, width * size, 1.0, 5.0)
    out = {}
    for lvl in range(levels):
        out[f"l{lvl}"] = _uniform_ranks(field)
        if field.shape[0] <= 8:
            break
        h = field.shape[0] // 2
        field = field.reshape(h, 2, h, 2).mean(axis=(1, 3))
    return out


def charcoal_streaks(size: int = 256, seed: int = 0, *, length: float = STREAK_LENGTH, width: float = STREAK_WIDTH,
                     levels: int = 6) -> list[np.ndarray]:
    """Surface streaks for charcoal: mip levels (finest first) of a tileable field.

    Seeded white noise through an elongated filter: a Gaussian of standard deviation
    ``length`` of the size along x, times a band-pass across (a Gaussian of ``width``
    less one five times wider).  Thin streaks along x that end, the marks a stick
    leaves where it drags over the tooth; nothing varies across many streaks at once,
    so there are no blotches or bands larger than a streak.  Every level (each a 2x2 box reduction of the
    filtered field, down to 8x8 or ``levels`` of them) is histogram-equalised on its own,
    so the values are uniform in (0, 1) at every distance: a contrast operator over them
    keeps the mean tone under minification.  ``size`` a power of two; cached; read-only.
    """
    size = _check_size(size)
    if size & (size - 1):
        raise ValueError(f"streak texture size must be a power of two, got {size}")
    seed = int(seed)
    length = _finite(length, "streak length")
    width = _finite(width, "streak width")
    if not (0.0 < width <= length <= 0.5):
        raise ValueError(f"streak width and length must satisfy 0 < width <= length <= 0.5, got {width}, {length}")
    levels = int(levels)
    if not 1 <= levels <= 12:
        raise ValueError(f"streak levels must be between 1 and 12, got {levels}")
    params = {"size": size, "seed": seed, "length": length, "width": width, "levels": levels,
              "v": _STREAK_VERSION}
    arrays = cached_arrays("charcoal-streaks", params, lambda: _build_streaks(size, seed, length, width, levels))
    return [_frozen(arrays[f"l{i}"]) for i in range(len(arrays))]


def _stroke_field(size: int, seed: int, stroke_angle: float, grain: float) -> np.ndarray:
    """The CET's noise before the tone ramp: every row uniform in (0, 1).

    The filtering is circular, so the field tiles along x exactly (and along y as far
    as the row-by-row equalisation keeps neighbouring rows alike).

    Broad strokes (white noise through an elongated Gaussian of ``STROKE_LENGTH`` by
    ``STROKE_WIDTH`` of the texture, turned by ``stroke_angle`` degrees) mixed with
    fine grain of weight ``grain``, then histogram-equalised row by row.
    """
    rng = np.random.default_rng([seed, 0xCE7])
    angle = math.radians(stroke_angle)
    strokes = _gaussian_filtered(
        rng.standard_normal((size, size)), STROKE_LENGTH * size, STROKE_WIDTH * size, angle
    )
    # a second, finer stroke layer breaks the strokes into streaks of varied width
    streaks = _gaussian_filtered(
        rng.standard_normal((size, size)),
        0.35 * STROKE_LENGTH * size,
        0.6 * STROKE_WIDTH * size,
        angle,
    )
    tooth = _grain_field(size, rng, 0.8)
    body = 0.8 * strokes + 0.45 * streaks
    field = (1.0 - grain) * body / body.std() + grain * tooth
    return _row_uniform_ranks(field)


def _build_cet(
    size: int, seed: int, contrast: float, stroke_angle: float, grain: float
) -> np.ndarray:
    u = _stroke_field(size, seed, stroke_angle, grain)
    tone = (np.arange(size, dtype=np.float64)[:, None] + 0.5) / size  # y: 0 dark .. 1 light
    # contrast enhancement: a logistic curve of gain ``contrast`` around the tone,
    # rescaled so that tone 0 / 1 with noise 1 / 0 reach exactly 0 / 1
    lo = 1.0 / (1.0 + math.exp(contrast))
    hi = 1.0 / (1.0 + math.exp(-contrast))
    x = (tone - u) * contrast
    value = (1.0 / (1.0 + np.exp(-x)) - lo) / (hi - lo)
    return np.clip(value, 0.0, 1.0).astype(np.float32)


def contrast_enhanced_texture(
    size: int = 256,
    seed: int = 0,
    *,
    contrast: float = 10.0,
    stroke_angle: float = 0.0,
    grain: float = 0.35,
) -> np.ndarray:
    """The charcoal CET: float32 ``(size, size)`` in [0, 1]; x = surface ``u``, y = ``I'``.

    The paper's CET construction is not fully described; this is our reading of it:

    1. *Strokes*: seeded white noise, filtered circularly with an elongated Gaussian
       (standard deviation ``STROKE_LENGTH`` of the width along the stroke direction,
       ``STROKE_WIDTH`` of the height across it), plus a finer layer of shorter
       streaks.  ``stroke_angle`` (degrees, from +x towards +y) turns the strokes; at 0
       they run along x, i.e. along the surface coordinate.
    2. *Grain*: fine, slightly anisotropic paper-tooth noise (as in
       :func:`paper_grain`), mixed in with weight ``grain`` (0 = smooth strokes, 1 =
       grain only).
    3. The mixture is histogram-equalised *row by row* to a field ``n`` in (0, 1):
       every row holds the same uniform distribution of values along x (only their
       arrangement differs), so the tone of a row depends on its ``y`` alone.
    4. *Tone ramp and contrast enhancement*: row ``y`` (tone ``t = (y + 0.5) / size``)
       holds ``S(contrast * (t - n))``, with ``S`` a logistic curve rescaled to reach
       0 and 1.  Where the noise is above the tone the paper is covered with charcoal,
       where it is below it shows through, and ``contrast`` sets how hard the stroke
       edges are.  So the rows are mostly dark, grainy charcoal near ``y = 0`` and
       mostly white with sparse grain near ``y = 1``.  Because of step 3 a row's mean
       depends on ``y`` alone and rises strictly with it (about ``t`` for a large
       ``contrast``), whatever the seed.

    Steps 1-2 are toroidal and step 3 works on whole rows, so the texture tiles along x
    (sample it with ``GL_REPEAT`` along ``u``).  Along y the tone ramp makes it a lookup
    axis, not a tile: sample it with ``CLAMP_TO_EDGE``.  Deterministic for a given seed;
    cached; read-only.
    """
    size = _check_size(size)
    seed = int(seed)
    contrast = _finite(contrast, "CET contrast")
    if not 0.5 <= contrast <= 200.0:
        raise ValueError(f"CET contrast must be between 0.5 and 200, got {contrast!r}")
    stroke_angle = _finite(stroke_angle, "CET stroke angle")
    grain = _finite(grain, "CET grain")
    if not 0.0 <= grain <= 1.0:
        raise ValueError(f"CET grain must be between 0 and 1, got {grain!r}")
    params = {
        "size": size,
        "seed": seed,
        "contrast": contrast,
        "stroke_angle": stroke_angle,
        "grain": grain,
        "stroke": [STROKE_LENGTH, STROKE_WIDTH],
        "v": _VERSION,
    }
    build = lambda: _build_cet(size, seed, contrast, stroke_angle, grain)  # noqa: E731
    return _frozen(cached_array("charcoal-cet", params, build))
