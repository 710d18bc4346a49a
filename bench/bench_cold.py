"""The first render of new meshes against the second: cold (an empty cache folder) and
warm, for a batch and for single `npr render` commands.  Prints a table.

    python bench/bench_cold.py [--meshes DIR] [--count 11] [--views 24] [--size 1024]
                               [--styles toon,hatching] [--render-styles toon,hatching,...]
                               [--workers auto] [--analysis 0,auto]

* the batch: ``--count`` meshes (the shared meshes and deterministic variants, as in
  bench_batch.py) x ``--styles`` x ``--views`` at ``--size``, cold with each
  ``NPR_ANALYSIS_PROCS`` value of ``--analysis`` (0 = no look-ahead pool; auto = by the
  cores), then warm;
* single renders: `npr render MESH --style S` of the bunny at ``--size``, cold, as a new
  mesh (the style's resources cached by an earlier render of another mesh, the bunny's
  analyses not: the first render of a new mesh for a user who has run the style before),
  then warm.

Every time is the wall-clock time of the whole command, as a user sees it.  The cache
folder is ``XDG_CACHE_HOME`` (npr's and Mesa's shader cache), fresh for each cold run.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from bench_batch import make_meshes  # noqa: E402
from benchutil import add_json_argument, header, report  # noqa: E402


def npr(args, cache: Path, env_extra: dict | None = None) -> float:
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), **(env_extra or {})}
    env.pop("NPR_CACHE_DIR", None)
    t = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "nprcli", *args], capture_output=True, text=True, env=env)
    dt = time.perf_counter() - t
    if res.returncode != 0:
        raise RuntimeError(f"npr {' '.join(args)} failed ({res.returncode}): {res.stderr[-2000:]}")
    return dt


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=Path, default=REPO.parent / "shared" / "meshes")
    ap.add_argument("--count", type=int, default=11)
    ap.add_argument("--views", type=int, default=24)
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--styles", default="toon,hatching")
    ap.add_argument("--render-styles", default="toon,hatching,stipple,suggestive,painterly")
    ap.add_argument("--workers", default="auto", help="batch workers (auto: npr's default)")
    ap.add_argument("--analysis", default="0,auto", help="NPR_ANALYSIS_PROCS values of the cold batch")
    ap.add_argument("--skip-batch", action="store_true")
    ap.add_argument("--skip-render", action="store_true")
    add_json_argument(ap)
    opts = ap.parse_args()
    info = header()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        meshes = make_meshes(opts.meshes, tmp / "meshes")[:opts.count]
        styles = opts.styles.split(",")
        jobs = [] if opts.workers == "auto" else ["-j", opts.workers]
        if not opts.skip_batch:
            manifest = tmp / "jobs.toml"
            listed = ", ".join(json.dumps(str(p)) for p in meshes)
            manifest.write_text(f'[defaults]\nrender = {{ size = [{opts.size}, {opts.size}] }}\n\n[[jobs]]\n'
                                f'meshes = [{listed}]\nstyles = {json.dumps(styles)}\n'
                                f'views = {{ frames = {opts.views}, elevation = 20 }}\n'
                                'output = "{mesh}/{style}/frame_{frame:04d}.png"\n')
            frames = len(meshes) * len(styles) * opts.views
            last = None
            for procs in opts.analysis.split(","):
                cache = tmp / f"cache-{procs}"
                extra = {} if procs == "auto" else {"NPR_ANALYSIS_PROCS": procs}
                sec = npr(["batch", str(manifest), "-o", str(tmp / f"out-{procs}"), "-q", *jobs], cache, extra)
                job = f"batch {len(meshes)} meshes x {'+'.join(styles)} x {opts.views}"
                rows.append((job, f"cold, analysis {procs}", frames, sec))
                last = cache
            sec = npr(["batch", str(manifest), "-o", str(tmp / "out-warm"), "-q", *jobs], last)
            rows.append((f"batch {len(meshes)} meshes x {'+'.join(styles)} x {opts.views}", "warm", frames, sec))
        if not opts.skip_render:
            bunny = next((p for p in meshes if p.stem == "bunny"), meshes[0])
            for style in opts.render_styles.split(","):
                cache = tmp / f"cache-r-{style}"
                size = f"{opts.size}x{opts.size}"
                cold = npr(["render", str(bunny), "--style", style, "--size", size, "-o", str(tmp / "r.png"), "-q"],
                           cache)
                warm = npr(["render", str(bunny), "--style", style, "--size", size, "-o", str(tmp / "r.png"), "-q"],
                           cache)
                # a new mesh where the style has run before: its resources (tonal art maps,
                # compiled shaders) cached by a render of the built-in sample, the mesh's
                # analyses not
                fresh = tmp / f"cache-n-{style}"
                npr(["render", "--style", style, "--size", "64x64", "-o", str(tmp / "s.png"), "-q"], fresh)
                new = npr(["render", str(bunny), "--style", style, "--size", size, "-o", str(tmp / "r.png"), "-q"],
                          fresh)
                rows.append((f"render {bunny.stem} {size}", f"{style} cold", 1, cold))
                rows.append((f"render {bunny.stem} {size}", f"{style} new mesh", 1, new))
                rows.append((f"render {bunny.stem} {size}", f"{style} warm", 1, warm))
                shutil.rmtree(cache, ignore_errors=True)
                shutil.rmtree(fresh, ignore_errors=True)
    columns = ["job", "run", "frames", "seconds", "frames/s"]
    table = [[job, run, n, round(sec, 3), round(n / sec, 2)] for job, run, n, sec in rows]
    report("cold", columns, table, opts.json, info=info)
    return 0


if __name__ == "__main__":
    sys.exit(main())
