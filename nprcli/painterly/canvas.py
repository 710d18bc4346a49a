"""The CPU painter: strokes composited onto an RGBA canvas exactly as the GPU painter
does (see docs/painterly.md, "Canvas").  Used between layers when no GPU painter is
given, and by the tests as the reference."""

from __future__ import annotations

import functools
import math

import numpy as np

from .strokes import StrokeBatch, default_spacing, spline_samples

# Coverage below which a canvas pixel counts as unpainted (half an 8-bit step).
_PAINTED = 0.5 / 255.0
# Shortest run of small strokes that paint_strokes composites in batches.
_BATCH_MIN = 32
# Strokes tested per batched round, per tile of the canvas.
_WINDOW = 1.0


def new_canvas(height: int, width: int, background=(1.0, 1.0, 1.0)) -> np.ndarray:
    """An unpainted RGBA canvas: RGB = ``background``, coverage 0."""
    c = np.zeros((int(height), int(width), 4), np.float32)
    c[..., :3] = np.asarray(background, np.float32)[:3]
    return c


def _as_canvas(canvas, shape) -> np.ndarray:
    c = np.asarray(canvas, np.float32)
    if c.shape[:2] != tuple(shape):
        raise ValueError(f"painter returned a canvas of shape {c.shape}, expected {tuple(shape)}")
    if c.ndim == 3 and c.shape[2] == 4:
        return c
    if c.ndim == 3 and c.shape[2] == 3:  # no coverage channel: count everything as painted
        return np.concatenate([c, np.ones(c.shape[:2] + (1,), np.float32)], axis=2)
    raise ValueError(f"canvas must be (H, W, 4) RGBA, got shape {c.shape}")


@functools.lru_cache(maxsize=64)
def _disc_offsets(radius: float):
    """Offsets from a sample's pixel that its disc (radius + 0.5 for the AA ramp) may
    touch, whatever the sample's position in that pixel: ``(ox, oy, reach)`` int32
    arrays and the largest |offset|."""
    reach = radius + 0.5
    k = int(math.ceil(reach)) + 1
    o = np.arange(-k, k + 1)
    oy, ox = np.meshgrid(o, o, indexing="ij")
    # Nearest distance from the offset pixel's centre to a point of pixel (0, 0).
    ex = np.maximum(0.0, np.abs(ox) - 0.5)
    ey = np.maximum(0.0, np.abs(oy) - 0.5)
    keep = np.hypot(ex, ey) < reach
    return ox[keep].astype(np.int32), oy[keep].astype(np.int32), k


def _composite_batched(planes, buf, strokes, boxoff, geom, paint_col, tile):
    """Composite small strokes (clipped boxes at most 2 tiles wide) in their order.

    Each round takes every remaining stroke that is the earliest remaining one in all
    the ``tile``-sized cells its box touches: those boxes are pairwise disjoint and no
    earlier stroke overlaps them, so they composite at once and the result equals
    painting one by one.
    """
    bx0, by0, bw, cx0, cy0, cx1, cy1 = geom
    nch, h, w = planes.shape
    flatp = planes.reshape(nch, h * w)
    pcol = paint_col[:, :, 0, 0]
    n = strokes.size
    ntx = -(-w // tile)
    nty = -(-h // tile)
    step = np.arange(3)
    s_cx0, s_cy0, s_cx1, s_cy1 = cx0[strokes], cy0[strokes], cx1[strokes], cy1[strokes]
    tx = np.minimum((s_cx0 // tile)[:, None] + step, ((s_cx1 - 1) // tile)[:, None])
    ty = np.minimum((s_cy0 // tile)[:, None] + step, ((s_cy1 - 1) // tile)[:, None])
    cells = (ty[:, :, None] * ntx + tx[:, None, :]).reshape(n, 9)
    earliest = np.empty(ntx * nty, np.int64)
    rem = np.arange(n)
    # Only a prefix of the remaining strokes can be ready in one round: test those.
    window = max(64, int(_WINDOW * ntx * nty))
    while rem.size:
        head = rem[:window]
        earliest.fill(n)
        cr = cells[head]
        np.minimum.at(earliest, cr.ravel(), np.repeat(head, 9))
        ready = (earliest[cr] == head[:, None]).all(axis=1)
        pick = head[ready]
        rem = np.concatenate([head[~ready], rem[window:]])
        # The picked strokes' clipped boxes: rows, then pixels along the rows.
        g = strokes[pick]
        cw = (s_cx1[pick] - s_cx0[pick]).astype(np.int32)
        ch = (s_cy1[pick] - s_cy0[pick]).astype(np.int32)
        row_owner = np.repeat(np.arange(pick.size, dtype=np.int32), ch)
        row = np.arange(row_owner.size, dtype=np.int32) - np.repeat((np.cumsum(ch) - ch).astype(np.int32), ch)
        py = s_cy0[pick].astype(np.int32)[row_owner] + row
        rw = cw[row_owner]
        # Start of each row in the canvas and in the stroke's distance box.
        row_pix = py * np.int32(w) + s_cx0[pick].astype(np.int32)[row_owner]
        row_buf = (boxoff[pick] + (s_cy0[pick] - by0[g]) * bw[g] + (s_cx0[pick] - bx0[g])).astype(np.int64)[row_owner] \
            + row.astype(np.int64) * bw[g].astype(np.int64)[row_owner]
        col_i = np.arange(int(rw.sum()), dtype=np.int32) - np.repeat((np.cumsum(rw) - rw).astype(np.int32), rw)
        px_owner = np.repeat(row_owner, rw)
        a = buf[np.repeat(row_buf, rw) + col_i]
        nz = a > 0
        pix = (np.repeat(row_pix, rw) + col_i)[nz]
        a = a[nz]
        cur = flatp[:, pix]
        flatp[:, pix] = cur + (pcol[g[px_owner[nz]]].T - cur) * a


def paint_strokes(canvas, strokes: StrokeBatch, *, spacing=None, budget: int = 4_000_000) -> np.ndarray:
    """Paint ``strokes`` in order onto a copy of ``canvas`` (CPU); returns it.

    ``canvas``: float RGBA (H, W, 4) (RGB (H, W, 3) also works: no coverage kept).
    Each stroke: its B-spline sampled every ``spacing`` px (default
    :func:`default_spacing`), a disc of its radius at each sample, the union of the
    discs antialiased over one pixel (coverage ``clip(R + 0.5 - d, 0, 1)``, ``d`` the
    distance of the pixel's centre to the nearest sample), composited once with the
    stroke's opacity.  ``budget`` bounds the temporary arrays (elements).
    """
    budget = int(min(max(budget, 1024), 2**30))
    out = np.array(canvas, np.float32, copy=True)
    if out.ndim != 3 or out.shape[2] not in (3, 4):
        raise ValueError(f"canvas must be (H, W, 3|4), got shape {out.shape}")
    ns = len(strokes)
    if ns == 0:
        return out
    h, w, nch = out.shape
    rad = np.asarray(strokes.radius, np.float64)
    sp = default_spacing(rad) if spacing is None else np.broadcast_to(np.asarray(spacing, np.float64), (ns,))
    samples, sid = spline_samples(strokes.points, strokes.counts, sp)
    samples = samples.astype(np.float64)
    reach = rad + 0.5
    # Samples too far off the canvas to touch it are dropped (keeps the boxes small).
    margin = reach[sid] + 2.0
    near = ((samples[:, 0] > -margin) & (samples[:, 0] < w + margin)
            & (samples[:, 1] > -margin) & (samples[:, 1] < h + margin))
    if not near.all():
        samples, sid = samples[near], sid[near]
    start = np.searchsorted(sid, np.arange(ns + 1))  # samples of stroke k: start[k]:start[k+1]
    has = start[1:] > start[:-1]
    kk = np.array([_disc_offsets(float(r))[2] for r in rad], np.int64)
    nstamp = (start[1:] - start[:-1]) * np.array([_disc_offsets(float(r))[0].size for r in rad])
    # Each stroke's box holds all its stamps (no bounds tests); painting clips it.
    base = np.floor(samples).astype(np.int64)

    def extent(values, ufunc):
        res = np.zeros((ns, 2), values.dtype)
        if has.any():
            res[has] = ufunc.reduceat(values, start[:-1][has], axis=0)
        return res

    lo, hi = extent(base, np.minimum), extent(base, np.maximum)
    bx0, by0 = lo[:, 0] - kk, lo[:, 1] - kk
    bw, bh = hi[:, 0] + kk + 1 - bx0, hi[:, 1] + kk + 1 - by0
    # Painting box: the pixels whose centres lie within reach of a sample, on the canvas.
    slo, shi = extent(samples, np.minimum), extent(samples, np.maximum)
    cx0 = np.clip(np.ceil(slo[:, 0] - reach - 0.5), np.maximum(bx0, 0), w).astype(np.int64)
    cy0 = np.clip(np.ceil(slo[:, 1] - reach - 0.5), np.maximum(by0, 0), h).astype(np.int64)
    cx1 = np.clip(np.floor(shi[:, 0] + reach - 0.5) + 1, 0, np.minimum(bx0 + bw, w)).astype(np.int64)
    cy1 = np.clip(np.floor(shi[:, 1] + reach - 0.5) + 1, 0, np.minimum(by0 + bh, h)).astype(np.int64)
    visible = has & (cx1 > cx0) & (cy1 > cy0)
    area = np.where(visible, bw * bh, 0)
    col = np.asarray(strokes.color, np.float32)
    alpha = col[:, 3].copy()
    # Paint channel planes; coverage composites like a colour of value 1.
    planes = np.ascontiguousarray(np.moveaxis(out, 2, 0))
    paint_col = np.ones((ns, nch, 1, 1), np.float32)
    paint_col[:, :3, 0, 0] = col[:, :3]
    frac = (samples - base).astype(np.float32)
    geom = (bx0, by0, bw, cx0, cy0, cx1, cy1)
    per_chunk = max(1, budget // 4)

    k = 0
    while k < ns:
        # A chunk of consecutive strokes within the budget (at least one stroke).
        ca = np.cumsum(area[k:])
        cs = np.cumsum(np.where(visible[k:], nstamp[k:], 0))
        e = k + max(1, int(np.searchsorted(np.maximum(ca, cs), budget, side="right")))
        idx = np.arange(k, e)
        off = np.concatenate([[0], np.cumsum(area[idx])])
        buf = np.full(int(off[-1]), np.inf, np.float32)
        # Squared distance to the nearest sample, per box pixel.
        chunk_samples = np.arange(start[k], start[e])
        chunk_samples = chunk_samples[visible[sid[chunk_samples]]]
        for r in np.unique(rad[idx]):
            ox, oy, _ = _disc_offsets(float(r))
            oxh = ox.astype(np.float32) + np.float32(0.5)
            oyh = oy.astype(np.float32) + np.float32(0.5)
            sel = chunk_samples[rad[sid[chunk_samples]] == r]
            per = max(1, per_chunk // ox.size)
            for a in range(0, sel.size, per):
                si = sel[a: a + per]
                st = sid[si]
                rowlen = bw[st]
                first = off[st - k] + (base[si, 1] - by0[st]) * rowlen + (base[si, 0] - bx0[st])
                # int32 indices: a chunk's boxes stay far below 2**31 elements
                flat = (first.astype(np.int32)[:, None] + ox[None, :]) \
                    + oy[None, :] * rowlen.astype(np.int32)[:, None]
                fx, fy = frac[si, 0][:, None], frac[si, 1][:, None]
                d2 = np.square(oxh[None, :] - fx) + np.square(oyh[None, :] - fy)
                np.minimum.at(buf, flat.ravel(), d2.ravel())
        np.sqrt(buf, out=buf)
        np.subtract(np.repeat(reach[idx].astype(np.float32), area[idx]), buf, out=buf)
        np.clip(buf, 0.0, 1.0, out=buf)
        buf *= np.repeat(alpha[idx], area[idx])
        vis = idx[visible[idx]]
        dims = np.maximum(cx1[vis] - cx0[vis], cy1[vis] - cy0[vis])
        tile = max(4, int(np.median(dims))) if vis.size else 4
        small = dims <= 2 * tile
        # Runs of small strokes are composited in batches, the others one by one.
        edges = np.flatnonzero(np.diff(small.astype(np.int8))) + 1
        for run in np.split(np.arange(vis.size), edges):
            if run.size == 0:
                continue
            if small[run[0]] and run.size >= _BATCH_MIN:
                _composite_batched(planes, buf, vis[run], off[vis[run] - k], geom, paint_col, tile)
                continue
            for j in vis[run]:
                a = buf[off[j - k]: off[j - k + 1]].reshape(bh[j], bw[j])
                a = a[cy0[j] - by0[j]: cy1[j] - by0[j], cx0[j] - bx0[j]: cx1[j] - bx0[j]]
                reg = planes[:, cy0[j]: cy1[j], cx0[j]: cx1[j]]
                reg += (paint_col[j] - reg) * a
        k = e
    return np.ascontiguousarray(np.moveaxis(planes, 0, 2))
