#!/usr/bin/env python3
"""PNG encoding cost per style: grey vs RGB vs RGBA, compression levels, encoders.

    python bench/bench_png.py [MESH] [--size 1024] [--styles a,b] [--repeat 5]

Renders one frame per style, then encodes it as npr writes it (the smallest exact mode:
8-bit grey where the image has no colour) and, for comparison, as RGB and RGBA, with
Pillow at levels 1, 3 and 6, and with fpng (``pip install fpng``) and OpenCV when they are
installed.  Prints milliseconds per frame and file size.  Encoding runs on one core here;
npr's writer threads run one encode per core (Pillow releases the GIL while compressing).
"""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import numpy as np
from benchutil import add_json_argument, report, timed

HERE = Path(__file__).resolve().parent
DEFAULT_MESH = HERE.parent.parent / "shared" / "meshes" / "stanford-bunny.obj"


def encoders():
    from PIL import Image

    def pillow(level):
        def enc(arr):
            buf = io.BytesIO()
            Image.fromarray(arr).save(buf, "PNG", compress_level=level)
            return buf.getvalue()
        return enc

    out = {f"pillow level {lv}": pillow(lv) for lv in (1, 3, 6)}
    try:
        import fpng  # noqa: F401

        def fpng_enc(arr):
            a = arr if arr.ndim == 3 else np.repeat(arr[..., None], 3, axis=2)
            return fpng.from_ndarray(np.ascontiguousarray(a))
        out["fpng"] = fpng_enc
    except ImportError:
        pass
    try:
        import cv2

        out["opencv"] = lambda arr: cv2.imencode(".png", arr)[1].tobytes()
    except ImportError:
        pass
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mesh", nargs="?", default=str(DEFAULT_MESH) if DEFAULT_MESH.exists() else None)
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--styles", default="toon,lines,hatching,gooch,charcoal,dither")
    ap.add_argument("--repeat", type=int, default=5)
    add_json_argument(ap)
    args = ap.parse_args()

    from nprcli.output import to_pil
    from nprcli.renderer import Renderer

    r = None
    rows = []
    enc = encoders()
    for style in args.styles.split(","):
        if r is None:
            r = Renderer(args.mesh, style, size=(args.size, args.size))
        else:
            r.restyle(style, size=(args.size, args.size))
        rgba = r.render_array()
        npr_mode = to_pil(rgba).mode
        variants = {"as written (" + npr_mode + ")": np.asarray(to_pil(rgba)), "RGB": rgba[..., :3].copy(),
                    "RGBA": rgba}
        for vname, arr in variants.items():
            for ename, fn in enc.items():
                if ename != "pillow level 6" and not vname.startswith("as written") and ename != "pillow level 1":
                    continue
                t, data = timed(lambda fn=fn, arr=arr: fn(arr), repeat=args.repeat)
                rows.append([style, vname, ename, round(t * 1000, 1), round(len(data) / 1024)])
    report("png", ["style", "image", "encoder", "ms/frame (1 core)", "KiB"], rows, args.json,
           notes=[f"frame {args.size}x{args.size}; mesh {args.mesh or 'sample'}"])


if __name__ == "__main__":
    main()
