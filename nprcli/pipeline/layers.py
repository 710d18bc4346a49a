"""A frame's layers (``--layers``): one antialiased mask per line type and the G-buffer
maps, named and converted from what the GPU read back (docs/datasets.md).

=================  =====================================================================
name               what
=================  =====================================================================
``line-<type>``    (H, W) uint8 coverage of the line type (``contour``, ``ridge``, ...)
``depth``          (H, W) float32 camera-space z in the mesh file's units (0: background)
``normal``         (H, W, 3) float16 unit normal facing the viewer, OpenCV camera axes
                   (x right, y down, z forward: a visible normal has z < 0; 0: background)
``ids``            (H, W, 2) uint16 (int32 past 65535) object and material id, 1-based
                   (0: background)
``ndotv``          (H, W) float16 N.V of the shaded normal (0: background)
=================  =====================================================================

The maps are point-sampled at the output pixels' centres (the same rays as
:func:`nprcli.camera.camera_matrices`), the masks box-filtered from the supersampled
lines like the frame.
"""

from __future__ import annotations

import functools

import numpy as np

from ..lines.types import LINE_TYPES, parse_type_names

__all__ = ["MAP_NAMES", "finish", "line_layer_name", "plan", "parse_type_names"]

#: the G-buffer maps, in the order they are listed
MAP_NAMES = ("depth", "normal", "ids", "ndotv")


def line_layer_name(code: int) -> str:
    return f"line-{LINE_TYPES[code].name}"


@functools.lru_cache(maxsize=4)
def _mean_table(n: int) -> np.ndarray:
    """The mean of ``n`` uint8 values from their sum, rounded as np.round rounds it (half
    to even; an exact half needs an even ``n``, where the division is exact)."""
    return np.round(np.arange(n * 255 + 1) / n).astype(np.uint8)


def _down(mask: np.ndarray, ssaa: int) -> np.ndarray:
    """(h, w, 4) uint8 at the internal size, bottom row first -> (H, W, 4) at the output
    size, top row first."""
    if ssaa > 1:
        # the box filter as integer sums: each block's rows added whole (contiguous
        # runs), then its columns with a pixel's four channels as the lanes of one uint64
        # (16 bits a lane hold a sum of up to 16 x 255: no carry between lanes), the mean
        # from a table -- 3-7x the strided sums of each sample (a 512^2 view at ssaa 2:
        # 7.5 -> 2.1 ms)
        s = ssaa
        h, w = mask.shape[0] // s, mask.shape[1] // s
        rows = np.ascontiguousarray(mask[:h * s, :w * s]).reshape(h, s, w * s * 4)
        acc = np.add(rows[:, 0], rows[:, 1], dtype=np.uint16)
        for i in range(2, s):
            acc += rows[:, i]
        px = acc.view(np.uint64).reshape(h, w, s)
        total = px[:, :, 0] + px[:, :, 1]
        for j in range(2, s):
            total += px[:, :, j]
        mask = np.take(_mean_table(s * s), total.view(np.uint16).reshape(h, w, 4))
    return mask[::-1]


def finish(raw: dict, ssaa: int, scale: float, codes: tuple[int, ...] | None = None) -> dict[str, np.ndarray]:
    """Named layers from :meth:`nprcli.pipeline.PendingFrame.layers`' ``raw``: the line
    masks of ``codes`` (None: every type drawn) and the maps."""
    masks: dict[int, np.ndarray | None] = {}         # None: blank (no segment of the type drawn)
    for key, arr in raw.items():
        if isinstance(key, tuple) and key[0] == "mask":          # split and filtered on the GPU
            code = key[1]
            if codes is None or code in codes:
                m = arr.reshape(arr.shape[:2])
                masks[code] = m if masks.get(code) is None else np.maximum(masks[code], m)
        elif isinstance(key, tuple) and key[0] == "lines":
            down = None
            for k, code in enumerate(key[1]):
                if codes is not None and code not in codes:
                    continue
                if arr is None:
                    masks.setdefault(code, None)
                    continue
                if down is None:
                    down = _down(arr, ssaa)
                m = np.empty(down.shape[:2], np.uint8)
                m[...] = down[..., k]           # the type's channel of the attachment
                masks[code] = m if masks.get(code) is None else np.maximum(masks[code], m)
    out: dict[str, np.ndarray] = {}
    shape = raw["gbuffer.depth"].shape[:2]
    # in the types' order (as asked, else as drawn: by code)
    for code in [c for c in codes if c in masks] if codes is not None else sorted(masks):
        m = masks[code]
        out[line_layer_name(code)] = np.zeros(shape, np.uint8) if m is None else m
    # (the targets are cleared to 0: the background is 0 in every map already)
    cover = None                # where the mesh is, as uint8 0/1
    if raw["gbuffer.normal"].shape[-1] == 3:
        # converted on the GPU (styles/_passes/maps.glsl): top row first, OpenCV axes
        h, w = raw["gbuffer.depth"].shape[:2]
        depth = raw["gbuffer.depth"].reshape(h, w)
        out["normal"] = raw["gbuffer.normal"]
        ndotv = raw["gbuffer.ndotv"].reshape(h, w)
        ids = raw.get("gbuffer.ids")
    else:
        # as GL stores them (bottom row first, every channel), converted here: GL -> OpenCV
        # axes, y and z negated, as sign bits (float16 arithmetic is slow in numpy), and
        # kept 0 on the background (copied as uint16 a channel at a time: numpy copies
        # float16, and 3 of 4 channels at once, several times slower)
        depth = raw["gbuffer.depth"][::-1, :, 0]
        h, w = depth.shape
        src = raw["gbuffer.normal"].view(np.uint16)[::-1]
        n = np.empty(src.shape[:2] + (3,), np.uint16)
        cover = (depth > 0.0).view(np.uint8)
        sign = np.left_shift(cover, 15, dtype=np.uint16)
        n[..., 0] = src[..., 0]
        np.bitwise_xor(src[..., 1], sign, out=n[..., 1])
        np.bitwise_xor(src[..., 2], sign, out=n[..., 2])
        out["normal"] = n.view(np.float16)
        # N.V: its own target, or gbuffer.light's z where the frame drew that
        nv = raw["gbuffer.ndotv"][..., 0] if "gbuffer.ndotv" in raw else raw["gbuffer.light"][..., 2]
        ndotv = np.ascontiguousarray(nv.view(np.uint16)[::-1]).view(np.float16)
        ids = raw["gbuffer.ids"][::-1, :, :2] if "gbuffer.ids" in raw else None
    out["depth"] = np.multiply(depth, np.float32(scale), dtype=np.float32)
    if ids is not None:
        top = float(ids.max(initial=0.0))
        out["ids"] = ids.astype(np.uint16 if top < 65536 else np.int32)     # exact integers in float32
    else:                       # a mesh of one object and one material: 1 on it, 0 off it
        # (both channels at once: the coverage times 0x00010001 is the pair (1, 1) in
        # either byte order)
        cover = (depth > 0.0).view(np.uint8) if cover is None else cover
        out["ids"] = np.multiply(cover, np.uint32(0x00010001), dtype=np.uint32).view(np.uint16).reshape(h, w, 2)
    out["ndotv"] = ndotv
    return out


def plan(drawn: tuple[int, ...], asked: tuple[int, ...] | None, style: str) -> tuple[tuple[int, ...], list[str]]:
    """(the line types whose layers are written, notes): ``drawn`` the types the style's
    passes draw, ``asked`` those ``output.line_layers`` names (None: all it draws)."""
    notes = []
    if asked is None:
        codes = drawn
        if not drawn:
            notes.append(f"style {style!r} draws no lines: only the G-buffer maps are written (line layers "
                         f"come from a lines pass, e.g. styles lines and suggestive)")
    else:
        codes = tuple(c for c in asked if c in drawn)
        missing = [LINE_TYPES[c].name for c in asked if c not in drawn]
        if missing:
            notes.append(f"style {style!r} does not draw {', '.join(missing)}: no layer for "
                         f"{'them' if len(missing) > 1 else 'it'} (turn its source on, or use a lines style)")
    return codes, notes
