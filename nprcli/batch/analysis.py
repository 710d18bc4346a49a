"""The per-mesh analyses of a batch, run ahead on the cores the render workers leave.

A cold batch (new meshes, an empty cache folder) spends most of its time on analyses that
need no GL: loading and welding the mesh, normals and feature edges, the hatch direction
field and its stripe phases, the framing of the turn.  A render worker does them for its
next mesh on a thread, one mesh ahead and under its process's one interpreter lock, so on
a many-core host the GPU waits for one core.  :class:`Analyses` runs them for the meshes
further ahead in a pool of processes: each job loads a mesh through the mesh cache and runs
every style's ``prepare`` (:func:`nprcli.pipeline.prepare_mesh`) for all the specs that
mesh's tasks render, which writes the mesh cache entry and the resource cache's arrays
(hatch phases, points); the worker that takes the mesh then reads them from disk.

The dispatcher hands a worker a task whose mesh is still being analysed only when the
worker has nothing else (:meth:`Analyses.ready`), so no analysis runs twice at once.  The
pool exists only where the results can travel, through the cache folder (not with
``NPR_CACHE_DIR=off``), and where cores are left over.  Its processes run at a lower
priority than the render workers, whose frames come first.
"""

from __future__ import annotations

import os
from concurrent.futures import Future, ProcessPoolExecutor

NICE = 5          # the analysis processes' niceness above the batch's own


def _init() -> None:  # pragma: no cover - runs in a pool process
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)       # the batch's Ctrl-C is the batch's to handle
    try:
        os.nice(NICE)
    except OSError:
        pass


def prepare(mesh: str, specs: list[dict], style_path, elevations) -> None:
    """Load ``mesh`` (through the mesh cache) and run every spec's per-mesh analysis
    (``pipeline.prepare_mesh``) and the whole turn's framing at each elevation (numpy
    that need not hold up a GPU).  Errors are left for the render worker,
    which reports them with the mesh's items.  Shared with the worker's own look-ahead."""
    from ..camera import framed
    from ..mesh.cache import get_mesh
    from ..pipeline import prepare_mesh
    from ..registry import resolve_config
    from ..renderer import view_camera

    try:
        for spec in specs:
            style, cfg, _ = resolve_config(spec["style"], spec["preset"], spec["set"], spec["options"],
                                           tuple(style_path))
            data = get_mesh(mesh, float(cfg.render["crease_angle"]), float(cfg.render["crease_length"]))
            prepare_mesh(style, cfg, data)
            for el in elevations:
                framed(view_camera(cfg, data, 0.0, el), data, "turn")
    except Exception:
        pass


def analyse(mesh: str, specs: list[dict], style_path: list[str], elevations: list[float]) -> float:
    """:func:`prepare` in a pool process, the caches written to disk before it returns;
    the seconds it took."""
    import time

    from .. import meshcache

    t0 = time.perf_counter()
    try:
        prepare(mesh, specs, style_path, elevations)
    finally:
        meshcache.flush()            # the entry is on disk before the worker looks for it
    return time.perf_counter() - t0


def procs_for(cores: int, workers: int, meshes: int) -> int:
    """Analysis processes: the cores the render workers leave, at most one a mesh (the
    first meshes go to the workers themselves); 0: none worth starting."""
    return max(0, min(cores - workers, meshes - workers))


class Analyses:
    """The analyses of the meshes of ``tasks`` (in their order) after the first
    ``skip`` meshes, ``procs`` at a time, the next ones queued as each ends."""

    def __init__(self, plan, tasks, procs: int, skip: int) -> None:
        import multiprocessing as mp

        self.jobs: dict[str, tuple] = {}
        order: list[str] = []
        for t in tasks:
            if t.mesh not in self.jobs:
                order.append(t.mesh)
                self.jobs[t.mesh] = ({}, set())
            specs, els = self.jobs[t.mesh]
            for it in t.items:
                specs.setdefault(it.spec, plan.specs[it.spec].renderer_args())
                els.add(float(it.elevation))
        self.queue = order[skip:]
        self.style_path = list(plan.style_path)
        self.futures: dict[str, Future] = {}
        self.running: set[str] = set()
        self.seconds: list[float] = []
        from ..beside import may_fork

        methods = mp.get_all_start_methods()
        method = "fork" if may_fork() else "forkserver" if "forkserver" in methods else "spawn"
        self.pool = ProcessPoolExecutor(procs, mp_context=mp.get_context(method), initializer=_init)
        self.depth = 2 * procs
        self.queue.reverse()           # popped from the end: the next mesh last
        self.feed()

    def feed(self) -> None:
        """Keep ``depth`` analyses in flight, the meshes in task order."""
        for mesh in [m for m in self.running if self.futures[m].done()]:
            self.running.discard(mesh)
            try:
                self.seconds.append(self.futures[mesh].result())
            except Exception:      # a pool process that died: the worker does it itself
                pass
        while self.queue and len(self.running) < self.depth:
            mesh = self.queue.pop()
            if mesh not in self.jobs:          # taken by a worker meanwhile
                continue
            specs, els = self.jobs[mesh]
            self.futures[mesh] = self.pool.submit(analyse, mesh, list(specs.values()), self.style_path,
                                                  sorted(els))
            self.running.add(mesh)

    def ready(self, mesh: str) -> bool:
        """Whether a worker may take ``mesh`` now: its analysis is done, or it was never
        queued here (the first meshes), or it has not started (then it is the worker's:
        it will not start here)."""
        fut = self.futures.get(mesh)
        if fut is None:
            self.jobs.pop(mesh, None)
            return True
        if fut.done():
            return True
        if fut.cancel():               # still queued, not started: the worker takes it
            del self.futures[mesh]
            self.running.discard(mesh)
            self.jobs.pop(mesh, None)
            return True
        return False

    def close(self, stop: bool = False) -> None:
        """End the pool; ``stop``: the batch is interrupted, so the analyses running are
        ended too (else the interpreter would wait for them at exit)."""
        procs = list(getattr(self.pool, "_processes", {}).values()) if stop else []
        self.pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            try:
                p.terminate()
            except Exception:
                pass
