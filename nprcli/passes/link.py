"""The ``link`` pass kind: an image-space line map linked into lines, as Canny's
hysteresis links edge pixels (Canny 1986).

Its input is a one-channel map of line marks, one pixel thin: 1 where a mark is
certain (strong), about 0.4 where it is a candidate (weak: a pixel that continues a
line but passes only a looser test).  On the CPU, marks closer than ``link_gap`` pixels
count as one line; a line is kept when it holds a strong mark and is at least
``min_stroke`` pixels long (a fragment shorter than a stroke is a speck, and specks pop
in and out as the object turns); its weak marks are kept with it, and the gaps of up to
``link_gap`` pixels between its marks are closed.  The output is 1 on the kept lines,
0 elsewhere, for a widening pass to draw (``dilate``).  Sizes are pixels at a 1024-px
image height (``render.pixel_sizes``).
"""

from __future__ import annotations

import numpy as np

from ..config import param
from ..core.frame import Frame
from ..core.passkind import PassContext, PassKind, PassSpec

#: map values from which a mark is strong, and from which it is a candidate
STRONG, WEAK = 0.75, 0.25


def link_marks(marks: np.ndarray, gap: int, min_length: float, strong: float = STRONG,
               weak: float = WEAK) -> np.ndarray:
    """(H, W) bool: the lines of ``marks`` (H, W, values 0..1) that hold a strong mark and
    are at least ``min_length`` pixels long, marks up to ``gap`` pixels apart linked and
    the gaps between them closed by straight runs of pixels.

    Works on the marks' pixels, not the image: marks are one pixel thin, a few
    thousand of a frame's millions."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if marks.dtype == np.uint8:                 # 8-bit maps as read back: thresholds in 1/255
        strong, weak = strong * 255.0, weak * 255.0
    cand = marks >= weak
    if min_length <= 0 and gap <= 0:
        return cand
    if gap <= 0:
        # no linking: the lines are the 8-connected runs of marks (the pairs within 1.5 px
        # below), labelled on the image in a few milliseconds
        from scipy import ndimage

        lab, n = ndimage.label(cand, structure=np.ones((3, 3), bool))
        if n == 0:
            return cand
        flat = lab.ravel()
        on = np.flatnonzero(flat)
        k = flat[on]
        length = np.bincount(k, minlength=n + 1)
        held = np.bincount(k, weights=marks.ravel()[on] >= strong, minlength=n + 1) > 0
        good = held & (length >= min_length)
        good[0] = False
        return good[lab]
    out = np.zeros(marks.shape, bool)
    ys, xs = np.nonzero(cand)
    n = len(ys)
    if n == 0:
        return out
    pts = np.c_[xs, ys].astype(np.float64)
    hard = marks[ys, xs] >= strong
    tree = cKDTree(pts)
    pairs = tree.query_pairs(gap + 1.5, output_type="ndarray")       # up to `gap` empty pixels between
    d = np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1) if len(pairs) else np.zeros(0)

    def components(p):
        g = coo_matrix((np.ones(len(p)), (p[:, 0], p[:, 1])), shape=(n, n))
        return connected_components(g, directed=False)[1]

    lab = components(pairs)                 # marks within `gap` of each other: one line
    length = np.bincount(lab)               # marks are one pixel thin: their count
    held = np.bincount(lab, weights=hard) > 0
    keep = (held & (length >= min_length))[lab]
    out[ys[keep], xs[keep]] = True
    if gap > 0 and len(pairs):
        # the gaps: the shortest pair of marks between two touching runs of one kept line
        touch = d <= 1.5
        run = components(pairs[touch])
        a, b = pairs[:, 0], pairs[:, 1]
        sel = np.flatnonzero(~touch & (run[a] != run[b]) & keep[a])
        if len(sel):
            lo, hi = np.minimum(run[a[sel]], run[b[sel]]), np.maximum(run[a[sel]], run[b[sel]])
            order = np.lexsort((d[sel], hi, lo))
            sel, lo, hi = sel[order], lo[order], hi[order]
            first = np.r_[True, (lo[1:] != lo[:-1]) | (hi[1:] != hi[:-1])]
            sel = sel[first]
            steps = np.ceil(d[sel]).astype(np.int64) + 1
            t = np.arange(steps.sum()) - np.repeat(np.cumsum(steps) - steps, steps)
            t = t / np.repeat(steps - 1, steps)
            p0, p1 = pts[a[sel]], pts[b[sel]]
            q = np.repeat(p0, steps, axis=0) + (np.repeat(p1 - p0, steps, axis=0) * t[:, None])
            q = np.rint(q).astype(np.int64)
            out[q[:, 1], q[:, 0]] = True
    return out


def read_map(tex, size: tuple[int, int]) -> np.ndarray:
    """(H, W, C) of an 8-bit texture of ``size``, as it is stored (uint8, 255 = 1)."""
    w, h = size
    if tex.dtype != "f1":
        raise ValueError("link maps are 8-bit")
    return np.frombuffer(tex.read(alignment=1), dtype=np.uint8).reshape(h, w, tex.components).copy()


def write_map(tex, values: np.ndarray) -> None:
    """Write (H, W, C) uint8 values into an 8-bit texture."""
    tex.write(np.ascontiguousarray(values, dtype=np.uint8).tobytes(), alignment=1)


class LinkPass(PassKind):
    """Link a one-channel map of line marks into lines (see the module)."""

    @classmethod
    def param_schema(cls, spec: PassSpec) -> dict:
        return {
            "min_stroke": param("float", 8.0, "lines shorter than this many pixels are not drawn (specks, and "
                                "fragments that flicker in a turntable)", (0.0, 200.0)),
            "link_gap": param("float", 2.0, "marks this many pixels apart or less are one line, and the gap "
                              "between them is filled", (0.0, 16.0)),
        }

    @classmethod
    def check_spec(cls, spec: PassSpec) -> None:
        if len(spec.inputs) != 1:
            raise ValueError(f"pass {spec.name!r} (kind link) needs one input (e.g. inputs = [\"sil\"])")
        if spec.format != "r8":
            raise ValueError(f"pass {spec.name!r} (kind link) writes a one-channel map: format = \"r8\"")

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx)
        self.source = next(iter(ctx.spec.inputs.values()))
        p = ctx.params
        self.min_stroke = float(p["min_stroke"])
        self.gap = float(p["link_gap"])

    def run(self, frame: Frame) -> None:
        src = self.input(frame, self.source)
        marks = read_map(src, frame.size)[..., 0]
        scale = frame.px                  # internal pixels per size pixel
        gap = int(round(self.gap * scale)) if self.gap > 0 else 0
        lines = link_marks(marks, gap, self.min_stroke * scale)
        out = self.ctx.output_target(frame.size)
        write_map(out, lines[..., None].astype(np.uint8) * 255)
        frame.targets[self.output] = out
