"""Dither threshold screens (after Veryovka & Buchanan 1999).

A *screen* is a float32 2-D array of thresholds in the open interval (0, 1).  The
renderer tiles it over the output image (``GL_REPEAT``) and a pixel is inked where its
lit intensity is *below* the screen value there::

    ink = intensity < threshold

Every screen here holds rank-normalised thresholds: the cells of an ``N``-cell screen
carry the values ``(rank + 0.5) / N`` for ``rank = 0 .. N-1``, each exactly once.  For a
constant intensity ``I`` the inked fraction is therefore ``1 - I`` to within ``0.5/N``,
whatever the screen's spatial arrangement.  The arrangement is what differs:

``bayer2`` .. ``bayer16``
    The recursive ordered-dither (Bayer) matrices: a regular, clearly periodic
    cross-hatch texture.
``blue-noise``
    A 128x128 void-and-cluster array (Ulichney 1993): isotropic, evenly spread dots
    with no visible period (stippling).
``white-noise``
    A random permutation: uncorrelated, clumpy dots.
any other string
    A path to an image file whose luminance, histogram-equalised, becomes the screen
    (dark parts of the image ink first).

Arrays returned by :func:`blue_noise` (and by :func:`screen` for it) come from the
resource cache and are read-only.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..errors import NprError
from .cache import cached_array

__all__ = [
    "SCREEN_NAMES",
    "ScreenError",
    "bayer",
    "blue_noise",
    "white_noise",
    "image_screen",
    "screen",
]

#: Built-in screen names accepted by :func:`screen`.
SCREEN_NAMES = ("bayer2", "bayer4", "bayer8", "bayer16", "blue-noise", "white-noise")

#: Tile size of the built-in ``blue-noise`` screen.
BLUE_NOISE_SIZE = 128

# Largest float32 below 1: the top threshold of a very large screen must stay < 1.
_BELOW_ONE = np.float32(1.0) - np.float32(2.0**-24)


class ScreenError(NprError, ValueError):
    """A screen name or screen image cannot be used.

    It is a ``ValueError`` for library callers and an :class:`~nprcli.errors.NprError`
    (a user error) for the command line.
    """


def _thresholds_from_ranks(ranks: np.ndarray) -> np.ndarray:
    """Map integer ranks ``0 .. N-1`` (any shape) to float32 thresholds ``(rank+0.5)/N``."""
    n = ranks.size
    t = (ranks.astype(np.float64) + 0.5) / n
    return np.minimum(t.astype(np.float32), _BELOW_ONE)


def _check_size(size, name: str, minimum: int) -> int:
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)):
        raise ScreenError(f"{name} must be an integer, got {size!r}")
    size = int(size)
    if size < minimum:
        raise ScreenError(f"{name} must be at least {minimum}, got {size}")
    return size


# ---------------------------------------------------------------------------
# Ordered dither
# ---------------------------------------------------------------------------


def bayer_ranks(n: int) -> np.ndarray:
    """Integer rank matrix of the ``n x n`` Bayer ordered dither (``n`` a power of 2).

    Built by the recursion ``M(2m) = [[4M, 4M+2], [4M+3, 4M+1]]`` from ``M(1) = [[0]]``,
    so ``bayer_ranks(2) == [[0, 2], [3, 1]]``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1 or (n & (n - 1)):
        raise ScreenError(f"Bayer matrix size must be a power of two, got {n!r}")
    m = np.zeros((1, 1), dtype=np.int64)
    while m.shape[0] < n:
        m = np.block([[4 * m, 4 * m + 2], [4 * m + 3, 4 * m + 1]])
    return m


def bayer(n: int) -> np.ndarray:
    """The ``n x n`` Bayer ordered-dither screen, ``n`` in 2, 4, 8, 16.

    Thresholds are ``(rank + 0.5) / n**2`` with the ranks of :func:`bayer_ranks`; for
    ``n = 2`` the rank order is ``[[0, 2], [3, 1]]``, i.e. thresholds
    ``[[0.125, 0.625], [0.875, 0.375]]``.  The screen repeats with period ``n``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n not in (2, 4, 8, 16):
        raise ScreenError(f"Bayer screen size must be 2, 4, 8 or 16, got {n!r}")
    return _thresholds_from_ranks(bayer_ranks(int(n)))


# ---------------------------------------------------------------------------
# White noise
# ---------------------------------------------------------------------------


def white_noise(size: int = 256, seed: int = 0) -> np.ndarray:
    """A ``size x size`` white-noise screen: a seeded random permutation of the ranks."""
    size = _check_size(size, "white-noise screen size", 1)
    rng = np.random.default_rng(seed)
    ranks = rng.permutation(size * size).reshape(size, size)
    return _thresholds_from_ranks(ranks)


# ---------------------------------------------------------------------------
# Blue noise: void-and-cluster
# ---------------------------------------------------------------------------


class _Kernel:
    """A toroidal Gaussian energy kernel on an ``n x n`` tile.

    The kernel is truncated at radius ``r`` (3.5 sigma rounded up, or less than half
    the tile if that is smaller), so its ``(2r+1)^2`` window never overlaps itself on
    the torus.  A window that crosses a tile edge wraps around: along each axis it is
    split into at most two pieces of plain slices, precomputed per row / column.
    """

    def __init__(self, n: int, sigma: float):
        self.n = n
        r = min(int(math.ceil(3.5 * sigma)), (n - 1) // 2)
        self.r = r
        d = np.arange(-r, r + 1, dtype=np.float64)
        self.plus = np.exp(-(d[:, None] ** 2 + d[None, :] ** 2) / (2.0 * sigma * sigma))
        self.minus = -self.plus
        self.total = float(self.plus.sum())
        # pieces[i] = ((tile slice, kernel slice), ...) covering rows i-r .. i+r mod n
        self.pieces = [self._pieces(i) for i in range(n)]

    def _pieces(self, i: int):
        n, r, w = self.n, self.r, 2 * self.r + 1
        lo = i - r
        if lo < 0:
            return ((slice(lo + n, n), slice(0, -lo)), (slice(0, i + r + 1), slice(-lo, w)))
        hi = i + r + 1
        if hi > n:
            return ((slice(lo, n), slice(0, n - lo)), (slice(0, hi - n), slice(n - lo, w)))
        return ((slice(lo, hi), slice(0, w)),)

    def energy(self, pattern: np.ndarray) -> np.ndarray:
        """Energy of the True pixels of ``pattern``: the sum of their kernels.

        Summed kernel by kernel in raster order rather than by FFT, so the result (and
        every later tie-break) carries no FFT round-off, which varies between builds.
        """
        e = np.zeros((self.n, self.n), dtype=np.float64)
        k = self.plus
        for flat in np.flatnonzero(pattern):
            i, j = divmod(int(flat), self.n)
            for rs, krs in self.pieces[i]:
                for cs, kcs in self.pieces[j]:
                    e[rs, cs] += k[krs, kcs]
        return e


_min_reduce = np.minimum.reduce


class _Score:
    """A per-pixel score to minimise, updated incrementally, with a fast ``argmin``.

    The score is a signed energy plus a large ``BIG`` term on the pixels that must not
    be chosen.  The minimum of every row is kept up to date (an update touches only the
    ``2r+1`` rows of its window), so finding the global minimum costs an ``argmin``
    over the row minima and one along the winning row, not a pass over the tile.
    """

    BIG = 1.0e6  # far above any energy, small enough to keep float64 precision

    def __init__(self, kernel: _Kernel, values: np.ndarray):
        self.k = kernel
        self.v = np.array(values, dtype=np.float64)
        self.rowmin = self.v.min(axis=1)

    def place(self, i: int, j: int, kernel: np.ndarray, amount: float) -> None:
        """Add ``kernel`` (a window-sized array) around (i, j) and ``amount`` at (i, j)."""
        v, rowmin, pieces = self.v, self.rowmin, self.k.pieces
        v[i, j] += amount
        col_pieces = pieces[j]
        for rs, krs in pieces[i]:
            for cs, kcs in col_pieces:
                v[rs, cs] += kernel[krs, kcs]
            rowmin[rs] = _min_reduce(v[rs], axis=1)

    def argmin(self) -> tuple[int, int]:
        i = int(self.rowmin.argmin())
        return i, int(self.v[i].argmin())


def _void_and_cluster_ranks(size: int, seed: int, sigma: float, density: float = 0.1) -> np.ndarray:
    """Ulichney's void-and-cluster dither array: an int64 ``size x size`` rank matrix.

    With ``E`` the Gaussian energy of the minority pixels ("1s"): the *tightest cluster*
    is the 1 with the largest ``E``, the *largest void* the 0 with the smallest.  All
    energies are toroidal, so the array tiles seamlessly.

    * initial pattern: ``density`` of the cells, drawn at random from ``seed``, then
      relaxed by moving the tightest cluster into the largest void until the move
      would put the pixel back where it came from;
    * phase 1: from that prototype, remove tightest clusters one by one, ranks
      ``ones-1`` down to 0;
    * phase 2: from the prototype, fill largest voids up to half the cells, ranks
      ``ones`` up to ``N/2 - 1``;
    * phase 3: the 0s are now the minority: turn the tightest cluster of 0s (largest
      energy of the 0s) into a 1 until none are left, ranks ``N/2`` to ``N-1``.
    """
    n = size
    total = n * n
    big = _Score.BIG
    kern = _Kernel(n, sigma)
    rng = np.random.default_rng(seed)
    ones = max(1, min(total // 2, int(round(density * total))))

    # -- initial binary pattern
    pattern = np.zeros((n, n), dtype=bool)
    pattern.flat[rng.choice(total, size=ones, replace=False)] = True
    energy = kern.energy(pattern)
    cluster = _Score(kern, -energy + big * ~pattern)  # argmin: tightest cluster of 1s
    void = _Score(kern, energy + big * pattern)  # argmin: largest void among 0s

    for _ in range(total):  # converges long before; the bound only guards
        ci, cj = cluster.argmin()
        pattern[ci, cj] = False
        cluster.place(ci, cj, kern.plus, +big)
        void.place(ci, cj, kern.minus, -big)
        vi, vj = void.argmin()
        pattern[vi, vj] = True
        cluster.place(vi, vj, kern.minus, -big)
        void.place(vi, vj, kern.plus, +big)
        if (vi, vj) == (ci, cj):
            break

    ranks = np.full((n, n), -1, dtype=np.int64)

    # -- phase 1: remove tightest clusters from the prototype (``cluster`` is consumed).
    for rank in range(ones - 1, -1, -1):
        i, j = cluster.argmin()
        cluster.place(i, j, kern.plus, +big)
        ranks[i, j] = rank

    # -- phase 2: fill largest voids of the prototype up to half full.
    half = total // 2
    for rank in range(ones, half):
        i, j = void.argmin()
        void.place(i, j, kern.plus, +big)
        pattern[i, j] = True
        ranks[i, j] = rank

    # -- phase 3: energy of the 0s.  On the torus it is the kernel sum minus the energy
    #    of the 1s, so its tightest cluster is the 0 with the smallest energy of 1s: the
    #    criterion continues phase 2's, seen from the other side.
    energy_of_ones = void.v - big * pattern
    zero_cluster = _Score(kern, -(kern.total - energy_of_ones) + big * pattern)
    for rank in range(half, total):
        i, j = zero_cluster.argmin()
        # the 0 at (i, j) becomes a 1: the energy of the 0s loses its kernel
        zero_cluster.place(i, j, kern.plus, +big)
        ranks[i, j] = rank

    assert ranks.min() >= 0
    return ranks


def blue_noise(size: int = BLUE_NOISE_SIZE, seed: int = 0, sigma: float = 1.5) -> np.ndarray:
    """A ``size x size`` blue-noise screen made by void-and-cluster (Ulichney 1993).

    The energy filter is a toroidal Gaussian of standard deviation ``sigma`` pixels
    (Ulichney's 1.5 by default), so the tile wraps seamlessly; the initial minority
    pattern (10% of the cells) is drawn from ``seed``.  Thresholds are the rank order,
    ``(rank + 0.5) / size**2``.  Cached in memory and on disk; the returned array is
    read-only.  128 is the usual size; the build grows with the cell count.
    """
    size = _check_size(size, "blue-noise screen size", 8)
    sigma = float(sigma)
    if not (math.isfinite(sigma) and 0.3 <= sigma <= size / 4):
        raise ScreenError(f"blue-noise sigma must be between 0.3 and size/4, got {sigma!r}")
    seed = int(seed)
    params = {"size": size, "seed": seed, "sigma": sigma, "algo": "void-and-cluster-1"}
    out = cached_array(
        "screen-blue-noise",
        params,
        lambda: _thresholds_from_ranks(_void_and_cluster_ranks(size, seed, sigma)),
    )
    out.setflags(write=False)  # also when it was read back from the disk cache
    return out


# ---------------------------------------------------------------------------
# Image screens
# ---------------------------------------------------------------------------


def _luminance(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as img:
        img.load()  # first frame of multi-frame files
        mode = img.mode
        if mode in ("I", "F") or mode.startswith("I;"):
            # 16/32-bit integer or float greyscale: keep the full precision.
            return np.asarray(img, dtype=np.float64)
        if mode in ("L", "LA", "La", "1"):
            return np.asarray(img.convert("L"), dtype=np.float64)
        rgb = np.asarray(img.convert("RGB"), dtype=np.float64)
    return rgb[..., 0] * 0.299 + rgb[..., 1] * 0.587 + rgb[..., 2] * 0.114


def image_screen(path) -> np.ndarray:
    """A screen made from an image file (any mode Pillow reads; the first frame).

    The image's luminance is histogram-equalised to uniform ranks, so the thresholds are
    exactly ``(rank + 0.5) / N`` and ink tracks ``1 - intensity`` as for every other
    screen.  Darker image pixels receive *higher* thresholds, so they ink first: a flat
    mid-grey surface screened by a picture looks like that picture thresholded at its
    median.  Pixels of equal luminance are ordered by a fixed pseudo-random tie-break,
    which keeps the thresholds uniform even for images with few grey levels.

    Raises :class:`ScreenError` (a ``ValueError``) naming the path if the file is
    missing or cannot be read as an image.
    """
    p = Path(os.fspath(path)).expanduser()
    if not p.exists():
        raise ScreenError(
            "screen image not found",
            str(p),
            f"use one of {', '.join(SCREEN_NAMES)} or a path to an image file",
        )
    if not p.is_file():
        raise ScreenError("screen image is not a file", str(p), "give a path to an image file")
    try:
        lum = _luminance(p)
    except Exception as exc:  # unidentified format, truncated data, decompression bomb
        raise ScreenError(
            f"cannot read screen image ({type(exc).__name__}: {exc})",
            str(p),
            "give a PNG, JPEG, TIFF or another format Pillow reads",
        ) from exc
    if lum.ndim != 2 or lum.size == 0 or not np.all(np.isfinite(lum)):
        raise ScreenError("screen image has no usable pixels", str(p))
    flat = lum.ravel()
    tiebreak = np.random.default_rng(0x5C2EE7).permutation(flat.size)
    # Brightest pixel gets rank 0 (lowest threshold); ties broken by ``tiebreak``.
    order = np.lexsort((tiebreak, -flat))
    ranks = np.empty(flat.size, dtype=np.int64)
    ranks[order] = np.arange(flat.size)
    return _thresholds_from_ranks(ranks.reshape(lum.shape))


# ---------------------------------------------------------------------------
# Dispatch
# ---------------------------------------------------------------------------


def _builtin_name(name: str) -> str | None:
    """The canonical built-in screen name for ``name``, or None.

    Case, spaces, ``-`` and ``_`` are ignored: ``Bayer_8`` and ``blue_noise`` match.
    """
    key = "".join(ch for ch in name.strip().lower() if ch not in "-_ ")
    for canonical in SCREEN_NAMES:
        if canonical.replace("-", "") == key:
            return canonical
    return None


def screen(name_or_path: str, *, seed: int = 0) -> np.ndarray:
    """Screen by name (see :data:`SCREEN_NAMES`) or from an image path.

    Names are matched ignoring case, ``-`` and ``_`` (``Bayer_8``, ``blue_noise``); write
    a path as ``./bayer8`` if a file happens to be called like a built-in screen.  ``seed`` selects
    the blue- and white-noise instances and is ignored otherwise.
    """
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise ScreenError(f"screen must be a name or a path, got {name_or_path!r}")
    if isinstance(name_or_path, str):
        name = _builtin_name(name_or_path)
        if name is not None and name.startswith("bayer"):
            return bayer(int(name[len("bayer"):]))
        if name == "blue-noise":
            return blue_noise(BLUE_NOISE_SIZE, seed=seed)
        if name == "white-noise":
            return white_noise(256, seed=seed)
    return image_screen(name_or_path)
