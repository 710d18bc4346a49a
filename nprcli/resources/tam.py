"""Procedural tonal art maps (TAMs) for hatching and stippling, after Praun, Hoppe, Webb &
Finkelstein, "Real-time hatching" (SIGGRAPH 2001): greedy placement of antialiased strokes
(or dots) nested across tones and mip levels.  docs/tam.md explains the construction, the
parameters and the measured tolerances.

Use :func:`tam` (cached in memory and on disk); :func:`generate_tam` always builds.

Long module: one generator (strokes and dots share the greedy placement, the nesting
and the tolerance checks).
"""

from __future__ import annotations

import math
import operator
import warnings
from dataclasses import dataclass, field

import numpy as np

from nprcli.errors import PresetError
from nprcli.resources.cache import cached_arrays

__all__ = ["TAM", "generate_tam", "tam", "render_strokes", "render_dots", "KINDS",
           "ALGORITHM_VERSION"]

#: Bump when the generator's output changes for the same parameters (part of the cache key).
ALGORITHM_VERSION = 1

KINDS = ("hatch", "stipple")


# --------------------------------------------------------------------------- result


@dataclass
class TAM:
    """A tonal art map.

    ``levels[k]`` is a float32 array ``(tones, size >> k, size >> k)`` of ink coverage
    (0 = paper, 1 = ink); ``k = 0`` is the finest level.  Rows are the texture's v axis,
    columns its u axis; hatching strokes run along u.
    """

    levels: list[np.ndarray]
    params: dict = field(default_factory=dict)

    @property
    def tones(self) -> int:
        return int(self.levels[0].shape[0])

    @property
    def size(self) -> int:
        return int(self.levels[0].shape[1])

    def targets(self) -> np.ndarray:
        """(tones,) target mean ink of each tone (the same at every level)."""
        dark = float(self.params.get("max_darkness", 0.9))
        return np.linspace(0.0, dark, self.tones)

    def darkness(self) -> np.ndarray:
        """(levels, tones) mean ink of every tone at every mip level."""
        return np.stack([lv.mean(axis=(1, 2), dtype=np.float64) for lv in self.levels])

    def packed(self, *, complete_chain: bool = False) -> tuple[list[np.ndarray], ...]:
        """Textures for the GPU: a tuple of ``ceil(tones / 3)`` textures.

        Each texture is a list of mip levels (finest first) of uint8 RGB ``(h, w, 3)``
        *intensity* (255 = paper, 0 = ink).  Texture ``g`` holds tones ``3g, 3g+1, 3g+2``
        in R, G, B; channels past the last tone are paper (255).  With the default six
        tones that is ``(A, B)``: A = tones 0, 1, 2 and B = tones 3, 4, 5.

        Only the TAM's own ``levels`` mip levels are returned (set the texture's max
        mip level to ``levels - 1``), unless ``complete_chain`` is true: then the chain
        is continued down to 1x1 by 2x2 box filtering of the coarsest level (tone is
        preserved there, nesting of strokes is not).
        """
        chain = [np.asarray(lv, dtype=np.float32) for lv in self.levels]
        if complete_chain:
            while chain[-1].shape[1] > 1 and chain[-1].shape[2] > 1:
                lv = chain[-1]
                t, h, w = lv.shape
                chain.append(lv.reshape(t, h // 2, 2, w // 2, 2).mean(axis=(2, 4), dtype=np.float32))
        textures = []
        for g in range(math.ceil(self.tones / 3)):
            mips = []
            for lv in chain:
                t, h, w = lv.shape
                rgb = np.full((h, w, 3), 255, dtype=np.uint8)
                for c in range(3):
                    tone = 3 * g + c
                    if tone < t:
                        rgb[..., c] = np.rint(np.clip(1.0 - lv[tone], 0.0, 1.0) * 255.0).astype(np.uint8)
                mips.append(rgb)
            textures.append(mips)
        return tuple(textures)


# --------------------------------------------------------------------------- rasterisation


def _capsule_band(cx, cy, length, theta, n, radius, major_x, reach=None):
    """Antialiased coverage of a batch of capsules at resolution ``n``.

    ``cx, cy`` (tile units, [0, 1)), ``length`` (tile units) and ``theta`` (radians, from
    the u axis toward +v) are arrays of C strokes.  Every stroke is sampled on a band
    that follows it along its major axis (x = columns if ``major_x``), a few texels
    across, which holds every texel centre closer than ``reach`` (default
    ``radius + 0.5``) texels to the segment.  Returns flat wrapped indices ``(C, M)``
    into an ``n * n`` image, the coverage ``(C, M)`` (float32, 0 on padding) and the
    texel centres' distances to the segment ``(C, M)`` (texels, inf on padding).  A
    stroke longer than the tile can list a texel twice (its two wrapped ends); callers
    that draw reduce those with max.
    """
    big_r = radius + 0.5
    reach = big_r if reach is None else max(reach, big_r)
    c, s = np.cos(theta), np.sin(theta)
    half = 0.5 * length * n
    px, py, hx, hy = cx * n, cy * n, half * c, half * s
    if major_x:
        pa, pb, ha, hb = px, py, hx, hy
    else:
        pa, pb, ha, hb = py, px, hy, hx
    flip = ha < 0
    ha = np.where(flip, -ha, ha)
    hb = np.where(flip, -hb, hb)
    ha = np.maximum(ha, 1e-9)
    a0, a1, b0 = pa - ha, pa + ha, pb - hb
    sa, sb = 2.0 * ha, 2.0 * hb
    slope = hb / ha
    rv = reach * np.sqrt(1.0 + slope * slope)

    a_start = np.floor(a0 - reach).astype(np.int64)
    widths = np.ceil(a1 + reach).astype(np.int64) - a_start
    w = int(widths.max())
    hb_rows = int(math.floor(2.0 * float(rv.max()))) + 2

    u = np.arange(w)
    acol = a_start[:, None] + u  # (C, W)
    ac = acol + 0.5
    bl = b0[:, None] + slope[:, None] * (np.clip(ac, a0[:, None], a1[:, None]) - a0[:, None])
    b_start = np.floor(bl - rv[:, None] - 0.5).astype(np.int64)
    brow = b_start[:, :, None] + np.arange(hb_rows)  # (C, W, H)

    da = (ac - a0[:, None])[:, :, None]
    db = brow + (0.5 - b0[:, None, None])
    inv_len2 = 1.0 / (sa * sa + sb * sb)
    t = np.clip((da * sa[:, None, None] + db * sb[:, None, None]) * inv_len2[:, None, None], 0.0, 1.0)
    ea = da - t * sa[:, None, None]
    eb = db - t * sb[:, None, None]
    dist = np.sqrt(ea * ea + eb * eb)
    dist[u[None, :] >= widths[:, None]] = np.inf
    cov = np.clip(big_r - dist, 0.0, 1.0).astype(np.float32)

    am = np.broadcast_to((acol % n)[:, :, None], brow.shape)
    bm = brow % n
    idx = bm * n + am if major_x else am * n + bm
    c = len(cx)
    return idx.reshape(c, -1), cov.reshape(c, -1), dist.reshape(c, -1)


def _disc_box(cx, cy, n, radius, reach):
    """Coverage of discs (radius ``radius`` texels) sampled on a square box that holds
    every texel centre closer than ``reach`` texels to the centre.

    Returns flat wrapped indices ``(C, M)``, the coverage ``(C, M)`` and the distances
    ``(C, M)`` of the box's texel centres from the disc centre (texels).
    """
    big_r = radius + 0.5
    b = int(math.floor(2.0 * reach)) + 2
    px, py = cx * n, cy * n
    x0 = np.floor(px - reach - 0.5).astype(np.int64)
    y0 = np.floor(py - reach - 0.5).astype(np.int64)
    k = np.arange(b)
    xs = x0[:, None] + k  # (C, B)
    ys = y0[:, None] + k
    dx = (xs + 0.5 - px[:, None])[:, None, :]
    dy = (ys + 0.5 - py[:, None])[:, :, None]
    d = np.sqrt(dx * dx + dy * dy)  # (C, B rows, B cols)
    cov = np.clip(big_r - d, 0.0, 1.0).astype(np.float32)
    idx = (ys % n)[:, :, None] * n + (xs % n)[:, None, :]
    c = len(cx)
    return idx.reshape(c, -1), cov.reshape(c, -1), d.reshape(c, -1)


def render_strokes(strokes, n, *, stroke_width=1.6) -> np.ndarray:
    """Draw strokes ``(cx, cy, length, theta_radians)`` (tile units) into an ``n x n``
    ink image with the TAM's compositing (for tests and previews)."""
    ink = np.zeros(n * n, dtype=np.float32)
    for cx, cy, length, theta in strokes:
        major_x = abs(math.cos(theta)) >= abs(math.sin(theta))
        idx, cov, _ = _capsule_band(
            np.array([cx]), np.array([cy]), np.array([length]), np.array([theta]),
            n, 0.5 * stroke_width, major_x,
        )
        _composite(ink, idx[0], cov[0])
    return ink.reshape(n, n)


def render_dots(dots, n, *, dot_radius=1.3) -> np.ndarray:
    """Draw dots ``(cx, cy)`` (tile units) into an ``n x n`` ink image."""
    ink = np.zeros(n * n, dtype=np.float32)
    for cx, cy in dots:
        idx, cov, _ = _disc_box(np.array([cx]), np.array([cy]), n, dot_radius, dot_radius + 0.5)
        _composite(ink, idx[0], cov[0])
    return ink.reshape(n, n)


def _composite(ink, idx, cov, unique=False) -> float:
    """Add coverage to a flat ink image in place; returns the ink added.

    Texels listed twice (a stroke meeting its own wrapped end) take the larger coverage,
    unless the caller promises the indices are ``unique``.  ``a + (1 - a) * s`` in
    floating point never drops below ``a``: tones nest exactly.
    """
    keep = cov > 0.0
    idx, cov = idx[keep], cov[keep]
    if unique:
        a = ink[idx]
        new = np.minimum(a + (1.0 - a) * cov, np.float32(1.0))
        ink[idx] = new
        return float((new - a).sum(dtype=np.float64))
    uniq, inv = np.unique(idx, return_inverse=True)
    if len(uniq) == len(idx):
        c = np.empty(len(uniq), dtype=np.float32)
        c[inv] = cov
    else:
        c = np.zeros(len(uniq), dtype=np.float32)
        np.maximum.at(c, inv, cov)
    a = ink[uniq]
    new = np.minimum(a + (1.0 - a) * c, np.float32(1.0))
    ink[uniq] = new
    return float((new - a).sum(dtype=np.float64))


# --------------------------------------------------------------------------- generator


class _Builder:
    def __init__(self, size, levels, rng):
        self.res = [size >> k for k in range(levels)]
        self.ink = [np.zeros(n * n, dtype=np.float32) for n in self.res]
        self.total = [0.0] * levels  # sum of ink per level
        self.rng = rng

    def mean(self, j):
        return self.total[j] / (self.res[j] ** 2)

    def resync(self):
        self.total = [float(a.sum(dtype=np.float64)) for a in self.ink]

    # -- hatching ----------------------------------------------------------------

    def fill_hatch(self, k, target, theta0, cfg):
        rng = self.rng
        cands = cfg["candidates"]
        lo, hi = cfg["length"]
        jit = math.radians(cfg["angle_jitter"])
        width = cfg["stroke_width"]
        radius = 0.5 * width
        big_r = radius + 0.5
        reach = big_r + cfg["hatch_gap"]
        spacing = cfg["spacing"]
        major_x = abs(math.cos(theta0)) >= abs(math.sin(theta0))
        n_k = self.res[k]
        # Ink a stroke of length L puts on blank paper at level j, as a fraction of the
        # level: (w L n_j + cap) / n_j^2, summed over the levels it is drawn into.  The
        # gain divided by it is the paper's progress per unit length, with the caps
        # counted (else short strokes would win by their caps alone).
        cap = math.pi * radius * radius + math.pi / 12.0
        per_len = sum(width / self.res[j] for j in range(k + 1))
        per_cap = sum(cap / self.res[j] ** 2 for j in range(k + 1))
        budget = cfg["max_strokes"]
        while budget > 0:
            budget -= 1
            deficit = target - self.mean(k)
            if deficit <= 0.0:
                break
            # On blank paper a stroke of length L (tile units) inks about w * L * n texels:
            # near the target, draw lengths that fit the remaining deficit.
            need = deficit * n_k / width
            top = min(hi, max(lo, need))
            length = rng.uniform(lo, top, cands) if top > lo else np.full(cands, lo)
            cx = rng.random(cands)
            cy = rng.random(cands)
            theta = theta0 + rng.uniform(-jit, jit, cands)
            gains = np.zeros(cands)
            bands = []
            delta_k = None
            crowd = 0.0
            for j in range(k, -1, -1):
                n = self.res[j]
                if j == k and spacing > 0.0:
                    idx, cov, dist = _capsule_band(cx, cy, length, theta, n, radius, major_x, reach)
                    a = self.ink[j][idx]
                    kern = np.clip((reach - dist) / (reach - big_r), 0.0, 1.0)
                    crowd = (a * kern).sum(axis=1) / kern.sum(axis=1)
                else:
                    idx, cov, _ = _capsule_band(cx, cy, length, theta, n, radius, major_x)
                    a = self.ink[j][idx]
                d = ((1.0 - a) * cov).sum(axis=1, dtype=np.float64) / (n * n)
                err = target - self.mean(j)
                gains += abs(err) - np.abs(err - d)
                bands.append((j, idx, cov))
                if j == k:
                    delta_k = d
            ok = np.abs(deficit - delta_k) < deficit
            if not ok.any():
                break
            score = np.where(ok, gains / (length * per_len + per_cap) - spacing * crowd, -np.inf)
            best = int(np.argmax(score))
            for j, idx, cov in bands:
                self.total[j] += _composite(self.ink[j], idx[best], cov[best])
        self.resync()

    # -- stippling ---------------------------------------------------------------

    def fill_stipple(self, k, target, cfg):
        """Add dots to level k (and every finer level) until it reaches ``target``.

        Dots are local, so one round picks the best candidate of each of several
        independent groups at once and keeps the winners whose sampling boxes are
        disjoint: each kept dot is then exactly the best of its candidates against the
        current images, as if the dots had been placed one after another.  The number
        of groups shrinks with the remaining deficit, so the last dots still stop at
        the target.
        """
        rng = self.rng
        cands = cfg["candidates"]
        radius = cfg["dot_radius"]
        big_r = radius + 0.5
        area = math.pi * radius * radius + math.pi / 12.0  # ink of one dot, in texels
        # Neighbourhood for the spacing term: about the mean dot spacing at this density.
        # (the sampling box must fit in the tile so that it lists no texel twice)
        n_k = self.res[k]
        reach = min(max(math.sqrt(area / max(target, 1e-3)), big_r + 1.0), 4.0 * big_r + 2.0)
        reach = max(min(reach, 0.5 * (n_k - 2)), big_r + 0.5)
        box = int(math.floor(2.0 * reach)) + 2  # side of the level-k sampling box
        nominal = sum(area / (self.res[j] ** 2) for j in range(k + 1))
        spacing = cfg["spacing"]
        max_groups = max(1, min(64, (n_k // (2 * box + 2)) ** 2))
        budget = cfg["max_strokes"]
        while budget > 0:
            deficit = target - self.mean(k)
            if deficit <= 0.0:
                break
            groups = int(min(max_groups, budget, max(1, 0.5 * deficit * n_k * n_k / area)))
            total = groups * cands
            cx = rng.random(total)
            cy = rng.random(total)
            gains = np.zeros(total)
            boxes = []
            delta_k = crowd = None
            for j in range(k, -1, -1):
                n = self.res[j]
                if j == k:
                    idx, cov, dist = _disc_box(cx, cy, n, radius, reach)
                    a = self.ink[j][idx]
                    # distance to the nearest inked texel, as a fraction of the reach
                    near = np.where(a >= 0.5, dist, reach).min(axis=1)
                    crowd = 1.0 - np.minimum(near, reach) / reach
                else:
                    idx, cov, _ = _disc_box(cx, cy, n, radius, big_r)
                    a = self.ink[j][idx]
                d = ((1.0 - a) * cov).sum(axis=1, dtype=np.float64) / (n * n)
                err = target - self.mean(j)
                gains += abs(err) - np.abs(err - d)
                boxes.append((j, idx, cov))
                if j == k:
                    delta_k = d
            ok = np.abs(deficit - delta_k) < deficit
            score = np.where(ok, gains / nominal - spacing * crowd, -np.inf).reshape(groups, cands)
            best = np.argmax(score, axis=1)
            win = np.arange(groups) * cands + best
            win = win[np.isfinite(score[np.arange(groups), best])]
            if len(win) == 0:
                break
            if len(win) > 1:
                # keep a winner only if its box is disjoint from every earlier winner's
                px, py = cx[win] * n_k, cy[win] * n_k
                ddx = np.abs(px[:, None] - px[None, :])
                ddy = np.abs(py[:, None] - py[None, :])
                ddx = np.minimum(ddx, n_k - ddx)
                ddy = np.minimum(ddy, n_k - ddy)
                clash = np.triu(np.maximum(ddx, ddy) < box + 1, 1).any(axis=0)
                win = win[~clash]
                # and stop where the next dot would overshoot the target
                dk = delta_k[win]
                before = np.concatenate(([0.0], np.cumsum(dk)[:-1]))
                fits = dk < 2.0 * (deficit - before)
                win = win[: int(np.argmin(fits)) if not fits.all() else len(win)]
            budget -= len(win)
            for j, idx, cov in boxes:
                self.total[j] += _composite(self.ink[j], idx[win].ravel(), cov[win].ravel(),
                                            unique=True)
        self.resync()


def _normalise(kw: dict) -> dict:
    """Validate generator parameters; return them as plain JSON types (the cache key)."""
    where = "TAM parameters"

    def integer(name, low):
        value = kw[name]
        try:
            value = operator.index(value)
        except TypeError:
            raise PresetError(f"{name} must be an integer, got {value!r}", where) from None
        if value < low:
            raise PresetError(f"{name} must be >= {low}, got {value}", where)
        return int(value)

    def number(name):
        value = kw[name]
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise PresetError(f"{name} must be a number, got {value!r}", where) from None
        if not math.isfinite(value):
            raise PresetError(f"{name} must be finite, got {value!r}", where)
        return value

    p = {}
    p["kind"] = kw["kind"]
    if p["kind"] not in KINDS:
        raise PresetError(f"unknown TAM kind {p['kind']!r}", where, f"use one of {', '.join(KINDS)}")
    p["tones"] = integer("tones", 2)
    p["levels"] = integer("levels", 1)
    p["size"] = integer("size", 8)
    p["seed"] = integer("seed", 0)
    p["candidates"] = integer("candidates", 1)
    p["max_strokes"] = integer("max_strokes", 1)
    for name in ("stroke_width", "max_darkness", "cross_from", "angle_jitter", "dot_radius",
                 "tolerance", "angle", "spacing", "hatch_gap"):
        p[name] = number(name)
    try:
        lo, hi = (float(v) for v in kw["length"])
    except (TypeError, ValueError):
        raise PresetError(f"length must be a (min, max) pair, got {kw['length']!r}", where) from None
    p["length"] = [lo, hi]

    size, levels = p["size"], p["levels"]
    coarsest = size >> (levels - 1)
    if size % (1 << (levels - 1)) or coarsest < 8:
        raise PresetError(
            f"size {size} does not fit {levels} mip levels", where,
            f"use a power of two of at least {8 << (levels - 1)}",
        )
    if not 0.0 <= p["max_darkness"] < 1.0:
        raise PresetError(f"max_darkness must be in [0, 1), got {p['max_darkness']}", where)
    if not 0.5 <= p["stroke_width"] <= coarsest / 4:
        raise PresetError(f"stroke_width {p['stroke_width']} out of range", where,
                          f"use 0.5 to {coarsest / 4:g} texels")
    if not 0.5 <= p["dot_radius"] <= coarsest / 4:
        raise PresetError(f"dot_radius {p['dot_radius']} out of range", where,
                          f"use 0.5 to {coarsest / 4:g} texels")
    if not 0.0 < lo <= hi <= 1.0:
        raise PresetError(f"length must satisfy 0 < min <= max <= 1, got ({lo}, {hi})", where)
    if not 0.0 <= p["angle_jitter"] < 45.0:
        raise PresetError(f"angle_jitter must be in [0, 45) degrees, got {p['angle_jitter']}", where)
    if p["tolerance"] <= 0.0:
        raise PresetError(f"tolerance must be positive, got {p['tolerance']}", where)
    if p["spacing"] < 0.0 or p["hatch_gap"] <= 0.0:
        raise PresetError("spacing must be >= 0 and hatch_gap > 0", where)
    p["algorithm"] = ALGORITHM_VERSION
    return p


def generate_tam(
    *,
    tones: int = 6,
    size: int = 256,
    levels: int = 4,
    kind: str = "hatch",
    seed: int = 0,
    stroke_width: float = 1.6,
    max_darkness: float = 0.9,
    cross_from: float = 0.5,
    length: tuple[float, float] = (0.3, 1.0),
    angle_jitter: float = 4.0,
    dot_radius: float = 1.3,
    candidates: int = 16,
    tolerance: float = 0.03,
    angle: float = 0.0,
    spacing: float = 1.0,
    hatch_gap: float = 2.0,
    max_strokes: int = 200_000,
) -> TAM:
    """Build a tonal art map (always; :func:`tam` is the cached front end).

    tones, size, levels: tone count; finest level's side in texels (a multiple of
        ``2 ** (levels - 1)``, coarsest level at least 8); mip levels (level k is
        ``size >> k`` squared).
    kind: ``"hatch"`` (line strokes) or ``"stipple"`` (dots).
    seed: random seed (>= 0); the result is a deterministic function of all parameters.
    stroke_width: stroke width in texels, the same at every mip level.
    max_darkness: target mean ink of the darkest tone; tone i targets
        ``i / (tones - 1) * max_darkness`` at every level.
    cross_from: tones whose target exceeds this add strokes rotated by 90 degrees.
    length: (min, max) stroke length, fraction of the tile width (uniformly drawn;
        the last strokes of a level are drawn from the short end to fit the target).
    angle_jitter: maximum deviation of a stroke from its direction (degrees, uniform).
    dot_radius: dot radius in texels at every level (stipple).
    candidates: random candidates tried for every stroke or dot.
    tolerance: allowed |mean ink - target| of every (level, tone); a RuntimeWarning
        says when a parameter set misses it.
    angle: hatching direction in degrees from the u axis (0 = along u, i.e. rows).
    spacing: weight of the preference for candidates with little ink around them
        (within ``hatch_gap`` texels of a stroke's rim; within about the mean dot
        spacing of a dot); 0 gives the paper's criterion alone.
    hatch_gap: width (texels) of the neighbourhood the spacing term looks at (hatch).
    max_strokes: safety limit on strokes per (tone, level).
    """
    p = _normalise(dict(
        tones=tones, size=size, levels=levels, kind=kind, seed=seed,
        stroke_width=stroke_width, max_darkness=max_darkness, cross_from=cross_from,
        length=length, angle_jitter=angle_jitter, dot_radius=dot_radius,
        candidates=candidates, tolerance=tolerance, angle=angle, spacing=spacing,
        hatch_gap=hatch_gap, max_strokes=max_strokes,
    ))
    return _build(p)


def _build(p: dict) -> TAM:
    tones, levels = p["tones"], p["levels"]
    rng = np.random.default_rng([p["seed"], KINDS.index(p["kind"]), ALGORITHM_VERSION])
    builder = _Builder(p["size"], levels, rng)
    out = [np.zeros((tones, n, n), dtype=np.float32) for n in builder.res]
    targets = np.linspace(0.0, p["max_darkness"], tones)
    for i in range(1, tones):
        target = float(targets[i])
        theta0 = math.radians(p["angle"] + (90.0 if target > p["cross_from"] else 0.0))
        for k in range(levels - 1, -1, -1):  # coarsest first
            if p["kind"] == "hatch":
                builder.fill_hatch(k, target, theta0, p)
            else:
                builder.fill_stipple(k, target, p)
        for k, n in enumerate(builder.res):
            out[k][i] = builder.ink[k].reshape(n, n)
    result = TAM(levels=out, params=dict(p))
    dark = result.darkness()
    err = np.abs(dark - targets[None, :])
    if err.max() > p["tolerance"]:
        k, i = np.unravel_index(int(np.argmax(err)), err.shape)
        warnings.warn(
            f"TAM tone {i} at level {k} has mean ink {dark[k, i]:.3f}, target "
            f"{targets[i]:.3f} (tolerance {p['tolerance']}); use a larger size, fewer "
            "levels or thinner strokes",
            RuntimeWarning,
            stacklevel=3,
        )
    return result


def tam(**kwargs) -> TAM:
    """Cached :func:`generate_tam` (same keyword arguments): the same parameters and
    seed give the same TAM, built once per process and stored on disk (see
    :mod:`nprcli.resources.cache`).  The returned arrays are read-only."""
    defaults = dict(generate_tam.__kwdefaults__)
    unknown = set(kwargs) - set(defaults)
    if unknown:
        raise PresetError(f"unknown TAM parameter(s) {', '.join(sorted(unknown))}",
                          "TAM parameters", f"known: {', '.join(sorted(defaults))}")
    defaults.update(kwargs)
    p = _normalise(defaults)
    arrays = cached_arrays(
        "tam", p, lambda: {f"level{k}": lv for k, lv in enumerate(_build(p).levels)}
    )
    return TAM(levels=[arrays[f"level{k}"] for k in range(p["levels"])], params=dict(p))
