"""The brush texture the stroke program reads: bristle streaks along a stroke, the paint
relief they leave, which bristles run dry first, and the raggedness of the stroke's edge
(docs/painterly.md, "Brushwork").

One RGBA float texture, ``u`` along the stroke (tiled: a stroke of any length reads it
repeatedly), ``v`` across it from one edge (0) to the other (1):

* R -- paint: the bristle streaks, mean about 0.5 (how much paint each bristle lays);
* G -- height: the ridges and furrows the bristles leave in the paint (Hertzmann 2002,
  "Fast paint texture": each stroke adds its own height texture to the painting's height
  field, which is then lit);
* B -- dryness: the paint load below which a bristle leaves no paint, constant along each
  bristle, so a stroke running out of paint breaks into its bristle streaks (dry brush);
* A -- edge: slow noise along ``u`` (different near either edge), how far the stroke's
  edge wanders in or out.

Deterministic for its seed; periodic along ``u`` (sums of whole-period sinusoids).
"""

from __future__ import annotations

import numpy as np

from ..resources import TextureSpec

#: texels along the stroke (one tile) and across it
LENGTH, WIDTH = 256, 64
#: bristles across the brush
BRISTLES = 30


def _periodic_noise(rng, n_rows: int, length: int, freqs) -> np.ndarray:
    """Smooth periodic noise (n_rows, length) in about [-1, 1]: random phases and
    amplitudes ~ 1/f for whole frequencies ``freqs``."""
    u = np.arange(length) / length
    out = np.zeros((n_rows, length))
    for f in freqs:
        amp = rng.uniform(0.5, 1.0, (n_rows, 1)) / f
        phase = rng.uniform(0, 2 * np.pi, (n_rows, 1))
        out += amp * np.sin(2 * np.pi * f * u[None, :] + phase)
    return out / max(np.abs(out).max(), 1e-9)


def brush_arrays(seed: int = 0, length: int = LENGTH, width: int = WIDTH, bristles: int = BRISTLES) -> np.ndarray:
    """The brush texture (width, length, 4) float32 in [0, 1] (see the module docs).

    Bristles gather in clumps of uneven width, each clump carrying its own load of
    paint that varies slowly along the stroke; within a clump the single bristles leave
    fine ridges."""
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0xB125])
    v = (np.arange(width) + 0.5) / width
    # clumps: uneven widths summing to the brush's width
    n_clumps = max(3, bristles // 3)
    widths = rng.gamma(2.0, 1.0, n_clumps)
    edges = np.concatenate([[0.0], np.cumsum(widths) / widths.sum()])
    centres, half = 0.5 * (edges[1:] + edges[:-1]), 0.5 * np.diff(edges)
    load = rng.uniform(0.25, 1.0, n_clumps)
    along = 0.5 + 0.5 * _periodic_noise(rng, n_clumps, length, (1, 2, 3, 5))
    wobble = _periodic_noise(rng, n_clumps, length, (1, 2)) * 0.3 * half[:, None]
    dv = v[None, :, None] - (centres[:, None, None] + wobble[:, None, :])              # (C, width, length)
    g = np.exp(-0.5 * (dv / (0.75 * half[:, None, None])) ** 4)                         # flat-topped clumps
    lay = load[:, None, None] * (0.55 + 0.45 * along[:, None, :])
    paint = (g * lay).sum(axis=0) / np.maximum(g.sum(axis=0), 1e-3) * np.clip(g.sum(axis=0), 0, 1)
    # fine bristles: ridges across the whole brush
    fine_c = (np.arange(bristles) + rng.uniform(0.2, 0.8, bristles)) / bristles
    fine_w = rng.uniform(0.25, 0.5, bristles) / bristles
    fine_wob = _periodic_noise(rng, bristles, length, (1, 3)) * 0.3 / bristles
    fd = v[None, :, None] - (fine_c[:, None, None] + fine_wob[:, None, :])
    ridges = np.exp(-0.5 * (fd / fine_w[:, None, None]) ** 2).max(axis=0)
    # which clump is nearest: its own dryness threshold, constant along it
    nearest = np.argmin(np.abs(dv), axis=0)
    dry = (1.0 - load[nearest]) * 0.6 + 0.4 * rng.uniform(0.0, 1.0, n_clumps)[nearest]
    edge_rows = _periodic_noise(rng, 2, length, (1, 2, 3, 4, 6))
    edge = 0.5 + 0.5 * (edge_rows[0][None, :] * (1 - v[:, None]) + edge_rows[1][None, :] * v[:, None])

    def unit(a):
        lo, hi = np.percentile(a, 1), np.percentile(a, 99)
        return np.clip((a - lo) / max(hi - lo, 1e-9), 0, 1)

    out = np.empty((width, length, 4), np.float32)
    out[..., 0] = unit(paint)
    out[..., 1] = unit(0.5 * ridges + 0.5 * paint)
    out[..., 2] = dry
    out[..., 3] = edge
    return out


def brush_texture(seed: int = 0) -> TextureSpec:
    """The brush texture as a :class:`~nprcli.resources.TextureSpec` (repeat along ``u``,
    clamped across, linear)."""
    return TextureSpec(levels=[brush_arrays(seed)], filter="linear", wrap="repeat-x", dtype="f32")
