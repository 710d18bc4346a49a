#!/usr/bin/env python3
"""The review page and the diff at scale: build time, page size, browser load time.

    python bench/bench_review.py [--items 100,1000,5000] [--frames 8] [--size 256]

Writes synthetic batch outputs (a disc turning over ``--frames`` frames of
``--size`` pixels per item: meshes x 10 styles), then times

- the page's first build (strips made: one lossless WebP per item) and a rebuild (strips kept),
- its size (index.html alone; the strips beside it),
- headless Chromium loading it from a file:// URL (the load event, the CPU time of the
  page's main thread until then, and the thumbnails in view decoded), where a ``chromium``
  is installed,
- ``npr diff`` of the outputs with themselves (every frame read and compared) and after
  one frame changed.

Prints one row per item count.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from benchutil import add_json_argument, report

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--items", default="100,1000")
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--size", type=int, default=256)
    add_json_argument(ap)
    args = ap.parse_args()

    from browser import Browser, browser_problem
    from review_helpers import disc_frame, fake_batch, save_png

    from nprcli.review import collect_reports, write_gallery_page
    from nprcli.review.diff import compare, read_side, write_report

    rows = []
    problem = browser_problem()
    browser = Browser() if problem is None else None
    try:
        for n in (int(x) for x in args.items.split(",")):
            tmp = Path(tempfile.mkdtemp(prefix="npr-bench-review-"))
            try:
                styles = [f"style{j}" for j in range(10)]
                meshes = [f"m/mesh{i:04d}.obj" for i in range(max(1, n // 10))]
                t = time.perf_counter()
                batch = fake_batch(tmp / "out", meshes, styles, frames=args.frames, size=args.size)
                t_out = time.perf_counter() - t
                t = time.perf_counter()
                page = write_gallery_page(collect_reports([batch]), tmp / "out")
                t_first = time.perf_counter() - t
                t = time.perf_counter()
                write_gallery_page(collect_reports([batch]), tmp / "out")
                t_again = time.perf_counter() - t
                strips = sum(p.stat().st_size for p in (tmp / "out" / "npr-gallery").iterdir()) / 2**20
                load = decoded = cpu = float("nan")
                if browser is not None:
                    tab = browser.new_page(thread_time=True)
                    before = tab.metrics()["ThreadTime"]
                    tab.open(page.path.resolve().as_uri())
                    cpu = (tab.metrics()["ThreadTime"] - before) * 1000
                    load = tab.eval("performance.getEntriesByType('navigation')[0].loadEventEnd")
                    decoded = tab.eval("""(async () => {
                        const imgs = [...document.querySelectorAll('#grid img[src]')];
                        await Promise.all(imgs.map(i => i.decode().catch(() => 0)));
                        return performance.now(); })()""")
                    tab.close()
                shutil.copytree(tmp / "out", tmp / "new", ignore=shutil.ignore_patterns("npr-gallery"))
                t = time.perf_counter()
                write_report(compare(read_side(tmp / "out"), read_side(tmp / "new")), tmp / "diff")
                t_same = time.perf_counter() - t
                first = sorted((tmp / "new").rglob("frame_0000.png"))[0]
                save_png(disc_frame(args.size, 1, 2, color=(200, 0, 0)), first)
                t = time.perf_counter()
                write_report(compare(read_side(tmp / "out"), read_side(tmp / "new")), tmp / "diff")
                t_one = time.perf_counter() - t
                def ms(v):
                    return None if v != v else round(v)
                rows.append([len(meshes) * 10, len(meshes) * 10 * args.frames, round(t_out, 2), round(t_first, 2),
                             round(t_again, 2), round(page.bytes / 1024), round(strips, 1), ms(load), ms(cpu),
                             ms(decoded), round(t_same, 2), round(t_one, 2),
                             round(os.getloadavg()[0] / (os.cpu_count() or 1), 1)])
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
    finally:
        if browser is not None:
            browser.close()
    report("review", ["items", "frames", "write outputs s", "page, first build s", "rebuild s", "index.html KiB",
                      "strips MiB", "load event ms", "main thread CPU ms", "in-view thumbnails decoded ms",
                      "diff same s", "diff one changed s", "load per core"], rows, args.json, gl=False,
           notes=[f"{args.frames} frames of {args.size} px per item",
                  *([f"no browser times: {problem}"] if problem else [])])


if __name__ == "__main__":
    main()
