"""Pictures made of many frames: contact sheets (``npr gallery``) and animations
(``npr turntable -o spin.gif|.webp|.mp4``).

A contact sheet shows one mesh in every style (or preset) side by side, each
tile labelled, so a user can pick a look at a glance.  The mesh is loaded once
and restyled per tile; a tile that fails is drawn as a grey tile with its error
instead of stopping the sheet.

Animations are encoded from RGBA frames: GIF with one palette shared by every
frame (no frame-to-frame palette flicker, no dithering shimmer), lossless
animated WebP through Pillow, and H.264 MP4 through imageio-ffmpeg (the
optional ``video`` extra).  Each is written atomically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from .errors import PresetError

# --------------------------------------------------------------------------- contact sheets


@dataclass
class GalleryEntry:
    label: str
    style: str | None = None
    preset: str | None = None


@dataclass
class Tile:
    label: str
    style: str
    preset: str | None
    box: tuple[int, int, int, int]        # x, y, width, height of the image (label below it)
    error: str | None = None
    seconds: float = 0.0
    camera: dict | None = None             # the view: up, azimuth (and whether chosen), distance

    def as_dict(self) -> dict:
        return {"label": self.label, "style": self.style, "preset": self.preset, "box": list(self.box),
                "error": self.error, "seconds": round(self.seconds, 4), "camera": self.camera}


@dataclass
class Sheet:
    image: np.ndarray                      # (H, W, 4) uint8
    tiles: list[Tile]
    mesh: dict
    config: dict = field(default_factory=dict)
    transparent: bool = False

    def metadata(self, file: str | None = None) -> dict:
        from ._version import __version__

        return {"npr_version": __version__, "file": file, "mesh": self.mesh,
                "tiles": [t.as_dict() for t in self.tiles], "options": self.config}


def gallery_entries(styles: Iterable[str] = (), presets: Iterable[str] = (),
                    style_path: tuple = ()) -> list[GalleryEntry]:
    """Tiles for the given styles and presets; every working style when both are empty."""
    from .registry import registry

    styles, presets = list(styles), list(presets)
    reg = registry(style_path)
    if not styles and not presets:
        styles = [n for n in reg.names() if not reg.styles[n].error]
    out = [GalleryEntry(label=s, style=s) for s in styles]
    for p in presets:
        out.append(GalleryEntry(label=Path(p).stem if p.endswith(".toml") else p, preset=p))
    if not out:
        raise PresetError("no styles to show", "npr gallery", "give --styles or --presets")
    return out


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: a fixed-size bitmap font
        return ImageFont.load_default()


def _fit_text(draw, text: str, font, width: int) -> str:
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "…", font=font) > width:
        text = text[:-1]
    return text + "…"


def sheet_layout(n: int, tile: tuple[int, int], columns: int | None = None, label_h: int = 0,
                 pad: int = 8, title_h: int = 0) -> tuple[tuple[int, int], list[tuple[int, int, int, int]]]:
    """(sheet size, image box of each tile) for ``n`` tiles of size ``tile``."""
    w, h = tile
    cols = columns or max(1, math.ceil(math.sqrt(n)))
    cols = min(cols, n)
    rows = math.ceil(n / cols)
    boxes = []
    for i in range(n):
        r, c = divmod(i, cols)
        boxes.append((pad + c * (w + pad), title_h + pad + r * (h + label_h + pad), w, h))
    size = (pad + cols * (w + pad), title_h + pad + rows * (h + label_h + pad))
    return size, boxes


def compose_sheet(tiles: list[tuple[str, np.ndarray | None, str | None]], tile_size: tuple[int, int],
                  columns: int | None = None, title: str | None = None, transparent: bool = False,
                  ) -> tuple[np.ndarray, list[tuple[int, int, int, int]]]:
    """Lay out labelled tiles: (label, RGBA array or None, error or None) -> (RGBA sheet, boxes)."""
    from PIL import Image, ImageDraw

    w, h = tile_size
    fs = max(10, min(24, round(min(w, 320) / 14)))
    font, small = _font(fs), _font(max(9, fs - 3))
    label_h = round(fs * 1.7)
    title_h = round(fs * 2.2) if title else 0
    size, boxes = sheet_layout(len(tiles), tile_size, columns, label_h, pad=max(4, fs // 2), title_h=title_h)
    paper = (255, 255, 255, 0 if transparent else 255)
    sheet = Image.new("RGBA", size, paper)
    draw = ImageDraw.Draw(sheet)
    if title:
        draw.text((boxes[0][0], boxes[0][1] / 2), _fit_text(draw, title, font, size[0] - 2 * boxes[0][0]),
                  fill=(0, 0, 0, 255), font=font, anchor="lm")
    for (label, img, error), (x, y, bw, bh) in zip(tiles, boxes):
        if img is not None:
            sheet.paste(Image.fromarray(np.ascontiguousarray(img), "RGBA"), (x, y))
        else:
            draw.rectangle((x, y, x + bw - 1, y + bh - 1), fill=(224, 224, 224, 255), outline=(160, 0, 0, 255))
            lines, line = [], ""
            for word in ("failed: " + (error or "")).split():
                cand = (line + " " + word).strip()
                if draw.textlength(cand, font=small) > bw - 8 and line:
                    lines.append(line)
                    line = word
                else:
                    line = cand
            lines.append(line)
            for k, text in enumerate(lines[: max(1, bh // (fs + 2))]):
                draw.text((x + 4, y + 4 + k * (fs + 1)), text, fill=(120, 0, 0, 255), font=small)
        color = (150, 0, 0, 255) if error else (0, 0, 0, 255)
        draw.text((x + bw / 2, y + bh + label_h / 2), _fit_text(draw, label, font, bw), fill=color, font=font,
                  anchor="mm")
    return np.asarray(sheet).copy(), boxes


def _filter_sets(sets: dict, style) -> dict:
    out = {k: dict(v) for k, v in sets.items() if k not in ("params", "style")}
    params = {k: v for k, v in (sets.get("params") or {}).items() if k in style.params}
    if params:
        out["params"] = params
    return out


def make_gallery(mesh=None, entries: list[GalleryEntry] | None = None, *, sets: dict | None = None,
                 options: dict | None = None, columns: int | None = None, title: str | None = None,
                 style_path: tuple = (), backend: str | None = None, device: int | None = None,
                 progress: bool = False) -> Sheet:
    """Render ``mesh`` once per entry (mesh loaded once) and compose the labelled sheet."""
    import time

    from tqdm import tqdm

    from .registry import resolve_config
    from .renderer import Renderer

    entries = entries or gallery_entries(style_path=style_path)
    sets = dict(sets or {})
    options = dict(options or {})
    options.setdefault("size", (256, 256))
    # check every tile's settings before rendering anything
    resolved = []
    known: set[str] = set()
    for e in entries:
        st, _, _ = resolve_config(e.style, [e.preset] if e.preset else [], None, None, style_path)
        known |= set(st.params)
        resolved.append((e, st))
    for k in (sets.get("params") or {}):
        if k not in known:
            raise PresetError(f"unknown key 'params.{k}' (no style of the gallery has it)", "--set",
                              "parameters: " + (", ".join(sorted(known)) or "none"))
    first, first_style = resolved[0]
    r = Renderer(mesh, first_style.name, preset=[first.preset] if first.preset else None,
                 set=_filter_sets(sets, first_style), options=options, style_path=style_path,
                 backend=backend, device=device)
    size = tuple(r.config.render["size"])
    transparent = r.transparent
    rendered, meta_tiles = [], []
    for e, st in tqdm(resolved, desc="gallery", unit="tile", disable=not progress):
        t = time.perf_counter()
        cam = None
        try:
            r.restyle(st.name, preset=[e.preset] if e.preset else None, set=_filter_sets(sets, st), options=options)
            fr = r.render_frame()
            img = fr.image
            cam = {k: fr.camera.as_dict()[k] for k in ("up", "front", "azimuth", "elevation", "distance")}
            cam["chosen"] = fr.camera.notes
            if tuple(img.shape[1::-1]) != size:
                raise PresetError(f"tile size {img.shape[1]}x{img.shape[0]} differs from {size[0]}x{size[1]}",
                                  f"tile {e.label!r}", "do not set render.size per preset in a gallery")
            rendered.append((e.label, img, None))
        except Exception as exc:
            from .errors import error_line

            rendered.append((e.label, None, error_line(exc)))
        meta_tiles.append((e, st, time.perf_counter() - t, cam))
    image, boxes = compose_sheet(rendered, size, columns, title, transparent)
    tiles = [Tile(label=e.label, style=st.name, preset=e.preset, box=box, error=err, seconds=sec, camera=cam)
             for (e, st, sec, cam), box, (_, _, err) in zip(meta_tiles, boxes, rendered)]
    m = r.mesh
    return Sheet(image=image, tiles=tiles, mesh={"path": m.source or m.name, "sha256": m.sha256, **m.summary()},
                 config={"options": {k: list(v) if isinstance(v, tuple) else v for k, v in options.items()},
                         "set": sets, "columns": columns}, transparent=transparent)
