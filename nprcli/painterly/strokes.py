"""Strokes: :class:`StrokeBatch` (control points, radius, colour per stroke) and their
uniform cubic B-spline samples.  See docs/painterly.md."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Most samples per spline segment (bounds memory for absurdly long segments).
_MAX_SUBDIVISIONS = 1 << 16


@dataclass
class StrokeBatch:
    """Strokes in paint order.  Control points are padded to ``Kmax`` per stroke."""

    points: np.ndarray  # (S, Kmax, 2) float32, pixel coordinates (x right, y down)
    counts: np.ndarray  # (S,) int32, valid control points (1 = a dab)
    radius: np.ndarray  # (S,) float32, pixels
    color: np.ndarray  # (S, 4) float32 RGBA, alpha = opacity
    layer: np.ndarray  # (S,) int32, index into the radii, 0 = largest brush

    def __len__(self) -> int:
        return int(self.counts.shape[0])

    @classmethod
    def empty(cls, kmax: int = 1) -> "StrokeBatch":
        return cls(
            np.zeros((0, max(1, kmax), 2), np.float32), np.zeros(0, np.int32),
            np.zeros(0, np.float32), np.zeros((0, 4), np.float32), np.zeros(0, np.int32),
        )

    @classmethod
    def concatenate(cls, batches) -> "StrokeBatch":
        batches = list(batches)
        if not batches:
            return cls.empty()
        kmax = max(b.points.shape[1] for b in batches)
        pts = []
        for b in batches:
            p = b.points
            if p.shape[1] < kmax:  # pad with the last point, as make_strokes does
                p = np.concatenate([p, np.repeat(p[:, -1:], kmax - p.shape[1], axis=1)], axis=1)
            pts.append(p)
        return cls(
            np.concatenate(pts).astype(np.float32, copy=False),
            np.concatenate([b.counts for b in batches]).astype(np.int32, copy=False),
            np.concatenate([b.radius for b in batches]).astype(np.float32, copy=False),
            np.concatenate([b.color for b in batches]).astype(np.float32, copy=False),
            np.concatenate([b.layer for b in batches]).astype(np.int32, copy=False),
        )

    def select(self, which) -> "StrokeBatch":
        """The strokes picked by a boolean mask or an index array, in that order."""
        return StrokeBatch(self.points[which], self.counts[which], self.radius[which],
                           self.color[which], self.layer[which])

    def of_layer(self, layer: int) -> "StrokeBatch":
        return self.select(self.layer == layer)



def default_spacing(radius) -> np.ndarray:
    """Sample spacing used to paint strokes of ``radius``: R/3, at least 0.5 px.

    The edge of a union of discs spaced ``s`` apart dips ``s**2 / (8 R)`` between them:
    R/72 here (0.1 px at R = 8), well under the one-pixel antialiasing ramp.
    """
    return np.maximum(0.5, np.asarray(radius, np.float64) / 3.0)


def _bspline(q0, q1, q2, q3, t):
    t = t[:, None]
    t2 = t * t
    t3 = t2 * t
    return ((1 - t) ** 3 * q0 + (3 * t3 - 6 * t2 + 4) * q1
            + (-3 * t3 + 3 * t2 + 3 * t + 1) * q2 + t3 * q3) / 6.0


def spline_samples(points, count=None, spacing=1.0):
    """Dense samples along uniform cubic B-splines with tripled end points.

    One stroke: ``points`` (K, 2), ``count`` its valid points (default K); returns
    (M, 2) float32 samples from the first control point to the last, consecutive
    samples about ``spacing`` pixels apart (at most, to a good approximation).
    Batched: ``points`` (S, Kmax, 2), ``count`` (S,), ``spacing`` scalar or (S,);
    returns ``(samples (N, 2) float32, stroke (N,) int64)``, in stroke order.  A stroke
    of one point gives one sample (a dab).
    """
    p = np.asarray(points, np.float64)
    single = p.ndim == 2
    if single:
        p = p[None]
        count = [p.shape[1] if count is None else int(count)]
    s, kmax = p.shape[:2]
    if count is None:
        count = np.full(s, kmax)
    n = np.clip(np.asarray(count, np.int64).reshape(-1), 1, kmax) if s else np.zeros(0, np.int64)
    sp = np.broadcast_to(np.asarray(spacing, np.float64), (s,))
    sp = np.maximum(sp, 1.0e-3)
    # Segments: stroke si, segment j in 0..n (n + 1 of them) for n >= 2.
    nseg = np.where(n >= 2, n + 1, 0)
    seg_s = np.repeat(np.arange(s), nseg)
    seg_first = np.cumsum(nseg) - nseg
    seg_j = np.arange(seg_s.size) - np.repeat(seg_first, nseg)
    nn = n[seg_s]

    def ctrl(k):  # padded control point k -> original index clip(k - 2, 0, n - 1)
        return p[seg_s, np.clip(seg_j + k - 2, 0, nn - 1)]

    q = [ctrl(k) for k in range(4)]
    # Subdivisions from the segment's largest speed |dB/dt| (sampled at t = 0, 1/2, 1):
    # the end segments start or stop slowly, so uniform steps in t are uneven there.
    v0 = (q[2] - q[0]) / 2.0
    v1 = (q[3] - q[1]) / 2.0
    vm = (-0.25 * q[0] - 1.25 * q[1] + 1.25 * q[2] + 0.25 * q[3]) / 2.0
    speed = np.maximum(np.maximum(np.hypot(*v0.T), np.hypot(*v1.T)), np.hypot(*vm.T))
    sub = np.clip(np.ceil(1.02 * speed / sp[seg_s] - 1.0e-9), 1, _MAX_SUBDIVISIONS).astype(np.int64)
    last_seg = seg_j == nn  # the stroke's last segment also gets its end point
    nsamp = sub + last_seg
    rep = np.repeat(np.arange(seg_s.size), nsamp)
    first = np.cumsum(nsamp) - nsamp
    t = (np.arange(rep.size) - np.repeat(first, nsamp)) / np.repeat(sub, nsamp)
    curve = _bspline(q[0][rep], q[1][rep], q[2][rep], q[3][rep], t)
    curve_s = seg_s[rep]
    # Dabs: one sample each; merge with the curves keeping stroke order.
    dab = np.nonzero(n < 2)[0]
    if dab.size:
        samples = np.concatenate([curve, p[dab, 0]])
        sid = np.concatenate([curve_s, dab])
        order = np.argsort(sid, kind="stable")
        samples, sid = samples[order], sid[order]
    else:
        samples, sid = curve, curve_s
    samples = samples.astype(np.float32)
    if single:
        return samples
    return samples, sid.astype(np.int64)
