#!/usr/bin/env python3
"""The coherent painterly painter: frame-to-frame coherence and the cost of a frame.

    python bench/bench_painterly.py [--meshes bunny fandisk] [--sizes 512 1024 2048]
                                    [--preset NAME] [--time 1024] [--frames 6]

Coherence: the band-pass correlation at the surface motion (tests/coherence.py) of two
turntable frames 3 degrees apart (azimuths 30 and 33, the turn's framing), per mesh and
size.  Cost: CPU seconds (process time, the GL driver included where it is software) of
warm turntable frames at --time pixels, after one frame to warm up; the minimum over
--frames.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))
MESHES = HERE.parent.parent / "shared" / "meshes"
NAMES = {"bunny": "stanford-bunny.obj", "fandisk": "fandisk.obj", "spot": "spot/spot_triangulated.obj",
         "engine": "2CylinderEngine.glb"}


def _path(name: str) -> str:
    return str(MESHES / NAMES[name]) if name in NAMES else name


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", nargs="+", default=["bunny", "fandisk"])
    ap.add_argument("--sizes", nargs="*", type=int, default=[512, 1024, 2048])
    ap.add_argument("--preset", default=None)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--time", type=int, default=0, help="also time warm frames at this size")
    ap.add_argument("--frames", type=int, default=6)
    args = ap.parse_args()

    from coherence import frame, motion_correlation

    from nprcli.renderer import Renderer

    for name in args.meshes:
        for size in args.sizes:
            r = Renderer(_path(name), "painterly", preset=[args.preset] if args.preset else None,
                         size=(size, size), set=list(args.set))
            a = frame(r, 30.0, 0, "turn")
            b = frame(r, 33.0, 1, "turn")
            print(f"{name:8s} {size:5d}^2  coherence {motion_correlation(a, b):.3f}", flush=True)
            r.close()
        if args.time:
            r = Renderer(_path(name), "painterly", preset=[args.preset] if args.preset else None,
                         size=(args.time, args.time), set=list(args.set))
            r.render_frame(0.0, None, 0, over="turn")
            best = []
            for i in range(args.frames):
                t0, w0 = time.process_time(), time.perf_counter()
                r.render_frame(3.0 * (i + 1), None, i + 1, over="turn")
                best.append((time.process_time() - t0, time.perf_counter() - w0))
            cpu = min(b[0] for b in best)
            wall = min(b[1] for b in best)
            print(f"{name:8s} {args.time:5d}^2  warm frame {cpu:.3f} CPU-s (wall {wall:.3f} s), min of {args.frames}",
                  flush=True)
            r.close()


if __name__ == "__main__":
    main()
