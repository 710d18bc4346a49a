"""Analytic sphere geometry for measuring what styles do with light."""

from __future__ import annotations

import numpy as np

from nprcli.renderer import Renderer

LIGHT = (-0.5, 0.45, 0.74)


def sphere_render(mesh, style, size=192, sets=(), **kw):
    kw.setdefault("azimuth", 30.0)     # a fixed side: these measure styles, not the choice of view
    r = Renderer(mesh, style, size=(size, size), ssaa=kw.pop("ssaa", 1), projection="orthographic",
                 set=[f"light.direction=[{LIGHT[0]}, {LIGHT[1]}, {LIGHT[2]}]", "light.ambient=0.0", *sets], **kw)
    return r, np.asarray(r.render().convert("RGBA")).astype(np.float64)


def sphere_ndotl(r: Renderer, erode: float = 0.97) -> tuple[np.ndarray, np.ndarray]:
    """(N.L per pixel, mask of pixels well inside the sphere) for an orthographic camera."""
    cam = r.camera()
    w, h = cam.width, cam.height
    m = cam.half_height                     # orthographic half-height in model units
    sx, sy = cam.shift                      # the lens shift, in NDC
    ys, xs = np.mgrid[0:h, 0:w]
    xv = ((xs + 0.5) / w * 2 - 1 - sx) * m * w / h
    yv = (1 - (ys + 0.5) / h * 2 - sy) * m
    rr = xv ** 2 + yv ** 2
    inside = rr < erode ** 2
    zv = np.sqrt(np.clip(1 - rr, 0, 1))
    L = np.asarray(LIGHT) / np.linalg.norm(LIGHT)
    ndl = xv * L[0] + yv * L[1] + zv * L[2]
    return ndl, inside


def binned(values: np.ndarray, key: np.ndarray, mask: np.ndarray, edges) -> np.ndarray:
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = mask & (key >= lo) & (key < hi)
        out.append(values[sel].mean() if sel.sum() > 20 else np.nan)
    return np.array(out)
