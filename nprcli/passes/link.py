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
    are at least ``min_length`` pixels long, marks closer than ``gap`` pixels linked and
    the gaps between them closed."""
    from scipy import ndimage

    cand = marks >= weak
    out = np.zeros(marks.shape, bool)
    if min_length <= 0 and gap <= 0:
        return cand
    rows, cols = np.flatnonzero(cand.any(axis=1)), np.flatnonzero(cand.any(axis=0))
    if not len(rows):
        return out
    pad = gap + 1
    r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, marks.shape[0])
    c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, marks.shape[1])
    cand = cand[r0:r1, c0:c1]
    hard = marks[r0:r1, c0:c1] >= strong
    eight = np.ones((3, 3), bool)
    # marks within `gap` pixels of each other are one line: dilate by half of it (twice
    # that bridges the gap), then label
    reach = ndimage.binary_dilation(cand, eight, iterations=(gap + 1) // 2) if gap > 0 else cand
    lab, n = ndimage.label(reach, eight)
    if n == 0:
        return out
    length = np.bincount(lab[cand], minlength=n + 1)   # marks are one pixel thin: their count
    held = np.bincount(lab[hard], minlength=n + 1) > 0
    keep = held & (length >= min_length)
    keep[0] = False
    kept = cand & keep[lab]
    if gap > 0 and kept.any():
        # close the gaps between a kept line's marks (a closing keeps a thin line thin)
        closed = ndimage.binary_closing(kept, eight, iterations=(gap + 1) // 2, border_value=0)
        kept |= closed & keep[lab]
    out[r0:r1, c0:c1] = kept
    return out


def read_map(tex, size: tuple[int, int]) -> np.ndarray:
    """(H, W, C) float32 0..1 of a texture of ``size`` (r8/rgba8 or float formats)."""
    w, h = size
    raw = np.frombuffer(tex.read(alignment=1), dtype=np.uint8 if tex.dtype == "f1" else
                        (np.float16 if tex.dtype == "f2" else np.float32))
    out = raw.reshape(h, w, tex.components).astype(np.float32)
    return out / 255.0 if tex.dtype == "f1" else out


def write_map(tex, values: np.ndarray) -> None:
    """Write (H, W, C) values 0..1 into an 8-bit texture."""
    data = np.clip(np.rint(values * 255.0), 0, 255).astype(np.uint8)
    tex.write(np.ascontiguousarray(data).tobytes(), alignment=1)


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
        write_map(out, lines[..., None].astype(np.float32))
        frame.targets[self.output] = out
