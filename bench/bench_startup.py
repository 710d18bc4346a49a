#!/usr/bin/env python3
"""Cold start: a fresh `npr render --style toon` of the built-in sample, whole command.

    python bench/bench_startup.py [--runs 5] [--style toon]

Prints the median and best wall-clock seconds of the command (interpreter start,
imports, GL context, sample mesh, shader compile, render, PNG write), the same for a
bare ``python -c "import numpy, PIL.Image, moderngl, click"`` (the floor any tool
built on these pays), and the imports that cost most (``python -X importtime``,
cumulative microseconds, top level only).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(cmd: list[str], env: dict) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--style", default="toon")
    ap.add_argument("--top", type=int, default=12)
    opts = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="npr-bench-start-"))
    env = dict(os.environ)
    out = str(tmp / "s.png")
    cmd = [sys.executable, "-m", "nprcli", "render", "--style", opts.style, "-o", out, "-q"]
    timed(cmd, env)                 # resource caches and the OS file cache warm, as for a user
    npr = [timed(cmd, env) for _ in range(opts.runs)]
    bare = [timed([sys.executable, "-c", "import numpy, PIL.Image, moderngl, click"], env) for _ in range(opts.runs)]
    res = subprocess.run([sys.executable, "-X", "importtime", *cmd[1:]], env=env, capture_output=True, text=True)
    rows = []
    for line in res.stderr.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        _, cum, name = line.split("|")
        if name.startswith("   "):         # nested imports: counted in their parent's total
            continue
        try:
            rows.append((int(cum), name.strip()))
        except ValueError:
            continue
    rows.sort(reverse=True)
    print(f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}")
    print()
    print("| command | median s | best s |")
    print("|---|--:|--:|")
    print(f"| npr render --style {opts.style} (sample, 1024x1024) | {statistics.median(npr):.3f} | {min(npr):.3f} |")
    print(f"| python -c 'import numpy, PIL.Image, moderngl, click' | {statistics.median(bare):.3f} | {min(bare):.3f} |")
    print()
    print("| import (top level) | cumulative ms |")
    print("|---|--:|")
    for cum, name in rows[:opts.top]:
        print(f"| {name} | {cum / 1000:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
