#!/usr/bin/env python3
"""Cold start: a fresh `npr render --style toon` of the built-in sample, whole command.

    python bench/bench_startup.py [--runs 5] [--style toon]

Prints the median and best wall-clock seconds and the median CPU seconds (user + system)
of the command (interpreter start, imports, GL context, sample mesh, shader compile,
render, PNG write), the same for a bare ``python -c "import numpy, PIL.Image, moderngl,
click"`` (the floor any tool built on these pays), the two run alternately, and the
imports that cost most (``python -X importtime``, cumulative microseconds, top level
only).  The package's modules are byte-compiled first, as an install does (a source
checkout run with ``PYTHONDONTWRITEBYTECODE`` would otherwise compile them every run).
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


def timed(cmd: list[str], env: dict) -> tuple[float, float]:
    """(wall s, CPU s of the child: user + system)."""
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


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
    import compileall

    import nprcli

    compileall.compile_dir(str(Path(nprcli.__file__).parent), quiet=1)     # as an install does
    timed(cmd, env)                 # resource caches and the OS file cache warm, as for a user
    npr, bare = [], []
    for _ in range(opts.runs):      # alternated: a machine's load falls on both alike
        npr.append(timed(cmd, env))
        bare.append(timed([sys.executable, "-c", "import numpy, PIL.Image, moderngl, click"], env))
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
    def row(name, runs):
        walls, cpus = [w for w, _ in runs], [c for _, c in runs]
        return [name, round(statistics.median(walls), 3), round(min(walls), 3), round(statistics.median(cpus), 3)]

    table = [row(f"npr render --style {opts.style} (sample, 1024x1024)", npr),
             row("python -c 'import numpy, PIL.Image, moderngl, click'", bare)]
    table.append(["ratio", round(table[0][1] / table[1][1], 2), round(table[0][2] / table[1][2], 2),
                  round(table[0][3] / max(table[1][3], 1e-9), 2)])
    imports = [[name, round(cum / 1000, 1)] for cum, name in rows[:opts.top]]
    report("startup", ["command", "median s", "best s", "median CPU s"], table, opts.json,
           tables={"imports (top level)": (["import", "cumulative ms"], imports)})
    return 0


if __name__ == "__main__":
    sys.exit(main())
