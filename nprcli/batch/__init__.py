"""Batch rendering: manifests, items, shards, resume, a crash-tolerant worker pool, Dask.

A batch is a list of *items*, one per (mesh, style, view), each writing one image:
manifest (``manifest.py``) -> plan, shards and tasks (``plan.py``) -> resume
(``resume.py``) -> a runner: local worker processes (``pool.py``, ``worker.py``,
``protocol.py``) or a Dask cluster (``cluster.py``) -> ``batch-report.json``
(``report.py``).  ``run_batch`` here ties them together.  See docs/batch.md.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

from ..errors import NprError, OutputError, PresetError, error_line
from ..fileio import check_writable, remove_file
from ..locks import LOCK_NAME, FolderLock, shards_in_use
from .cluster import run_dask
from .manifest import DEFAULT_TEMPLATE, Overrides, load_manifest, shortcut_manifest
from .plan import Item, Plan, Spec, Task, make_plan, make_tasks, parse_shard, select_shard
from .pool import (
    FRAMES_PER_GPU_WORKER,
    LocalPool,
    contexts_per_gpu,
    cpu_count,
    default_workers,
    gpu_workers,
    hardware_devices,
    run_inprocess,
    worker_devices,
)
from .report import REPORT_NAME, BatchResult, scheduler_name, summary_line, write_report
from .resume import RECORD_KEY, clean_partials, completed_items, config_hash, item_done, record_path
from .worker import DEFAULT_RENDER, RENDER_ENV, RenderState, load_render, render_frame


def run_batch(plan: Plan, *, workers: int | None = None, devices: list | None = None, resume: bool = False,
              shard: tuple[int, int] | None = None, scheduler=None, report: Path | str | None = None,
              progress: bool = False, write: bool = True, render: str | None = None,
              scheduler_timeout: float = 60.0) -> BatchResult:
    """Render a plan.  Never raises for a failing item: see ``BatchResult.status``.

    ``render`` ("module:function", default ``$NPR_BATCH_RENDER``, else the renderer's
    own ``render_frame``) is the function each worker calls per item, as
    ``fn(renderer, azimuth, elevation, frame) -> FrameResult``: a place to wrap or
    instrument rendering (the test suite injects crashes and delays there).

    The output root is locked for the run (``nprcli.fileio.FolderLock``; the shards of
    one batch share it) and checked writable before anything renders; a report left by
    an earlier run is removed first, so the one there always describes the last run.
    A report that cannot be written is ``BatchResult.report_error``.
    """
    render = render if render is not None else (os.environ.get(RENDER_ENV) or None)
    if render:
        load_render(render)   # a bad name fails here, before anything renders
    devices = list(devices) if devices else [None]
    items = select_shard(plan.items, *shard) if shard else list(plan.items)
    if report is None:
        report = plan.default_report if not shard else plan.root / f"batch-report.shard-{shard[0]}-of-{shard[1]}.json"
    report = Path(report)
    what = "npr batch" + (f" shard {shard[0]}/{shard[1]}" if shard else "")
    locks = [FolderLock(plan.root, shared=bool(shard), purpose=what, wait=1.0, tree=True)]
    if shard:
        locks.append(FolderLock(plan.root, name=f"{LOCK_NAME}.shard-{shard[0]}-of-{shard[1]}", purpose=what,
                                wait=1.0))
    held = []
    try:
        for lock in locks:
            held.append(lock.acquire())
        others = shards_in_use(plan.root, shard[1]) if shard else []
        if others:          # another split of the items: its shards and these would overlap
            raise OutputError(f"output folder {plan.root} is in use by the shards of another count "
                              f"({', '.join(others)}), not of {shard[1]}", str(plan.root / others[0]),
                              f"run every shard of one batch with the same N (--shard K/{shard[1]}), or "
                              "write somewhere else (-o)")
        return _run_locked(plan, items, workers, devices, resume, shard, scheduler, report, progress, write,
                           render, scheduler_timeout)
    finally:
        for lock in reversed(held):
            lock.release()


def _frame_bytes(plan: Plan, items: list) -> int:
    sizes = [plan.specs[s].size for s in {it.spec for it in items}]
    return max((w * h * 4 for w, h in sizes), default=0)


def check_sizes(plan: Plan, items: list, limit: int, where: str) -> None:
    """PresetError before anything renders when a spec's supersampled frame is larger than
    ``limit`` (the workers' OpenGL) allows."""
    for sid in sorted({it.spec for it in items}):
        spec = plan.specs[sid]
        side = max(spec.size) * spec.ssaa
        if limit and side > limit:
            w, h = spec.size
            raise PresetError(f"render.size {w}x{h} at render.ssaa {spec.ssaa} (style {spec.label!r}) needs "
                              f"{side}-pixel render targets; {where} allows {limit}", plan.source,
                              f"lower --size or --ssaa (at most {limit // spec.ssaa} pixels a side at ssaa "
                              f"{spec.ssaa})")


def _run_locked(plan, items, workers, devices, resume, shard, scheduler, report, progress, write, render,
                scheduler_timeout) -> BatchResult:
    from tqdm import tqdm

    t0 = time.perf_counter()
    check_writable(plan.root, need_bytes=_frame_bytes(plan, items))
    if write:
        if Path(report).resolve().parent != Path(plan.root).resolve():
            check_writable(Path(report).parent, what="the report's folder")    # before hours of rendering
        remove_file(report, "remove the earlier report")
    status: dict[int, str] = {it.id: "pending" for it in items}
    errors: dict[int, str] = {}
    clean_partials(plan, items)
    if resume:
        for i in completed_items(plan, items):
            status[i] = "skipped"
    todo = [it for it in items if status[it.id] == "pending"]
    if scheduler is None and list(devices) == [None]:
        devices = hardware_devices(plan.backend) or devices   # one GL context per GPU
    per_gpu = contexts_per_gpu(any(plan.specs[it.spec].layers for it in todo))
    n_workers = default_workers(devices, per_gpu) if workers is None else workers
    asked = n_workers
    if scheduler is None:
        n_workers = gpu_workers(n_workers, devices, len(todo), per_gpu)
        if n_workers != asked and progress and workers is not None:     # the user's count was capped
            gpus = sum(d is not None for d in devices)
            print(f"npr batch: {n_workers} of {asked} workers for {len(todo)} frames on {gpus} GPU"
                  f"{'s' if gpus != 1 else ''} (at most {per_gpu} GL contexts per GPU, one per "
                  f"{FRAMES_PER_GPU_WORKER} frames)", file=sys.stderr)
    if todo and scheduler is None and n_workers == 0:
        from ..renderer import gl_size_limit

        check_sizes(plan, todo, gl_size_limit(), "this OpenGL")
    skipped = len(items) - len(todo)
    bar = tqdm(total=len(todo), unit="frame", desc="npr batch" + (f" ({skipped} done before)" if skipped else ""),
               disable=not progress, dynamic_ncols=True, smoothing=0.1)
    lock = threading.Lock()
    failed = [0]
    timings: dict[int, dict] = {}
    warnings: dict[int, list] = {}

    def on_result(item_id: int, st: str, info) -> None:
        with lock:
            if status.get(item_id) != "pending":
                return
            status[item_id] = st
            if st == "failed":
                errors[item_id] = str(info)
                failed[0] += 1
                bar.set_postfix_str(f"failed={failed[0]}", refresh=False)
            elif isinstance(info, dict):
                if info.get("warnings"):
                    warnings[item_id] = list(info["warnings"])
                timings[item_id] = {k: round(float(v), 4) for k, v in info.items() if k != "warnings"}
            bar.update(1)

    result = BatchResult(plan, items, status, errors, 0.0, report if write else None, timings=timings,
                         warnings=warnings)
    tasks = make_tasks(todo, max(1, n_workers))
    extra = {"shard": f"{shard[0]}/{shard[1]}" if shard else None,
             "workers": n_workers if scheduler is None else None,
             "workers_asked": asked if scheduler is None else None,
             "devices": list(devices) if scheduler is None else None,
             "scheduler": scheduler_name(scheduler), "resume": resume}
    try:
        if tasks:
            if scheduler is not None:
                run_dask(plan, tasks, scheduler, on_result, render, timeout=scheduler_timeout)
            elif n_workers == 0:
                run_inprocess(plan, tasks, on_result, devices[0], render)
            else:
                pool = LocalPool(plan, n_workers, devices, on_result, render=render,
                                 check_limits=lambda limit: check_sizes(plan, todo, limit, "the workers' OpenGL"))
                try:
                    pool.run(tasks)
                finally:
                    result.crashes = pool.crashes
                    result.analysed_ahead = pool.analysed_ahead
    except KeyboardInterrupt:
        result.interrupted = True
        raise
    finally:
        bar.close()
        result.seconds = time.perf_counter() - t0
        if write:
            try:
                write_report(result, report, extra)
            except NprError as exc:
                result.report_error = exc.line()
    return result


__all__ = ["Item", "Spec", "Plan", "Overrides", "Task", "BatchResult", "load_manifest", "shortcut_manifest",
           "make_plan", "parse_shard", "select_shard", "worker_devices", "default_workers", "cpu_count", "item_done",
           "completed_items", "clean_partials", "check_sizes", "make_tasks", "RenderState", "LocalPool",
           "run_inprocess", "run_dask", "run_batch", "write_report", "record_path", "config_hash", "summary_line",
           "error_line", "render_frame", "load_render", "DEFAULT_RENDER", "RENDER_ENV", "DEFAULT_TEMPLATE",
           "REPORT_NAME", "RECORD_KEY"]
