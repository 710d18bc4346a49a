#!/usr/bin/env python3
"""npr against Blender on the same turntable, in one run on one machine.  Prints tables.

    python bench/bench_blender.py [--meshes a.obj b.obj] [--sizes 512,1024] [--frames 12]
                                  [--repeat 2] [--rows npr-lines,fs-cycles,...]
                                  [--blender /usr/bin/blender] [--keep DIR]

For each mesh (default: the Stanford bunny, a scan, from ../shared/meshes; fandisk, a
CAD part, is another there) and square size (default 1024), a turntable of ``--frames``
(default 12) views at 20 degrees elevation and a 35-degree field of view, the mesh
normalised to the unit sphere around its bounding-box centre.  Blender gets npr's own
camera: the distance and lens shift npr fits to the whole turn, so both frame the mesh
alike (the ink bounding boxes of frame 0 are printed to show it).

Rows: npr ``lines`` against Freestyle (silhouette + crease + border edges, visible
lines, npr's crease angle and line width) on Cycles (CPU, 1 sample, no denoising, no
bounces, persistent data), Eevee (1 sample, effects off) and Workbench (flat, no
antialiasing); npr ``toon`` (and ``toon`` with ``--ssaa 1``) against Workbench with
the toon matcap, object outline and FXAA.  Blender's mesh has a plain white emission
material over a plain white world, Standard view transform.

Times: "steady" is seconds per frame after ``--warmup`` frames, frames written as
PNG (npr: in-process, a Renderer's turntable written on the writer threads as
``npr turntable`` does; Blender: the mean of the timed ``bpy.ops.render.render(
write_still=True)`` calls inside ``blender -b``).  "Whole" is the wall time of the
whole command: ``python -m nprcli turntable ...`` and ``blender -b --factory-startup
--python ...`` (start-up, import, set-up, every frame).  npr's whole command runs with
an empty cache folder (``NPR_CACHE_DIR``), so it parses the mesh as Blender does on
every run, and then once more with the cache it wrote ("again", cache warm); the
in-process runs load the mesh with an empty cache folder too.  Each is run
``--repeat`` times, interleaved; the best and the spread ((max - min) / min) are
printed.  The defaults take about 4 minutes on 2 cores with llvmpipe, most of it
Blender's Eevee and Workbench Freestyle rows.
Everything is written to a temporary folder, removed afterwards unless ``--keep``
(which keeps frame 0 of every row and a contact sheet of them).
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

import numpy as np
from benchutil import add_json_argument, header, print_header, report

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
MESHES = REPO.parent / "shared" / "meshes"
ELEVATION = 20.0
FOV = 35.0

# (key, label, tool, mode, engine): mode 'lines' or 'toon'; engine None = npr
ROWS = [
    ("npr-lines", "npr lines", "npr", "lines", None),
    ("fs-cycles", "Freestyle, Cycles 1 spp", "blender", "lines", "CYCLES"),
    ("fs-eevee", "Freestyle, Eevee 1 sample", "blender", "lines", "BLENDER_EEVEE"),
    ("fs-workbench", "Freestyle, Workbench flat", "blender", "lines", "BLENDER_WORKBENCH"),
    ("npr-toon", "npr toon", "npr", "toon", None),
    ("npr-toon-ss1", "npr toon --ssaa 1", "npr", "toon", None),
    ("wb-toon", "Workbench toon matcap + outline, FXAA", "blender", "toon", "BLENDER_WORKBENCH"),
]
PAIR = {"fs-cycles": "npr-lines", "fs-eevee": "npr-lines", "fs-workbench": "npr-lines", "wb-toon": "npr-toon"}

BLENDER_SCRIPT = r'''
import json, math, sys, time
from array import array
T0 = time.perf_counter()
import bpy
from mathutils import Matrix, Vector

a = json.loads(sys.argv[sys.argv.index("--") + 1])
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
t = time.perf_counter()
p = a["mesh"]
ext = p.lower().rsplit(".", 1)[-1]
if ext == "obj":
    bpy.ops.wm.obj_import(filepath=p, forward_axis="NEGATIVE_Z", up_axis="Y")   # +Y up, +Z front -> -Y
elif ext == "ply":
    bpy.ops.import_mesh.ply(filepath=p)
elif ext == "stl":
    bpy.ops.import_mesh.stl(filepath=p)
else:
    raise SystemExit("bench: Blender side reads .obj, .ply, .stl only: " + p)
objs = [o for o in scene.objects if o.type == "MESH"]
if len(objs) > 1:
    bpy.context.view_layer.objects.active = objs[0]
    for o in objs:
        o.select_set(True)
    bpy.ops.object.join()
obj = [o for o in scene.objects if o.type == "MESH"][0]
me = obj.data
me.transform(obj.matrix_world)
obj.matrix_world = Matrix.Identity(4)
if ext == "ply":     # npr takes PLY as +Y up with +Z front, as the OBJ import above does
    me.transform(Matrix.Rotation(math.radians(90.0), 4, "X"))
co = array("f", [0.0]) * (3 * len(me.vertices))
me.vertices.foreach_get("co", co)
lo = [min(co[i::3]) for i in range(3)]
hi = [max(co[i::3]) for i in range(3)]
c = [(x + y) / 2.0 for x, y in zip(lo, hi)]
r = max(math.sqrt((co[i] - c[0]) ** 2 + (co[i + 1] - c[1]) ** 2 + (co[i + 2] - c[2]) ** 2)
        for i in range(0, len(co), 3))
me.transform(Matrix.Scale(1.0 / r, 4) @ Matrix.Translation(Vector(c) * -1.0))   # npr's unit sphere
load_s = time.perf_counter() - t

rd = scene.render
rd.resolution_x = rd.resolution_y = a["size"]
rd.resolution_percentage = 100
rd.image_settings.file_format = "PNG"
rd.image_settings.color_mode = "RGB"
scene.view_settings.view_transform = "Standard"
world = bpy.data.worlds.new("white")
scene.world = world
world.color = (1.0, 1.0, 1.0)
world.use_nodes = True
bg = world.node_tree.nodes["Background"]
bg.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
bg.inputs["Strength"].default_value = 1.0
mat = bpy.data.materials.new("white")
mat.use_nodes = True
nt = mat.node_tree
for n in list(nt.nodes):
    nt.nodes.remove(n)
em = nt.nodes.new("ShaderNodeEmission")
em.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
nt.links.new(em.outputs[0], nt.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
me.materials.clear()
me.materials.append(mat)

eng = a["engine"]
rd.engine = eng
if eng == "CYCLES":
    cy = scene.cycles
    cy.device = "CPU"
    cy.samples = 1
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.max_bounces = 0
    rd.use_persistent_data = True
elif eng == "BLENDER_EEVEE":
    ee = scene.eevee
    ee.taa_render_samples = 1
    for k in ("use_gtao", "use_bloom", "use_ssr", "use_soft_shadows", "use_motion_blur", "use_volumetric_lights"):
        if hasattr(ee, k):
            setattr(ee, k, False)
else:
    scene.display.render_aa = "FXAA" if a["mode"] == "toon" else "OFF"
    s = scene.display.shading
    s.color_type = "SINGLE"
    s.single_color = (1.0, 1.0, 1.0)
    s.background_type = "WORLD"
    s.show_cavity = s.show_shadows = s.show_specular_highlight = False
    if a["mode"] == "toon":
        s.light = "MATCAP"
        s.studio_light = "toon.exr"
        s.show_object_outline = True
        s.object_outline_color = (0.0, 0.0, 0.0)
    else:
        s.light = "FLAT"

rd.use_freestyle = a["mode"] == "lines"
if rd.use_freestyle:
    rd.line_thickness_mode = "ABSOLUTE"
    rd.line_thickness = 1.0
    fs = bpy.context.view_layer.freestyle_settings
    fs.mode = "EDITOR"
    fs.crease_angle = math.radians(180.0 - a["crease_angle"])   # Freestyle: dihedral angle below which
    ls = fs.linesets[0] if len(fs.linesets) else fs.linesets.new("lines")
    ls.select_by_visibility = True
    ls.visibility = "VISIBLE"
    ls.select_by_edge_types = True
    ls.select_silhouette = ls.select_crease = ls.select_border = True
    for k in ("contour", "external_contour", "suggestive_contour", "ridge_valley", "material_boundary", "edge_mark"):
        setattr(ls, "select_" + k, False)
    if ls.linestyle is None:
        ls.linestyle = bpy.data.linestyles.new("ink")
    ls.linestyle.thickness = a["line_px"]
    ls.linestyle.color = (0.0, 0.0, 0.0)

cam_data = bpy.data.cameras.new("cam")
cam_data.sensor_fit = "VERTICAL"
cam_data.angle_y = math.radians(a["fov"])
cam_data.clip_start, cam_data.clip_end = 0.01, 100.0
# npr's lens shift moves the image by `shift` NDC units (2 per frame); Blender's moves the frame
cam_data.shift_x, cam_data.shift_y = -a["shift"][0] / 2.0, -a["shift"][1] / 2.0
cam = bpy.data.objects.new("cam", cam_data)
scene.collection.objects.link(cam)
scene.camera = cam
setup_s = time.perf_counter() - T0 - load_s

d, el = a["distance"], math.radians(a["elevation"])
times = []
for k, az_deg in enumerate(a["azimuths"]):
    az = math.radians(az_deg)
    # npr's orbit (x, y, z) = d (sin az cos el, sin el, cos az cos el), +Y up; Blender is +Z up, -Y front
    eye = Vector((d * math.sin(az) * math.cos(el), -d * math.cos(az) * math.cos(el), d * math.sin(el)))
    cam.location = eye
    cam.rotation_euler = (-eye).to_track_quat("-Z", "Y").to_euler()
    rd.filepath = "%s/frame_%04d.png" % (a["out"], k)
    t = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    times.append(time.perf_counter() - t)
print("BENCH_JSON " + json.dumps({"load_s": load_s, "setup_s": setup_s, "frames_s": times,
                                  "faces": len(me.polygons), "script_s": time.perf_counter() - T0}))
'''


# --------------------------------------------------------------------------- runs

def npr_options(key: str, size: int) -> tuple[str, dict]:
    style = "lines" if key == "npr-lines" else "toon"
    opts = {"size": (size, size), "elevation": ELEVATION, "fov": FOV}
    if key == "npr-toon-ss1":
        opts["ssaa"] = 1
    return style, opts


def npr_steady(mesh: Path, key: str, size: int, frames: int, warmup: int, out: Path) -> dict:
    """A Renderer's turntable written as ``npr turntable`` writes it: first-frame and steady
    seconds.  The mesh is loaded afresh (no per-mesh data cached from an earlier run), so
    the first frame pays for the framing and the per-mesh analysis as in a new process."""
    from nprcli import meshcache
    from nprcli.mesh import load_mesh
    from nprcli.output import AsyncWriter
    from nprcli.renderer import Renderer

    style, opts = npr_options(key, size)
    out.mkdir(parents=True, exist_ok=True)
    os.environ["NPR_CACHE_DIR"] = str(empty_dir(out / "cache"))
    t0 = time.perf_counter()
    r = Renderer(load_mesh(mesh), style, options=opts)
    meshcache.flush()      # its cache entry's write (on a thread in the CLI too), before the timed frames
    t_ready = time.perf_counter()
    stamps = []
    o = r.config.output
    with AsyncWriter() as writer:
        for fr in r.turntable(frames, look_ahead=True):
            writer.submit(fr.image, out / f"frame_{fr.index:04d}.png", compress_level=o["compress_level"],
                          grayscale=o["grayscale"], transparent=r.transparent)
            stamps.append(time.perf_counter())
    t_end = time.perf_counter()
    r.close()
    w = min(max(warmup, 1), frames - 1)
    return {"first_s": stamps[0] - t_ready, "steady_s": (t_end - stamps[w - 1]) / (frames - w),
            "open_s": t_ready - t0}


def empty_dir(d: Path) -> Path:
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    return d


def npr_whole(mesh: Path, key: str, size: int, frames: int, out: Path, cache: Path) -> float:
    """Wall seconds of ``python -m nprcli turntable ...`` with ``cache`` as its cache folder."""
    style, _ = npr_options(key, size)
    cmd = [sys.executable, "-m", "nprcli", "turntable", str(mesh), "--style", style, "--frames", str(frames),
           "--size", f"{size}x{size}", "--elevation", str(ELEVATION), "--fov", str(FOV),
           "-o", str(out), "-q", "--json"]
    if key == "npr-toon-ss1":
        cmd += ["--ssaa", "1"]
    t = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, env=dict(os.environ, NPR_CACHE_DIR=str(cache)))
    dt = time.perf_counter() - t
    if res.returncode != 0:
        raise SystemExit(f"npr turntable failed ({res.returncode}): {res.stderr.strip()[-800:]}")
    return dt


def npr_camera(mesh: Path, size: int, frames: int) -> dict:
    """npr's turntable camera (distance and lens shift fitted to the whole turn) and azimuths."""
    from nprcli.renderer import Renderer

    r = Renderer(str(mesh), "lines", options={"size": (size, size), "elevation": ELEVATION, "fov": FOV})
    azimuths = r.turntable_azimuths(frames)
    cam = r.camera(azimuths[0], ELEVATION, over="turn")
    crease = float(r.config.render["crease_angle"])
    width = float(r.config.params["line_width"])     # pixels at a 1024-px height
    r.close()
    return {"distance": cam.as_dict()["distance"], "shift": list(cam.shift), "azimuths": azimuths,
            "crease_angle": crease, "line_px": max(width * size / 1024.0, 1.0)}


def blender_run(blender: str, script: Path, mesh: Path, key: str, engine: str, mode: str, size: int,
                cam: dict, out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    args = {"mesh": str(mesh), "out": str(out), "size": size, "engine": engine, "mode": mode,
            "elevation": ELEVATION, "fov": FOV, **cam}
    cmd = [blender, "-b", "--factory-startup", "--python", str(script), "--", json.dumps(args)]
    t = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t
    line = next((x for x in res.stdout.splitlines() if x.startswith("BENCH_JSON ")), None)
    if res.returncode != 0 or line is None:
        tail = (res.stdout + res.stderr).strip().splitlines()[-15:]
        raise SystemExit(f"Blender run {key} on {mesh.name} failed ({res.returncode}):\n" + "\n".join(tail))
    data = json.loads(line.split(" ", 1)[1])
    data["wall_s"] = wall
    return data


def blender_version(blender: str) -> str:
    try:
        res = subprocess.run([blender, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"unavailable ({e})"
    return (res.stdout.strip().splitlines() or ["?"])[0]


def ink_box(path: Path) -> tuple[int, int, int, int] | None:
    """(x0, y0, x1, y1) of the pixels darker than mid-grey (the drawn lines), or None."""
    from PIL import Image

    a = np.asarray(Image.open(path).convert("L")) < 128
    ys, xs = np.nonzero(a)
    if len(xs) == 0:
        return None
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


# --------------------------------------------------------------------------- table

def best_spread(values: list[float]) -> tuple[float, str]:
    lo, hi = min(values), max(values)
    return lo, (f"{100.0 * (hi - lo) / lo:.0f}%" if len(values) > 1 and lo > 0 else "-")


def table_rows(results: dict, rows: list, faces: dict, meshes: list[Path], sizes: list[int]) -> list[list]:
    """The result's rows: per mesh, size and tool the best of the runs, their spread, and
    Blender's time over npr's (steady frames and the whole command)."""
    out = []
    for m in meshes:
        for size in sizes:
            for key, label, _tool, _mode, _eng in rows:
                runs = results.get((m.name, size, key))
                if not runs:
                    continue
                st, st_sp = best_spread([x["steady_s"] for x in runs])
                wh, wh_sp = best_spread([x["whole_s"] for x in runs])
                first = min(x["first_s"] for x in runs)
                again = [x["again_s"] for x in runs if "again_s" in x]
                ratio_s = ratio_w = None
                ref = results.get((m.name, size, PAIR.get(key, "")))
                if ref:
                    ratio_s = round(st / min(x["steady_s"] for x in ref), 1)
                    ratio_w = round(wh / min(x["whole_s"] for x in ref), 1)
                out.append([m.stem, faces.get(m.name, 0), f"{size}²", label, round(first, 2), round(st, 3), st_sp,
                            round(wh, 2), wh_sp, round(min(again), 2) if again else None, ratio_s, ratio_w])
    return out


COLUMNS = ["mesh", "faces", "size", "tool", "first frame s", "s/frame steady", "spread",
           "whole command s (npr: empty cache)", "spread ", "npr whole again s (cache warm)",
           "Blender ÷ npr steady", "Blender ÷ npr whole"]


def contact_sheet(paths: list[tuple[str, Path]], dst: Path, cell: int = 384) -> None:
    from PIL import Image, ImageDraw

    cols = min(len(paths), 4)
    rows = (len(paths) + cols - 1) // cols
    sheet = Image.new("RGB", (cols * cell, rows * (cell + 18)), "white")
    draw = ImageDraw.Draw(sheet)
    for i, (label, p) in enumerate(paths):
        im = Image.open(p).convert("RGB").resize((cell, cell), Image.LANCZOS)
        x, y = (i % cols) * cell, (i // cols) * (cell + 18)
        sheet.paste(im, (x, y + 18))
        draw.rectangle([x, y + 18, x + cell - 1, y + 17 + cell], outline=(200, 0, 0))
        draw.text((x + 4, y + 3), label, fill=(0, 0, 0))
    sheet.save(dst)


# --------------------------------------------------------------------------- main

def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", type=Path, nargs="+",
                    default=[MESHES / "stanford-bunny.obj"],
                    help="mesh files (.obj, .ply, .stl: what both tools read)")
    ap.add_argument("--sizes", default="1024", help="square image sizes, comma-separated")
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--warmup", type=int, default=2, help="frames left out of the steady state")
    ap.add_argument("--repeat", type=int, default=2)
    keys = ", ".join(r[0] for r in ROWS)
    ap.add_argument("--rows", default=",".join(r[0] for r in ROWS), help="rows to run, comma-separated: " + keys)
    ap.add_argument("--blender", default=shutil.which("blender") or "/usr/bin/blender")
    ap.add_argument("--keep", type=Path, default=None, help="keep frame 0 of every row and a contact sheet here")
    add_json_argument(ap)
    args = ap.parse_args()

    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    wanted = {k.strip() for k in args.rows.split(",") if k.strip()}
    unknown = wanted - {r[0] for r in ROWS}
    if unknown:
        ap.error(f"unknown rows {sorted(unknown)}; choose from {keys}")
    rows = [r for r in ROWS if r[0] in wanted]
    for m in args.meshes:
        if not m.is_file():
            ap.error(f"mesh {m} not found (give --meshes)")
    if args.frames <= args.warmup:
        ap.error("--frames must be larger than --warmup")
    has_blender = any(r[2] == "blender" for r in rows)
    if has_blender and not shutil.which(args.blender):
        ap.error(f"Blender not found at {args.blender} (give --blender, or --rows with npr rows only)")

    info = header()
    print_header(info)
    notes = [*([blender_version(args.blender)] if has_blender else []),
             f"turntable: {args.frames} frames, elevation {ELEVATION:g}°, fov {FOV:g}°, steady state after "
             f"{args.warmup} frames, best of {args.repeat}"]
    for note in notes:
        print(f"# {note}")
    print(flush=True)

    import trimesh

    faces = {m.name: len(trimesh.load(str(m), force="mesh", process=False).faces) for m in args.meshes}
    results: dict = {}
    framing: dict = {}
    tmp = Path(tempfile.mkdtemp(prefix="npr-bench-blender-"))
    os.environ["NPR_CACHE_DIR"] = str(empty_dir(tmp / "cache"))     # this process's: never the user's cache
    try:
        script = tmp / "blender_turntable.py"
        script.write_text(BLENDER_SCRIPT)
        cams = {(m.name, s): npr_camera(m, s, args.frames) for m in args.meshes for s in sizes}
        for rep in range(args.repeat):
            for m in args.meshes:
                for size in sizes:
                    cam = cams[(m.name, size)]
                    for key, label, tool, mode, engine in rows:
                        out = tmp / f"{m.stem}-{size}-{key}-{rep}"
                        if tool == "npr":
                            st = npr_steady(m, key, size, args.frames, args.warmup, out / "api")
                            cache = empty_dir(out / "cli-cache")
                            whole = npr_whole(m, key, size, args.frames, out / "cli", cache)
                            again = npr_whole(m, key, size, args.frames, out / "cli-again", cache)
                            rec = {"first_s": st["first_s"], "steady_s": st["steady_s"], "whole_s": whole,
                                   "again_s": again}
                            frames_dir = out / "cli"
                        else:
                            b = blender_run(args.blender, script, m, key, engine, mode, size, cam, out)
                            fs = b["frames_s"]
                            w = min(max(args.warmup, 1), len(fs) - 1)
                            rec = {"first_s": fs[0], "steady_s": sum(fs[w:]) / len(fs[w:]), "whole_s": b["wall_s"]}
                            frames_dir = out
                        results.setdefault((m.name, size, key), []).append(rec)
                        print(f"  [{rep + 1}/{args.repeat}] {m.stem} {size}² {label}: first {rec['first_s']:.2f} s, "
                              f"steady {rec['steady_s']:.3f} s/frame, whole {rec['whole_s']:.2f} s"
                              + (f" (again, cache warm {rec['again_s']:.2f} s)" if "again_s" in rec else ""),
                              flush=True)
                        if rep == 0:
                            frame0 = frames_dir / "frame_0000.png"
                            boxes = [ink_box(frames_dir / f"frame_{k:04d}.png") for k in (0, args.frames // 4)]
                            framing[(m.name, size, key)] = (label, frame0, boxes)
                            if args.keep:
                                args.keep.mkdir(parents=True, exist_ok=True)
                                shutil.copy(frame0, args.keep / f"{m.stem}-{size}-{key}.png")
        print()
        q = args.frames // 4
        boxes = [[Path(mname).stem, f"{size}²", label, str(b[0]), str(b[1])]
                 for (mname, size, _key), (label, _p, b) in framing.items()]
        framing_title = (f"Framing check: bounding box (x0, y0, x1, y1) of the pixels darker than mid-grey, "
                         f"frame 0 (azimuth 0) and frame {q} (azimuth {360.0 * q / args.frames:g})")
        report("blender", COLUMNS, table_rows(results, rows, faces, args.meshes, sizes), args.json, info=info,
               notes=notes, tables={framing_title: (["mesh", "size", "tool", "frame 0", f"frame {q}"], boxes)})
        if args.keep:
            for m in args.meshes:
                for size in sizes:
                    cells = [(v[0], args.keep / f"{m.stem}-{size}-{k[2]}.png") for k, v in framing.items()
                             if k[0] == m.name and k[1] == size]
                    contact_sheet(cells, args.keep / f"sheet-{m.stem}-{size}.png")
            print(f"\nframe 0 of every row and contact sheets: {args.keep}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
