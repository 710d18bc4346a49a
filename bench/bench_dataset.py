"""A line-drawing dataset batch: N seeded random views per mesh of the `lines` style at
``--size`` with every layer (a mask per line type, depth / normal / ids / N.V maps, the
cameras in the sidecars), the whole `npr batch` command timed.  Prints a table.

    python bench/bench_dataset.py [--meshes DIR] [--views 1700] [--size 512]
                                  [--out /dev/shm/npr-dataset] [--workers auto] [--json]

The default is about 10,000 views over the shared meshes (six): ~4 MB a view at 512^2,
so ``--out`` should be a fast, large folder (a RAM disk where the machine has the
memory); it is removed afterwards.  The first line of the table is the whole command
(interpreter, per-mesh analyses, rendering, writing), the second the batch as its report
times it (from its start to its last file).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from benchutil import add_json_argument, header, report  # noqa: E402

SHARED = HERE.parent.parent / "shared" / "meshes"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=Path, default=SHARED)
    ap.add_argument("--views", type=int, default=1700, help="random views per mesh")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--out", type=Path, default=Path("/dev/shm/npr-dataset"))
    ap.add_argument("--workers", default="auto")
    add_json_argument(ap)
    opts = ap.parse_args()
    meshes = sorted(p.resolve() for p in opts.meshes.rglob("*") if p.suffix.lower() in (".obj", ".glb", ".ply", ".stl"))
    if not meshes:
        print(f"no meshes under {opts.meshes}", file=sys.stderr)
        return 2
    info = header()
    out = opts.out
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    manifest = out / "dataset.toml"
    listed = ", ".join(json.dumps(str(p)) for p in meshes)
    manifest.write_text("[defaults]\nlayers = true\n"
                        f"render = {{ size = [{opts.size}, {opts.size}] }}\n"
                        f"views = {{ random = {opts.views}, seed = 1, elevation_range = [-15, 60] }}\n\n"
                        f"[[jobs]]\nmeshes = [{listed}]\nstyles = [\"lines\"]\n"
                        'output = "{mesh}/view_{frame:05d}.png"\n', encoding="utf-8")
    jobs = [] if opts.workers == "auto" else ["-j", opts.workers]
    t = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "nprcli", "batch", str(manifest), "-o", str(out / "ds"), "-q", *jobs],
                         capture_output=True, text=True)
    sec = time.perf_counter() - t
    if res.returncode != 0:
        print(res.stderr[-3000:], file=sys.stderr)
        return 1
    n_files = n_bytes = 0
    for root, _, files in os.walk(out / "ds"):
        for f in files:
            n_files += 1
            n_bytes += os.path.getsize(os.path.join(root, f))
    batch = json.loads((out / "ds" / "batch-report.json").read_text())
    views = len(meshes) * opts.views
    batch_s = batch.get("seconds")
    shutil.rmtree(out, ignore_errors=True)
    columns = ["job", "views", "seconds", "views/s", "files", "MB", "MB/view"]
    table = [[f"{len(meshes)} meshes x {opts.views} random views, lines + layers, {opts.size}^2", views,
              round(sec, 2), round(views / sec, 1), n_files, round(n_bytes / 1e6, 1), round(n_bytes / 1e6 / views, 2)]]
    if isinstance(batch_s, (int, float)) and batch_s > 0:
        table.append(["(the batch itself, as its report times it)", views, round(batch_s, 2),
                      round(views / batch_s, 1), "", "", ""])
    report("dataset", columns, table, opts.json, info=info)
    return 0


if __name__ == "__main__":
    sys.exit(main())
