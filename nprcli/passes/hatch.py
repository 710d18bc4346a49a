"""The ``hatch`` pass kind: ink strokes that follow the form.

Per mesh (once; kept on the mesh and in the disk cache): a line field of principal
curvature directions, smoothed, with a fallback where the surface is umbilic or flat
(:func:`nprcli.geometry.stripes.hatch_field`), held along or square to the feature lines
the hatch mesh is split at (:func:`~nprcli.geometry.stripes.crease_borders`), and two stripe phase fields along it and
across it (:func:`~nprcli.geometry.phases.stripe_phases`), as per-corner phases in an
extra vertex stream.  Every frame the pass rasterises the mesh with that stream against
the geometry pass's depth buffer; ``styles/_include/hatch.glsl`` draws ink strokes of
constant screen width along the level sets, as many as the tone asks for on screen (its
vertex stage, shared with charcoal's streaks, is ``styles/_include/phase_stream.glsl``).
With ``direction`` ``uv`` or ``axes`` it draws nothing: the style's tonal-art-map pass
does the hatching.  docs/styles.md (``hatching``) tells what the parameters do.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..config import Field, param
from ..core.frame import Frame, VertexStream, set_uniforms
from ..core.passkind import PassContext, PassKind, PassSpec
from ..core.targets import ZBUFFER
from ..geometry.clusters import cluster_mesh
from ..geometry.phases import corner_phases, stripe_phases
from ..geometry.stripes import crease_borders, hatch_field
from ..geometry.weld import unique_rows
from ..resources.cache import cached_arrays, layout
from .points import mesh_key

#: bump when the phases change for the same mesh and parameters (disk cache key)
PHASES_VERSION = 6
CURVATURE_SMOOTH = 2
#: Taubin smoothing rounds before the curvature is taken (the form, not the scan noise)
FORM_ROUNDS = 20
#: curvature anisotropy (1 / model units; the model spans 2) at which a direction is trusted
CONFIDENT = 1.0
#: stroke lines one base period apart are at least this many mean edge lengths apart
EDGES_PER_PERIOD = 6.0
#: feature lines shorter than this many smoothing lengths do not steer the field
BORDER_LENGTH = 2.0
#: a face's width is measured up to this many base periods from its borders (wider ones
#: are all alike: no stroke is that wide)
ROOM_PERIODS = 5.0
#: meshes with more vertices are solved on a clustered copy of about CLUSTERED vertices
MAX_SOLVE, CLUSTERED = 80_000, 40_000


def hatch_stream(mesh, smooth: float, seed: int) -> dict[str, np.ndarray]:
    """Per render corner (3 F rows): position, the width of the face it lies on (model
    units; :func:`face_room`) and the two phases (along the strokes' normal and across it)
    -- {"corners": (3F, 6) float32, "period": (1,) model units}."""
    def build():
        key = {"mesh": mesh_key(mesh), "smooth": float(smooth), "seed": int(seed), "v": PHASES_VERSION}
        def verify(a):      # a corner per face corner
            return None if len(a["corners"]) == 3 * mesh.n_faces else f"{len(a['corners'])} corners"
        return cached_arrays("hatch-phases", key, lambda: _build_stream(mesh, smooth, seed), memory=False,
                             check=layout({"corners": ("f", (None, 6)), "period": ("f", (1,))}), verify=verify)
    return mesh.derived(("hatch-phases", float(smooth), int(seed)), build)


def form_curvature(mesh, rounds: int = FORM_ROUNDS):
    """Curvature of the mesh's form: of its surface after ``rounds`` of Taubin smoothing
    (scan noise and small bumps gone, shape kept), once per mesh."""
    def build():
        from ..geometry.curvature import compute_curvature, vertex_normals
        from ..geometry.stripes import taubin_smooth

        v = taubin_smooth(mesh.vertices, mesh.faces, rounds)
        return compute_curvature(v, np.asarray(mesh.faces, np.int64), vertex_normals(v, mesh.faces),
                                 smooth=CURVATURE_SMOOTH)
    return mesh.derived(("form-curvature", int(rounds)), build)


def hatch_mesh(mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The mesh the field is solved on: render vertices merged across UV, colour and
    material splits, kept apart across creases (one per topology vertex and normal) --
    (positions (H, 3), normals (H, 3), faces (F, 3) into them, topology vertex (H,))."""
    rf = np.asarray(mesh.r_indices, np.int64)
    topo = np.empty(len(mesh.r_positions), np.int64)
    topo[rf.ravel()] = np.asarray(mesh.faces, np.int64).ravel()
    rn = np.asarray(mesh.r_normals, np.float64)
    qn = np.round(rn * 4096).astype(np.int64)
    _, hv = unique_rows(np.column_stack([topo, qn]))
    hv = np.asarray(hv).reshape(-1)
    nh = int(hv.max()) + 1
    first = np.zeros(nh, np.int64)
    first[hv] = np.arange(len(hv))
    return np.asarray(mesh.r_positions, np.float64)[first], rn[first], hv[rf], topo[first]


def solve_field(mesh, smooth: float):
    """The line field the strokes follow, on the hatch mesh (:func:`hatch_mesh`) or, for a
    large mesh, a clustered copy of it: (field, the hatch mesh's (positions, normals,
    faces), the cluster of each hatch vertex (None: solved on the hatch mesh itself))."""
    hpos, hnrm, hfaces, htopo = hatch_mesh(mesh)
    nh = len(hpos)
    curv = form_curvature(mesh)
    k1, k2 = curv.k1[htopo], curv.k2[htopo]
    d = np.where((np.abs(k1) >= np.abs(k2))[:, None], curv.d1[htopo], curv.d2[htopo])
    aniso = np.abs(np.abs(k1) - np.abs(k2))
    conf = aniso / (aniso + CONFIDENT)
    # at creases the welded mesh's curvature is not this side's: no confidence there
    agree = np.einsum("ij,ij->i", hnrm, np.asarray(mesh.vertex_normals, np.float64)[htopo])
    conf = np.where(agree > math.cos(math.radians(20.0)), conf, 0.0)
    # the form's curvature is taken after smoothing, which rounds creases: next to one, a
    # flat CAD face borrows the rounded edge's curvature.  The hatch mesh's own normals
    # (split there) say how curved the face is: no more confidence than they bear out
    # (half of it or more counts as all: scans and smooth parts keep theirs)
    kmax = np.maximum(np.maximum(np.abs(k1), np.abs(k2)), 1e-9)
    conf *= np.clip(2.0 * normal_turn(hpos, hnrm, hfaces) / kmax, 0.0, 1.0)
    # the solves run on a clustered copy of large meshes (the fields are smooth on the
    # scale of the smoothing length and the stripe period), then carried to every vertex
    # the feature lines the hatch mesh is cut along: the field meets them square
    borders = crease_borders(hpos, hnrm, hfaces, htopo, min_length=BORDER_LENGTH * smooth)
    lab = None
    spos, snrm, sfaces, sd, sconf = hpos, hnrm, hfaces, d, conf
    if nh > MAX_SOLVE:
        lab, spos, snrm, sfaces = cluster_mesh(hpos, hnrm, hfaces, CLUSTERED)
        pick = np.zeros(len(spos), np.int64)
        order = np.argsort(conf, kind="stable")           # the most confident member wins
        pick[lab[order]] = order
        sd, sconf = d[pick], np.bincount(lab, conf, len(spos)) / np.maximum(np.bincount(lab, None, len(spos)), 1)
        order = np.argsort(borders[1], kind="stable")     # and the clearest border member
        pick[lab[order]] = order
        share = np.bincount(lab, borders[3], len(spos))   # (the cluster's share of the length)
        borders = (borders[0][pick], borders[1][pick], borders[2][pick], share)
    field = hatch_field(spos, snrm, sfaces, sd, sconf, smooth=smooth,
                        borders=borders if borders[1].any() else None)
    return field, (hpos, hnrm, hfaces), lab


def _build_stream(mesh, smooth: float, seed: int) -> dict[str, np.ndarray]:
    rf = np.asarray(mesh.r_indices, np.int64)
    field, (hpos, hnrm, hfaces), lab = solve_field(mesh, smooth)
    spos, sfaces = field.vertices, field.faces
    e = np.linalg.norm(spos[sfaces[:, 1]] - spos[sfaces[:, 0]], axis=1)
    period = float(max(0.08, EDGES_PER_PERIOD * float(np.mean(e))))
    freq = 2.0 * math.pi / period
    across = np.cross(field.normals, field.direction)
    out = np.empty((len(rf) * 3, 6), np.float32)
    out[:, :3] = np.asarray(mesh.r_positions, np.float32)[rf.ravel()]
    out[:, 3] = face_room(hpos, hfaces, ROOM_PERIODS * period)[hfaces].ravel()

    def layer(col: int, grad: np.ndarray) -> None:
        psi = stripe_phases(spos, sfaces, grad, freq, seed=seed + col - 1)
        if lab is not None:
            # each vertex: its cluster's phase, carried along the field to where it is
            g = grad[lab] - hnrm * np.einsum("ij,ij->i", grad[lab], hnrm)[:, None]
            g /= np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)
            psi = psi[lab] * np.exp(1j * freq * np.einsum("ij,ij->i", grad[lab], hpos - spos[lab]))
            grad = g
        out[:, col] = corner_phases(hpos, hfaces, grad, psi, freq).ravel()

    # the two layers' stripe phases are independent: on two threads where there are two
    # cores (SuperLU's factorisation, most of each, runs without the interpreter lock)
    layers = ((4, across), (5, field.direction))
    if (os.cpu_count() or 1) > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(2, thread_name_prefix="npr-stripes") as ex:
            for fut in [ex.submit(layer, col, grad) for col, grad in layers]:
                fut.result()
    else:
        for col, grad in layers:
            layer(col, grad)
    return {"corners": out, "period": np.array([period])}


def face_room(vertices, faces, reach: float) -> np.ndarray:
    """Per vertex (V,): about how wide the face it lies on is there (model units), at
    most 2 ``reach``: twice the largest distance from the face's borders (the mesh's
    boundary edges; the hatch mesh is cut at its creases) of the vertices within about
    ``reach`` of it -- a narrow strip's width across it, a large face 2 ``reach``, as is a
    face whose vertices all lie on its borders."""
    from scipy import sparse
    from scipy.sparse.csgraph import dijkstra

    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    nv = len(v)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    u, cnt = np.unique(e[:, 0] * nv + e[:, 1], return_counts=True)
    edges = np.stack([u // nv, u % nv], -1)
    rim = np.unique(edges[cnt == 1])
    if not len(rim):
        return np.full(nv, 2.0 * reach)
    length = np.maximum(np.linalg.norm(v[edges[:, 1]] - v[edges[:, 0]], axis=1), 1e-12)
    g = sparse.coo_matrix((length, (edges[:, 0], edges[:, 1])), shape=(nv, nv)).tocsr()
    dist = np.minimum(dijkstra(g, directed=False, indices=rim, limit=reach, min_only=True), reach)
    # the largest distance nearby: rings of neighbours, as many as span about reach
    adj = (g + g.T).tocsr()
    rings = int(min(32, max(1, math.ceil(reach / float(np.median(length))))))
    has = np.diff(adj.indptr) > 0
    start = adj.indptr[:-1][has]
    for _ in range(rings):
        near = np.maximum.reduceat(dist[adj.indices], start) if len(start) else dist[has]
        dist[has] = np.maximum(dist[has], near)
    # a face with no vertex inside its borders (a coarse export's two triangles) says
    # nothing of its width: taken as wide
    return 2.0 * np.where(dist > 0.0, dist, reach)


def normal_turn(vertices, normals, faces) -> np.ndarray:
    """Per vertex (V,): the largest turn of the normal per unit length along its edges
    (|n_j - n_i| / |x_j - x_i|, 1 / model units) -- about the larger principal curvature
    where the normals are smooth, 0 on a flat face whatever its borders."""
    v = np.asarray(vertices, np.float64)
    n = np.asarray(normals, np.float64)
    f = np.asarray(faces, np.int64)
    i = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    j = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    k = np.linalg.norm(n[j] - n[i], axis=1) / np.maximum(np.linalg.norm(v[j] - v[i], axis=1), 1e-12)
    out = np.zeros(len(v))
    np.maximum.at(out, i, k)
    np.maximum.at(out, j, k)
    return out


def draw_on_surface(eng, fbo, prog, buf, blend: bool) -> None:
    """The mesh's phase stream ``buf`` drawn with ``prog`` over the z-buffer already in
    ``fbo`` (depth ``<=``, pulled a little toward the eye, depth not written), optionally
    blended as premultiplied colour over what is there; GL state restored after."""
    import moderngl

    ctx = eng.ctx
    flags = moderngl.DEPTH_TEST | (moderngl.BLEND if blend else 0)
    ctx.enable(flags)
    ctx.depth_func = "<="
    ctx.polygon_offset = (-1.0, -4.0)
    if blend:
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
    fbo.depth_mask = False
    try:
        eng.draw_triangles(buf.vao(prog), 0, buf.count // 3)
    finally:
        fbo.depth_mask = True
        ctx.polygon_offset = (0.0, 0.0)
        ctx.depth_func = "<"
        if blend:
            ctx.blend_func = moderngl.DEFAULT_BLENDING
        ctx.disable(flags)


class HatchPass(PassKind):
    """Strokes over the target written before (its one non-G-buffer input)."""

    @classmethod
    def param_schema(cls, spec: PassSpec) -> dict[str, Field]:
        return {
            "direction": param("choice", "curvature", "stroke direction: `curvature` follows the principal "
                               "curvature directions (smoothed; along or square to a CAD part's feature "
                               "lines); `uv` the mesh's UVs (tonal art map; object axes where it has none); "
                               "`axes` object-space axes (tonal art map, triplanar)",
                               choices=("curvature", "uv", "axes")),
            "direction_smooth": param("float", 0.15, "smoothing length of the curvature directions, in model "
                                      "units (the model spans 2; more = calmer strokes)", (0.005, 2.0)),
            "stroke_width": param("float", 1.6, "stroke width: pixels at a 1024-px image height (curvature), "
                                  "texels (tonal art map)", (0.5, 6.0)),
            "max_darkness": param("float", 0.9, "ink coverage of the darkest tone", (0.1, 0.98)),
            "cross_from": param("float", 0.5, "ink coverage from which a second, crossing stroke direction is "
                                "added (1 = never)", (0.0, 1.0)),
            "ink": param("color", "#141414", "ink colour"),
            "exposure": param("float", 1.0, "scales the lit intensity before it picks the tones", (0.1, 4.0)),
            "gray_threshold": param("float", 0.9, "values lighter than this become paper white", (0.0, 1.0)),
        }

    @classmethod
    def check_spec(cls, spec: PassSpec) -> None:
        if len([t for t in spec.inputs.values() if not t.startswith("gbuffer.")]) > 1:
            raise ValueError(f"pass {spec.name!r} (kind hatch) draws over one input")

    @classmethod
    def prepare(cls, spec: PassSpec, config, mesh) -> None:
        p = config.params
        if p["direction"] == "curvature":
            hatch_stream(mesh, float(p["direction_smooth"]), int(config.render["seed"]))

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx)
        under = [t for t in ctx.spec.inputs.values() if not t.startswith("gbuffer.")]
        self.under = under[0] if under else "out"
        self.program = ctx.program(ctx.shader_path(None, "hatch.glsl"))

    def needs(self) -> set[str]:
        return {"gbuffer.light"} if self.ctx.params["direction"] == "curvature" else set()

    def run(self, frame: Frame) -> None:

        under = self.input(frame, self.under)
        p = self.ctx.params
        if p["direction"] != "curvature":
            frame.targets[self.output] = under
            return
        eng = self.ctx.engine
        ctx = eng.ctx
        seed = int(self.ctx.config.render["seed"])
        smooth = float(p["direction_smooth"])
        data = hatch_stream(frame.mesh, smooth, seed)
        buf = frame.mesh_gpu.extra(("hatch-phases", smooth, seed),
                                   lambda: VertexStream(ctx, data["corners"], ("4f 2f", "in_position", "in_phase")))
        # strokes are drawn into the target under them: it is not read while drawn
        fbo = eng.fbo((under,), frame.targets[ZBUFFER])
        fbo.use()
        fbo.viewport = (0, 0, *frame.size)
        prog = self.program
        values = dict(frame.uniforms)
        values.update({
            "gbuffer_light": 0, "u_width": frame.width_px(p["stroke_width"]), "u_period": float(data["period"][0]),
            "u_max_darkness": p["max_darkness"], "u_cross_from": p["cross_from"], "u_ink": tuple(p["ink"]),
            "u_exposure": p["exposure"], "u_gray_threshold": p["gray_threshold"],
        })
        frame.targets["gbuffer.light"].use(0)
        set_uniforms(prog, values)
        draw_on_surface(eng, fbo, prog, buf, blend=True)
        frame.targets[self.output] = under


class PhasesPass(PassKind):
    """The mesh rasterised again, with the hatch field's two stripe phases per corner
    (``in_phase``; ``u_period`` model units per 2 pi of phase at level 0), through the
    style's shader (``shader``; it gets the style's parameters and textures) into a target
    of its own at the output size (``u_field_scale`` internal pixels per pixel of it),
    cleared to 0 where no visible surface is drawn.  A surface texture that follows the
    form (charcoal's streaks) reads it in the pass after."""

    receives_param_uniforms = True

    @classmethod
    def param_schema(cls, spec: PassSpec) -> dict[str, Field]:
        return {
            "direction_smooth": param("float", 0.15, "smoothing length of the curvature directions the strokes "
                                      "follow, in model units (the model spans 2; more = calmer strokes)",
                                      (0.005, 2.0)),
        }

    @classmethod
    def prepare(cls, spec: PassSpec, config, mesh) -> None:
        hatch_stream(mesh, float(config.params["direction_smooth"]), int(config.render["seed"]))

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx)
        self.program = ctx.program(ctx.shader_path(ctx.spec.shader))
        self.active = {u: t for u, t in ctx.spec.inputs.items() if self.program.get(u, None) is not None}
        self._depth: dict[tuple[int, int], object] = {}

    def needs(self) -> set[str]:
        return {t for t in self.active.values() if t.startswith("gbuffer.")}

    def run(self, frame: Frame) -> None:

        eng = self.ctx.engine
        ctx = eng.ctx
        seed = int(self.ctx.config.render["seed"])
        smooth = float(self.ctx.params["direction_smooth"])
        data = hatch_stream(frame.mesh, smooth, seed)
        buf = frame.mesh_gpu.extra(("hatch-phases", smooth, seed),
                                   lambda: VertexStream(ctx, data["corners"], ("4f 2f", "in_position", "in_phase")))
        # at the output size (a quarter of the fragments at 2x2 supersampling: the field is
        # smooth at that scale) against a depth buffer of its own; supersampled, the pass
        # after reads it at its pixel's output pixel
        size = frame.out_size
        out = self.ctx.output_target(size)
        if size == frame.size:
            clear = eng.fbo((out,))
            clear.use()
            clear.viewport = (0, 0, *size)
            clear.clear(0.0, 0.0, 0.0, 0.0)
            fbo = eng.fbo((out,), frame.targets[ZBUFFER])
        else:
            depth = self._depth.get(size)
            if depth is None:
                depth = self._depth[size] = ctx.depth_texture(size)
            fbo = eng.fbo((out,), depth)
            fbo.use()
            fbo.viewport = (0, 0, *size)
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        fbo.use()
        fbo.viewport = (0, 0, *size)
        prog = self.program
        values = dict(frame.uniforms)
        values.update(self.ctx.param_uniforms)
        values["u_period"] = float(data["period"][0])
        values["u_field_scale"] = float(frame.size[1]) / float(size[1])   # internal pixels per pixel here
        textures = {u: self.input(frame, t) for u, t in self.active.items()}
        for uname in self.ctx.textures:      # (made on first use: only those it samples)
            if prog.get(uname, None) is not None:
                textures[uname] = self.ctx.textures[uname]
        for unit, (uname, tex) in enumerate(textures.items()):
            tex.use(unit)
            values[uname] = unit
        set_uniforms(prog, values)
        if size == frame.size:
            draw_on_surface(eng, fbo, prog, buf, blend=False)
        else:
            import moderngl

            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<"
            try:
                eng.draw_triangles(buf.vao(prog), 0, buf.count // 3)
            finally:
                ctx.disable(moderngl.DEPTH_TEST)
        frame.targets[self.output] = out
