"""``npr diff OLD NEW``: two outputs compared frame by frame.

A side is a folder (every image under it, by its path inside the folder) or a batch
report (the frames it lists, failed ones included). Frames are paired by that path.
For each pair, both images are put over white (transparent pixels then compare as what
a viewer sees) and a pixel's difference is the largest of its colour channels'
differences and its alpha difference, from 0 to 1. A frame is measured by

- ``mean``: the mean of that difference over the frame;
- ``over``: the fraction of pixels whose difference exceeds the pixel threshold;
- ``max``: the largest difference;
- ``ssim``: the structural similarity of the two frames' luminance (``ssim.py``).

A frame *fails* when ``over`` exceeds the threshold (or ``ssim`` is below a minimum
that was asked for), when the two frames differ in size, when one cannot be read or
failed in its batch, and when it is missing from NEW; a frame only in NEW is listed as
new (a failure with ``fail_on_new``). Every frame that differs gets a heat map; the
report folder gets ``index.html`` (old / new / difference side by side, failures
first), ``diff.json`` and copies of the frames it shows, so it can be kept on its own
(a CI artifact).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import NprError
from ..fileio import atomic_write_bytes, atomic_write_text, check_writable
from ..output import IMAGE_FORMATS, json_bytes
from .collect import GALLERY_DIR, PAGE_NAME, read_report, report_root
from .page import now_text, render_template, url
from .ssim import ssim

FRAMES_DIR = "frames"
REPORT_JSON = "diff.json"
FAILING = ("over", "size", "unreadable", "missing", "failed")


@dataclass
class Side:
    """One side of a comparison: frame name -> (path or None, error or None)."""

    label: str                 # as given
    root: Path
    frames: dict[str, tuple[Path | None, str | None]]
    kind: str                  # "folder" | "report"


@dataclass
class FrameDiff:
    name: str
    status: str                # same | within | over | size | unreadable | missing | failed | new
    old: Path | None = None
    new: Path | None = None
    old_size: tuple[int, int] | None = None
    new_size: tuple[int, int] | None = None
    mean: float | None = None
    over: float | None = None
    max: float | None = None
    ssim: float | None = None
    box: tuple[int, int, int, int] | None = None     # x0, y0, x1, y1 of the pixels over the pixel threshold
    message: str | None = None

    @property
    def failing(self) -> bool:
        return self.status in FAILING

    def as_dict(self) -> dict:
        d = {"name": self.name, "status": self.status, "old": str(self.old) if self.old else None,
             "new": str(self.new) if self.new else None,
             "old_size": list(self.old_size) if self.old_size else None,
             "new_size": list(self.new_size) if self.new_size else None, "message": self.message}
        for k in ("mean", "over", "max", "ssim"):
            v = getattr(self, k)
            d[k] = None if v is None else round(float(v), 6)
        d["box"] = list(self.box) if self.box else None
        return d


@dataclass
class DiffResult:
    old: Side
    new: Side
    frames: list[FrameDiff]
    threshold: float
    pixel_threshold: float
    min_ssim: float | None
    fail_on_new: bool

    def count(self, status: str) -> int:
        return sum(1 for f in self.frames if f.status == status)

    @property
    def failing(self) -> list[FrameDiff]:
        return [f for f in self.frames if f.failing or (self.fail_on_new and f.status == "new")]

    @property
    def ok(self) -> bool:
        return not self.failing


# --------------------------------------------------------------------------- reading a side

def _is_image(name: str) -> bool:
    return Path(name).suffix.lower() in IMAGE_FORMATS


def read_side(path: str | os.PathLike, exclude: tuple[Path, ...] = ()) -> Side:
    """A folder's images (hidden files and folders, temporary ``.part`` files, the gallery
    page's images and ``exclude`` left out) or a batch report's frames."""
    p = Path(path)
    if not p.exists():
        raise NprError("not found", str(p), "give an output folder or a batch-report.json")
    if p.is_file():
        if p.suffix.lower() != ".json":
            raise NprError("not a folder or a batch report", str(p), "give an output folder or a batch-report.json")
        data = read_report(p)
        root = report_root(data, p)
        frames: dict[str, tuple[Path | None, str | None]] = {}
        for e in data["results"]:
            if not isinstance(e, dict) or not isinstance(e.get("output"), str):
                raise NprError("a result without an output", str(p), "give a batch-report.json written by npr batch")
            name = Path(e["output"]).as_posix()
            st = e.get("status")
            if st in ("rendered", "skipped"):
                frames[name] = (root / name, None)
            else:
                frames[name] = (None, f"{st} in the batch" + (f": {e['error']}" if e.get("error") else ""))
        return Side(str(path), root, frames, "report")
    root = p.resolve()
    skip = {(root / GALLERY_DIR).resolve(), *(Path(x).resolve() for x in exclude)}
    frames = {}
    for folder, dirs, files in os.walk(root):
        here = Path(folder)
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and (here / d).resolve() not in skip)
        for f in sorted(files):
            if f.startswith(".") or not _is_image(f):
                continue
            full = here / f
            frames[full.relative_to(root).as_posix()] = (full, None)
    return Side(str(path), root, frames, "folder")


# --------------------------------------------------------------------------- comparing

def load_rgba(path: Path) -> np.ndarray:
    """An image file as (H, W, 4) uint8 (``NprError`` naming the file when it cannot be read)."""
    from PIL import Image

    try:
        with Image.open(path) as im:
            im.load()
            return np.asarray(im.convert("RGBA"))
    except (OSError, ValueError, Image.DecompressionBombError) as exc:
        raise NprError(f"cannot read the image ({exc})", str(path)) from None


def _over_white(rgba: np.ndarray) -> np.ndarray:
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    return rgba[..., :3].astype(np.float32) * a + 255.0 * (1.0 - a)


def _luma(rgb: np.ndarray) -> np.ndarray:
    return rgb @ np.array([0.299, 0.587, 0.114], np.float32)


def difference(old: np.ndarray, new: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-pixel difference in 0..1 (largest channel over white, or alpha), and the two
    images over white (float RGB)."""
    a, b = _over_white(old), _over_white(new)
    d = np.abs(a - b).max(axis=2)
    d = np.maximum(d, np.abs(old[..., 3].astype(np.float32) - new[..., 3].astype(np.float32)))
    return d / 255.0, a, b


# a sequential colour map for the heat map: pale yellow -> orange -> red -> dark magenta
_STOPS = np.array([[255, 236, 150], [250, 160, 60], [225, 60, 40], [150, 10, 80]], np.float32)


def _colormap(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0) * (len(_STOPS) - 1)
    i = np.minimum(t.astype(np.int32), len(_STOPS) - 2)
    f = (t - i)[..., None]
    return _STOPS[i] * (1 - f) + _STOPS[i + 1] * f


def heat_map(d: np.ndarray, new_rgb: np.ndarray, pixel_threshold: float,
             box: tuple[int, int, int, int] | None) -> np.ndarray:
    """The difference drawn over a faded grey copy of the new frame: differing pixels in
    colour (pale below the pixel threshold, strong above, darker the larger), the box
    around the pixels over the threshold outlined in blue; where none is over it, a paler
    box around those that differ at all, so a change of a few faint pixels is found too.
    (H, W, 3) uint8."""
    h, w = d.shape
    grey = _luma(new_rgb)
    base = 255.0 - (255.0 - grey) * 0.22
    out = np.repeat(base[..., None], 3, axis=2)
    diff = d > 0
    if diff.any():
        col = _colormap(np.sqrt(d))
        strong = d > pixel_threshold
        alpha = np.where(strong, 1.0, 0.45)[..., None] * diff[..., None]
        out = out * (1 - alpha) + col * alpha
    out = np.clip(out + 0.5, 0, 255).astype(np.uint8)
    blue = np.array([40, 100, 230], np.uint8)
    if box is None and diff.any():
        ys, xs = np.nonzero(diff)
        box = (int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max()))
        blue = np.array([150, 185, 245], np.uint8)
    if box is not None:
        lw = max(1, round(min(w, h) / 200))
        pad = 2 * lw + 1
        x0, y0 = max(0, box[0] - pad), max(0, box[1] - pad)
        x1, y1 = min(w - 1, box[2] + pad), min(h - 1, box[3] + pad)
        out[y0:y0 + lw, x0:x1 + 1] = blue
        out[max(y0, y1 - lw + 1):y1 + 1, x0:x1 + 1] = blue
        out[y0:y1 + 1, x0:x0 + lw] = blue
        out[y0:y1 + 1, max(x0, x1 - lw + 1):x1 + 1] = blue
    return out


def _same_bytes(old: Path, new: Path) -> tuple[int, int] | None:
    """The frame's size when the two files are byte for byte the same (then nothing is
    decoded: a batch of unchanged frames compares at the speed of reading it), else None."""
    from PIL import Image

    try:
        if os.path.getsize(old) != os.path.getsize(new) or old.read_bytes() != new.read_bytes():
            return None
        with Image.open(old) as im:
            return im.size
    except (OSError, ValueError, Image.DecompressionBombError):
        return None


def compare_frames(name: str, old: Path, new: Path, pixel_threshold: float, threshold: float,
                   min_ssim: float | None) -> FrameDiff:
    fd = FrameDiff(name, "same", old=old, new=new)
    size = _same_bytes(old, new)
    if size is not None:
        fd.old_size = fd.new_size = size
        fd.mean = fd.over = fd.max = 0.0
        fd.ssim = 1.0
        return fd
    try:
        a = load_rgba(old)
    except NprError as exc:
        fd.status, fd.message = "unreadable", f"old frame: {exc.what}"
        return fd
    try:
        b = load_rgba(new)
    except NprError as exc:
        fd.status, fd.message = "unreadable", f"new frame: {exc.what}"
        return fd
    fd.old_size, fd.new_size = a.shape[1::-1], b.shape[1::-1]
    if a.shape != b.shape:
        fd.status = "size"
        fd.message = (f"the frames differ in size: old {a.shape[1]}x{a.shape[0]}, new {b.shape[1]}x{b.shape[0]} "
                      "(not compared pixel by pixel)")
        return fd
    if np.array_equal(a, b):                 # the same pixels in other bytes (another encoder, level)
        fd.mean = fd.over = fd.max = 0.0
        fd.ssim = 1.0
        return fd
    d, a_rgb, b_rgb = difference(a, b)
    fd.mean, fd.max = float(d.mean()), float(d.max())
    strong = d > pixel_threshold
    fd.over = float(strong.mean())
    if fd.max == 0.0:
        fd.ssim = 1.0
        return fd
    fd.ssim = ssim(_luma(a_rgb), _luma(b_rgb))
    if strong.any():
        ys, xs = np.nonzero(strong)
        fd.box = (int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max()))
    bad = fd.over > threshold or (min_ssim is not None and fd.ssim < min_ssim)
    fd.status = "over" if bad else "within"
    return fd


def frame_heat_map(f: FrameDiff, pixel_threshold: float) -> np.ndarray | None:
    """The heat map of a compared frame that differs (its two images read again: a
    report draws only the frames it shows, so a large batch never holds them all)."""
    if f.status not in ("within", "over") or f.old is None or f.new is None:
        return None
    a, b = load_rgba(f.old), load_rgba(f.new)
    if a.shape != b.shape:
        return None
    d, _, b_rgb = difference(a, b)
    return heat_map(d, b_rgb, pixel_threshold, f.box)


def compare(old: Side, new: Side, *, threshold: float = 0.001, pixel_threshold: float = 0.1,
            min_ssim: float | None = None, fail_on_new: bool = False, threads: int | None = None) -> DiffResult:
    """Every frame of ``old`` and ``new``, paired by name and measured."""
    from ..output import usable_cores

    names = sorted(set(old.frames) | set(new.frames))
    if not names:
        raise NprError("no frames on either side", f"{old.label} and {new.label}",
                       "give output folders holding images, or batch reports")

    def one(name: str) -> FrameDiff:
        o, n = old.frames.get(name), new.frames.get(name)
        if n is None:
            return FrameDiff(name, "missing", old=o[0], message="only in OLD")
        if o is None:
            if n[0] is None:
                return FrameDiff(name, "failed", message=f"in NEW only, and {n[1]}")
            return FrameDiff(name, "new", new=n[0], message="in NEW only")
        if n[0] is None or o[0] is None:
            which, why = ("new", n[1]) if n[0] is None else ("old", o[1])
            return FrameDiff(name, "failed", old=o[0], new=n[0], message=f"{which} frame {why}")
        return compare_frames(name, o[0], n[0], pixel_threshold, threshold, min_ssim)

    with ThreadPoolExecutor(max_workers=threads or usable_cores()) as ex:
        frames = list(ex.map(one, names))
    return DiffResult(old, new, frames, threshold, pixel_threshold, min_ssim, fail_on_new)


# --------------------------------------------------------------------------- the report

_ORDER = {"over": 0, "size": 1, "unreadable": 2, "failed": 3, "missing": 4, "new": 5, "within": 6, "same": 7}


def _sorted(frames: list[FrameDiff]) -> list[FrameDiff]:
    return sorted(frames, key=lambda f: (_ORDER[f.status], -(f.over or 0.0), -(f.mean or 0.0), f.name))


def write_report(result: DiffResult, out_dir: str | os.PathLike, max_shown: int = 200) -> Path:
    """``out_dir/index.html``, ``out_dir/diff.json`` and ``out_dir/frames/`` (copies of the
    frames shown, heat maps); returns the page's path."""
    from PIL import Image

    out = Path(out_dir)
    check_writable(out)
    fdir = out / FRAMES_DIR
    fdir.mkdir(parents=True, exist_ok=True)
    shown = [f for f in _sorted(result.frames) if f.status != "same"][:max_shown]
    files: dict[str, dict] = {}
    written: set[str] = set()

    def copy(src: Path | None, stem: str) -> str | None:
        if src is None or not src.is_file():
            return None
        name = f"{stem}{src.suffix.lower()}"
        try:
            data = src.read_bytes()
        except OSError:
            return None
        atomic_write_bytes(fdir / name, data)
        written.add(name)
        return url(fdir / name, out)

    for k, f in enumerate(shown):
        stem = f"{k:05d}"
        entry = {"old": copy(f.old, stem + "-old"), "new": copy(f.new, stem + "-new"), "diff": None}
        heat = frame_heat_map(f, result.pixel_threshold)
        if heat is not None:
            import io

            buf = io.BytesIO()
            Image.fromarray(heat, "RGB").save(buf, "PNG", compress_level=6)
            atomic_write_bytes(fdir / f"{stem}-diff.png", buf.getvalue())
            written.add(f"{stem}-diff.png")
            entry["diff"] = url(fdir / f"{stem}-diff.png", out)
        files[f.name] = entry
    for e in os.scandir(fdir):        # frames of an earlier report in this folder
        if e.is_file() and e.name[:5].isdigit() and e.name not in written:
            try:
                os.unlink(e.path)
            except OSError:
                pass
    summary = summary_counts(result)
    data = {"old": result.old.label, "new": result.new.label, "threshold": result.threshold,
            "pixel_threshold": result.pixel_threshold, "min_ssim": result.min_ssim,
            "fail_on_new": result.fail_on_new, "ok": result.ok, "counts": summary,
            "failing": [f.name for f in result.failing],
            "frames": [{**f.as_dict(), "report_files": files.get(f.name)} for f in _sorted(result.frames)]}
    atomic_write_bytes(out / REPORT_JSON, json_bytes(data))
    rows = []
    for f in shown:
        size = f.new_size or f.old_size
        rows.append({**f.as_dict(), "failing": f.failing or (result.fail_on_new and f.status == "new"),
                     "files": files[f.name], "ar": f"{size[0]} / {size[1]}" if size else "1",
                     "label": _label(f)})
    html = render_template(
        "diff.html", title=f"npr diff: {result.old.label} → {result.new.label}", generated=now_text(),
        result=result, counts=summary, rows=rows, hidden=max(0, sum(1 for f in result.frames if f.status != "same")
                                                             - len(shown)),
        same=[f.name for f in result.frames if f.status == "same"], json_href=url(out / REPORT_JSON, out))
    page = out / PAGE_NAME
    atomic_write_text(page, html)
    return page


def _label(f: FrameDiff) -> str:
    return {"same": "identical", "within": "within the threshold", "over": "over the threshold",
            "size": "different size", "unreadable": "unreadable", "missing": "missing from NEW",
            "failed": "failed", "new": "new in NEW"}[f.status]


def summary_counts(result: DiffResult) -> dict:
    return {s: result.count(s) for s in _ORDER}


def summary_line(result: DiffResult, page: Path | None = None) -> str:
    c = summary_counts(result)
    parts = [f"{c['same']} identical", f"{c['within']} within the threshold", f"{c['over']} over it"]
    for k, text in (("size", "of another size"), ("unreadable", "unreadable"), ("failed", "failed"),
                    ("missing", "missing from NEW"), ("new", "new")):
        if c[k]:
            parts.append(f"{c[k]} {text}")
    line = f"npr diff: {len(result.frames)} frames: " + ", ".join(parts)
    if page is not None:
        line += f"; report: {page}"
    return line


def frame_line(f: FrameDiff) -> str:
    """One line about a failing (or new) frame, naming it."""
    if f.status == "over":
        s = f"{f.name}: {f.over * 100:.3g} % of pixels differ (mean {f.mean * 100:.3g} %, SSIM {f.ssim:.4f})"
        return s
    return f"{f.name}: {f.message or _label(f)}"
