"""How often `--up auto` stands a mesh upright, and what the choice costs.

Every procedural figure of tests/figures.py and every mesh of a folder (default
../shared/meshes, when it is there) is turned to each of the six axes and written as
OBJ, PLY, OFF, STL and GLB; each file is loaded the way `npr render` loads it and the
auto up axis is compared with the axis the object was turned to.  Prints one row per
object and turn, then the totals, then the choice's cost on a large mesh.

    python bench/bench_upright.py [--meshes DIR] [--formats obj,ply,off,stl,glb] [--verbose]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import trimesh  # noqa: E402
from benchutil import add_json_argument, report  # noqa: E402
from figures import FIGURES, TURNS, turned  # noqa: E402

from nprcli.camera import resolve_axes  # noqa: E402
from nprcli.geometry import upright  # noqa: E402
from nprcli.mesh import load_mesh  # noqa: E402

#: shared meshes and the axis each stands on in its file (None: it has no base to stand on)
SHARED = {"stanford-bunny.obj": "y", "spot/spot_triangulated.obj": "y", "teapot.obj": "y",
          "fandisk.obj": "-z", "suzanne.obj": None, "2CylinderEngine.glb": None}


def objects(meshes: Path | None):
    for name, make in FIGURES.items():
        yield name, make(), "y"
    if meshes is not None and meshes.is_dir():
        for rel, up in SHARED.items():
            p = meshes / rel
            if p.exists() and up is not None:
                m = trimesh.load(str(p), force="mesh", process=False)
                if up != "y":      # bring it to +Y up first
                    inv = np.eye(4)
                    inv[:3, :3] = TURNS[up].T
                    m.apply_transform(inv)
                yield Path(rel).stem, m, "y"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=Path, default=ROOT.parent / "shared" / "meshes")
    ap.add_argument("--formats", default="obj,ply,off,stl,glb")
    ap.add_argument("--verbose", "-v", action="store_true")
    ap.add_argument("--large", type=int, default=1_000_000, help="faces of the timing mesh (0: none)")
    add_json_argument(ap)
    args = ap.parse_args()
    os.environ["NPR_CACHE_DIR"] = "off"
    formats = args.formats.split(",")
    total = right = lost = gained = by_design = 0
    wrong = []
    convention = {"stl": "z"}
    per_format = {f: [0, 0] for f in formats}
    with tempfile.TemporaryDirectory() as tmp:
        for name, mesh, _ in objects(args.meshes):
            row = []
            for up in TURNS:
                m = turned(mesh, up)
                for fmt in formats:
                    path = Path(tmp) / f"{name}_{up.replace('-', 'n')}.{fmt}"
                    m.export(str(path))
                    md = load_mesh(path)
                    got, _, why = resolve_axes("auto", "auto", md.up_auto)
                    total += 1
                    ok = got == up
                    right += ok
                    per_format[fmt][0] += ok
                    per_format[fmt][1] += 1
                    before = convention.get(fmt, "y") == up     # what the format alone gave
                    lost += before and not ok
                    gained += ok and not before
                    by_design += fmt == "glb" and up == "-y" and not ok
                    row.append("." if ok else got)
                    if not ok:
                        wrong.append((name, up, fmt, got, why))
                        if args.verbose:
                            ev = md.up_evidence()["axes"]
                            print(f"  {name} turned {up} as {fmt}: chose {got} ({why})")
                            for a in upright.AXES:
                                print(f"      {a:>3} {ev[a]}")
                            print("      mirror", md.up_evidence()["mirror"])
            print(f"{name:<22} " + " ".join(f"{c:>3}" for c in row))
    if args.verbose:
        for w in wrong:
            print("  wrong:", *w)
    rows = [[f, r, n, round(100.0 * r / max(n, 1), 1)] for f, (r, n) in per_format.items()]
    rows.append(["all", right, total, round(100.0 * right / max(total, 1), 1)])
    rows.append(["all but glTF stored upside down", right, total - by_design,
                 round(100.0 * right / max(total - by_design, 1), 1)])
    timing = []
    if args.large:
        big = trimesh.creation.icosphere(subdivisions=int(np.ceil(np.log(args.large / 20) / np.log(4))))
        v, f = big.vertices, big.faces
        t = time.perf_counter()
        upright.evidence(v, f)
        timing.append([len(f), round(1000 * (time.perf_counter() - t), 1)])
    print()
    report("upright", ["format", "upright", "of", "%"], rows, args.json, gl=False,
           notes=[f"turns {', '.join(TURNS)} x formats {', '.join(formats)}",
                  f"against the format's convention alone: {gained} gained, {lost} lost; the {by_design} glTF files "
                  "stored upside down are never turned over (by the specification)"],
           tables={"evidence on one large mesh": (["faces", "ms"], timing)} if timing else None)

if __name__ == "__main__":
    main()
