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
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchutil import add_json_argument, report  # noqa: E402


def timed(cmd: list[str], env: dict) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--style", default="toon")
    ap.add_argument("--top", type=int, default=12)
    add_json_argument(ap)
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
    table = [[f"npr render --style {opts.style} (sample, 1024x1024)", round(statistics.median(npr), 3),
              round(min(npr), 3)],
             ["python -c 'import numpy, PIL.Image, moderngl, click'", round(statistics.median(bare), 3),
              round(min(bare), 3)]]
    imports = [[name, round(cum / 1000, 1)] for cum, name in rows[:opts.top]]
    report("startup", ["command", "median s", "best s"], table, opts.json,
           tables={"imports (top level)": (["import", "cumulative ms"], imports)})
    return 0


if __name__ == "__main__":
    sys.exit(main())
