"""Helpers shared by the bench scripts: timing, the header every result carries (commit,
version, CPU, GL renderer, Python), one table printer, and dated result files under
bench/results/ (``--json``) that ``bench/compare.py`` compares."""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "results"


def timed(fn, repeat: int = 1):
    """(best seconds over ``repeat`` calls, the last result) of ``fn()``."""
    best = float("inf")
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def _git(*args: str) -> str:
    try:
        res = subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True, timeout=10)
        return res.stdout.strip() if res.returncode == 0 else ""
    except (OSError, subprocess.SubprocessError):
        return ""


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def header(gl: bool = True) -> dict:
    """Where a result comes from: the commit (with ``+dirty`` for uncommitted changes),
    npr's version, the CPU and its usable cores, the GL renderer (``npr doctor``), Python."""
    commit = _git("rev-parse", "--short=10", "HEAD") or "?"
    if _git("status", "--porcelain", "--untracked-files=no"):
        commit += "+dirty"
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    renderer = "?"
    if gl:
        res = subprocess.run([sys.executable, "-m", "nprcli", "doctor", "--json"], capture_output=True, text=True,
                             cwd=REPO)
        try:
            renderer = json.loads(res.stdout).get("gl", {}).get("renderer", "?")
        except ValueError:
            pass
    try:
        from nprcli import __version__ as version
    except ImportError:
        version = "?"
    return {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "commit": commit, "version": version, "cpu": _cpu(), "cores": cores, "gl_renderer": renderer,
            "python": platform.python_version()}


def print_header(info: dict) -> None:
    print(f"# {info['date']}  commit {info['commit']}  npr {info['version']}")
    print(f"# {info['cpu']}, {info['cores']} cores, {info['gl_renderer']}, Python {info['python']}")


def print_table(columns: list[str], rows: list[list], right: set[int] | None = None) -> None:
    """A Markdown table; ``right``: the columns aligned right (default every numeric one);
    None (not measured) is shown as ``-``."""
    if right is None:
        right = {k for k in range(len(columns))
                 if rows and all(r[k] is None or isinstance(r[k], (int, float)) for r in rows)
                 and any(r[k] is not None for r in rows)}

    def cell(v):
        if v is None:
            return "-"
        return f"{v:.3g}" if isinstance(v, float) and abs(v) < 1000 else f"{v:,}" if isinstance(v, int) else str(v)
    print("| " + " | ".join(columns) + " |")
    print("|" + "|".join("--:" if k in right else "---" for k in range(len(columns))) + "|")
    for r in rows:
        print("| " + " | ".join(cell(v) for v in r) + " |")


def write_result(bench: str, info: dict, columns: list[str], rows: list[list], path: Path | None = None) -> Path:
    """The result as JSON: ``path``, or bench/results/DATE-BENCH-HOST.json by default."""
    if path is None or path.is_dir():
        host = "".join(c if c.isalnum() else "-" for c in f"{info['cores']}core-{info['gl_renderer']}")[:40]
        name = f"{info['date'][:10]}-{bench}-{host}.json"
        path = (path or RESULTS) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"bench": bench, **info, "columns": columns, "rows": rows}, indent=1) + "\n")
    return path


def add_json_argument(ap) -> None:
    """``--json [PATH]`` on an argparse parser: also write the result (a file, or a folder:
    default bench/results/)."""
    ap.add_argument("--json", type=Path, nargs="?", const=RESULTS, default=None,
                    help="also write the result as JSON (a file, or a folder: default bench/results/)")


def report(bench: str, columns: list[str], rows: list[list], json_path: Path | None = None, *,
           gl: bool = True, info: dict | None = None, notes: list[str] = (),
           tables: dict[str, tuple[list[str], list[list]]] | None = None) -> dict:
    """Print a bench's result -- the header, ``notes`` (one ``#`` line each), its table and
    any further ``tables`` ({title: (columns, rows)}) -- and, given ``json_path``
    (``--json``), write it under bench/results/ (the further tables ride along as
    ``tables``; ``bench/compare.py`` compares the main one).  Returns the header."""
    info = info or header(gl)
    print_header(info)
    for note in notes:
        print(f"# {note}")
    print()
    print_table(columns, rows)
    for title, (cols, rws) in (tables or {}).items():
        print(f"\n{title}\n")
        print_table(cols, rws)
    if json_path is not None:
        extra = {"notes": list(notes)} if notes else {}
        if tables:
            extra["tables"] = {t: {"columns": c, "rows": r} for t, (c, r) in tables.items()}
        path = write_result(bench, {**info, **extra}, columns, rows, json_path)
        print(f"\nwrote {path}")
    return info
