#!/usr/bin/env python3
"""Host and GPU-target memory over a long run of many output sizes.

    python bench/bench_memory.py [--sizes 200] [--style toon]

Renders the built-in sample once at each of N sizes (64..1024 px, each a different
width and height) through one Renderer, and prints peak RSS, the RSS at the end and the
bytes held in render targets.  On llvmpipe, GPU memory is host memory, so RSS shows it.
"""

from __future__ import annotations

import argparse
import resource
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchutil import add_json_argument, report  # noqa: E402


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, default=200)
    ap.add_argument("--style", default="toon")
    add_json_argument(ap)
    args = ap.parse_args()

    from nprcli.renderer import Renderer

    r = Renderer(None, args.style, size=(64, 64))
    r.render_array()
    start = rss_mb()
    rows = []
    for k in range(args.sizes):
        w = 64 + (k * 37) % 961
        h = 64 + (k * 53) % 961
        r.restyle(args.style, size=(w, h))
        r.render_array()
        if (k + 1) % max(1, args.sizes // 5) == 0:
            held = getattr(r.engine, "target_bytes", lambda: sum(
                t.width * t.height * t.components * (4 if t.dtype == "f4" else 2 if t.dtype == "f2" else 1)
                for t in r.engine.targets.values() if hasattr(t, "components")))()
            rows.append([k + 1, round(rss_mb()), round(held / 2**20)])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    report("memory", ["sizes rendered", "RSS MB", "render targets MB"], rows, args.json,
           notes=[f"style {args.style}; RSS after the first frame {start:.0f} MB, peak RSS {peak:.0f} MB"])


if __name__ == "__main__":
    main()
