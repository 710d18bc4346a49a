"""Built-in texture generators (listed by name in :data:`nprcli.resources.GENERATORS`)."""

from __future__ import annotations

import numpy as np

from . import TextureSpec


def toon_ramp_values(bands: int, thresholds=(), shades=(), min_shade: float = 0.35,
                     width: int = 256) -> np.ndarray:
    """The 1D toon texture of Lake et al. 2000: ``bands`` flat tones over intensity.

    ``thresholds`` (bands-1 increasing values in 0..1) are where the tone changes;
    by default evenly spaced.  ``shades`` (bands values) are the tones, darkest
    first; by default evenly spaced from ``min_shade`` to 1.
    """
    if thresholds:
        th = np.asarray(sorted(thresholds), dtype=np.float64)
        if len(th) != bands - 1:
            raise ValueError(f"toon ramp: {bands} bands need {bands - 1} thresholds, got {len(th)}")
    else:
        th = np.arange(1, bands) / bands
    if shades:
        sh = np.asarray(shades, dtype=np.float64)
        if len(sh) != bands:
            raise ValueError(f"toon ramp: {bands} bands need {bands} shades, got {len(sh)}")
    else:
        sh = np.linspace(min_shade, 1.0, bands)
    x = (np.arange(width) + 0.5) / width
    return sh[np.searchsorted(th, x, side="right")].astype(np.float32)


def toon_ramp(bands: int = 3, thresholds=(), shades=(), min_shade: float = 0.35) -> TextureSpec:
    ramp = toon_ramp_values(int(bands), tuple(thresholds), tuple(shades), float(min_shade))
    return TextureSpec(levels=[ramp[None, :]], filter="nearest", wrap="clamp", dtype="f32",
                       meta={"bands": int(bands)})


def dither_screen(screen: str = "bayer8", seed: int = 0) -> TextureSpec:
    """A dither threshold screen (float thresholds, nearest filtering, tiled)."""
    from .screens import screen as make_screen

    arr = np.asarray(make_screen(screen, seed=int(seed)), dtype=np.float32)
    return TextureSpec(levels=[arr], filter="nearest", wrap="repeat", dtype="f32",
                       meta={"size": arr.shape})


def cet(size: int = 256, seed: int = 0, contrast: float = 10.0, grain: float = 0.35,
        stroke_angle: float = 0.0) -> TextureSpec:
    """The charcoal contrast-enhanced texture: x = surface u (repeats), y = enhanced intensity."""
    from .charcoal import contrast_enhanced_texture

    arr = contrast_enhanced_texture(int(size), int(seed), contrast=float(contrast), grain=float(grain),
                                    stroke_angle=float(stroke_angle))
    return TextureSpec(levels=[np.asarray(arr, dtype=np.float32)], filter="mipmap", wrap="repeat-x", dtype="f32")


def grain(size: int = 256, seed: int = 0, scale: float = 1.0, uniform: bool = False) -> TextureSpec:
    """Paper tooth (tiled, linear); ``uniform``: histogram-equalised heights."""
    from .charcoal import paper_grain

    arr = paper_grain(int(size), int(seed) + 7919, float(scale), uniform=bool(uniform))
    return TextureSpec(levels=[np.asarray(arr, dtype=np.float32)], filter="linear", wrap="repeat", dtype="f32")


def streaks(size: int = 256, seed: int = 0, length: float | None = None, width: float | None = None) -> TextureSpec:
    """Charcoal surface streaks along x (tiled), uniform values at every mip level."""
    from .charcoal import STREAK_LENGTH, STREAK_WIDTH, charcoal_streaks

    levels = charcoal_streaks(int(size), int(seed), length=float(STREAK_LENGTH if length is None else length),
                              width=float(STREAK_WIDTH if width is None else width))
    return TextureSpec(levels=[np.asarray(a, dtype=np.float32) for a in levels], filter="mipmap", wrap="repeat",
                       dtype="f32")


def _tam_spec(index: int, **kw) -> TextureSpec:
    from .tam import tam

    t = tam(**kw)
    textures = t.packed()
    if index >= len(textures):
        # fewer tones than this texture slot: blank paper (weights are zero there anyway)
        lv = textures[0]
        return TextureSpec(levels=[np.full_like(a, 255) for a in lv], filter="mipmap", wrap="repeat")
    return TextureSpec(levels=list(textures[index]), filter="mipmap", wrap="repeat",
                       meta={"tones": t.tones})


def _tam_args(kind, tones, size, levels, seed, stroke_width, max_darkness, cross_from, dot_radius, angle):
    kw = dict(kind=kind, tones=int(tones), size=int(size), levels=int(levels), seed=int(seed),
              max_darkness=float(max_darkness), angle=float(angle))
    if kind == "hatch":
        kw.update(stroke_width=float(stroke_width), cross_from=float(cross_from))
    else:
        kw.update(dot_radius=float(dot_radius))
    return kw


def tam_texture(index: int = 0, kind: str = "hatch", tones: int = 6, size: int = 256, levels: int = 4,
                seed: int = 0, stroke_width: float = 1.6, max_darkness: float = 0.9, cross_from: float = 0.5,
                dot_radius: float = 1.3, angle: float = 0.0) -> TextureSpec:
    """One of the packed tonal-art-map textures (3 tones in R, G, B) with explicit mip levels."""
    return _tam_spec(int(index), **_tam_args(kind, tones, size, levels, seed, stroke_width, max_darkness,
                                             cross_from, dot_radius, angle))
