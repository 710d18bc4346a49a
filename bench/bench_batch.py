"""Batch throughput: npr (turntable, batch with 1 and 2 workers) against pyrender and
against the PNG-encode-only bound, in one run on one machine.  Prints a table.

    python bench/bench_batch.py --pyrender-python /tmp/benchvenv/bin/python

Jobs:

* a 36-frame 512x512 turntable of the Stanford bunny;
* a batch of 20 meshes x 8 views at 512x512: the meshes in ../shared/meshes
  (or --meshes DIR) plus deterministic variants (rotated and scaled,
  subdivided, vertex-clustered) written to a temporary folder.

npr renders the ``toon`` style with its defaults (2x2 supersampling, outlines),
PNG at npr's default compress level (1).  pyrender (installed in a separate environment, run as a
subprocess with that interpreter) renders the same meshes and views with its
offscreen EGL renderer -- plain lit shading, and flat (unlit) shading -- and
writes the frames with Pillow at the same compress level, looping the way a
user script would.  The encode-only bound PNG-encodes npr's own frames (decoded
beforehand) with the same settings: on one thread, and on as many threads as
workers.  Every time is the wall-clock time of the whole command (interpreter
start, imports, loading, rendering, writing), so the rates are what a user sees.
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
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from benchutil import add_json_argument, header, print_header, report

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
SIZE = 512
TT_FRAMES = 36
VIEWS = 8
ELEVATION = 20.0
LEVEL = 1          # npr's default output.compress_level; pyrender's frames are written alike


# --------------------------------------------------------------------------- meshes

def _cluster(mesh, cells: int):
    """Vertex-clustering decimation on a cells^3 grid (deterministic)."""
    import trimesh

    v = np.asarray(mesh.vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    step = float((hi - lo).max()) / cells
    q = np.floor((v - lo) / step).astype(np.int64)
    _, first, inv = np.unique(q, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    sums = np.zeros((len(first), 3))
    np.add.at(sums, inv, v)
    counts = np.bincount(inv, minlength=len(first))[:, None]
    nv = sums / counts
    f = inv[np.asarray(mesh.faces)]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return trimesh.Trimesh(nv, f[keep], process=False)


def make_meshes(src: Path, out: Path) -> list[Path]:
    """20 meshes: the 6 given ones and 14 deterministic variants."""
    import trimesh

    out.mkdir(parents=True, exist_ok=True)
    names = {"bunny": "stanford-bunny.obj", "teapot": "teapot.obj", "suzanne": "suzanne.obj",
             "fandisk": "fandisk.obj", "spot": "spot/spot_triangulated.obj"}
    paths: list[Path] = []
    base = {}
    for key, rel in names.items():
        p = src / rel
        base[key] = trimesh.load(str(p), force="mesh", process=False)
        dst = out / f"{key}.obj"
        base[key].export(str(dst))
        paths.append(dst)
    engine = src / "2CylinderEngine.glb"
    if engine.exists():
        dst = out / "engine.glb"
        shutil.copyfile(engine, dst)
        paths.append(dst)
    rot = trimesh.transformations.rotation_matrix(0.7, [0.3, 1.0, 0.2])
    for key in names:
        m = base[key].copy()
        m.apply_transform(rot)
        m.apply_scale(3.0)
        dst = out / f"{key}-turned.obj"
        m.export(str(dst))
        paths.append(dst)
    for key in ("suzanne", "spot", "teapot", "fandisk"):
        v, f = trimesh.remesh.subdivide(base[key].vertices, base[key].faces)
        dst = out / f"{key}-sub1.obj"
        trimesh.Trimesh(v, f, process=False).export(str(dst))
        paths.append(dst)
    v, f = trimesh.remesh.subdivide(base["suzanne"].vertices, base["suzanne"].faces)
    v, f = trimesh.remesh.subdivide(v, f)
    dst = out / "suzanne-sub2.obj"
    trimesh.Trimesh(v, f, process=False).export(str(dst))
    paths.append(dst)
    for key, cells in (("bunny", 96), ("bunny", 48), ("fandisk", 64), ("teapot", 48), ("spot", 40)):
        dst = out / f"{key}-cluster{cells}.obj"
        _cluster(base[key], cells).export(str(dst))
        paths.append(dst)
    return paths[:20]


# --------------------------------------------------------------------------- pyrender

PYRENDER_SCRIPT = r'''
import json, math, os, sys, time
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
import multiprocessing as mp

def look_at(eye):
    f = -eye / np.linalg.norm(eye)
    s = np.cross(f, [0.0, 1.0, 0.0]); s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4); m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = s, u, -f, eye
    return m

def work(args):
    global np
    import numpy as np
    import trimesh, pyrender
    from PIL import Image
    jobs, size, flat, level = args
    r = pyrender.OffscreenRenderer(size, size)
    flags = pyrender.RenderFlags.FLAT if flat else pyrender.RenderFlags.NONE
    fov = math.radians(35.0)
    dist = 1.08 / math.sin(fov / 2)
    n = 0
    for mesh_path, views, pattern in jobs:
        m = trimesh.load(mesh_path, force="mesh")
        lo, hi = m.bounds
        c = (lo + hi) / 2
        rad = float(np.linalg.norm(m.vertices - c, axis=1).max())
        m.apply_translation(-c); m.apply_scale(1.0 / rad)
        scene = pyrender.Scene(bg_color=[1.0, 1.0, 1.0, 1.0], ambient_light=[0.15, 0.15, 0.15])
        scene.add(pyrender.Mesh.from_trimesh(m, smooth=not flat))
        cam = scene.add(pyrender.PerspectiveCamera(yfov=fov), pose=np.eye(4))
        light = scene.add(pyrender.DirectionalLight(intensity=3.0), pose=np.eye(4))
        for k, (az, el) in enumerate(views):
            a, e = math.radians(az), math.radians(el)
            eye = dist * np.array([math.sin(a) * math.cos(e), math.sin(e), math.cos(a) * math.cos(e)])
            pose = look_at(eye)
            scene.set_pose(cam, pose); scene.set_pose(light, pose)
            color, _ = r.render(scene, flags=flags)
            Image.fromarray(color).save(pattern.format(frame=k), compress_level=level)
            n += 1
    r.delete()
    return n

if __name__ == "__main__":
    spec = json.loads(open(sys.argv[1]).read())
    import numpy as np
    jobs = spec["jobs"]; w = spec["workers"]
    parts = [jobs[i::w] for i in range(w)]
    args = [(p, spec["size"], spec["flat"], spec["level"]) for p in parts]
    if w == 1:
        n = work(args[0])
    else:
        with mp.get_context("spawn").Pool(w) as pool:
            n = sum(pool.map(work, args))
    print(json.dumps({"frames": n}))
'''


def run_pyrender(python: str, jobs: list, workers: int, flat: bool, tmp: Path) -> float:
    script = tmp / "pyrender_loop.py"
    script.write_text(PYRENDER_SCRIPT)
    spec = tmp / "pyrender_spec.json"
    spec.write_text(json.dumps({"jobs": jobs, "workers": workers, "size": SIZE, "flat": flat, "level": LEVEL}))
    env = dict(os.environ, PYOPENGL_PLATFORM="egl")
    t = time.perf_counter()
    res = subprocess.run([python, str(script), str(spec)], capture_output=True, text=True, env=env)
    dt = time.perf_counter() - t
    if res.returncode != 0:
        raise RuntimeError(f"pyrender failed: {res.stderr[-2000:]}")
    return dt


# --------------------------------------------------------------------------- npr

def npr(*args, cwd: Path | None = None) -> float:
    t = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "nprcli", *args], capture_output=True, text=True, cwd=cwd)
    dt = time.perf_counter() - t
    if res.returncode not in (0,):
        raise RuntimeError(f"npr {' '.join(args)} failed ({res.returncode}): {res.stderr[-2000:]}")
    return dt


def encode_bound(folder: Path, threads: int, level: int | None = None) -> tuple[float, int]:
    """Seconds to PNG-encode every image under ``folder`` (decoded first), as npr writes them."""
    import io

    from PIL import Image

    from nprcli.output import to_pil

    arrays = [np.asarray(Image.open(p).convert("RGBA")) for p in sorted(folder.rglob("*.png"))]
    imgs = [to_pil(a) for a in arrays]

    def enc(im):
        buf = io.BytesIO()
        im.save(buf, "PNG", compress_level=LEVEL if level is None else level)
        return buf.tell()

    t = time.perf_counter()
    if threads == 1:
        for im in imgs:
            enc(im)
    else:
        with ThreadPoolExecutor(threads) as ex:
            list(ex.map(enc, imgs))
    return time.perf_counter() - t, len(imgs)


# --------------------------------------------------------------------------- main

def main() -> int:
    global SIZE, TT_FRAMES, VIEWS
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--meshes", type=Path, default=REPO.parent / "shared" / "meshes",
                    help="folder of the source meshes")
    ap.add_argument("--pyrender-python", default=None, help="interpreter with pyrender installed (else skipped)")
    ap.add_argument("--workers", default="1,2", help="worker counts to measure (comma list; auto = no -j)")
    ap.add_argument("--skip-ssaa1", action="store_true", help="skip the batch row at ssaa 1")
    ap.add_argument("--keep", type=Path, default=None, help="keep the outputs in this folder")
    add_json_argument(ap)
    ap.add_argument("--skip-flat", action="store_true", help="skip pyrender's flat-shading runs")
    ap.add_argument("--size", type=int, default=512, help="image side in pixels")
    ap.add_argument("--tt-frames", type=int, default=36, help="frames of the turntable")
    ap.add_argument("--views", type=int, default=8, help="views per mesh and style in the batch")
    ap.add_argument("--styles", default="toon", help="styles of the batch (comma list)")
    ap.add_argument("--mesh-count", type=int, default=20, help="meshes in the batch (at most 20)")
    ap.add_argument("--skip-turntable", action="store_true")
    opts = ap.parse_args()
    SIZE, TT_FRAMES, VIEWS = opts.size, opts.tt_frames, opts.views
    styles = [s.strip() for s in opts.styles.split(",") if s.strip()]
    workers = [w.strip() for w in opts.workers.split(",") if w.strip()]   # "auto": npr's default
    tmp = Path(tempfile.mkdtemp(prefix="npr-bench-batch-"))
    work = opts.keep or tmp
    work.mkdir(parents=True, exist_ok=True)
    rows = []

    def row(job, tool, w, frames, seconds, note=""):
        rows.append({"job": job, "tool": tool, "workers": w, "frames": frames, "seconds": round(seconds, 3),
                     "fps": round(frames / seconds, 2), "note": note})
        print(f"  {job:<12} {tool:<34} {w:>2}  {frames:>4} frames  {seconds:7.2f} s  {frames / seconds:6.2f} f/s",
              flush=True)

    info = header()
    print_header(info)
    meshes = make_meshes(opts.meshes, work / "meshes")[:opts.mesh_count]
    bunny = work / "meshes" / "bunny.obj"

    # ---- turntable of the bunny
    tt = work / "tt"
    if not opts.skip_turntable:
        _turntable(opts, row, bunny, tt, workers, tmp)
    _batch(opts, row, meshes, work, workers, styles, tmp)
    _table(opts, info, rows, tmp)
    return 0


def _turntable(opts, row, bunny, tt, workers, tmp):
    # untimed: the mesh cache and the style's resources filled, as after a user's first render
    npr("render", str(bunny), "--style", "toon", "--size", "64x64", "-o", str(tmp / "warm.png"), "-q")
    row("turntable", "npr turntable (toon)", 1, TT_FRAMES,
        npr("turntable", str(bunny), "--frames", str(TT_FRAMES), "--size", f"{SIZE}x{SIZE}", "--style", "toon",
            "--elevation", str(ELEVATION), "-o", str(tt / "turntable"), "-q"))
    row("turntable", "npr turntable (toon, ssaa 1)", 1, TT_FRAMES,
        npr("turntable", str(bunny), "--frames", str(TT_FRAMES), "--size", f"{SIZE}x{SIZE}", "--style", "toon",
            "--elevation", str(ELEVATION), "--ssaa", "1", "-o", str(tt / "turntable-ssaa1"), "-q"))
    for w in workers:
        row("turntable", "npr batch (toon)", w, TT_FRAMES,
            npr("batch", str(bunny), "--frames", str(TT_FRAMES), "--size", f"{SIZE}x{SIZE}", "--style", "toon",
                "--elevation", str(ELEVATION), "-o", str(tt / f"batch{w}"), *_jobs(w), "-q"))
    tt_frames = tt / "turntable"
    for th in _threads(workers):
        sec, n = encode_bound(tt_frames, th)
        row("turntable", f"encode only ({th} thread{'s' if th > 1 else ''})", th, n, sec)
    views = [(30.0 + k * 360.0 / TT_FRAMES, ELEVATION) for k in range(TT_FRAMES)]
    if opts.pyrender_python:
        (tt / "pyrender").mkdir(parents=True, exist_ok=True)
        for flat in ((False,) if opts.skip_flat else (False, True)):
            for w in workers:
                # one mesh: its views are split over the workers (each loads the mesh)
                n = _count(w)
                jobs = [[str(bunny), views[i::n], str(tt / "pyrender" / f"p{i}_{{frame:04d}}.png")] for i in range(n)]
                row("turntable", f"pyrender {'flat' if flat else 'plain shading'}", w, TT_FRAMES,
                    run_pyrender(opts.pyrender_python, jobs, n, flat, tmp))



def _batch(opts, row, meshes, work, workers, styles, tmp):
    # ---- batch of meshes x styles x views
    bt = work / "bt"
    manifest = bt / "jobs.toml"
    bt.mkdir(parents=True, exist_ok=True)
    mesh_list = ", ".join(json.dumps(str(p)) for p in meshes)
    manifest.write_text(f"""[defaults]
render = {{ size = [{SIZE}, {SIZE}] }}

[[jobs]]
meshes = [{mesh_list}]
styles = {json.dumps(styles)}
views = {{ frames = {VIEWS}, elevation = {ELEVATION} }}
output = "{{mesh}}/{{style}}/frame_{{frame:04d}}.png"
""")
    n_batch = len(meshes) * VIEWS * len(styles)
    # untimed: every mesh cached and analysed once (hatch fields, stipple points), as in a
    # repository's CI after its first run; the first row then times rendering, not analysis
    warm = bt / "warm.toml"
    warm.write_text(manifest.read_text().replace(f"frames = {VIEWS},", "frames = 1,"))
    npr("batch", str(warm), "-o", str(bt / "warm"), "--size", "64x64", "-q")
    label = "+".join(styles)
    for w in workers:
        row(f"{len(meshes)}x{VIEWS} batch", f"npr batch ({label})", w, n_batch,
            npr("batch", str(manifest), "-o", str(bt / f"npr{w}"), *_jobs(w), "-q"))
    if not opts.skip_ssaa1:
        row(f"{len(meshes)}x{VIEWS} batch", f"npr batch ({label}, ssaa 1)", workers[-1], n_batch,
            npr("batch", str(manifest), "-o", str(bt / "npr-ssaa1"), *_jobs(workers[-1]), "--ssaa", "1", "-q"))
    for th in _threads(workers):
        sec, n = encode_bound(bt / f"npr{workers[0]}", th)
        row(f"{len(meshes)}x{VIEWS} batch", f"encode only ({th} thread{'s' if th > 1 else ''})", th, n, sec)
    if opts.pyrender_python:
        bviews = [(30.0 + k * 360.0 / VIEWS, ELEVATION) for k in range(VIEWS)]
        for flat in ((False,) if opts.skip_flat else (False, True)):
            for w in workers:
                out = bt / f"pyrender{'-flat' if flat else ''}{w}"
                out.mkdir(parents=True, exist_ok=True)
                jobs = [[str(p), bviews, str(out / f"{p.stem}_{{frame:04d}}.png")] for p in meshes]
                row(f"{len(meshes)}x{VIEWS} batch", f"pyrender {'flat' if flat else 'plain shading'}", w,
                    len(meshes) * VIEWS, run_pyrender(opts.pyrender_python, jobs, _count(w), flat, tmp))



def _jobs(w: str) -> list[str]:
    return [] if w == "auto" else ["-j", w]


def _count(w: str) -> int:
    """Processes for a peer's run of "w" workers (auto: one per core)."""
    return (os.cpu_count() or 1) if w == "auto" else max(1, int(w))


def _threads(workers: list[str]) -> list[int]:
    return sorted({1, *(_count(w) for w in workers)})


def _table(opts, info, rows, tmp):
    print()
    report("batch", ["job", "tool", "workers", "frames", "seconds", "frames/s", "note"],
           [[r["job"], r["tool"], r["workers"], r["frames"], r["seconds"], r["fps"], r["note"]] for r in rows],
           opts.json, info=info, notes=[f"{SIZE}x{SIZE}, PNG compress level {LEVEL}"])
    if opts.keep is None:
        shutil.rmtree(tmp, ignore_errors=True)

if __name__ == "__main__":
    sys.exit(main())
