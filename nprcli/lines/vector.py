"""Visible lines as polylines, for vector (SVG) output.

The raster test of ``styles/_include/lines.glsl`` repeated on the CPU against the depth
buffer of the frame just rendered: each segment is cut into pieces about one internal
pixel long; a piece is visible when the test passes at its midpoint.  The visible pieces
of each line type are chained into polylines in output pixels (y down).
"""

from __future__ import annotations

import numpy as np

from .types import MAX_LINE_TYPES


def linear_depth(window_depth: np.ndarray, proj: np.ndarray, orthographic: bool) -> np.ndarray:
    """Depth-buffer values (0..1) -> linear view depth; background (1.0) -> 1e30."""
    w = np.asarray(window_depth, dtype=np.float64)
    ndc = 2.0 * w - 1.0
    a, b = proj[2, 2], proj[2, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = (b - ndc) / a if orthographic else b / (ndc + a)
    return np.where(w >= 1.0, 1e30, z)


def visible_at(depth: np.ndarray, points: np.ndarray, z: np.ndarray, bias: float) -> np.ndarray:
    """The shader's test (``lines_visible``) at window points (K,2) of depth z (K,),
    against a linear depth image (H,W) whose row 0 is the bottom row."""
    h, w = depth.shape
    q = np.floor(points).astype(np.int64)
    zmin = np.full(len(points), 1e30)
    zmax = np.full(len(points), -1e30)
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            x = np.clip(q[:, 0] + di, 0, w - 1)
            y = np.clip(q[:, 1] + dj, 0, h - 1)
            d = depth[y, x]
            np.minimum(zmin, d, out=zmin)
            np.maximum(zmax, d, out=zmax)
    return z <= zmax + (zmax - zmin) + bias * z


def visible_polylines(segments: np.ndarray, types: np.ndarray, window_depth: np.ndarray, camera,
                      ssaa: int, depth_bias: float) -> tuple[list[np.ndarray], list[int]]:
    """Visible polylines of model-space ``segments`` (N,2,3) with type codes ``types``
    (N,), given the frame's depth buffer ``window_depth`` (H,W internal pixels, row 0 at
    the bottom).  Returns polylines in output pixels (y down) and the type of each."""
    if len(segments) == 0:
        return [], []
    from ..geometry.chains import chain_segments

    h, w = window_depth.shape
    proj = camera.projection_matrix()
    depth = linear_depth(window_depth, proj, camera.orthographic)
    mv = camera.view_matrix() @ camera.model_matrix()
    mvp = proj @ mv
    pts = segments.reshape(-1, 3)
    hom = np.c_[pts, np.ones(len(pts))]
    clip = hom @ mvp.T
    win = (clip[:, :2] / clip[:, 3:4] * 0.5 + 0.5) * np.array([w, h], dtype=np.float64)
    zv = -(hom @ mv.T)[:, 2]
    a, b = win[0::2], win[1::2]
    za, zb = zv[0::2], zv[1::2]
    # pieces of about one internal pixel
    k = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1)).astype(np.int64))
    seg_of = np.repeat(np.arange(len(a)), k)
    start = np.cumsum(k) - k
    j = np.arange(len(seg_of)) - start[seg_of]
    kk = k[seg_of].astype(np.float64)
    sm = (j + 0.5) / kk
    aa, bb = a[seg_of], b[seg_of]
    mid = aa * (1.0 - sm[:, None]) + bb * sm[:, None]
    z0, z1 = za[seg_of], zb[seg_of]
    zm = z0 + (z1 - z0) * sm if camera.orthographic else 1.0 / (1.0 / z0 + (1.0 / z1 - 1.0 / z0) * sm)
    vis = visible_at(depth, mid, zm, depth_bias)
    # runs of visible pieces of a segment become one sub-segment; its ends are the
    # segment's own end points where the run reaches them (bit-identical across the
    # segments that share a vertex, so the chains join)
    last_piece = j == k[seg_of] - 1
    prev_vis = np.r_[False, vis[:-1]] & (j > 0)
    next_vis = np.r_[vis[1:], False] & ~last_piece
    run_start = np.flatnonzero(vis & ~prev_vis)
    run_end = np.flatnonzero(vis & ~next_vis)
    rs = seg_of[run_start]
    ta = (j[run_start] / kk[run_start])[:, None]
    tb = ((j[run_end] + 1) / kk[run_end])[:, None]
    p0 = a[rs] * (1.0 - ta) + b[rs] * ta
    p1 = a[rs] * (1.0 - tb) + b[rs] * tb
    polylines: list[np.ndarray] = []
    line_types: list[int] = []
    ptype = types[rs]
    for t in range(MAX_LINE_TYPES):
        sel = ptype == t
        if not sel.any():
            continue
        pieces = np.stack([p0[sel], p1[sel]], axis=1)
        for pl in chain_segments(pieces, tol=1e-6):
            out = np.empty_like(pl)
            out[:, 0] = pl[:, 0] / ssaa
            out[:, 1] = (h - pl[:, 1]) / ssaa
            polylines.append(out)
            line_types.append(t)
    return polylines, line_types
