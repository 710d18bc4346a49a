#!/usr/bin/env python3
"""CPU work done once per mesh or per parameter set, and the painterly planner.

    python bench/bench_geometry.py [MESH] [--subdivide 2]

Prints a table: mesh loading, feature-edge extraction, curvature and its derivatives
(once per mesh), silhouettes and suggestive contours (per view) on MESH Loop-subdivided
(default: the Stanford bunny twice, about 1.1M faces) and the coherent painterly
mode's surface particles for it (once per mesh and brush set); the stipple point
hierarchy and the hatching direction field and stripe phases (once per mesh) on MESH
itself and on the subdivided one; TAM generation, blue noise, the CET and the charcoal
streaks and paper (once per parameter set, cache disabled); painterly planning at
1024^2 on the `toon` rendering of the sample (per frame).
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np
from benchutil import add_json_argument, report, timed

HERE = Path(__file__).resolve().parent
DEFAULT_MESH = HERE.parent.parent / "shared" / "meshes" / "stanford-bunny.obj"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mesh", nargs="?", default=str(DEFAULT_MESH))
    ap.add_argument("--subdivide", type=int, default=2)
    add_json_argument(ap)
    args = ap.parse_args()
    os.environ["NPR_CACHE_DIR"] = "off"

    import trimesh

    from nprcli.camera import Camera
    from nprcli.geometry import features as F
    from nprcli.geometry.curvature import compute_curvature
    from nprcli.geometry.suggestive import ViewPoint, suggestive_segments
    from nprcli.mesh import load_mesh

    src = trimesh.load(args.mesh, force="mesh")
    src.merge_vertices()
    v, f = src.vertices, src.faces
    if args.subdivide:
        v, f = trimesh.remesh.subdivide_loop(v, f, iterations=args.subdivide)
    tmp = Path(tempfile.mkdtemp(prefix="npr-geom-")) / "mesh.ply"
    trimesh.Trimesh(v, f, process=False).export(str(tmp))
    rows = []
    t, md = timed(lambda: load_mesh(tmp))
    rows.append(("load + normalise + crease normals (once per mesh)", t))
    t, fe = timed(lambda: F.extract_feature_edges(md.vertices, md.faces, md.face_object, md.face_material, 30.0))
    rows.append(("feature edges (once per mesh)", t))
    t, curv = timed(lambda: compute_curvature(md.vertices, md.faces, md.vertex_normals, smooth=0))
    rows.append(("curvature + derivative tensor (once per mesh)", t))
    t, _ = timed(lambda: compute_curvature(md.vertices, md.faces, md.vertex_normals, smooth=5))
    rows.append(("  ... with smooth = 5 (the suggestive default)", t))
    cam = Camera(azimuth=30, elevation=20)
    eye = cam.eye_in_model()
    t, _ = timed(lambda: F.silhouette_edges(fe, None, eye), repeat=3)
    rows.append(("silhouette edges (per view)", t))
    t, _ = timed(lambda: F.smooth_contours(md.vertices, md.faces, md.vertex_normals, eye), repeat=3)
    rows.append(("smooth contours (per view)", t))
    vp = ViewPoint(position=eye)
    t, _ = timed(lambda: suggestive_segments(md.vertices, md.faces, curv, vp), repeat=3)
    rows.append(("suggestive contours (per view)", t))

    from nprcli.camera import framed
    from nprcli.painterly.particles import mesh_particles
    from nprcli.passes.painterly_coherent import px_per_unit

    turn = framed(Camera(azimuth=0, elevation=0, width=1024, height=1024), md, "turn")
    ppu = px_per_unit(turn)             # size pixels per model unit at 1024 px
    t, ps = timed(lambda: mesh_particles(md, ppu, (16.0, 8.0, 4.0), 1.0, 1.0, 0, 4, 16))
    rows.append((f"painterly surface particles, default brushes ({len(ps)}; once per mesh)", t))

    from nprcli.passes import hatch as H
    from nprcli.passes.points import stipple_points

    small = load_mesh(args.mesh)
    # what the stipple pass plans for the bunny's default view at any size (5-px dots at a
    # 1024-px height, 40 % ink), and for 2048^2 with render.pixel_sizes = "absolute"
    counts = (65536, 262144)
    for label, mesh in (("the mesh as given", small), ("subdivided", md)):
        for count in counts:
            t, pts = timed(lambda mesh=mesh, count=count: stipple_points(mesh, count, 0))
            rows.append((f"stipple points, {len(pts['points'])} ({label}, {mesh.n_faces} faces; once per mesh)", t))
        t, _ = timed(lambda mesh=mesh: H.form_curvature(mesh))
        rows.append((f"hatching: curvature of the smoothed form ({label}; once per mesh)", t))
        t, _ = timed(lambda mesh=mesh: H._build_stream(mesh, 0.15, 0))
        rows.append((f"hatching: direction field + 2 stripe phases ({label}; once per mesh)", t))

    from nprcli.resources.charcoal import charcoal_streaks, contrast_enhanced_texture, paper_grain
    from nprcli.resources.screens import blue_noise
    from nprcli.resources.tam import generate_tam

    t, _ = timed(lambda: generate_tam(kind="hatch"))
    rows.append(("hatching TAM, 6 tones x 4 levels, 256^2 (once per parameter set)", t))
    t, _ = timed(lambda: generate_tam(kind="stipple"))
    rows.append(("stipple TAM, defaults (once per parameter set)", t))
    t, _ = timed(lambda: blue_noise(128, seed=1))
    rows.append(("void-and-cluster blue noise 128^2 (once per seed)", t))
    t, _ = timed(lambda: contrast_enhanced_texture(256, 1))
    rows.append(("charcoal CET 256^2 (once per parameter set)", t))
    t, _ = timed(lambda: charcoal_streaks(256, 1))
    rows.append(("charcoal streaks 256^2, 6 levels (once per seed)", t))
    t, _ = timed(lambda: paper_grain(256, 1, uniform=True))
    rows.append(("charcoal paper tooth 256^2, uniform (once per seed)", t))

    from nprcli.painterly import PainterlyParams, plan_strokes
    from nprcli.passes.painterly import _COHERENT_ONLY
    from nprcli.registry import find_preset
    from nprcli.renderer import Renderer

    ref = Renderer(None, "toon", size=(1024, 1024)).render_array()
    rgb = ref[..., :3].astype(np.float32) / 255.0
    for name in ("impressionist", "pointillist"):
        p = PainterlyParams.from_mapping({**{k: v for k, v in find_preset(name).data["params"].items()
                                              if k not in _COHERENT_ONLY}, "flat_gradient": 4.0})
        t, strokes = timed(lambda p=p: plan_strokes(rgb, p, painter=lambda c, b: c))
        rows.append((f"painterly planning 1024^2, {name} ({len(strokes)} strokes; per frame)", t))

    report("geometry", ["step", "seconds"], [[name, round(t, 4)] for name, t in rows], args.json,
           notes=[f"mesh {args.mesh} subdivided {args.subdivide}x -> {md.n_faces} faces, {len(md.vertices)} vertices"])

if __name__ == "__main__":
    main()
