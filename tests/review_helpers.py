"""Batch outputs made without rendering, for the review page and diff tests: frames drawn
with numpy (a dark disc that moves with the frame), sidecars, a batch report."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def disc_frame(size: int, frame: int, frames: int, color=(40, 40, 40), background=(255, 255, 255),
               transparent: bool = False) -> np.ndarray:
    """(size, size, 4) uint8: a disc whose centre turns with the frame."""
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) + 0.5
    ang = 2 * np.pi * frame / max(1, frames)
    cx, cy = size / 2 + size * 0.18 * np.cos(ang), size / 2 + size * 0.18 * np.sin(ang)
    inside = (xx - cx) ** 2 + (yy - cy) ** 2 <= (size * 0.28) ** 2
    img = np.zeros((size, size, 4), np.uint8)
    img[...] = (*background, 0 if transparent else 255)
    img[inside] = (*color, 255)
    return img


def save_png(img: np.ndarray, path: Path) -> Path:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img, "RGBA").save(path, compress_level=1)
    return path


def fake_batch(root: Path, meshes: list[str], styles: list[str], frames: int = 3, size: int = 32,
               failed: dict | None = None, svg_styles: tuple = (), params: dict | None = None) -> Path:
    """Write what ``npr batch`` would for meshes x styles x frames under ``root`` (frames,
    sidecars, SVGs for ``svg_styles``, batch-report.json); ``failed`` maps (mesh, style)
    to an error that fails every frame of that cell. Returns the report's path."""
    failed = failed or {}
    results = []
    for mi, mesh in enumerate(meshes):
        label = Path(mesh).stem
        for si, style in enumerate(styles):
            for k in range(frames):
                out = f"{label}/{style}/frame_{k:04d}.png"
                entry = {"job": "batch", "mesh": mesh, "style": style, "frame": k, "azimuth": 360.0 * k / frames,
                         "elevation": 20.0, "output": out}
                if (mesh, style) in failed:
                    entry.update(status="failed", error=failed[(mesh, style)])
                else:
                    shade = 30 + (37 * (mi + si)) % 160
                    p = save_png(disc_frame(size, k, frames, color=(shade, 60, 200 - shade)), root / out)
                    meta = {"npr_version": "test", "style": style, "file": p.name,
                            "mesh": {"path": mesh, "name": label, "faces": 100 + mi, "vertices": 52 + mi,
                                     "sha256": f"{mi:064x}", "format": "obj", "objects": 1, "materials": 1},
                            "config": {"style": style, "params": dict(params or {"bands": 3, "width": 1.5}),
                                       "camera": {"fov": 35.0, "projection": "perspective"},
                                       "render": {"size": [size, size], "ssaa": 2}},
                            "camera": {"azimuth": entry["azimuth"], "elevation": 20.0, "distance": 3.1, "fov": 35.0,
                                       "projection": "perspective", "up": "y", "size": [size, size]},
                            "gl": {"renderer": "test renderer"}}
                    p.with_name(p.name + ".json").write_text(json.dumps(meta))
                    if style in svg_styles:
                        p.with_suffix(".svg").write_text(
                            f'<svg xmlns="http://www.w3.org/2000/svg" width="{size}" height="{size}" '
                            f'viewBox="0 0 {size} {size}"><circle cx="{size / 2}" cy="{size / 2}" r="{size / 4}" '
                            f'fill="none" stroke="black"/></svg>\n')
                    entry.update(status="rendered", seconds={"render": 0.01, "encode": 0.002})
                results.append(entry)
    n_failed = sum(1 for r in results if r["status"] == "failed")
    report = {"npr_version": "test", "manifest": "the command line", "root": str(root), "items": len(results),
              "rendered": len(results) - n_failed, "skipped": 0, "failed": n_failed, "pending": 0,
              "interrupted": False, "seconds": 1.5, "failures": [r for r in results if r["status"] == "failed"],
              "results": results}
    root.mkdir(parents=True, exist_ok=True)
    path = root / "batch-report.json"
    path.write_text(json.dumps(report))
    return path
