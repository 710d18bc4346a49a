"""The ``points`` pass kind: stippling with dots on the surface, drawn in screen space.

A blue-noise point hierarchy (:mod:`nprcli.geometry.samples`) is made once per mesh
(cached on the mesh and on disk) and uploaded once; every frame each point is drawn as
an antialiased round dot of constant screen size where its rank is below the density
the local tone asks for, and where it is visible (its depth against the geometry
pass's depth buffer).  ``styles/_include/points.glsl`` does the per-point work;
docs/styles.md (``stipple``) tells what the parameters do.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from ..config import Field, param
from ..core.frame import Frame, VertexStream, draw_fullscreen, set_uniforms
from ..core.passkind import PassContext, PassKind, PassSpec
from ..core.targets import ZBUFFER
from ..geometry.samples import point_hierarchy
from ..resources.cache import cached_arrays, layout

#: bump when the point sets change for the same mesh and parameters (disk cache key)
POINTS_VERSION = 2
#: points of a hierarchy asked for per point it holds (a maximal Poisson set from
#: 2.5x candidates keeps about 0.66 of the count asked for)
_YIELD = 0.66
MIN_POINTS, MAX_POINTS = 4096, 1 << 22
#: nominal coverage (dot density x dot area) up to which the dots keep their size: the
#: closest pairs of the hierarchy's prefixes start to touch at about 0.25
#: (tests/test_stipple_dots.py); darker tones grow the dots at that density
SEPARATE = 0.22
#: the largest dot, as a factor on dot_size (near the limb, where the density is capped)
MAX_GROWTH = 2.2
#: the densest screen scale planned for, as a factor on the one at the model centre's
#: depth (the near side of the model, perspective)
NEAR_FACTOR = 1.4
#: the least distance between two dots' centres, over the sum of their radii, up to the
#: coverage SPACING_TO[0], falling to 1 (the dots still apart) by SPACING_TO[1]
#: (tests/test_stipple_dots.py counts touching pairs: the relaxed hierarchy keeps most of
#: its points that far apart up to a coverage of 0.5; the dart-thrown one before it, only
#: to 0.3)
SPACING, SPACING_TO = 1.1, (0.3, 0.5)
#: darker, the rule holds on (the same least distance in every direction on screen: no
#: rows of merged dots along a slant): the gap below lapses by DARK[1], and from there the
#: factor falls by DARK[0] per unit of coverage (0.7 at 0.95), so that the dots overlap
#: and merge into a dark mass with small irregular holes, the ink following the tone
#: (tests/test_stipple_dots.py)
DARK = (0.85, 0.6)
#: from LIFT[0] to LIFT[1] the candidates' density on a slanted face rises from the
#: face-on one on screen to the face-on one on the surface (1 / N.V denser on screen), so
#: that the rule finds dots across the slant as close as along it
LIFT = (0.45, 0.65)
#: the densest candidates, as nominal coverage (density x the light tones' dot area) on
#: a face-on surface: the hierarchy holds enough points for it on the model's near side
DENSE = 0.28
#: and the least paper between two dots, pixels at a 1024-px height (closer, they read as
#: one mark)
GAP = 1.0
#: rounds over the candidates' grid that bound the radii the dots keep (even: each dot is
#: drawn at a lower bound, so that no two touch)
RESOLVE_ROUNDS = 2


def mesh_key(mesh) -> str:
    """A hash of the mesh's normalised geometry (vertices and faces), once per mesh."""
    def build():
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(mesh.vertices, np.float64).tobytes())
        h.update(np.ascontiguousarray(mesh.faces, np.int64).tobytes())
        return h.hexdigest()[:24]
    return mesh.derived(("geometry-hash",), build)


def stipple_points(mesh, count: int, seed: int) -> dict[str, np.ndarray]:
    """The mesh's point hierarchy of about ``count`` points: {"points": (N, 3) float32,
    "area": (1,)}, ranked by row (row i has rank i / N).  Made once per mesh, count and
    seed (kept on the mesh, and on disk by the resource cache)."""
    def build():
        def make():
            h = point_hierarchy(mesh.vertices, mesh.faces, int(count / _YIELD), seed=seed)
            return {"points": h.points, "area": np.array([h.area])}
        key = {"mesh": mesh_key(mesh), "count": int(count), "seed": int(seed), "v": POINTS_VERSION}
        def verify(a):
            return None if np.all(np.isfinite(a["points"])) and np.isfinite(a["area"][0]) else "not finite"
        return cached_arrays("stipple-points", key, make, memory=False, verify=verify,
                             check=layout({"points": ("f", (None, 3)), "area": ("f", (1,))}))
    return mesh.derived(("stipple-points", int(count), int(seed)), build)


def _point_stream(ctx, points: np.ndarray) -> VertexStream:
    """A mesh's points on the GPU: position + rank (its index / count) per point."""
    n = len(points)
    data = np.empty((n, 4), np.float32)
    data[:, :3] = points
    data[:, 3] = np.arange(n, dtype=np.float64) / max(n, 1)
    return VertexStream(ctx, data, ("3f 1f", "in_position", "in_rank"))


class PointsPass(PassKind):
    """Dots over the target written before (its first input, default ``out``)."""

    @classmethod
    def param_schema(cls, spec: PassSpec) -> dict[str, Field]:
        return {
            "method": param("choice", "dots", "`dots`: round dots on the surface, drawn in screen space; `tam`: "
                            "the dot tonal art map (texture-space dots)", choices=("dots", "tam")),
            "dot_size": param("float", 5.0, "dot diameter in pixels (at a 1024-px image height) in the light and "
                              "middle tones; darker tones grow the dots until they merge", (0.5, 32.0)),
            "dot_ink": param("float", 0.95, "the most ink any tone gets (the ink covers 1 - the luminance of the "
                             "`shaded` reference up to this)", (0.02, 1.0)),
            "edges": param("float", 0.6, "gain of the local contrast on the tone (0 = none): the dark side of an "
                           "edge darker, the light side lighter, so that features stay readable", (0.0, 3.0)),
            "ink": param("color", "#101010", "ink colour"),
            "exposure": param("float", 1.0, "scales the lit intensity before it picks the tones", (0.1, 4.0)),
            "gray_threshold": param("float", 0.95, "values lighter than this become paper white", (0.0, 1.0)),
        }

    @classmethod
    def check_spec(cls, spec: PassSpec) -> None:
        if len([t for t in spec.inputs.values() if not t.startswith("gbuffer.")]) > 1:
            raise ValueError(f"pass {spec.name!r} (kind points) draws over one input")

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx)
        under = [t for t in ctx.spec.inputs.values() if not t.startswith("gbuffer.")]
        self.under = under[0] if under else "out"
        self.program = ctx.program(ctx.shader_path(None, "points.glsl"))
        self.candidates = ctx.program(ctx.shader_path(None, "points.glsl"), {"POINTS_CANDIDATES": 1})
        self.resolve = ctx.program(ctx.shader_path(None, "points.glsl"), {"POINTS_RESOLVE": 1})
        self.composite = ctx.program(ctx.shader_path(None, "lines.glsl"), {"LINES_COMPOSITE": 1})
        self._grid_depth: dict[tuple[int, int], object] = {}

    def needs(self) -> set[str]:
        return set() if self.ctx.params["method"] == "tam" else {"gbuffer.light", "gbuffer.color"}

    def plan(self, frame: Frame) -> tuple[int, float, float]:
        """(points the mesh's hierarchy should hold, dot radius in internal pixels, the
        peak of density x dot area over the tones) for this frame's camera."""
        p = self.ctx.params
        cam = frame.camera
        radius = 0.5 * frame.width_px(p["dot_size"])
        peak = min(nominal_coverage(p["dot_ink"]), DENSE)
        scale = self.screen_scale(frame) * (1.0 if cam.orthographic else NEAR_FACTOR)
        area = float(stipple_area(frame.mesh))
        need = peak * scale * scale * area / (math.pi * radius * radius)
        count = 2.0 ** (math.ceil(2.0 * math.log2(max(need, 1.0))) / 2.0)
        return int(min(max(count, MIN_POINTS), MAX_POINTS)), radius, peak

    @staticmethod
    def screen_scale(frame: Frame) -> float:
        """Internal pixels per model unit at the model centre's depth."""
        cam = frame.camera
        p11 = float(cam.projection_matrix()[1, 1])
        h = frame.size[1]
        if cam.orthographic:
            return 0.5 * h * p11
        return 0.5 * h * p11 / float(np.linalg.norm(cam.eye()))

    def run(self, frame: Frame) -> None:
        import moderngl

        under = self.input(frame, self.under)
        if self.ctx.params["method"] == "tam":
            frame.targets[self.output] = under
            return
        eng = self.ctx.engine
        ctx = eng.ctx
        p = self.ctx.params
        count, radius, peak = self.plan(frame)
        seed = int(self.ctx.config.render["seed"])
        pts = stipple_points(frame.mesh, count, seed)
        buf = frame.mesh_gpu.extra(("stipple-points", count, seed), lambda: _point_stream(ctx, pts["points"]))
        density = buf.count / float(pts["area"][0])
        # the densest rank any point can need: the peak tone, face-on, on the near side
        near = self.screen_scale(frame) * (1.0 if frame.camera.orthographic else NEAR_FACTOR)
        draw = min(buf.count, int(math.ceil(buf.count * peak * near * near / (density * math.pi * radius ** 2))) + 1)
        cell = max(radius, 1.0)
        values = dict(frame.uniforms)
        values.update({
            "gbuffer_light": 0, "u_zbuffer": 1, "gbuffer_color": 2, "u_candidates": 3, "u_radii": 4,
            "u_density": density,
            "u_radius": radius, "u_dot_ink": p["dot_ink"], "u_separate": SEPARATE, "u_max_growth": MAX_GROWTH,
            "u_edges": p["edges"], "u_ink": tuple(p["ink"]), "u_exposure": p["exposure"],
            "u_gray_threshold": p["gray_threshold"], "u_spacing": SPACING, "u_spacing_to": SPACING_TO,
            "u_dark": DARK, "u_lift": LIFT, "u_dense": DENSE,
            "u_cell": cell, "u_gap": frame.width_px(GAP),
        })
        frame.targets["gbuffer.light"].use(0)
        frame.targets[ZBUFFER].use(1)
        frame.targets["gbuffer.color"].use(2)
        # the candidates, the lowest rank of each grid cell (nearest filtering: texelFetch)
        grid_size = (math.ceil(frame.size[0] / cell), math.ceil(frame.size[1] / cell))
        grid = self.ctx.target("candidates", grid_size, "rgba32f")
        bounds = [self.ctx.target(f"radii{i}", grid_size, "rg32f") for i in range(2)]
        depth = self._grid_depth.get(grid_size)
        if depth is None:
            depth = self._grid_depth[grid_size] = ctx.depth_texture(grid_size)
        gfbo = eng.fbo((grid, bounds[0]), depth)
        gfbo.use()
        gfbo.viewport = (0, 0, *grid_size)
        gfbo.clear(0.0, 0.0, 0.0, 2.0, depth=1.0)
        set_uniforms(self.candidates, values)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        try:
            buf.vao(self.candidates).render(moderngl.POINTS, vertices=draw)
        finally:
            ctx.disable(moderngl.DEPTH_TEST)
        # the radii the dots keep, bounded from both sides in turn (RESOLVE_ROUNDS rounds over
        # the grid; the draw takes one more): the closer to the radii they would keep taken
        # one by one in rank order, the fewer give way to dots that are left out themselves
        for i in range(RESOLVE_ROUNDS):
            src, dst = bounds[i % 2], bounds[(i + 1) % 2]
            draw_fullscreen(eng, self.resolve, eng.fbo((dst,)), grid_size, values,
                            {"u_candidates": grid, "u_radii": src})
        radii = bounds[RESOLVE_ROUNDS % 2]
        layer = self.ctx.target("layer", frame.size, "rgba8")
        fbo = eng.fbo((layer,))
        fbo.use()
        fbo.viewport = (0, 0, *frame.size)
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        frame.targets["gbuffer.light"].use(0)       # (the rounds bound their own textures)
        frame.targets[ZBUFFER].use(1)
        frame.targets["gbuffer.color"].use(2)
        grid.use(3)
        radii.use(4)
        prog = self.program
        set_uniforms(prog, values)
        ctx.enable(moderngl.BLEND | moderngl.PROGRAM_POINT_SIZE)
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        try:
            buf.vao(prog).render(moderngl.POINTS, vertices=draw)
        finally:
            ctx.blend_func = moderngl.DEFAULT_BLENDING
            ctx.disable(moderngl.BLEND | moderngl.PROGRAM_POINT_SIZE)
        out = self.ctx.target("out", frame.size, self.format)
        draw_fullscreen(eng, self.composite, eng.fbo((out,)), frame.size, {},
                        {"u_under": under, "u_layer": layer})
        frame.targets[self.output] = out


#: the overlap term of the union coverage of blue-noise discs (styles/_include/points.glsl)
OVERLAP = 0.8


def union_coverage(x):
    """The share of the plane that discs of a hierarchy prefix cover at nominal coverage
    ``x`` (density x disc area): 1 - exp(-x - OVERLAP x^2)."""
    x = np.asarray(x, np.float64)
    return 1.0 - np.exp(-x - OVERLAP * x * x)


def nominal_coverage(c: float) -> float:
    """The nominal coverage whose union covers ``c`` (the inverse of :func:`union_coverage`)."""
    lg = -math.log(max(1.0 - c, 1e-4))
    return (math.sqrt(1.0 + 4.0 * OVERLAP * lg) - 1.0) / (2.0 * OVERLAP)


def stipple_area(mesh) -> float:
    """The mesh's surface area (normalised units), once per mesh."""
    def build():
        v, f = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
        return float(0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())
    return mesh.derived(("surface-area",), build)
