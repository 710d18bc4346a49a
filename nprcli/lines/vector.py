"""Visible strokes as polylines, for vector (SVG) output.

The raster test of ``styles/_include/lines.glsl`` repeated on the CPU against the depth
buffer of the frame just rendered: every stroke segment is cut into pieces about one
internal pixel long; a piece is visible when the test passes at its midpoint.  Runs of
visible pieces along a stroke become polylines (the stroke's own points inside a run,
cut points at its ends), in output pixels (y down), with their widths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class VectorLines:
    """The visible strokes of one frame as data: polylines (output pixels, y down), the
    per-point widths (output pixels), the line type code, colour and SVG group name of
    each, the image size and background (None: transparent).  ``svg_text`` is its SVG
    document; the caller writes it (``nprcli.svg.write_svg_text``)."""

    polylines: list
    widths: list
    types: list
    colors: list
    groups: list
    size: tuple[int, int]
    background: object = None

    def svg_text(self) -> str:
        from ..svg import svg_text

        return svg_text(self.polylines, *self.size, stroke=self.colors, stroke_width=self.widths,
                        background=self.background, groups=self.groups)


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


def _pieces(strokes, depth: np.ndarray, camera, depth_bias: float, where: bool = False):
    """Every stroke segment cut into pieces about one internal pixel long: (segment
    point index i0, piece j, pieces of its segment k, piece length, visible), and with
    ``where`` each piece's midpoint and depth."""
    seg = strokes.segment_index()
    p, z = strokes.points, strokes.depth
    a, b = p[seg], p[seg + 1]
    seg_len = np.linalg.norm(b - a, axis=1)
    k = np.maximum(1, np.ceil(seg_len).astype(np.int64))
    piece_seg = np.repeat(np.arange(len(seg)), k)
    j = np.arange(len(piece_seg)) - np.repeat(np.cumsum(k) - k, k)
    kk = k[piece_seg].astype(np.float64)
    tm = (j + 0.5) / kk
    i0 = seg[piece_seg]
    mid = p[i0] * (1.0 - tm[:, None]) + p[i0 + 1] * tm[:, None]
    z0, z1 = z[i0], z[i0 + 1]
    zm = z0 + (z1 - z0) * tm if camera.orthographic else 1.0 / (1.0 / z0 + (1.0 / z1 - 1.0 / z0) * tm)
    vis = visible_at(depth, mid, zm, depth_bias)
    out = (piece_seg, i0, j, kk, (seg_len / k)[piece_seg], vis)
    return (*out, mid, zm) if where else out


def second_layer_at(peel: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The shader's ``second_layer``: the farthest second-layer depth of the 3x3 pixels
    around window points (K,2), none (0) counting as infinitely far."""
    h, w = peel.shape
    q = np.floor(points).astype(np.int64)
    far = np.zeros(len(points))
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            d = peel[np.clip(q[:, 1] + dj, 0, h - 1), np.clip(q[:, 0] + di, 0, w - 1)]
            np.maximum(far, np.where(d <= 0.0, 1e30, d), out=far)
    return far


def short_hidden_segments(strokes, window_depth: np.ndarray, camera, depth_bias: float,
                          min_length: float, second_layer: np.ndarray | None = None) -> np.ndarray:
    """(S,) bool over ``strokes.segment_index()``: segments hidden all along that draw
    nothing but hidden runs of their stroke shorter than ``min_length`` internal pixels
    (fragments that would draw as specks instead of dashes).  With ``second_layer``
    (the linear depth of the second front-facing layer, H x W, 0 = none) hidden pieces
    behind it are not drawn (quantitative invisibility 2 or more) and end a run."""
    seg = strokes.segment_index()
    drop = np.zeros(len(seg), bool)
    if len(seg) == 0:
        return drop
    depth = linear_depth(window_depth, camera.projection_matrix(), camera.orthographic)
    piece_seg, i0, _, _, plen, vis, mid, zm = _pieces(strokes, depth, camera, depth_bias, True)
    stroke = strokes.point_stroke()[i0]
    hidden = ~vis
    drawn = hidden.copy()
    if second_layer is not None:
        drawn &= zm <= second_layer_at(second_layer, mid) * (1.0 + depth_bias)
    starts = drawn & ~(np.r_[False, drawn[:-1]] & (np.r_[-1, stroke[:-1]] == stroke))
    run = np.cumsum(starts) - 1                       # run id of each drawn hidden piece
    run_len = np.bincount(run[drawn], weights=plen[drawn], minlength=int(starts.sum()))
    short_piece = hidden.copy()
    short_piece[drawn] = run_len[run[drawn]] < min_length
    all_short = np.bincount(piece_seg, weights=short_piece, minlength=len(seg)) == \
        np.bincount(piece_seg, minlength=len(seg))
    return all_short


def visible_strokes(strokes, window_depth: np.ndarray, camera, ssaa: int,
                    depth_bias: float) -> tuple[list[np.ndarray], list[np.ndarray], list[int]]:
    """The visible parts of ``strokes`` (:class:`~nprcli.lines.strokes.Strokes`) given the
    frame's depth buffer ``window_depth`` (H,W internal pixels, row 0 at the bottom):
    polylines (M,2) in output pixels (y down), their widths (M,) in output pixels, and
    the line type of each."""
    if len(strokes.segment_index()) == 0:
        return [], [], []
    h = window_depth.shape[0]
    depth = linear_depth(window_depth, camera.projection_matrix(), camera.orthographic)
    p = strokes.points
    _, i0, j, kk, _, vis = _pieces(strokes, depth, camera, depth_bias)
    # a run: consecutive visible pieces of one stroke
    stroke_of_point = strokes.point_stroke()
    piece_stroke = stroke_of_point[i0]
    new_run = vis & ~(np.r_[False, vis[:-1]] & (np.r_[-1, piece_stroke[:-1]] == piece_stroke))
    end_run = vis & ~(np.r_[vis[1:], False] & (np.r_[piece_stroke[1:], -1] == piece_stroke))
    starts, ends = np.flatnonzero(new_run), np.flatnonzero(end_run)
    polylines, widths, types = [], [], []
    for s, e in zip(starts.tolist(), ends.tolist()):
        ga, gb = i0[s], i0[e]                              # first and last segment (point index)
        ta, tb = j[s] / kk[s], (j[e] + 1) / kk[e]
        pts = np.concatenate([[p[ga] * (1 - ta) + p[ga + 1] * ta], p[ga + 1:gb + 1],
                              [p[gb] * (1 - tb) + p[gb + 1] * tb]])
        w = strokes.width
        ws = np.concatenate([[w[ga] * (1 - ta) + w[ga + 1] * ta], w[ga + 1:gb + 1],
                             [w[gb] * (1 - tb) + w[gb + 1] * tb]])
        out = np.empty_like(pts)
        out[:, 0] = pts[:, 0] / ssaa
        out[:, 1] = (h - pts[:, 1]) / ssaa
        polylines.append(out)
        widths.append(ws / ssaa)
        types.append(int(strokes.types[piece_stroke[s]]))
    return polylines, widths, types
