"""The structural similarity index (SSIM) of two grey images: Wang, Bovik, Sheikh and
Simoncelli, "Image quality assessment: from error visibility to structural similarity",
IEEE TIP 13(4), 2004.

Local means, variances and the covariance come from a Gaussian window (sigma 1.5,
truncated at 3.5 sigma: 11 x 11), with the paper's constants K1 = 0.01 and K2 = 0.03 of
the data range; the mean is taken over the pixels whose window lies inside the image.
These are scikit-image's ``structural_similarity(..., gaussian_weights=True,
use_sample_covariance=False)`` settings, and the test suite checks the two agree. The
formula is five filters of scipy (already a dependency of npr), so npr does not depend
on scikit-image (and what it installs) for it.
"""

from __future__ import annotations

import numpy as np

SIGMA = 1.5
TRUNCATE = 3.5
K1, K2 = 0.01, 0.03


def ssim_map(a: np.ndarray, b: np.ndarray, data_range: float = 255.0) -> np.ndarray:
    """The local SSIM of two (H, W) images, per pixel (1 where they agree)."""
    from scipy.ndimage import gaussian_filter

    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"ssim needs two grey images of one size, got {a.shape} and {b.shape}")
    x = a.astype(np.float64)
    y = b.astype(np.float64)

    def filt(v):
        return gaussian_filter(v, sigma=SIGMA, truncate=TRUNCATE, mode="reflect")

    ux, uy = filt(x), filt(y)
    vx = filt(x * x) - ux * ux
    vy = filt(y * y) - uy * uy
    vxy = filt(x * y) - ux * uy
    c1, c2 = (K1 * data_range) ** 2, (K2 * data_range) ** 2
    return ((2 * ux * uy + c1) * (2 * vxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2))


def ssim(a: np.ndarray, b: np.ndarray, data_range: float = 255.0) -> float:
    """The mean SSIM of two (H, W) images over the pixels whose whole window lies inside
    (over every pixel of an image too small for that)."""
    s = ssim_map(a, b, data_range)
    pad = int(TRUNCATE * SIGMA + 0.5)
    if min(s.shape) > 2 * pad:
        s = s[pad:-pad, pad:-pad]
    return float(s.mean())
