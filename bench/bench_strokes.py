#!/usr/bin/env python3
"""The line styles' CPU work of one view: sources, merge, chaining and stroke building.

    python bench/bench_strokes.py [MESH ...] [--styles lines,suggestive] [--size 1024]
                                  [--views 24] [--repeat 3] [--threads 1,2]

For each mesh and style: the strokes of ``--views`` views of a turntable (the per-mesh
analysis built first and not timed), ms a view as the best of ``--repeat`` passes; with
``--threads 2`` also the rate when two threads share the views (numpy releases the GIL in
its loops, so this says what a helper thread could add).  On a GPU host this work is what
bounds the line styles' frame rate.  The default meshes are the Stanford bunny and the
fandisk from ../shared/meshes.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from benchutil import add_json_argument, report  # noqa: E402

SHARED = HERE.parent.parent / "shared" / "meshes"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("meshes", nargs="*", default=[str(SHARED / m) for m in ("stanford-bunny.obj", "fandisk.obj")
                                                   if (SHARED / m).exists()] or [None])
    ap.add_argument("--styles", default="lines,suggestive")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--views", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", default="1", help="comma-separated thread counts to time (e.g. 1,2)")
    add_json_argument(ap)
    args = ap.parse_args()

    from nprcli.lines.ahead import view_strokes
    from nprcli.renderer import Renderer

    threads = [int(t) for t in args.threads.split(",")]
    rows = []
    for mesh in args.meshes:
        for style in args.styles.split(","):
            r = Renderer(mesh, style, size=(args.size, args.size))
            for _ in r.turntable(2):          # the per-mesh analysis, compiles: not timed
                pass
            lp = r.pipeline.passes[-1]
            names = lp.source_names(lp.ctx.spec)
            cams = [r.camera(az, None, over="turn") for az in np.linspace(0, 360, args.views, endpoint=False)]
            light = np.array([0.3, 0.5, 0.8])

            def work(cs, lp=lp, names=names, r=r, light=light):
                for c in cs:
                    view_strokes(names, lp.ctx.params, r.config.render, r.mesh, c, (args.size, args.size), 1.0,
                                 1, light)

            work(cams[:2])
            row = [Path(mesh).stem if mesh else "sample", r.mesh.n_faces, style]
            for n in threads:
                best = float("inf")
                for _ in range(args.repeat):
                    parts = [threading.Thread(target=work, args=(cams[i::n],)) for i in range(n)]
                    t = time.perf_counter()
                    for p in parts:
                        p.start()
                    for p in parts:
                        p.join()
                    best = min(best, (time.perf_counter() - t) / len(cams) * 1000)
                row.append(round(best, 2))
            rows.append(row)
            r.close()

    columns = ["mesh", "faces", "style", *(f"ms a view, {n} thread{'s' if n > 1 else ''}" for n in threads)]
    report("strokes", columns, rows, args.json,
           notes=[f"{args.views} views at {args.size}x{args.size}, best of {args.repeat}"])


if __name__ == "__main__":
    main()
