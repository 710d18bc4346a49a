"""The gallery page of a batch: ``index.html``, a grid of meshes (rows) x styles
(columns), each cell a scrubbable strip of its frames; a click opens the frame at full
size with its SVG (where the batch wrote one) and its sidecar's settings, camera and
timings. See docs/review.md.
"""

from __future__ import annotations

import json
import os
import posixpath
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from ..errors import NprError
from ..fileio import atomic_write_text, check_writable
from .collect import GALLERY_DIR, PAGE_NAME, Collection, read_sidecar
from .page import now_text, render_template, url
from .thumbs import write_strips

THUMB_SIZE = 160


@dataclass
class PageResult:
    path: Path
    cells: int
    frames: int
    failed_frames: int
    bytes: int


def _config_of(sidecar: dict) -> dict:
    cfg = sidecar.get("config") if isinstance(sidecar.get("config"), dict) else {}
    keep = ("params", "camera", "light", "render", "outline", "output")
    return {"style": sidecar.get("style"), **{k: cfg[k] for k in keep if isinstance(cfg.get(k), dict)}}


def _camera_of(sidecar: dict) -> dict | None:
    cam = sidecar.get("camera")
    if not isinstance(cam, dict):
        return None
    keys = ("projection", "fov", "distance", "height", "up", "front", "margin", "fit", "size", "chosen")
    return {k: cam[k] for k in keys if k in cam}


def _mesh_of(sidecar: dict | None, name: str) -> dict:
    m = sidecar.get("mesh") if sidecar and isinstance(sidecar.get("mesh"), dict) else {}
    keys = ("path", "name", "format", "faces", "vertices", "objects", "materials", "has_uv", "sha256")
    return {"label": name, **{k: m[k] for k in keys if k in m}}


def _trim(cell: dict, gl: str | None, npr: str | None) -> dict:
    """A cell's data without empty values, and without the renderer and version that most
    cells share (the page's own ``gl`` and ``npr``)."""
    out = {k: v for k, v in cell.items() if v is not None and v != [] and v != ""}
    if out.get("gl") == gl:
        out.pop("gl", None)
    if out.get("npr") == npr:
        out.pop("npr", None)
    return out


def gallery_context(col: Collection, out_dir: Path, title: str, strips: list[dict | None],
                    thumb_dir: Path) -> dict:
    """What the template gets: the grid (escaped by the template) and the data block."""
    styles: list[str] = []
    rows: list[tuple[str, str]] = []
    for c in col.cells:
        if c.style not in styles:
            styles.append(c.style)
        if (c.job, c.mesh) not in rows:
            rows.append((c.job, c.mesh))
    several_jobs = len({j for j, _ in rows}) > 1
    configs: list[dict] = []
    config_index: dict[str, int] = {}
    meshes: list[dict] = []
    mesh_index: dict[str, int] = {}
    gl = Counter()
    grid = {(c.job, c.mesh, c.style): i for i, c in enumerate(col.cells)}
    row_index = {r: i for i, r in enumerate(rows)}
    cameras: list[dict] = []
    camera_index: dict[str, int] = {}
    style_index = {s: i for i, s in enumerate(styles)}
    cells_view, cells_data = [], []
    for i, (c, strip) in enumerate(zip(col.cells, strips)):
        first = c.first_ok()
        sc = read_sidecar(first.sidecar) if first is not None else None
        if c.mesh not in mesh_index:
            mesh_index[c.mesh] = len(meshes)
            meshes.append(_mesh_of(sc, Path(c.mesh).name))
        elif sc and "sha256" not in meshes[mesh_index[c.mesh]]:
            meshes[mesh_index[c.mesh]] = _mesh_of(sc, Path(c.mesh).name)
        cfg_i = None
        if sc:
            cfg = _config_of(sc)
            key = json.dumps(cfg, sort_keys=True, default=str)
            if key not in config_index:
                config_index[key] = len(configs)
                configs.append(cfg)
            cfg_i = config_index[key]
            if isinstance(sc.get("gl"), dict) and sc["gl"].get("renderer"):
                gl[str(sc["gl"]["renderer"])] += 1
        failed = c.failed
        status = "ok" if not failed else ("failed" if len(failed) == len(c.frames) or strip is None else "partial")
        error = next((f.error for f in failed if f.error), None)
        if status != "ok" and error is None:
            error = f"{failed[0].status}: {failed[0].output} was not rendered"
        folder = _common_folder([f.output for f in c.frames])
        frames = [_frame_data(f, folder) for f in c.frames]
        cam = _camera_of(sc) if sc else None
        cam_i = None
        if cam is not None:
            key = json.dumps(cam, sort_keys=True, default=str)
            cam_i = camera_index.setdefault(key, len(cameras))
            if cam_i == len(cameras):
                cameras.append(cam)
        data = {"row": row_index[(c.job, c.mesh)], "col": style_index[c.style], "job": c.job,
                "mesh": mesh_index[c.mesh], "style": c.style, "config": cfg_i, "camera": cam_i,
                "gl": (sc or {}).get("gl", {}).get("renderer"), "npr": (sc or {}).get("npr_version"),
                "warnings": (sc or {}).get("warnings"), "dir": folder,
                "base": _base_url(col.root / folder, out_dir),
                "strip": url(thumb_dir / strip["name"], out_dir) if strip else None, "frames": frames}
        cells_data.append(data)
        cells_view.append({"id": i, "status": status, "n": len(c.frames), "failed": len(failed), "error": error,
                           "strip": data["strip"], "w": strip["width"] if strip else THUMB_SIZE,
                           "h": strip["height"] if strip else THUMB_SIZE,
                           "label": f"{Path(c.mesh).name} · {c.style}"})
    sizes = sorted((v["w"], v["h"]) for v, st in zip(cells_view, strips) if st)
    usual = sizes[len(sizes) // 2] if sizes else (THUMB_SIZE, THUMB_SIZE)
    for v, st in zip(cells_view, strips):
        if not st:                     # a failed item takes the size of the others
            v["w"], v["h"] = usual
    grid_rows = []
    for r, (job, mesh) in enumerate(rows):
        m = meshes[mesh_index[mesh]]
        grid_rows.append({
            "index": r, "job": job if several_jobs else None, "name": Path(mesh).name, "path": mesh,
            "info": _mesh_line(m),
            "failed": any(cells_view[grid[k]]["status"] != "ok" for k in grid if k[:2] == (job, mesh)),
            "cells": [cells_view[grid[(job, mesh, s)]] if (job, mesh, s) in grid else None for s in styles],
        })
    common_gl = gl.most_common(1)[0][0] if gl else None
    common_npr = Counter(d["npr"] for d in cells_data if d["npr"]).most_common(1)
    common_npr = common_npr[0][0] if common_npr else None
    s = col.summary
    failed_frames = sum(len(c.failed) for c in col.cells)
    return {
        "title": title, "generated": now_text(), "styles": styles, "rows": grid_rows,
        "summary": {"cells": len(col.cells), "frames": col.frames, "failed": failed_frames,
                    "failed_cells": sum(1 for v in cells_view if v["status"] != "ok"),
                    "meshes": len(rows), "seconds": round(s.get("seconds") or 0.0, 1),
                    "interrupted": bool(s.get("interrupted")), "npr_version": s.get("npr_version"),
                    "gl": gl.most_common(1)[0][0] if gl else None},
        "reports": [{"name": p.name, "href": url(p, out_dir)} for p in col.reports],
        "data": {"styles": styles, "rows": [{"job": j, "mesh": mesh_index[m], "label": Path(m).name, "path": m}
                                            for j, m in rows],
                 "meshes": meshes, "configs": configs, "cameras": cameras, "gl": common_gl, "npr": common_npr,
                 "cells": [_trim(d, common_gl, common_npr) for d in cells_data]},
    }


def _base_url(folder: Path, out_dir: Path) -> str:
    u = url(folder, out_dir)
    return "" if u == "." else u.rstrip("/") + "/"


def _common_folder(outputs: list[str]) -> str:
    """The folder (``/``-separated, relative to the batch root) that holds all ``outputs``."""
    parents = [posixpath.dirname(o) for o in outputs]
    try:
        common = posixpath.commonpath(parents) if parents else ""
    except ValueError:          # absolute and relative names mixed
        return ""
    return "" if common in (".", "/") else common


def _frame_data(f, folder: str) -> dict:
    """One frame in the page's data, short keys and defaults left out (a 1,000-item page
    stays small): ``n`` its file under the cell's folder, ``k`` its number, ``a``/``e``
    azimuth and elevation, ``t`` render and encode seconds, ``v``/``j`` whether an SVG / a
    sidecar is there, ``s``/``x`` status and error where it is not rendered, ``w`` warnings."""
    name = posixpath.relpath(f.output, folder) if folder else f.output
    d: dict = {"n": name, "k": f.frame}
    if f.azimuth is not None:
        d["a"] = round(f.azimuth, 4)
    if f.elevation is not None:
        d["e"] = round(f.elevation, 4)
    if f.seconds:
        d["t"] = [round(float(f.seconds.get("render", 0.0)), 4), round(float(f.seconds.get("encode", 0.0)), 4)]
    if f.ok:
        if f.svg:
            d["v"] = 1
        if f.sidecar:
            d["j"] = 1
    else:
        d["s"] = f.status
        d["x"] = f.error or f"{f.status}: not rendered"
    if f.status == "skipped":
        d["s"] = "skipped"
    if f.warnings:
        d["w"] = list(f.warnings)
    return d


def _mesh_line(m: dict) -> str:
    parts = []
    if isinstance(m.get("faces"), int):
        parts.append(f"{m['faces']:,} faces")
    if isinstance(m.get("objects"), int) and m["objects"] > 1:
        parts.append(f"{m['objects']} objects")
    return " · ".join(parts)


def write_gallery_page(col: Collection, out_dir: str | os.PathLike, title: str | None = None,
                       thumb: int = THUMB_SIZE, threads: int | None = None) -> PageResult:
    """Write ``out_dir/index.html`` and its strips (``out_dir/npr-gallery/``) for ``col``."""
    out_dir = Path(out_dir)
    if not col.cells:
        raise NprError("nothing to show: the batch has no items", str(col.reports[0]) if col.reports else None)
    check_writable(out_dir)
    thumb_dir = out_dir / GALLERY_DIR
    strips = write_strips(col.cells, thumb_dir, thumb, threads)
    ctx = gallery_context(col, out_dir, title or _default_title(col), strips, thumb_dir)
    html = render_template("gallery.html", **ctx)
    page = out_dir / PAGE_NAME
    atomic_write_text(page, html)
    return PageResult(page, len(col.cells), col.frames, ctx["summary"]["failed"], len(html.encode()))


def _default_title(col: Collection) -> str:
    meshes = len({(c.job, c.mesh) for c in col.cells})
    styles = len({c.style for c in col.cells})
    return f"npr gallery: {meshes} mesh{'es' if meshes != 1 else ''} × {styles} style{'s' if styles != 1 else ''}"
