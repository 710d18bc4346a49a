"""Frame-to-frame coherence of a turn, measured on the images: the band-pass correlation
at the surface motion.

Frame A's surface pixels are carried to frame B by the surface's known motion (A's
depth buffer unprojected with A's camera, projected with B's); both images are
band-passed (a difference of Gaussians of their luminance, so the shading's slow
change and the pixel noise are left out and what is left is the marks: strokes,
hatches, dots); the measure is the Pearson correlation of A's band-passed values with
B's at the points they moved to (bilinear), over the surface both frames see away from
silhouettes and depth steps.  1: the marks move with the surface; 0: they are
re-drawn independently (a new painting every frame boils).

Used by tests/test_painterly_coherent.py and bench/bench_painterly.py.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

#: band-pass scales (Gaussian sigmas) in pixels of the image
BAND = (1.0, 4.0)


def gbuffer_depth(renderer) -> np.ndarray:
    """The last frame's linear depth (H, W) at the output size, top row first (0 = no
    surface): the G-buffer's view normals' w, one sample at each output pixel's
    block centre when supersampled."""
    cam = renderer.config.render
    w, h = renderer.config.render["size"]
    ssaa = int(cam["ssaa"])
    key = ("gbuffer.normal", (w * ssaa, h * ssaa), "rgba16f")
    tex = renderer.engine.targets[key]
    g = np.frombuffer(tex.read(), np.float16).astype(np.float64).reshape(h * ssaa, w * ssaa, 4)[::-1]
    return g[ssaa // 2::ssaa, ssaa // 2::ssaa, 3]


def frame(renderer, azimuth: float, index: int = 0, over: str | None = "turn"):
    """(RGB float image, camera, depth) of one frame of ``renderer`` at ``azimuth``."""
    fr = renderer.render_frame(azimuth, None, index, over=over)
    return fr.image[..., :3].astype(np.float64), fr.camera, gbuffer_depth(renderer)


def _unproject(cam, depth):
    """Model-space points (4, N) of the pixels with depth > 0, and their rows, columns."""
    h, w = depth.shape
    ys, xs = np.nonzero(depth > 0)
    d = depth[ys, xs]
    xn = (xs + 0.5) / w * 2 - 1
    yn = 1 - (ys + 0.5) / h * 2
    p = cam.projection_matrix()
    zv = -d
    wc = p[3, 2] * zv + p[3, 3]
    xv = (xn * wc - p[0, 2] * zv - p[0, 3]) / p[0, 0]
    yv = (yn * wc - p[1, 2] * zv - p[1, 3]) / p[1, 1]
    view = np.stack([xv, yv, zv, np.ones_like(d)])
    model = np.linalg.inv(cam.view_matrix() @ cam.model_matrix()) @ view
    return model, ys, xs


def surface_motion(cam_a, cam_b, depth_a, depth_b, erode: int = 3):
    """Where frame A's surface pixels land in frame B: rows, columns in A and the
    (fractional) rows, columns in B of the points both frames see, at least ``erode``
    pixels inside A's and B's surface (no silhouettes, no depth steps)."""
    h, w = depth_a.shape
    model, ys, xs = _unproject(cam_a, depth_a)
    mv = cam_b.view_matrix() @ cam_b.model_matrix()
    clip = cam_b.projection_matrix() @ mv @ model
    xb = ((clip[0] / clip[3]) + 1) / 2 * w - 0.5
    yb = (1 - clip[1] / clip[3]) / 2 * h - 0.5
    db = -(mv @ model)[2]
    ib, jb = np.round(yb).astype(int), np.round(xb).astype(int)
    ok = (ib >= 0) & (ib < h) & (jb >= 0) & (jb < w)
    # inside both surfaces, away from depth steps: a local depth range test
    def inner(depth):
        cover = depth > 0
        lo = ndimage.minimum_filter(np.where(cover, depth, np.inf), size=2 * erode + 1)
        hi = ndimage.maximum_filter(np.where(cover, depth, -np.inf), size=2 * erode + 1)
        return ndimage.binary_erosion(cover, iterations=erode) & (hi - lo < 0.05 * erode)
    inner_a, inner_b = inner(depth_a), inner(depth_b)
    keep = ok.copy()
    keep[ok] = inner_a[ys[ok], xs[ok]] & inner_b[ib[ok], jb[ok]] & (np.abs(depth_b[ib[ok], jb[ok]] - db[ok]) < 0.02)
    return ys[keep], xs[keep], yb[keep], xb[keep]


def band_pass(img: np.ndarray, band=BAND) -> np.ndarray:
    """Difference of Gaussians of the luminance of an RGB image (0..255), sigmas
    ``band`` in pixels."""
    lum = img @ np.array([0.299, 0.587, 0.114])
    return ndimage.gaussian_filter(lum, band[0]) - ndimage.gaussian_filter(lum, band[1])


def motion_correlation(a, b, band=BAND) -> float:
    """Band-pass correlation at the surface motion of two frames, each ``(image, camera,
    depth)`` (see the module docs)."""
    img_a, cam_a, dep_a = a
    img_b, cam_b, dep_b = b
    ys, xs, yb, xb = surface_motion(cam_a, cam_b, dep_a, dep_b)
    if ys.size < 100:
        raise ValueError("the two frames share too little visible surface to compare")
    ba, bb = band_pass(img_a, band), band_pass(img_b, band)
    va = ba[ys, xs]
    vb = ndimage.map_coordinates(bb, [yb, xb], order=1)
    va, vb = va - va.mean(), vb - vb.mean()
    return float((va * vb).sum() / np.sqrt((va * va).sum() * (vb * vb).sum() + 1e-12))


def band_energy(img: np.ndarray, mask: np.ndarray, band=BAND) -> float:
    """Mean squared band-passed luminance over ``mask`` (the marks' energy)."""
    return float((band_pass(img, band)[mask] ** 2).mean())
