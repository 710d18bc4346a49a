#!/usr/bin/env python3
"""Cost against face count, 10k to 2.2M faces, in one run on one machine.  Prints tables.

    python bench/bench_scaling.py [MESH] [--sizes 10k,35k,...,2.2M] [--max-faces 1.2M]
                                  [--frames 3] [--repeat 2] [--skip-cold] [--keep DIR]

MESH (default ../shared/meshes/stanford-bunny.obj) is made into a series of meshes
near each target face count: the mesh itself, vertex-clustered (``_cluster`` of
bench_batch.py) to fewer faces, and Loop-subdivided (``trimesh.remesh.subdivide_loop``)
to more (a clustered base subdivided where that lands nearer the target), each
written as binary PLY to a temporary folder.  For each:

* once per mesh: ``nprcli.mesh.load_mesh`` with an empty mesh cache (read, normalise,
  weld, normals, the convex hull the framing and the cache entry need), the background
  write of its cache entry (waited for, timed apart; the entry's size), and
  ``load_mesh`` again from that entry (cache warm); what the first ``toon`` frame costs
  over a steady one (vertex upload); for ``lines`` the per-mesh analysis its first frame
  triggers (the builds of ``MeshData.derived``, timed one by one) and its first frame
  over a steady one;
* per frame, steady state: ``Renderer.render_frame`` at 1024x1024 for ``toon`` and
  ``lines`` after a warm-up frame (best of ``--frames``, and the spread);
* the whole command ``npr render MESH --style toon --size 1024x1024`` in a fresh process
  (start-up, imports, load, auto side, compile, render, write), first with an empty
  cache folder (``NPR_CACHE_DIR``: the mesh parsed and its entry written, resources
  built) and then the same command again (cache warm), each with its peak host memory
  (max RSS, from ``os.wait4`` in a small launcher process);
* the GPU vertex buffers as uploaded (``r_positions``, ``r_normals``, ``r_uvs``,
  ``r_colors``, ``r_ids``, ``r_indices``; an array that does not vary over the mesh is
  one row), peak RSS / buffers, and the growth of peak RSS over the smallest mesh's / the
  growth of the buffers (host bytes per vertex-buffer byte), also against the buffers of
  every attribute per vertex (60 bytes a vertex, the layout before one-row attributes).

A second table divides each cost's growth from the previous size by the growth in
faces: 1.0 is linear, above it worse than linear.  Nothing is written outside the
temporary folder unless ``--keep`` (which keeps the meshes and a frame of each); every
cache folder, this process's included, is a new one in the temporary folder, so the
user's cache is neither read nor written.  The default sizes take about 3 minutes and
2.3 GB peak on 2 cores with llvmpipe, half of it the 2.2M-face mesh (``--max-faces 1.2M``
leaves it out); ``--repeat 1`` halves it.
"""

from __future__ import annotations

import argparse
import gc
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_batch import _cluster
from benchutil import add_json_argument, header, print_header, report

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DEFAULT_MESH = REPO.parent / "shared" / "meshes" / "stanford-bunny.obj"
DEFAULT_SIZES = "10k,35k,70k,140k,280k,560k,1.1M,2.2M"
SIZE = 1024
BUFFERS = ("r_positions", "r_normals", "r_uvs", "r_colors", "r_ids", "r_indices")


def uploaded_bytes(a) -> int:
    """Bytes of ``a`` in the GPU's buffers: one row where it does not vary (a one-row view)."""
    from nprcli.mesh import constant_row

    row = constant_row(a)
    return int(a.nbytes if row is None else row.nbytes)


def parse_count(text: str) -> int:
    """'35k' -> 35000, '1.1M' -> 1100000, '5000' -> 5000."""
    t = text.strip().lower()
    mult = {"k": 1_000, "m": 1_000_000}.get(t[-1:], 1)
    return int(round(float(t[:-1] if mult > 1 else t) * mult))


# --------------------------------------------------------------------------- meshes

def cluster_to(mesh, target: int):
    """Vertex-cluster ``mesh`` to about ``target`` faces (bisection on the grid size)."""
    lo, hi = 4, 4096
    best = None
    for _ in range(14):
        cells = (lo + hi) // 2
        m = _cluster(mesh, cells)
        if best is None or abs(len(m.faces) - target) < abs(len(best.faces) - target):
            best = m
        if abs(len(m.faces) - target) < 0.03 * target or hi - lo <= 1:
            break
        if len(m.faces) < target:
            lo = cells
        else:
            hi = cells
    return best


def make_series(src: Path, targets: list[int], out: Path) -> list[dict]:
    """One binary PLY per target face count: [{"path", "faces", "how"}]."""
    import trimesh
    from trimesh.remesh import subdivide_loop

    base = trimesh.load(str(src), force="mesh", process=False)
    f0 = len(base.faces)
    bases: dict[int, object] = {}
    series = []
    for target in targets:
        k = 0
        while target / 4**k > 1.15 * f0:
            k += 1
        want = target / 4**k
        if abs(want - f0) <= 0.15 * f0:
            m, how = base, src.stem
        else:
            key = int(round(want))
            if key not in bases:
                bases[key] = cluster_to(base, key)
            m = bases[key]
            how = f"{src.stem} clustered to {len(m.faces):,}"
        if k:
            v, f = subdivide_loop(np.asarray(m.vertices), np.asarray(m.faces), iterations=k)
            m = trimesh.Trimesh(v, f, process=False)
            how += f", Loop x{k}"
        path = out / f"mesh-{len(m.faces)}.ply"
        m.export(str(path))
        series.append({"path": path, "faces": int(len(m.faces)), "how": how, "target": target})
        print(f"  {target:>9,} -> {len(m.faces):>9,} faces ({how})", flush=True)
    return series


# --------------------------------------------------------------------------- measurements

def instrument(md) -> dict:
    """Time every build of ``md.derived`` (the per-mesh cache): {key name: seconds}, each
    build's own time (the builds it calls counted under their own names)."""
    spent: dict[str, float] = {}
    orig = md.derived
    stack: list[float] = []        # per open build: seconds spent in the builds it called

    def derived(key, build):
        if key in md._cache:
            return orig(key, build)
        stack.append(0.0)
        t = time.perf_counter()
        try:
            return orig(key, build)
        finally:
            total = time.perf_counter() - t
            inner = stack.pop()
            spent[str(key[0])] = spent.get(str(key[0]), 0.0) + total - inner
            if stack:
                stack[-1] += total

    md.derived = derived
    return spent


def frame_costs(md, style: str, frames: int, keep: Path | None, tag: str = "") -> dict:
    """First-frame and steady per-frame seconds of ``style`` at SIZE² (over the turn's framing)."""
    from nprcli.renderer import Renderer

    r = Renderer(md, style, size=(SIZE, SIZE))
    _ = r.pipeline    # compile outside the timings (cached per engine after the first mesh anyway)
    t = time.perf_counter()
    first = r.render_frame(0.0, over="turn")
    first_s = time.perf_counter() - t
    r.render_frame(15.0, over="turn")      # warm-up
    steady = []
    for k in range(frames):
        t = time.perf_counter()
        fr = r.render_frame(30.0 + 40.0 * k, over="turn")
        steady.append(time.perf_counter() - t)
    if keep is not None:
        fr.pil().save(keep / f"{tag or md.n_faces}-{style}.png")
    del first
    r.close()
    return {"first_s": first_s, "steady": steady}


# Runs a command in a child forked from this small process and prints its wall time and
# peak RSS.  A child forked (or vforked) straight from the big benchmark process would
# inherit that process's resident-set high-water mark into its own max RSS (Linux keeps
# the pre-exec mark), so the peak is measured one process away, as /usr/bin/time does.
LAUNCHER = r"""
import os, sys, time
t = time.perf_counter()
pid = os.fork()
if pid == 0:
    os.execv(sys.argv[2], sys.argv[2:])
_, status, usage = os.wait4(pid, 0)
with open(sys.argv[1], "w") as fh:
    fh.write("%d %.6f %d" % (os.waitstatus_to_exitcode(status), time.perf_counter() - t, usage.ru_maxrss))
"""


def fresh_cache(base: Path, name: str) -> Path:
    """A new, empty cache folder under ``base``, made this process's ``NPR_CACHE_DIR``."""
    d = base / name
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    os.environ["NPR_CACHE_DIR"] = str(d)
    return d


def folder_bytes(d: Path) -> int:
    return sum(f.stat().st_size for f in d.rglob("*") if f.is_file())


def cold_render(path: Path, out: Path, cache: Path) -> tuple[float, int]:
    """(wall seconds, peak RSS bytes) of a fresh ``npr render PATH --style toon --size 1024x1024``
    whose cache folder is ``cache`` (empty for a first run)."""
    cmd = [sys.executable, "-m", "nprcli", "render", str(path), "--style", "toon", "--size", f"{SIZE}x{SIZE}",
           "-o", str(out), "-q"]
    log, report = out.with_suffix(".log"), out.with_suffix(".rusage")
    with open(log, "wb") as fh:
        res = subprocess.run([sys.executable, "-c", LAUNCHER, str(report), *cmd], stdout=fh,
                             stderr=subprocess.STDOUT, cwd=REPO,
                             env=dict(os.environ, NPR_CACHE_DIR=str(cache)))
    if res.returncode != 0 or not report.is_file():
        raise SystemExit(f"could not run npr render on {path.name}: {log.read_text()[-800:]}")
    code, wall, maxrss_kb = report.read_text().split()
    if int(code) != 0:
        raise SystemExit(f"npr render {path.name} failed ({code}): {log.read_text()[-800:]}")
    return float(wall), int(maxrss_kb) * 1024     # ru_maxrss is in kilobytes on Linux


# --------------------------------------------------------------------------- tables

def growth(rows: list[dict], key: str) -> list[str]:
    out = ["-"]
    for prev, cur in zip(rows, rows[1:]):
        a, b = prev.get(key), cur.get(key)
        if not a or not b or min(a) <= 0:
            out.append("-")
            continue
        out.append(f"{(min(b) / min(a)) / (cur['faces'] / prev['faces']):.2f}")
    return out


def best(values: list[float], digits: int = 3) -> float | None:
    """The best (smallest) of ``values``, None where there is none."""
    return round(min(values), digits) if values else None


def print_tables(rows: list[dict], skip_cold: bool, json_path, info: dict, note: str) -> None:
    """The tables: once per mesh and per frame (in this process; load_mesh's first run
    with an empty cache folder) -- the result's main table --, the whole command in a
    fresh process, and the growth against faces."""
    head = ["faces", "made from", "render vertices", "vertex buffers MB", "load_mesh s, empty cache",
            "cache write s", "cache entry MB", "load_mesh s, cache warm", "first toon frame extra s",
            "lines analysis s", "first lines frame extra s", "toon s/frame", "lines s/frame"]
    main = [[r["faces"], r["how"], r["rverts"], round(r["buffers"] / 2**20, 1), best(r["load"], 2),
             best(r["write"], 2), round(r["entry"] / 2**20, 1), best(r["load_warm"], 2), best(r["framing"], 2),
             best(r["analysis"], 2), best(r["lines_extra"], 2), best(r["toon"]), best(r["lines"])] for r in rows]
    tables = {}
    if not skip_cold:
        cold_head = ["faces", "vertex buffers MB", "`npr render` s, empty cache", "`npr render` s, cache warm",
                     "peak RSS MB, empty cache", "peak RSS MB, cache warm", "RSS ÷ buffers, empty cache",
                     "extra RSS ÷ extra buffers, empty cache", "extra RSS ÷ extra 60 B/vertex buffers"]
        cold = []
        rss0 = min(rows[0]["rss"])
        for i, r in enumerate(rows):
            rss = min(r["rss"])
            marginal = None if i == 0 else round((rss - rss0) / max(r["buffers"] - rows[0]["buffers"], 1), 1)
            full = None if i == 0 else round((rss - rss0) / max(r["full"] - rows[0]["full"], 1), 1)
            cold.append([r["faces"], round(r["buffers"] / 2**20, 1), best(r["cold"], 2), best(r["warm"], 2),
                         round(rss / 2**20), round(min(r["rss_warm"]) / 2**20), round(rss / r["buffers"], 1),
                         marginal, full])
        tables[f"The whole command `npr render MESH --style toon --size {SIZE}x{SIZE}` in a fresh process: first "
               "with an empty cache folder, then the same command again (cache warm); peak RSS of each"] = \
            (cold_head, cold)
    keys = [("load", "load_mesh, empty cache"), ("load_warm", "load_mesh, cache warm"),
            ("analysis", "lines analysis"), ("toon", "toon frame"), ("lines", "lines frame")]
    if not skip_cold:
        keys += [("cold", "`npr render`, empty cache"), ("warm", "`npr render`, cache warm"),
                 ("rss", "peak RSS, empty cache"), ("rss_warm", "peak RSS, cache warm")]
    cols = [growth(rows, k[0]) for k in keys]
    grow = [[r["faces"], "-" if i == 0 else f"{r['faces'] / rows[i - 1]['faces']:.2f}", *(c[i] for c in cols)]
            for i, r in enumerate(rows)]
    tables["Growth against faces: (cost / previous size's cost) / (faces / previous faces); 1.0 = linear, above = "
           "worse than linear, below = better (a fixed part, e.g. fill-bound frames)"] = \
        (["faces", "faces ÷ previous", *(k[1] for k in keys)], grow)
    builds = [[r["faces"], ", ".join(f"{k} {v:.2f}" for k, v in sorted(r["builds"].items(), key=lambda kv: -kv[1]))
               or "none"] for r in rows]
    tables["\"lines analysis\": the per-mesh builds the first `lines` frame triggered (``MeshData.derived``), "
           "each build's own seconds, first run"] = (["faces", "builds s"], builds)
    report("scaling", head, main, json_path, info=info, notes=[note], tables=tables)


# --------------------------------------------------------------------------- main

def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mesh", nargs="?", type=Path, default=DEFAULT_MESH, help="the source mesh")
    ap.add_argument("--sizes", default=DEFAULT_SIZES, help="target face counts, comma-separated (k, M suffixes)")
    ap.add_argument("--max-faces", default=None, help="leave out targets above this (e.g. 1.2M)")
    ap.add_argument("--frames", type=int, default=3, help="steady frames per style, after a warm-up frame")
    ap.add_argument("--repeat", type=int, default=2, help="runs of load_mesh, the frame costs and the cold render")
    ap.add_argument("--skip-cold", action="store_true", help="leave out the cold `npr render` and its peak RSS")
    ap.add_argument("--keep", type=Path, default=None, help="keep the meshes and a frame of each here")
    add_json_argument(ap)
    args = ap.parse_args()

    if not args.mesh.is_file():
        ap.error(f"mesh {args.mesh} not found (give the mesh path as the first argument)")
    try:
        targets = sorted(parse_count(s) for s in args.sizes.split(",") if s.strip())
        cap = parse_count(args.max_faces) if args.max_faces else None
    except ValueError as e:
        ap.error(f"--sizes / --max-faces: {e}")
    if cap is not None:
        targets = [t for t in targets if t <= cap]
    if not targets:
        ap.error("no sizes left (check --sizes and --max-faces)")

    info = header()
    print_header(info)
    note = f"source {args.mesh.name}; frames {SIZE}x{SIZE}; best of {args.repeat}"
    print(f"# {note}\n", flush=True)

    tmp = Path(tempfile.mkdtemp(prefix="npr-bench-scaling-"))
    fresh_cache(tmp, "cache")       # this process's: never the user's cache

    from nprcli import meshcache
    from nprcli.mesh import load_mesh
    from nprcli.renderer import Renderer

    keep = args.keep
    if keep is not None:
        keep.mkdir(parents=True, exist_ok=True)
    try:
        print("meshes:", flush=True)
        series = make_series(args.mesh, targets, keep or tmp)
        gc.collect()
        for style in ("toon", "lines"):      # compile once, outside every timing
            Renderer(None, style, size=(SIZE, SIZE)).render_array()    # and allocate the SIZE² targets
        rows = []
        print("\nruns:", flush=True)
        for s in series:
            row = {"faces": s["faces"], "how": s["how"], "load": [], "write": [], "load_warm": [], "framing": [],
                   "analysis": [], "lines_extra": [], "toon": [], "lines": [], "cold": [], "warm": [], "rss": [],
                   "rss_warm": [], "builds": {}}
            for rep in range(args.repeat):
                cache = fresh_cache(tmp, f"cache-{s['faces']}-{rep}")
                t = time.perf_counter()
                md = load_mesh(s["path"])
                row["load"].append(time.perf_counter() - t)
                t = time.perf_counter()
                meshcache.flush()          # the entry's write, on a thread: waited for here, not in a timing
                row["write"].append(time.perf_counter() - t)
                row["entry"] = folder_bytes(cache)
                row["rverts"] = int(len(md.r_positions))
                row["buffers"] = int(sum(uploaded_bytes(getattr(md, b)) for b in BUFFERS))
                row["full"] = int(sum(getattr(md, b).nbytes for b in BUFFERS))
                spent = instrument(md)
                toon = frame_costs(md, "toon", args.frames, keep if rep == 0 else None, str(s["faces"]))
                row["framing"].append(max(toon["first_s"] - min(toon["steady"]), 0.0))
                row["toon"] += toon["steady"]
                before = dict(spent)
                lines = frame_costs(md, "lines", args.frames, keep if rep == 0 else None, str(s["faces"]))
                builds = {k: v - before.get(k, 0.0) for k, v in spent.items() if v - before.get(k, 0.0) > 0}
                row["analysis"].append(sum(builds.values()))
                row["lines_extra"].append(max(lines["first_s"] - min(lines["steady"]), 0.0))
                row["lines"] += lines["steady"]
                if rep == 0:
                    row["builds"] = builds
                del md
                gc.collect()
                t = time.perf_counter()
                md = load_mesh(s["path"])  # from the entry just written
                row["load_warm"].append(time.perf_counter() - t)
                del md
                gc.collect()
                shutil.rmtree(cache, ignore_errors=True)
                if not args.skip_cold:
                    cache = tmp / f"cold-cache-{s['faces']}-{rep}"      # new, so empty: made by the command
                    for first in (True, False):
                        wall, rss = cold_render(s["path"], tmp / f"cold-{s['faces']}-{rep}-{int(first)}.png", cache)
                        row["cold" if first else "warm"].append(wall)
                        row["rss" if first else "rss_warm"].append(rss)
                    shutil.rmtree(cache, ignore_errors=True)
                print(f"  {s['faces']:,} faces, run {rep + 1}: load {row['load'][-1]:.2f} s "
                      f"(cache warm {row['load_warm'][-1]:.2f} s), toon {min(toon['steady']):.3f} s/frame, "
                      f"lines {min(lines['steady']):.3f} s/frame, lines analysis {row['analysis'][-1]:.2f} s"
                      + ("" if args.skip_cold else f", `npr render` {row['cold'][-1]:.2f} s / again "
                         f"{row['warm'][-1]:.2f} s, peak RSS {row['rss'][-1] / 2**20:.0f} / "
                         f"{row['rss_warm'][-1] / 2**20:.0f} MB"),
                      flush=True)
            rows.append(row)
        print()
        print_tables(rows, args.skip_cold, args.json, info, note)
        if keep is not None:
            print(f"\nmeshes and frames: {keep}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
