"""Writers: atomic image files, metadata sidecars, sequence manifests.

Every write goes to a temporary file in the destination folder and is renamed
into place, so an interrupted run never leaves a truncated image.  PNG encoding
runs on a thread pool (Pillow releases the GIL while compressing), so encoding
overlaps the rendering of the next frame.
"""

from __future__ import annotations

import functools
import json
import os
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .errors import OutputError
from .fileio import Chunks, atomic_path, atomic_write_bytes

IMAGE_FORMATS = {".png": "PNG", ".webp": "WEBP", ".jpg": "JPEG", ".jpeg": "JPEG", ".tif": "TIFF",
                 ".tiff": "TIFF", ".bmp": "BMP"}


def to_pil(rgba: np.ndarray, grayscale: str = "auto", transparent: bool = False):
    """RGBA array -> PIL image in the smallest exact mode (L, LA, RGB, RGBA)."""
    from PIL import Image

    opaque = not transparent and bool(rgba[..., 3].min() == 255)
    gray = False
    if grayscale == "always":
        gray = True
    elif grayscale == "auto":
        r, g, b = rgba[..., 0], rgba[..., 1], rgba[..., 2]
        gray = bool(np.array_equal(r, g) and np.array_equal(g, b))
    if gray:
        if grayscale == "always":
            lum = (rgba[..., :3].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32))
            lum = np.clip(np.round(lum), 0, 255).astype(np.uint8)
        else:
            lum = np.ascontiguousarray(rgba[..., 0])
        if opaque:
            return Image.fromarray(lum, "L")
        return Image.fromarray(np.dstack([lum, rgba[..., 3]]), "LA")
    if opaque:
        return Image.fromarray(np.ascontiguousarray(rgba[..., :3]), "RGB")
    return Image.fromarray(rgba, "RGBA")


def encode_image(img, path: Path, compress_level: int = 6) -> bytes:
    import io

    fmt = IMAGE_FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise OutputError(f"unsupported image format {path.suffix!r}", str(path),
                          f"use one of {', '.join(sorted(IMAGE_FORMATS))}")
    buf = io.BytesIO()
    if fmt == "PNG":
        img.save(buf, "PNG", compress_level=compress_level)
    elif fmt == "JPEG":
        if img.mode in ("LA", "RGBA"):
            img = img.convert("RGB" if img.mode == "RGBA" else "L")
        img.save(buf, "JPEG", quality=95)
    elif fmt == "WEBP":
        img.save(buf, "WEBP", lossless=True, method=4)
    else:
        if fmt == "BMP" and img.mode == "LA":     # BMP has no grey + alpha: RGBA keeps both
            img = img.convert("RGBA")
        img.save(buf, fmt)
    return buf.getvalue()


def image_bytes(rgba: np.ndarray, path: Path, *, compress_level: int = 6, grayscale: str = "auto",
                transparent: bool = False) -> bytes:
    """The encoded file of an (H, W, 4) uint8 image, in the format ``path``'s suffix names."""
    return encode_image(to_pil(rgba, grayscale, transparent), Path(path), compress_level)


def write_image(rgba: np.ndarray, path: Path, *, compress_level: int = 6, grayscale: str = "auto",
                transparent: bool = False) -> Path:
    path = Path(path)
    atomic_write_bytes(path, image_bytes(rgba, path, compress_level=compress_level, grayscale=grayscale,
                                         transparent=transparent))
    return path


def json_bytes(data: dict) -> bytes:
    """``data`` as the JSON npr writes (indented, sorted keys, numpy values as numbers)."""
    return (json.dumps(data, indent=2, sort_keys=True, default=_json_default) + "\n").encode()


def write_json(path: Path, data: dict) -> None:
    atomic_write_bytes(Path(path), json_bytes(data))


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (set, tuple)):
        return list(o)
    if isinstance(o, Path):
        return str(o)
    return str(o)


def sidecar_path(image: Path) -> Path:
    return image.with_name(image.name + ".json")


def layer_path(image: Path, name: str, array: np.ndarray) -> Path:
    """Where layer ``name`` of the frame ``image`` goes: ``<stem>.<name>.png`` for a mask
    (2-D uint8), ``<stem>.<name>.npy`` for a map (``frame_0001.line-contour.png``,
    ``frame_0001.depth.npy``)."""
    image = Path(image)
    mask = array.ndim == 2 and array.dtype == np.uint8
    return image.with_name(f"{image.stem}.{name}{'.png' if mask else '.npy'}")


@functools.lru_cache(maxsize=8)
def _blank_png(h: int, w: int, compress_level: int) -> bytes:
    return _grey_png(np.zeros((h, w), np.uint8), compress_level)


def grey_png(array: np.ndarray, compress_level: int = 1) -> bytes:
    """An 8-bit grey PNG of ``array`` (H, W) uint8, unfiltered: a line mask is mostly
    zeros, which zlib packs as well without PNG's row filters, at a quarter of Pillow's
    time (its adaptive filtering is most of it), and with zlib's run-length strategy
    (matches one byte back only): a mask is runs of zeros and of a few coverage values,
    which that packs smaller than the default strategy does even at level 9, and faster
    (the mean of 55 masks at 512^2: 2,745 B in 0.27 CPU ms, against 4,213 B in 0.30 ms
    at level 1 and 2,969 B in 6.5 ms at 9).  A mask with no ink (a line type the view
    does not show: most of a frame's) is the same file every time, made once."""
    if not array.any():
        return _blank_png(*array.shape, int(compress_level))
    return _grey_png(array, compress_level)


#: runs of at least this many blank rows are not compressed but stitched in, made once
ZERO_RUN_ROWS = 8


@functools.lru_cache(maxsize=64)
def _zeros_deflated(nbytes: int, level: int) -> bytes:
    """``nbytes`` zero bytes as raw deflate blocks (zlib's run-length strategy) ending on a
    byte boundary (a sync flush), to be stitched between other such blocks."""
    import zlib

    c = zlib.compressobj(level, zlib.DEFLATED, -15, 8, zlib.Z_RLE)
    return c.compress(bytes(nbytes)) + c.flush(zlib.Z_SYNC_FLUSH)


def _deflate_rows(rows: np.ndarray, level: int) -> bytes:
    """The zlib stream of ``rows`` ((H, W + 1) uint8, C order), the same bytes once
    inflated as ``zlib.compress(rows)`` gives: the rows with ink compressed (run-length
    strategy, :func:`grey_png`), and each run of ``ZERO_RUN_ROWS`` blank rows or more
    stitched in from made-once blocks of zeros (zlib spends about a nanosecond a byte
    even on zeros, and a mask's ink is on a third of its rows).  Every part ends on a
    byte boundary, so the parts follow one another as deflate blocks; the Adler-32 of a
    zero run is computed, not scanned."""
    import struct
    import zlib

    h, row = rows.shape
    blank = ~rows.any(axis=1)
    edges = np.flatnonzero(np.diff(np.concatenate(([False], blank, [False])).view(np.int8)))
    starts, stops = edges[0::2], edges[1::2]               # the runs of blank rows
    long = stops - starts >= ZERO_RUN_ROWS
    parts, adler, pos = [b"\x78\x01"], 1, 0
    for start, stop in zip([*starts[long].tolist(), h], [*stops[long].tolist(), h]):
        if start > pos:
            seg = rows[pos:start]
            c = zlib.compressobj(level, zlib.DEFLATED, -15, 8, zlib.Z_RLE)
            parts += (c.compress(seg), c.flush(zlib.Z_SYNC_FLUSH))
            adler = zlib.adler32(seg, adler)
        n, bit = stop - start, 0
        while n >> bit:                                     # the run as blocks of 2^k rows
            if (n >> bit) & 1:
                parts.append(_zeros_deflated(row << bit, level))
            bit += 1
        a, b = adler & 0xFFFF, adler >> 16                  # zeros leave a; b grows by a a byte
        adler = ((b + (stop - start) * row * a) % 65521) << 16 | a
        pos = stop
    parts.append(zlib.compressobj(level, zlib.DEFLATED, -15).flush())      # the final (empty) block
    parts.append(struct.pack(">I", adler))
    return b"".join(parts)


def _grey_png(array: np.ndarray, compress_level: int) -> bytes:
    import struct
    import zlib

    h, w = array.shape
    rows = np.zeros((h, w + 1), np.uint8)       # filter byte 0 ("none") before each row
    rows[:, 1:] = array

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", _deflate_rows(rows, max(0, min(9, int(compress_level)))))
            + chunk(b"IEND", b""))


@functools.lru_cache(maxsize=32)
def _npy_header(descr: str, shape: tuple[int, ...]) -> bytes:
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": shape})
    return buf.getvalue()


def layer_bytes(array: np.ndarray, compress_level: int = 1) -> bytes | Chunks:
    """A layer's file: an 8-bit grey PNG for a mask, an ``.npy`` for a map -- what
    np.save writes, as :class:`~nprcli.fileio.Chunks`: its header (the same for every
    frame of a size, made once) and the array's memory, not copied."""
    if array.ndim == 2 and array.dtype == np.uint8:
        return grey_png(array, compress_level)
    array = np.ascontiguousarray(array)
    header = _npy_header(np.lib.format.dtype_to_descr(array.dtype), array.shape)
    return Chunks((header, memoryview(array).cast("B")))


def layer_files(image: Path, layers: dict | None, compress_level: int = 1) -> tuple[list, dict]:
    """([(path, bytes or Chunks)], {name: file name}) of a frame's layers, to write with
    the frame (:func:`nprcli.fileio.write_together` takes both) and list in its sidecar."""
    files, names = [], {}
    for name, arr in (layers or {}).items():
        p = layer_path(image, name, arr)
        files.append((p, layer_bytes(arr, compress_level)))
        names[name] = p.name
    return files, names


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover
        return max(1, os.cpu_count() or 1)


class AsyncWriter:
    """Encodes and writes images on worker threads; ``wait()`` re-raises failures."""

    def __init__(self, threads: int | None = None) -> None:
        n = threads or usable_cores()      # zlib releases the GIL: encoding scales with threads
        self.pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="npr-write")
        self.futures: list[Future] = []
        self.encode_seconds = 0.0
        self._lock = threading.Lock()
        # bound the queue so a fast GPU cannot pile up frames in memory
        self._slots = threading.BoundedSemaphore(2 * n + 2)

    def submit(self, rgba: np.ndarray, path: Path, after=None, **kw) -> Future:
        self._slots.acquire()

        def job():
            try:
                t = time.perf_counter()
                write_image(rgba, path, **kw)
                with self._lock:
                    self.encode_seconds += time.perf_counter() - t
                if after is not None:
                    after()
                return path
            finally:
                self._slots.release()

        fut = self.pool.submit(job)
        self.futures.append(fut)
        return fut

    def submit_layers(self, layers: dict, image: Path, compress_level: int = 1) -> Future:
        """Encode and write a frame's layers (:func:`layer_files`) beside ``image``."""
        from .fileio import write_together

        self._slots.acquire()

        def job():
            try:
                t = time.perf_counter()
                write_together(layer_files(image, layers, compress_level)[0])
                with self._lock:
                    self.encode_seconds += time.perf_counter() - t
                return image
            finally:
                self._slots.release()

        fut = self.pool.submit(job)
        self.futures.append(fut)
        return fut

    def wait(self) -> list[Path]:
        out = [f.result() for f in self.futures]
        self.futures.clear()
        return out

    def close(self) -> None:
        try:
            self.wait()
        finally:
            self.pool.shutdown(wait=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if exc[0] is not None:
            for f in self.futures:
                f.cancel()
            self.pool.shutdown(wait=True, cancel_futures=True)
        else:
            self.close()


# --------------------------------------------------------------------------- animations

ANIMATION_FORMATS = (".gif", ".webp", ".mp4")


def _flatten(rgba: np.ndarray, background=(255, 255, 255)) -> np.ndarray:
    """RGBA -> RGB over ``background``."""
    if rgba[..., 3].min() == 255:
        return np.ascontiguousarray(rgba[..., :3])
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    bg = np.asarray(background, np.float32)
    return np.clip(rgba[..., :3] * a + bg * (1.0 - a) + 0.5, 0, 255).astype(np.uint8)


def encode_gif(frames: list[np.ndarray], fps: float, transparent: bool = False) -> bytes:
    """An endless-loop GIF with one shared adaptive palette and no dithering."""
    import io

    from PIL import Image

    h, w = frames[0].shape[:2]
    step = max(1, len(frames) // 12)
    sample = frames[::step][:12]
    montage = Image.new("RGB", (w, h * len(sample)))
    for k, f in enumerate(sample):
        montage.paste(Image.fromarray(_flatten(f)), (0, k * h))
    pal = montage.quantize(colors=255 if transparent else 256, method=Image.Quantize.MEDIANCUT,
                           dither=Image.Dither.NONE)
    out = []
    for f in frames:
        im = Image.fromarray(_flatten(f)).quantize(palette=pal, dither=Image.Dither.NONE)
        if transparent:
            idx = np.asarray(im).copy()
            idx[f[..., 3] < 128] = 255
            im = Image.fromarray(idx, "P")
            im.putpalette(pal.getpalette()[: 255 * 3] + [255, 255, 255])
        out.append(im)
    buf = io.BytesIO()
    kw = {"transparency": 255, "disposal": 2} if transparent else {}
    out[0].save(buf, "GIF", save_all=True, append_images=out[1:], duration=max(20, round(1000.0 / fps)),
                loop=0, optimize=False, **kw)
    return buf.getvalue()


def encode_webp(frames: list[np.ndarray], fps: float, transparent: bool = False) -> bytes:
    """A lossless animated WebP (exact pixels), endless loop."""
    import io

    from PIL import Image

    ims = [Image.fromarray(np.ascontiguousarray(f), "RGBA") if transparent else Image.fromarray(_flatten(f))
           for f in frames]
    buf = io.BytesIO()
    ims[0].save(buf, "WEBP", save_all=True, append_images=ims[1:], duration=max(1, round(1000.0 / fps)),
                loop=0, lossless=True, quality=50, method=1)
    return buf.getvalue()


def write_mp4(frames: list[np.ndarray], path: Path, fps: float, crf: int = 18) -> None:
    """H.264 (yuv420p, plays everywhere); odd sizes are padded by one edge pixel."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise OutputError("MP4 output needs imageio-ffmpeg", str(path),
                          "pip install 'npr-render[video]' (imageio-ffmpeg), or write .gif/.webp") from None
    path = Path(path)
    h, w = frames[0].shape[:2]
    ph, pw = h + (h % 2), w + (w % 2)
    with atomic_path(path) as tmp:
        gen = imageio_ffmpeg.write_frames(tmp, (pw, ph), fps=fps, codec="libx264", quality=None,
                                          macro_block_size=1, pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
                                          output_params=["-crf", str(crf), "-movflags", "+faststart", "-f", "mp4"],
                                          ffmpeg_log_level="error")
        gen.send(None)
        for f in frames:
            rgb = _flatten(f)
            if (ph, pw) != (h, w):
                rgb = np.pad(rgb, ((0, ph - h), (0, pw - w), (0, 0)), mode="edge")
            gen.send(np.ascontiguousarray(rgb))
        gen.close()


def write_animation(frames: list[np.ndarray], path: str | os.PathLike, fps: float = 24.0,
                    transparent: bool = False) -> Path:
    """Write RGBA frames as an animated .gif, .webp or .mp4 (chosen by the suffix)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if not frames:
        raise OutputError("no frames to write", str(path), "render at least one frame")
    if not (0 < fps <= 1000):
        raise OutputError(f"--fps {fps} is out of range", str(path), "use 1..1000")
    if suffix == ".gif":
        atomic_write_bytes(path, encode_gif(frames, fps, transparent))
    elif suffix == ".webp":
        atomic_write_bytes(path, encode_webp(frames, fps, transparent))
    elif suffix == ".mp4":
        write_mp4(frames, path, fps)
    else:
        raise OutputError(f"unsupported animation format {suffix or '(none)'!r}", str(path),
                          f"use one of {', '.join(ANIMATION_FORMATS)}")
    return path
