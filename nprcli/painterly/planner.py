"""The stroke planner of Hertzmann 1998 ("Painterly rendering with curved brush strokes
of multiple sizes"): layers largest brush first, grid starts where the area error
exceeds T, curved strokes along the normal of the luminance gradient.  The algorithm,
its conventions and its extensions are in docs/painterly.md.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .canvas import _PAINTED, _as_canvas, new_canvas, paint_strokes
from .params import PainterlyParams
from .strokes import StrokeBatch

# Colour distance of a pixel the canvas has not painted: "infinitely far".
_FAR = np.float32(1.0e6)
# Largest-error ties: pixels within this distance (0..255 units) of the cell's maximum.
_TIE = 1.0e-3
# Random tie-break target: within +-_TIE_JITTER cell sides of the cell's centre.
_TIE_JITTER = 0.25
# Where neither gradient says anything (flat_gradient on): strokes run up and to the
# right at 37 degrees, as a painter's hand would (x right, y down).
_FALLBACK = (0.8, -0.6)
# Rec. 601 luma weights.
_LUMA = np.array([0.299, 0.587, 0.114], np.float32)


# --------------------------------------------------------------------------- images


def _as_reference(reference, mask):
    """float32 RGB (H, W, 3) in [0, 1] and a boolean mask or None."""
    ref = np.asarray(reference)
    if ref.dtype == np.uint8:
        ref = ref.astype(np.float32) / 255.0
    elif ref.dtype == np.uint16:
        ref = ref.astype(np.float32) / 65535.0
    else:
        ref = ref.astype(np.float32, copy=False)
    if ref.ndim == 2:
        ref = np.repeat(ref[:, :, None], 3, axis=2)
    if ref.ndim != 3 or ref.shape[2] not in (1, 3, 4) or ref.shape[0] < 1 or ref.shape[1] < 1:
        raise ValueError(f"reference must be (H, W, 3) RGB, got shape {ref.shape}")
    if ref.shape[2] == 1:
        ref = np.repeat(ref, 3, axis=2)
    if ref.shape[2] == 4:
        if mask is None:
            mask = ref[:, :, 3]
        ref = ref[:, :, :3]
    ref = np.clip(np.nan_to_num(ref), 0.0, 1.0).astype(np.float32, copy=False)
    if mask is not None:
        mask = np.asarray(mask)
        if mask.shape != ref.shape[:2]:
            raise ValueError(f"mask shape {mask.shape} does not match the reference {ref.shape[:2]}")
        mask = mask.astype(bool) if mask.dtype == np.bool_ else mask > 0.5
        if mask.all():
            mask = None
    return np.ascontiguousarray(ref), mask


def blur_reference(reference: np.ndarray, sigma: float, mask: np.ndarray | None = None) -> np.ndarray:
    """The reference blurred with a Gaussian of ``sigma`` pixels (float32 RGB).

    With a boolean ``mask``, a normalised convolution (blur of ``ref * mask`` over blur
    of ``mask``) so colours near the silhouette are the object's, not the background's;
    far outside the mask the reference itself is kept.
    """
    from scipy import ndimage  # the planner only: not loaded for the coherent painter

    ref = np.asarray(reference, np.float32)
    if sigma < 0.25:
        return ref.copy()
    # Channel-first contiguous planes filter faster than interleaved RGB.
    if mask is None:
        planes = np.ascontiguousarray(np.moveaxis(ref, 2, 0))
        out = ndimage.gaussian_filter(planes, (0, sigma, sigma), mode="nearest", truncate=3.0)
        return np.ascontiguousarray(np.moveaxis(out, 0, 2))
    m = mask.astype(np.float32)
    planes = np.empty((4,) + m.shape, np.float32)
    planes[:3] = np.moveaxis(ref, 2, 0) * m
    planes[3] = m
    out = ndimage.gaussian_filter(planes, (0, sigma, sigma), mode="nearest", truncate=3.0)
    w = out[3]
    ok = w > 1.0e-3
    res = np.moveaxis(ref, 2, 0).copy()
    res[:, ok] = out[:3, ok] / w[ok]
    return np.ascontiguousarray(np.moveaxis(np.clip(res, 0.0, 1.0), 0, 2))


def luminance_gradient(blurred: np.ndarray) -> np.ndarray:
    """Sobel gradient ``(gx, gy)`` of the luminance, (H, W, 2) float32, per pixel."""
    from scipy import ndimage  # the planner only: not loaded for the coherent painter

    lum = np.asarray(blurred, np.float32) @ _LUMA
    g = np.empty(lum.shape + (2,), np.float32)
    g[..., 0] = ndimage.sobel(lum, axis=1, mode="nearest") / 8.0
    g[..., 1] = ndimage.sobel(lum, axis=0, mode="nearest") / 8.0
    return g


def coarse_gradient(blurred: np.ndarray, sigma: float, mask: np.ndarray | None = None):
    """Luminance gradient at a large ``sigma``, computed on a reduced grid.

    Returns ``(gradient (h, w, 2) float32, factor)``: pixel ``(i, j)`` of the image
    reads cell ``(i // factor, j // factor)``; values are per image pixel.  With a
    boolean ``mask`` the blur is a normalised convolution over the object, so the
    silhouette itself is no edge (strokes in flat areas do not circle the outline).
    """
    from scipy import ndimage  # the planner only: not loaded for the coherent painter

    lum = np.asarray(blurred, np.float32) @ _LUMA
    m = None if mask is None else np.asarray(mask, np.float32)
    f = max(1, int(sigma // 4))
    h, w = lum.shape

    def reduce(a):
        if f == 1:
            return a
        hp, wp = -(-h // f) * f, -(-w // f) * f
        a = np.pad(a, ((0, hp - h), (0, wp - w)), mode="edge")
        return a.reshape(hp // f, f, wp // f, f).mean(axis=(1, 3))

    if m is None:
        lum = ndimage.gaussian_filter(reduce(lum), sigma / f, mode="nearest", truncate=3.0)
    else:
        num = ndimage.gaussian_filter(reduce(lum * m), sigma / f, mode="nearest", truncate=3.0)
        den = ndimage.gaussian_filter(reduce(m), sigma / f, mode="nearest", truncate=3.0)
        lum = num / np.maximum(den, 1e-3)
    g = np.empty(lum.shape + (2,), np.float32)
    g[..., 0] = ndimage.sobel(lum, axis=1, mode="nearest") / (8.0 * f)
    g[..., 1] = ndimage.sobel(lum, axis=0, mode="nearest") / (8.0 * f)
    return g, f


# ------------------------------------------------------------------------- planning


def _colour_error(blurred, canvas, valid):
    """Per-pixel distance canvas <-> reference on the 0..255 scale; unpainted = far."""
    diff = canvas[..., :3] - blurred
    d = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff)) * np.float32(255.0)
    d[canvas[..., 3] < _PAINTED] = _FAR
    if valid is not None:
        d[~valid] = 0.0
    return d.astype(np.float32, copy=False)


def _select_starts(d, valid, step, threshold, rng):
    """Rows and columns of the stroke starts of one layer (cell order, row-major)."""
    h, w = d.shape
    g = int(step)
    hc, wc = -(-h // g), -(-w // g)
    dp = np.zeros((hc * g, wc * g), np.float32)
    dp[:h, :w] = d
    vp = np.zeros((hc * g, wc * g), bool)
    vp[:h, :w] = True if valid is None else valid
    db = dp.reshape(hc, g, wc, g)
    vb = vp.reshape(hc, g, wc, g)
    cnt = vb.sum(axis=(1, 3))
    err = db.sum(axis=(1, 3), dtype=np.float64) / np.maximum(cnt, 1)
    ci, cj = np.nonzero((cnt > 0) & (err > threshold))
    n = ci.size
    if n == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    # The selected cells' pixels, (n, g*g).
    ds = db[ci, :, cj, :].reshape(n, g * g)
    vs = vb[ci, :, cj, :].reshape(n, g * g)
    ds = np.where(vs, ds, -np.inf)
    tied = ds >= ds.max(axis=1, keepdims=True) - _TIE
    # Tie-break: the tied pixel nearest a random point near the cell's (clipped) centre.
    y0, x0 = ci * g, cj * g
    cy = 0.5 * (y0 + np.minimum(y0 + g, h))
    cx = 0.5 * (x0 + np.minimum(x0 + g, w))
    jit = rng.uniform(-_TIE_JITTER * g, _TIE_JITTER * g, size=(n, 2))
    ty, tx = cy + jit[:, 0], cx + jit[:, 1]
    loc = np.arange(g * g)
    ly, lx = loc // g, loc % g
    d2 = (y0[:, None] + ly[None] + 0.5 - ty[:, None]) ** 2 + (x0[:, None] + lx[None] + 0.5 - tx[:, None]) ** 2
    k = np.argmax(np.where(tied, -d2, -np.inf), axis=1)
    return y0 + ly[k], x0 + lx[k]


def _rgb_to_hsv(rgb):
    r, g, b = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    mx = rgb.max(axis=1)
    mn = rgb.min(axis=1)
    c = mx - mn
    safe = np.where(c > 0, c, 1.0)
    h = np.where(mx == r, ((g - b) / safe) % 6.0,
                 np.where(mx == g, (b - r) / safe + 2.0, (r - g) / safe + 4.0))
    h = np.where(c > 0, h / 6.0, 0.0)
    s = np.where(mx > 0, c / np.where(mx > 0, mx, 1.0), 0.0)
    return np.stack([h, s, mx], axis=1)


def _hsv_to_rgb(hsv):
    h, s, v = hsv[:, 0] % 1.0, hsv[:, 1], hsv[:, 2]
    k = (np.array([5.0, 3.0, 1.0])[None, :] + 6.0 * h[:, None]) % 6.0
    return v[:, None] - v[:, None] * s[:, None] * np.clip(np.minimum(k, 4.0 - k), 0.0, 1.0)


def jitter_colors(colors: np.ndarray, params: PainterlyParams, rng: np.random.Generator) -> np.ndarray:
    """Per-stroke colour jitter (see the module docs); (S, 3) float32 in [0, 1]."""
    out = np.asarray(colors, np.float64).copy()
    n = out.shape[0]
    jh, js, jv = float(params.jitter_hue), float(params.jitter_saturation), float(params.jitter_value)
    jrgb = np.array([params.jitter_r, params.jitter_g, params.jitter_b], np.float64)
    if n and (jh or js or jv):
        hsv = _rgb_to_hsv(out)
        u = rng.random((n, 3)) - 0.5
        hsv[:, 0] = (hsv[:, 0] + u[:, 0] * jh) % 1.0
        hsv[:, 1] = np.clip(hsv[:, 1] + u[:, 1] * js, 0.0, 1.0)
        hsv[:, 2] = np.clip(hsv[:, 2] + u[:, 2] * jv, 0.0, 1.0)
        out = _hsv_to_rgb(hsv)
    if n and jrgb.any():
        out = out + (rng.random((n, 3)) - 0.5) * jrgb[None, :]
    return np.clip(out, 0.0, 1.0).astype(np.float32)


def make_strokes(starts, radius, blurred, gradient, canvas, colors, *, min_length=4,
                 max_length=16, f_curvature=1.0, gradient_epsilon=1.0e-4, mask=None,
                 coarse=None, max_turn=180.0, fallback=None):
    """Trace many strokes at once (the paper's makeSplineStroke, in lock-step).

    ``starts`` (S, 2) are (x, y) pixel coordinates; ``blurred`` the layer's blurred
    reference, ``gradient`` its :func:`luminance_gradient`; ``canvas`` the RGBA canvas
    before this layer (None: nothing painted yet); ``colors`` (S, 3) the strokes'
    colours; ``mask`` a boolean (H, W) array outside which strokes may not step;
    ``coarse`` an optional :func:`coarse_gradient` result to steer by where
    ``gradient`` vanishes; ``max_turn`` the most a stroke turns per step (degrees);
    ``fallback`` a unit (x, y) direction to go on in where even ``coarse`` vanishes
    (None: the stroke ends there, as in the paper).
    Returns ``points`` (S, max_length + 1, 2) float32, padded with the last point, and
    ``counts`` (S,) int32.
    """
    starts = np.asarray(starts, np.float64).reshape(-1, 2)
    s = starts.shape[0]
    h, w = blurred.shape[:2]
    kmax = int(max_length) + 1
    pts = np.empty((s, kmax, 2), np.float32)
    pts[:] = starts[:, None, :]
    counts = np.ones(s, np.int32)
    if s == 0 or max_length <= 0:
        return pts, counts
    ref_f = blurred.reshape(-1, 3)
    grad_f = gradient.reshape(-1, 2)
    if canvas is not None:
        can_f = canvas.reshape(-1, 4)
    mask_f = None if mask is None else mask.reshape(-1)
    colors = np.asarray(colors, np.float32).reshape(-1, 3)
    fc = float(f_curvature)
    eps2 = float(gradient_epsilon) ** 2
    turn = np.radians(float(max_turn))
    cos_limit = np.cos(turn)
    r = float(radius)

    x = starts[:, 0].copy()
    y = starts[:, 1].copy()
    last = np.zeros((s, 2))
    act = np.arange(s)  # indices of the strokes still growing
    for i in range(1, int(max_length) + 1):
        xa, ya = x[act], y[act]
        flat = np.floor(ya).astype(np.intp) * w + np.floor(xa).astype(np.intp)
        keep = np.ones(act.size, bool)
        if i > min_length and canvas is not None:
            ref = ref_f[flat]
            can = can_f[flat]
            d_can = np.einsum("ij,ij->i", ref - can[:, :3], ref - can[:, :3])
            d_col = np.einsum("ij,ij->i", ref - colors[act], ref - colors[act])
            keep &= ~((can[:, 3] >= _PAINTED) & (d_can < d_col))
        g = grad_f[flat].astype(np.float64)
        mag2 = g[:, 0] ** 2 + g[:, 1] ** 2
        if coarse is not None:
            weak = np.nonzero(mag2 <= eps2)[0]
            if weak.size:
                cg, cf = coarse
                cy = np.floor(ya[weak]).astype(np.intp) // cf
                cx = np.floor(xa[weak]).astype(np.intp) // cf
                g[weak] = cg[cy, cx]
                mag2[weak] = g[weak, 0] ** 2 + g[weak, 1] ** 2
        if fallback is not None:
            none = mag2 <= eps2
            if none.any():         # the normal of this "gradient" is the fallback direction
                g[none] = (float(fallback[1]), -float(fallback[0]))
                mag2[none] = 1.0
        keep &= mag2 > eps2
        mag = np.sqrt(np.where(mag2 > 0, mag2, 1.0))
        dx, dy = -g[:, 1] / mag, g[:, 0] / mag  # normal of the gradient
        lx, ly = last[act, 0], last[act, 1]
        flip = lx * dx + ly * dy < 0
        dx = np.where(flip, -dx, dx)
        dy = np.where(flip, -dy, dy)
        dx = fc * dx + (1.0 - fc) * lx
        dy = fc * dy + (1.0 - fc) * ly
        n = np.hypot(dx, dy)
        keep &= n > 1.0e-12
        n = np.where(n > 1.0e-12, n, 1.0)
        dx, dy = dx / n, dy / n
        if max_turn < 180.0 and i > 1:          # limit the turn from the last step
            cos_t = lx * dx + ly * dy
            sharp = cos_t < cos_limit
            if sharp.any():
                sgn = np.where(lx * dy - ly * dx < 0.0, -1.0, 1.0)
                a = turn * sgn
                ca, sa = np.cos(a), np.sin(a)
                tx, ty = lx * ca - ly * sa, lx * sa + ly * ca
                dx, dy = np.where(sharp, tx, dx), np.where(sharp, ty, dy)
        nx, ny = xa + r * dx, ya + r * dy
        keep &= (nx >= 0) & (nx < w) & (ny >= 0) & (ny < h)
        if mask_f is not None:
            inside = keep.copy()
            ix = np.clip(np.floor(nx).astype(np.intp), 0, w - 1)
            iy = np.clip(np.floor(ny).astype(np.intp), 0, h - 1)
            inside[keep] = mask_f[iy[keep] * w + ix[keep]]
            keep &= inside
        act = act[keep]
        if act.size == 0:
            break
        x[act], y[act] = nx[keep], ny[keep]
        last[act, 0], last[act, 1] = dx[keep], dy[keep]
        pts[act, i:, 0] = nx[keep, None]
        pts[act, i:, 1] = ny[keep, None]
        counts[act] = i + 1
    return pts, counts


def make_stroke(start, radius, blurred, gradient, canvas=None, color=None, **kw) -> np.ndarray:
    """One stroke (see :func:`make_strokes`); returns its control points (K, 2).

    ``color`` defaults to the blurred reference at the start pixel.
    """
    start = np.asarray(start, np.float64).reshape(1, 2)
    if color is None:
        color = blurred[int(start[0, 1]), int(start[0, 0])]
    pts, counts = make_strokes(start, radius, blurred, gradient, canvas,
                               np.asarray(color, np.float32).reshape(1, 3), **kw)
    return pts[0, : counts[0]].copy()


def _plan(reference, params, mask, painter, paint_last):
    params = params.validated() if params is not None else PainterlyParams()
    ref, mask = _as_reference(reference, mask)
    h, w = ref.shape[:2]
    paint_fn = painter if painter is not None else paint_strokes
    canvas = new_canvas(h, w, params.background)
    radii = params.scaled_radii(h)
    batches = []
    clip_mask = mask if params.clip_to_mask else None
    for li, r in enumerate(radii):
        rng = np.random.default_rng([int(params.seed) & 0xFFFFFFFF, li])
        blurred = blur_reference(ref, float(params.f_sigma) * r, mask)
        d = _colour_error(blurred, canvas, mask)
        step = max(1, int(round(float(params.f_grid) * r)))
        iy, ix = _select_starts(d, mask, step, float(params.threshold), rng)
        if iy.size == 0:
            continue
        order = rng.permutation(iy.size)  # the layer's paint order
        iy, ix = iy[order], ix[order]
        colors = jitter_colors(blurred[iy, ix], params, rng)
        grad = luminance_gradient(blurred)
        coarse = None
        if float(params.flat_gradient) > 0 and int(params.max_length) > 0:
            coarse = coarse_gradient(blurred, float(params.flat_gradient) * r, mask)
        starts = np.stack([ix + 0.5, iy + 0.5], axis=1)
        pts, counts = make_strokes(
            starts, r, blurred, grad, canvas, colors,
            min_length=int(params.min_length), max_length=int(params.max_length),
            f_curvature=float(params.f_curvature),
            gradient_epsilon=float(params.gradient_epsilon), mask=clip_mask, coarse=coarse,
            max_turn=float(params.max_turn), fallback=_FALLBACK if coarse is not None else None,
        )
        n = iy.size
        rgba = np.empty((n, 4), np.float32)
        rgba[:, :3] = colors
        rgba[:, 3] = float(params.opacity)
        batch = StrokeBatch(pts, counts, np.full(n, r, np.float32), rgba, np.full(n, li, np.int32))
        batches.append(batch)
        if li < len(radii) - 1 or paint_last:
            canvas = _as_canvas(paint_fn(canvas, batch), (h, w))
    kmax = int(params.max_length) + 1
    return (StrokeBatch.concatenate(batches) if batches else StrokeBatch.empty(kmax)), canvas


def plan_strokes(reference, params: PainterlyParams | None = None, *, mask=None,
                 painter: Callable | None = None) -> StrokeBatch:
    """Plan the strokes of a painting of ``reference`` (see the module docs).

    ``reference``: float RGB (H, W, 3) in [0, 1] (uint8, grey or RGBA accepted; the
    alpha of RGBA is the mask unless ``mask`` is given).  ``mask``: (H, W), where the
    object is (> 0.5); strokes start only there.  ``painter(canvas, layer_batch) ->
    canvas`` paints a layer onto an RGBA canvas between layers (default
    :func:`paint_strokes`); the last layer is not painted here.
    """
    return _plan(reference, params, mask, painter, paint_last=False)[0]


def paint(reference, params: PainterlyParams | None = None, *, mask=None,
          painter: Callable | None = None):
    """Plan and paint every layer; returns ``(canvas RGBA (H, W, 4), StrokeBatch)``."""
    batch, canvas = _plan(reference, params, mask, painter, paint_last=True)
    return canvas, batch
