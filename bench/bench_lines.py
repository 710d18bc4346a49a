#!/usr/bin/env python3
"""Feature lines at scale: per-mesh extraction, per-view work, frames of `lines`.

    python bench/bench_lines.py [MESH] [--subdivide 2] [--size 1024] [--ssaa 2] [--views 8]

The mesh (default: the Stanford bunny from ../shared/meshes, else the built-in
sample) is Loop-subdivided ``--subdivide`` times (twice: about 1.1M faces for the
bunny) and prints a table:

- per mesh, once: load into MeshData, feature-edge extraction (creases, boundaries,
  borders on the welded topology), the crease decision, corner normals;
- per view: silhouette edges, contours, the frame's lines, its strokes;
- per frame: a `lines` render (lines + depth-buffer visibility) and an `edges`
  render, next to `shaded` as the baseline, render only (no PNG encoding);
- SVG: visibility readback, chaining and writing of one view.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from benchutil import add_json_argument, report, timed

HERE = Path(__file__).resolve().parent
DEFAULT_MESH = HERE.parent.parent / "shared" / "meshes" / "stanford-bunny.obj"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mesh", nargs="?", default=str(DEFAULT_MESH) if DEFAULT_MESH.exists() else None)
    ap.add_argument("--subdivide", type=int, default=2, help="Loop subdivisions before timing")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--ssaa", type=int, default=2)
    ap.add_argument("--views", type=int, default=8)
    add_json_argument(ap)
    args = ap.parse_args()

    import trimesh

    from nprcli.camera import turntable_azimuths
    from nprcli.config import size_scale
    from nprcli.geometry.contours import piecewise_contours
    from nprcli.geometry.creases import crease_chains
    from nprcli.geometry.features import CREASE, extract_feature_edges, silhouette_edges
    from nprcli.lines.settings import LineSettings
    from nprcli.lines.sources import SOURCES, feature_edges, merge, mesh_corner_normals, view_of
    from nprcli.lines.strokes import build_strokes
    from nprcli.mesh import from_trimesh
    from nprcli.renderer import Renderer
    from nprcli.svg import write_svg_text

    if args.mesh:
        tm = trimesh.load(args.mesh, force="mesh", process=False)
    else:
        from nprcli.sample import sample_mesh

        s = sample_mesh()
        tm = trimesh.Trimesh(s.vertices, s.faces, process=False)
    v, f = np.asarray(tm.vertices), np.asarray(tm.faces)
    t_sub, (v, f) = timed(lambda: _subdivide(v, f, args.subdivide))
    rows = []
    t_load, md = timed(lambda: from_trimesh(trimesh.Trimesh(v, f, process=False), name="bench"))
    rows.append(("per mesh", "MeshData (normalise, weld, crease-split normals)", t_load))
    t_fe, fe = timed(lambda: extract_feature_edges(md.vertices, md.faces, md.face_object, md.face_material, 40.0),
                     repeat=3)
    rows.append(("per mesh", f"feature edges ({len(fe)} edges)", t_fe))
    cand = np.flatnonzero((fe.kind & CREASE) != 0)
    t_ch, keep = timed(lambda: crease_chains(md.vertices, fe.edges[cand], fe.dihedral[cand]), repeat=3)
    rows.append(("per mesh", f"crease chains ({int(keep.sum())} of {len(cand)} candidates)", t_ch))
    feature_edges(md, 40.0)
    t_cn, (field, split) = timed(lambda: mesh_corner_normals(md, 40.0))
    rows.append(("per mesh", f"corner normal field, split edges ({len(split.edges)})", t_cn))

    r = Renderer(md, "lines", size=(args.size, args.size), ssaa=args.ssaa)
    r.render_frame()
    lines_pass = r.pipeline.passes[-1]
    params = lines_pass.ctx.params
    sources = [SOURCES[n] for n in lines_pass.source_names(lines_pass.ctx.spec)]
    cams = [r.camera(az, over="turn") for az in turntable_azimuths(args.views)]
    sil_t, con_t, seg_t, str_t = [], [], [], []
    n_sil = n_con = n_str = 0
    size = (args.size * args.ssaa,) * 2
    for cam in cams:
        view = view_of(cam)
        t, sil = timed(lambda view=view: silhouette_edges(fe, None, view.position))
        sil_t.append(t)
        n_sil += len(sil)
        t, con = timed(lambda view=view: piecewise_contours(md.vertices, md.faces, field, split, fe,
                                                                 view.position))
        con_t.append(t)
        n_con += len(con[0])
        settings = LineSettings.from_params(params, sources, size_scale(r.config.render, cam.height))
        t, lines = timed(lambda view=view, settings=settings: merge(
            [src.select(md, view, params, settings.enabled) for src in sources if src.enabled(params)]))
        seg_t.append(t)
        t, st = timed(lambda cam=cam, lines=lines, settings=settings: build_strokes(
            lines, md, cam, size, args.ssaa * 1.0, args.ssaa, settings.widths, r.config.params,
            np.array([0.0, 0.0, 1.0])))
        str_t.append(t)
        n_str += len(st)
    rows.append(("per view", f"silhouette edges (~{n_sil // len(cams)} per view)", float(np.mean(sil_t))))
    rows.append(("per view", f"contours (~{n_con // len(cams)} segments)", float(np.mean(con_t))))
    rows.append(("per view", "the frame's lines (select, merge)", float(np.mean(seg_t))))
    rows.append(("per view", f"strokes (chain, project, smooth, widths; ~{n_str // len(cams)})",
                 float(np.mean(str_t))))

    for style in ("shaded", "lines", "edges"):
        r.restyle(style, size=(args.size, args.size), ssaa=args.ssaa)
        r.render_frame()  # compile, per-mesh caches, first upload: not timed
        frames = [r.render_frame(az).seconds for az in turntable_azimuths(args.views)]
        rows.append(("per frame", f"{style} render ({args.size}px, ssaa {args.ssaa})", float(np.mean(frames))))

    r.restyle("lines", size=(args.size, args.size), ssaa=args.ssaa)
    cam = r.camera()
    out = Path(tempfile.mkdtemp(prefix="npr-bench-")) / "lines.svg"
    r.pipeline.render(r.mesh, cam)
    t_svg, _ = timed(lambda: write_svg_text(out, r.vector_lines(cam).svg_text()))
    rows.append(("per view", f"SVG: visibility, chaining, writing ({out.stat().st_size // 1024} KiB)", t_svg))

    report("lines", ["when", "what", "seconds"], [[w, what, round(s, 4)] for w, what, s in rows], args.json,
           notes=[f"mesh {args.mesh or 'built-in sample'}, Loop-subdivided {args.subdivide}x in {t_sub:.1f} s: "
                  f"{len(md.faces)} faces, {len(md.vertices)} vertices"])

def _subdivide(v, f, times: int):
    import trimesh

    for _ in range(times):
        v, f = trimesh.remesh.subdivide_loop(v, f)
    return v, f


if __name__ == "__main__":
    main()
