"""The camera fit: the nearest eye distance at which the projected points span
``1 - margin`` of the frame (perspective), for one view or the union of a turn's views."""

from __future__ import annotations

import numpy as np
import pytest

from nprcli.camera import TURN, Camera, _extents, _projected, fit_camera


def bisected(cam: Camera, pts: np.ndarray, azimuths) -> float:
    """The fitted distance by plain bisection, 80 halvings: the reference."""
    suw = _projected(cam, pts @ cam.model_matrix()[:3, :3].T, list(azimuths))
    fill = 1.0 - cam.margin

    def fits(d):
        x0, x1, y0, y1 = _extents(cam, suw, d)
        return max(x1 - x0, y1 - y0) <= 2.0 * fill

    lo, hi = float(suw[2].max()) + 1e-3, 64.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("fov,aspect,elevation", [(35.0, 1.0, 20.0), (70.0, 2.5, -40.0), (10.0, 0.4, 80.0)])
def test_fit_finds_the_nearest_distance_that_frames_the_points(seed, fov, aspect, elevation):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(3000, 3)) * (0.2, 0.6, 0.35)
    pts /= max(1.0, np.linalg.norm(pts, axis=1).max())          # inside the unit sphere
    h = 300
    cam = Camera(azimuth=30.0, elevation=elevation, fov=fov, width=int(h * aspect), height=h, margin=0.1)
    for azimuths in (None, TURN):
        got = fit_camera(cam, pts, azimuths)
        want = bisected(cam, pts, [cam.azimuth] if azimuths is None else TURN)
        assert got.distance == pytest.approx(want, rel=1e-9)
        # the silhouette's box spans 1 - margin of the frame along its tighter axis
        suw = _projected(cam, pts @ cam.model_matrix()[:3, :3].T,
                         [cam.azimuth] if azimuths is None else list(TURN))
        x0, x1, y0, y1 = _extents(cam, suw, got.distance)
        assert max(x1 - x0, y1 - y0) == pytest.approx(2 * 0.9, rel=1e-9)
        assert max(x1 - x0, y1 - y0) <= 2 * 0.9 * (1 + 1e-12)
        assert got.shift == pytest.approx((-(x0 + x1) / 2, -(y0 + y1) / 2), abs=1e-12)
