#!/usr/bin/env python3
"""What ``--layers`` costs: a `lines` frame with and without its layers.

    python bench/bench_layers.py [MESH ...] [--size 512] [--views 6] [--repeat 3]

For each mesh (default: fandisk, the Stanford bunny and spot from ../shared/meshes where
they are, else the built-in sample) renders ``--views`` views of the `lines` style over a
turn (the per-mesh analysis done before timing) and prints a table: per view, the best of
``--repeat`` of

- ``plain``: the frame rendered and read back, and its PNG encoded;
- ``layers``: the same with ``layers = true``: the frame, a mask per line type, the depth,
  normal, ids and N.V maps read back and converted, and every file encoded (PNG masks,
  ``.npy`` maps: a header and the array's memory, which the writers write unjoined) --
  what a batch worker does before writing;
- the ratios, and the bytes of one view's files.

Wall time and the process's CPU time (llvmpipe rasterises on this process's threads) are
both given: on a machine shared with other work the CPU time is the steadier measure.

Nothing is written to disk (encoding into memory), so the numbers do not depend on the
disk.  ``--extra`` also turns on the curvature ridges and apparent ridges (their layers
and their lines in both columns).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from benchutil import add_json_argument, report

HERE = Path(__file__).resolve().parent
SHARED = HERE.parent.parent / "shared" / "meshes"
DEFAULT_MESHES = [SHARED / "fandisk.obj", SHARED / "stanford-bunny.obj", SHARED / "spot" / "spot_triangulated.obj"]


def view_costs(runs, azimuths, repeat: int) -> list[tuple[float, float, int]]:
    """Per (renderer, encode) of ``runs``: (median over the views of the best wall time of
    ``repeat``, the same of the process's CPU time -- llvmpipe's threads included, and
    what other processes on a shared machine do not change --, bytes of a view's files).
    The runs alternate view by view, so a change in the machine's load hits them alike."""
    wall = [[] for _ in runs]
    cpu = [[] for _ in runs]
    nbytes = [0] * len(runs)
    for az in azimuths:
        best = [[float("inf"), float("inf")] for _ in runs]
        for _ in range(repeat):
            for k, (r, encode) in enumerate(runs):
                t, c = time.perf_counter(), time.process_time()
                fr = r.render_frame(az, 20.0, over="turn")
                nbytes[k] = encode(fr)
                best[k][0] = min(best[k][0], time.perf_counter() - t)
                best[k][1] = min(best[k][1], time.process_time() - c)
        for k in range(len(runs)):
            wall[k].append(best[k][0])
            cpu[k].append(best[k][1])
    return [(statistics.median(w), statistics.median(c), n) for w, c, n in zip(wall, cpu, nbytes)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("meshes", nargs="*")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--views", type=int, default=6)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--extra", action="store_true", help="also curvature ridges and apparent ridges")
    add_json_argument(ap)
    ap.add_argument("--plain-heap", action="store_true",
                    help="leave the C heap as it is (the CLI and batch workers keep freed frame buffers)")
    args = ap.parse_args()

    from nprcli.camera import turntable_azimuths
    from nprcli.heap import keep_freed_memory

    if not args.plain_heap:
        keep_freed_memory()
    try:
        from nprcli.fileio import Chunks
    except ImportError:     # an earlier npr (compared against): its files are bytes
        Chunks = ()
    from nprcli.output import image_bytes, layer_files
    from nprcli.renderer import Renderer

    meshes = args.meshes or [str(p) for p in DEFAULT_MESHES if p.exists()] or [None]
    sets = ["params.curvature_ridges=true", "params.apparent_ridges=true"] if args.extra else []
    azimuths = turntable_azimuths(args.views, 15.0)
    out = Path("/tmp/bench-layers.png")

    def plain(fr):
        return len(image_bytes(fr.image, out, compress_level=1))

    def layered(fr):
        files, _ = layer_files(out, fr.layers, 1)
        return len(image_bytes(fr.image, out, compress_level=1)) + sum(
            b.nbytes if isinstance(b, Chunks) else len(b) for _, b in files)

    rows = []
    for mesh in meshes:
        name = Path(mesh).stem if mesh else "sample"
        kw = dict(style="lines", size=(args.size, args.size), set=sets)
        with Renderer(mesh, **kw) as a, Renderer(mesh, layers=True, **kw) as b:
            faces = a.mesh.n_faces
            a.render_frame(0.0, 20.0, over="turn")            # per-mesh analysis, programs
            b.render_frame(0.0, 20.0, over="turn")
            (tp, cp, n_plain), (tl, cl, n_layers) = view_costs([(a, plain), (b, layered)], azimuths, args.repeat)
            n_files = 1 + len(b.render_frame(0.0, 20.0, over="turn").layers)
        rows.append([name, faces, round(tp * 1e3, 1), round(tl * 1e3, 1), round(tl / tp, 2), round(cp * 1e3, 1),
                     round(cl * 1e3, 1), round(cl / cp, 2), n_plain, n_layers, n_files])

    report("layers", ["mesh", "faces", "plain ms", "all layers ms", "ratio", "plain CPU ms", "layers CPU ms",
                      "CPU ratio", "plain bytes", "layers bytes", "layer files"], rows, args.json,
           notes=[f"lines at {args.size}x{args.size}, {args.views} views, best of {args.repeat}, median over views"
                  f"{' (+ curvature and apparent ridges)' if args.extra else ''}"])

if __name__ == "__main__":
    main()
