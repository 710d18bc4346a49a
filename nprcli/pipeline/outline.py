"""The image-space outline any style may add (``[outline]``): an edge map over chosen
G-buffer attributes, an exact distance transform inside the line's radius, an
antialiased composite over ``out``.  Shaders: ``styles/_passes/outline_*.glsl``."""

from __future__ import annotations

import numpy as np

from ..config import EDGE_ATTRIBUTES
from ..core.passkind import PassSpec
from ..passes.fullscreen import FullscreenPass


def outline_geometry(outline: dict, px: float, ssaa: int) -> tuple[int, float]:
    """(window radius, half width), internal pixels, for ``px`` internal pixels per size
    pixel; the outline is at least one output pixel wide."""
    half = max(outline["width"] * px, ssaa) / 2.0
    return int(np.ceil(half)) + 1, half


def outline_passes(make_ctx, outline: dict, px: float, ssaa: int) -> list[FullscreenPass]:
    """The three passes of the outline; ``make_ctx(spec)`` gives each its context."""
    o = outline
    attrs = set(o["attributes"])
    defines = {f"EDGE_{a.upper()}": 1 for a in attrs}
    if o["silhouette"]:
        defines["EDGE_SILHOUETTE"] = 1
    if o["operator"] == "roberts":
        defines["EDGE_OP_ROBERTS"] = 1
    inputs = {"gbuffer_normal": "gbuffer.normal"}   # normals, depth and coverage
    if attrs & {"object", "material"}:
        inputs["gbuffer_ids"] = "gbuffer.ids"
    if "color" in attrs:
        inputs["gbuffer_color"] = "gbuffer.color"
    radius, half = outline_geometry(o, px, ssaa)
    edges = PassSpec("outline-edges", shader="outline_edges.glsl", inputs=inputs, output="outline.edges",
                     format="r8", defines=defines)
    dist = PassSpec("outline-dist", shader="outline_dist_h.glsl", inputs={"edges": "outline.edges"},
                    output="outline.dist", format="r16f", defines={"RADIUS": radius})
    comp = PassSpec("outline-composite", shader="outline_composite.glsl",
                    inputs={"src": "out", "dist_h": "outline.dist"}, output="out", defines={"RADIUS": radius})
    return [
        FullscreenPass(make_ctx(edges), uniforms={
            "u_depth_threshold": o["depth_threshold"], "u_normal_threshold": o["normal_threshold"],
            "u_color_threshold": o["color_threshold"],
            **{f"u_{a}_weight": o[f"{a}_weight"] for a in EDGE_ATTRIBUTES}}),
        FullscreenPass(make_ctx(dist)),
        FullscreenPass(make_ctx(comp), uniforms={"u_color": tuple(o["color"]), "u_half_width": half}),
    ]
