"""Frame strips: a cell's frames side by side, small, in one lossless WebP.

The page shows one frame of the strip and moves along it as the pointer crosses the
cell (a scrubbable turntable for the price of one image request). A strip is named by a
hash of its frames' paths, sizes and modification times and of the thumbnail size (and
by one frame's size, so the page need not open it), so an unchanged cell keeps its strip
from one page to the next and a changed one gets a new name (no stale image from a
browser's cache).
"""

from __future__ import annotations

import hashlib
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ..fileio import atomic_write_bytes
from .collect import Cell

STRIP_VERSION = "1"
PREFIX = "strip-"


def _state(path: Path) -> str:
    try:
        st = os.stat(path)
        return f"{path}:{st.st_size}:{st.st_mtime_ns}"
    except OSError:
        return f"{path}:-"


def strip_key(cell: Cell, size: int) -> str:
    """What names a cell's strip: its frames as they are on disk, and the thumbnail size."""
    h = hashlib.sha256(f"{STRIP_VERSION}:{size}".encode())
    for f in cell.frames:
        h.update(("\0" + (_state(f.path) if f.ok else "failed")).encode())
    return h.hexdigest()[:16]


def strip_file(key: str, frame_size: tuple[int, int]) -> str:
    """``strip-KEY-WxH.webp``: the name says one frame's size, so a page reuses a strip
    without opening it."""
    return f"{PREFIX}{key}-{frame_size[0]}x{frame_size[1]}.webp"


def _existing(folder: Path) -> dict[str, tuple[str, int, int]]:
    """key -> (file name, frame width, height) of the strips in ``folder``."""
    out = {}
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return out
    for e in entries:
        n = e.name
        if not (n.startswith(PREFIX) and n.endswith(".webp")):
            continue
        key, _, dims = n[len(PREFIX):-5].partition("-")
        w, _, h = dims.partition("x")
        if w.isdigit() and h.isdigit():
            out[key] = (n, int(w), int(h))
    return out


def thumb_size(frame_size: tuple[int, int], size: int) -> tuple[int, int]:
    """A frame's thumbnail size: its longer side ``size`` (never enlarged)."""
    w, h = frame_size
    s = min(1.0, size / max(w, h))
    return max(1, round(w * s)), max(1, round(h * s))


def _placeholder(w: int, h: int):
    """A failed frame: light grey with a red cross."""
    from PIL import Image, ImageDraw

    im = Image.new("RGBA", (w, h), (232, 232, 232, 255))
    d = ImageDraw.Draw(im)
    lw = max(1, round(min(w, h) / 40))
    d.line((w * 0.3, h * 0.3, w * 0.7, h * 0.7), fill=(176, 32, 32, 255), width=lw)
    d.line((w * 0.7, h * 0.3, w * 0.3, h * 0.7), fill=(176, 32, 32, 255), width=lw)
    return im


def make_strip(cell: Cell, size: int) -> tuple[bytes, tuple[int, int]] | None:
    """The strip's WebP bytes and one frame's size, or None when no frame is readable."""
    from PIL import Image

    tiles: list = []
    tw = th = None
    for f in cell.frames:
        im = None
        if f.ok:
            try:
                with Image.open(f.path) as src:
                    src.draft("RGB", (size, size))       # JPEG frames decode small
                    im = src.convert("RGBA")
            except (OSError, ValueError, Image.DecompressionBombError):
                im = None
        if im is not None and tw is None:
            tw, th = thumb_size(im.size, size)
        tiles.append(im)
    if tw is None:
        return None
    strip = Image.new("RGBA", (tw * len(tiles), th), (0, 0, 0, 0))
    for k, im in enumerate(tiles):
        if im is None:
            im = _placeholder(tw, th)
        elif im.size != (tw, th):
            im = im.resize((tw, th), Image.Resampling.LANCZOS, reducing_gap=3.0)
        strip.paste(im, (k * tw, 0))
    if np.asarray(strip.getchannel("A")).min() == 255:
        strip = strip.convert("RGB")
    import io

    buf = io.BytesIO()
    strip.save(buf, "WEBP", lossless=True, method=2)
    return buf.getvalue(), (tw, th)


def write_strips(cells: list[Cell], folder: Path, size: int, threads: int | None = None) -> list[dict | None]:
    """Each cell's strip in ``folder`` (made only where its key is new): per cell
    ``{"name", "width", "height"}`` (one frame's size) or None; strips of earlier pages
    that no cell names any more are removed."""
    from ..output import usable_cores

    folder.mkdir(parents=True, exist_ok=True)
    have = _existing(folder)
    keys = [strip_key(c, size) for c in cells]

    def one(args):
        cell, key = args
        if key in have:
            name, w, h = have[key]
            return {"name": name, "width": w, "height": h}
        made = make_strip(cell, size)
        if made is None:
            return None
        data, (w, h) = made
        name = strip_file(key, (w, h))
        atomic_write_bytes(folder / name, data)
        return {"name": name, "width": w, "height": h}

    with ThreadPoolExecutor(max_workers=threads or usable_cores()) as ex:
        out = list(ex.map(one, zip(cells, keys)))
    keep = {o["name"] for o in out if o}
    for entry in os.scandir(folder):
        if entry.name.startswith(PREFIX) and entry.name.endswith(".webp") and entry.name not in keep:
            try:
                os.unlink(entry.path)
            except OSError:
                pass
    return out
