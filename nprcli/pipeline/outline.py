"""The image-space outline any style may add (``[outline]``): an edge map over chosen
G-buffer attributes, an exact distance transform inside the line's radius, an
antialiased composite over ``out``.  Shaders: ``styles/_passes/outline_*.glsl``.

At ``resolution = "output"`` (the default) the edge map and the horizontal distance
pass run at the output size over the supersampled G-buffer, and the final resolve
does the vertical pass and the composite (``final.glsl`` with ``OUTLINE``): a quarter
of the pixels at 2x2 supersampling.  ``"supersampled"`` runs all three at the
internal size, before the resolve."""

from __future__ import annotations

import numpy as np

from ..config import EDGE_ATTRIBUTES
from ..core.passkind import PassKind, PassSpec
from ..passes.fullscreen import FullscreenPass


class _OutputSizePass(FullscreenPass):
    """A pass of the outline that writes a target of the output size."""

    def target_size(self, frame):
        return frame.out_size


class _LinkEdges(PassKind):
    """The edge map's lines shorter than ``outline.min_stroke`` dropped (each channel on
    its own; :func:`nprcli.passes.link.link_marks` with no gap): the specks and dashes a
    scan's bumps leave along its rims, which pop in and out as it turns."""

    def __init__(self, ctx, min_stroke: float, output_size: bool) -> None:
        super().__init__(ctx)
        self.min_stroke = min_stroke
        self.output_size = output_size

    def run(self, frame) -> None:
        from ..passes.link import link_marks, read_map, write_map

        src = self.input(frame, "outline.edges")
        size = frame.out_size if self.output_size else frame.size
        px = frame.px / frame.ssaa if self.output_size else frame.px      # map pixels per size pixel
        edges = read_map(src, size)
        for c in range(min(2, edges.shape[2])):
            ch = edges[..., c]
            if ch.any():
                # soft values stay as found; a line's pixel count is its length x its width
                # (R: edges marked on both sides, G: on one)
                thick = 1 if c == 1 else 2
                core = link_marks(ch, 0, self.min_stroke * px * thick, strong=0.5, weak=0.5)
                ch[~_grown(core)] = 0                                            # with its soft fringe
        out = self.ctx.output_target(size)
        write_map(out, edges)
        frame.targets[self.output] = out


def _grown(mask: np.ndarray) -> np.ndarray:
    """``mask`` dilated by a 3x3 square (as scipy's binary_dilation), from its pixels: a
    line map's few thousand, not the image's million."""
    h, w = mask.shape
    ys, xs = np.nonzero(mask)
    out = np.zeros_like(mask)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            out[np.clip(ys + dy, 0, h - 1), np.clip(xs + dx, 0, w - 1)] = True
    return out


def at_output(outline: dict, ssaa: int) -> bool:
    return outline["resolution"] == "output"


def outline_geometry(outline: dict, px: float, ssaa: int) -> tuple[int, float]:
    """(window radius, half width) in the pixels the outline is widened at (output
    pixels at ``resolution = "output"``, else internal), for ``px`` internal pixels per
    size pixel; the outline is at least one output pixel wide."""
    half = max(outline["width"] * px, ssaa) / 2.0
    if at_output(outline, ssaa):
        half /= ssaa
    return int(np.ceil(half)) + 1, half


def final_defines(outline: dict, px: float, ssaa: int) -> dict:
    """Defines of the final resolve: its supersampling factor, and the outline's last pass
    when it runs at output size."""
    if not (outline["enabled"] and at_output(outline, ssaa)):
        return {"FACTOR": ssaa}
    return {"FACTOR": ssaa, "OUTLINE": 1, "RADIUS": outline_geometry(outline, px, ssaa)[0]}


def outline_passes(make_ctx, outline: dict, px: float, ssaa: int, one_id: bool = False) -> list[FullscreenPass]:
    """The passes of the outline; ``make_ctx(spec)`` gives each its context.  With
    ``one_id`` (the mesh has one object and one material) the id attributes are left out:
    they cannot find an edge, and the G-buffer's ids target need not be written."""
    o = outline
    attrs = set(o["attributes"])
    if one_id:
        attrs -= {"object", "material"}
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
    output = at_output(o, ssaa)
    if output:
        defines.update(STRIDE=ssaa, ONE_SIDED=1)
    edges = PassSpec("outline-edges", shader="outline_edges.glsl", inputs=inputs, output="outline.edges",
                     format="rgba8" if output else "r8", defines=defines)
    linked = o["min_stroke"] > 0
    dist = PassSpec("outline-dist", shader="outline_dist_h.glsl",
                    inputs={"edges": "outline.linked" if linked else "outline.edges"},
                    output="outline.dist", format="rg16f" if output else "r16f", defines={"RADIUS": radius})
    kind = _OutputSizePass if output else FullscreenPass
    passes = [
        kind(make_ctx(edges), uniforms={
            "u_depth_threshold": o["depth_threshold"], "u_normal_threshold": o["normal_threshold"],
            "u_color_threshold": o["color_threshold"],
            **{f"u_{a}_weight": o[f"{a}_weight"] for a in EDGE_ATTRIBUTES}}),
    ]
    if linked:
        link = PassSpec("outline-link", kind="link", inputs={"edges": "outline.edges"}, output="outline.linked",
                        format=edges.format)
        passes.append(_LinkEdges(make_ctx(link), float(o["min_stroke"]), output))
    passes.append(kind(make_ctx(dist)))
    if not output:            # at output size the final resolve composites (final_defines)
        comp = PassSpec("outline-composite", shader="outline_composite.glsl",
                        inputs={"src": "out", "dist_h": "outline.dist"}, output="out", defines={"RADIUS": radius})
        passes.append(FullscreenPass(make_ctx(comp), uniforms={"u_color": tuple(o["color"]), "u_half_width": half}))
    return passes
