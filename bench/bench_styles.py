#!/usr/bin/env python3
"""Per-style throughput: turntables in steady state and a cold `npr render`.

    python bench/bench_styles.py [MESH] [--size 1024] [--frames 36] [--styles a,b] [--ssaa 2]

Prints a table: for each style, after ``--warmup`` frames (compiles, resources, driver
warm-up), turntable frames/s rendered only (frames in flight, pixels read back and
dropped) and rendered + written (PNG on the writer threads, as `npr turntable` does),
the caller's time per frame, and the end-to-end seconds of a cold `npr render`
subprocess (interpreter start, imports, context, mesh load, shader compile, render,
write).  Default mesh: the Stanford bunny from ../shared/meshes if present, else the
built-in sample.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchutil import add_json_argument, report

HERE = Path(__file__).resolve().parent
DEFAULT_MESH = HERE.parent.parent / "shared" / "meshes" / "stanford-bunny.obj"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mesh", nargs="?", default=str(DEFAULT_MESH) if DEFAULT_MESH.exists() else None)
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--frames", type=int, default=36)
    ap.add_argument("--ssaa", type=int, default=2)
    ap.add_argument("--styles", default=None, help="comma-separated (default: every built-in style)")
    ap.add_argument("--warmup", type=int, default=4, help="frames rendered before timing")
    ap.add_argument("--no-cold", action="store_true", help="skip the cold `npr render` subprocess")
    add_json_argument(ap)
    args = ap.parse_args()

    from nprcli.output import AsyncWriter
    from nprcli.registry import StyleRegistry
    from nprcli.renderer import Renderer

    reg = StyleRegistry()
    styles = args.styles.split(",") if args.styles else [n for n in reg.names() if reg.styles[n].origin == "built-in"]
    size = (args.size, args.size)
    r = None
    rows = []
    out = Path(tempfile.mkdtemp(prefix="npr-bench-"))
    for style in styles:
        if r is None:
            r = Renderer(args.mesh, style, size=size, ssaa=args.ssaa)
        else:
            r.restyle(style, size=size, ssaa=args.ssaa)
        for _ in r.turntable(args.warmup):  # compile + resources + first-frame driver work, not timed
            pass
        t0 = time.perf_counter()
        for _ in r.turntable(args.frames, look_ahead=True):
            pass
        render_only = time.perf_counter() - t0
        render_s = 0.0
        t0 = time.perf_counter()
        with AsyncWriter() as w:
            for fr in r.turntable(args.frames, look_ahead=True):
                render_s += fr.seconds
                w.submit(fr.image, out / style / f"frame_{fr.index:04d}.png",
                         compress_level=r.config.output["compress_level"], grayscale=r.config.output["grayscale"],
                         transparent=r.transparent)
        total = time.perf_counter() - t0
        cold = warm = float("nan")
        if not args.no_cold:
            cmd = [sys.executable, "-m", "nprcli", "render", "--style", style, "--size", f"{args.size}x{args.size}",
                   "--ssaa", str(args.ssaa), "-o", str(out / f"{style}-cold.png"), "--quiet"]
            if args.mesh:
                cmd.insert(4, args.mesh)
            env = dict(os.environ, NPR_CACHE_DIR=str(out / f"cache-{style}"))
            t = time.perf_counter()
            subprocess.run(cmd, check=True, env=env)
            cold = time.perf_counter() - t
            t = time.perf_counter()
            subprocess.run(cmd, check=True, env=env)        # the same again: meshes and resources cached
            warm = time.perf_counter() - t
        rows.append([style, round(args.frames / render_only, 2), round(args.frames / total, 2),
                     round(1000 * render_s / args.frames, 1), round(total, 2),
                     None if cold != cold else round(cold, 2), None if warm != warm else round(warm, 2)])
        print(f"  {style}: {args.frames / render_only:.2f} / {args.frames / total:.2f} frames/s", file=sys.stderr,
              flush=True)
        shutil.rmtree(out / style, ignore_errors=True)

    report("styles", ["style", "render only frames/s", "written frames/s", "caller ms/frame", "written s",
                      "cold render s", "again s"], rows, args.json,
           notes=[f"mesh {args.mesh or 'built-in sample'} ({r.mesh.n_faces} faces); {args.frames}-frame turntable "
                  f"at {args.size}x{args.size}, ssaa {args.ssaa}",
                  "cold render: a fresh `npr render` process with an empty cache (meshes, resources); again: the "
                  "same command once more, everything cached"])

if __name__ == "__main__":
    main()
