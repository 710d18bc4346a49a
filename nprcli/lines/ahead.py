"""A frame's lines and strokes as one pure function of the view, and a look-ahead that
computes them for the views a turntable will render in worker processes.

The per-view work of a line drawing -- contours, suggestive contours, chaining, smoothing,
widths -- is numpy on the CPU and holds the GIL (threads gain little).  On a GPU host the
GPU renders such a frame faster than that work takes, so it sets the rate; the views of a
turntable are known before the first is drawn, so :class:`StrokeAhead` hands them to a
pool of processes forked from the rendering process (sharing its mesh and per-mesh
analysis), and the lines pass takes each view's strokes when it draws it (identical to
computing them there: the function is deterministic; docs/performance.md has its figures).
It starts on hardware rasterisers with ``MIN_CORES`` cores for turntables of ``MIN_VIEWS``
views or more; ``NPR_LINE_WORKERS`` overrides the count (0 = off).
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from ..config import size_scale
from .catalog import SOURCES
from .settings import LineSettings
from .sources import LineSet, merge, view_of
from .strokes import Strokes, build_strokes

#: environment override of the look-ahead's process count (0 = off)
AHEAD_ENV = "NPR_LINE_WORKERS"
#: hosts with fewer usable cores keep the work in the rendering process
MIN_CORES = 8
#: turntables with fewer views keep the work in the rendering process
MIN_VIEWS = 24
#: at most this many processes (the rendering process and its encoders keep the rest)
MAX_WORKERS = 12
#: host memory the workers may take together, each counted at three times the mesh's
#: arrays (what a spawned copy holds once its analysis is built; forked ones share the
#: mesh and hold their views' temporaries)
MEMORY_BUDGET = 4 << 30


def view_strokes(source_names, params: dict, render: dict, mesh, camera, size: tuple[int, int], px: float,
                 ssaa: int, light) -> tuple[LineSettings, LineSet, Strokes]:
    """The lines of one view and their strokes: every enabled source's selection,
    merged, chained and given widths (``size``: the frame's internal pixels, ``px``
    internal pixels per size unit, ``light``: the view-space light direction)."""
    sources = [SOURCES[n] for n in source_names]
    s = LineSettings.from_params(params, sources, size_scale(render, camera.height))
    view = view_of(camera)
    lines = merge([src.select(mesh, view, params, s.enabled) for src in sources if src.enabled(params)])
    strokes = build_strokes(lines, mesh, camera, size, px, ssaa, s.widths, params,
                            np.asarray(light, np.float64))
    return s, lines, strokes


def mesh_bytes(mesh) -> int:
    """The bytes of a mesh's arrays."""
    return sum(int(getattr(v, "nbytes", 0)) for v in vars(mesh).values())


def ahead_workers(views: int, software: bool, mesh_nbytes: int = 0) -> int:
    """Processes for a look-ahead over ``views`` views of a mesh of ``mesh_nbytes``:
    ``$NPR_LINE_WORKERS`` if set, else none on a software rasteriser, below ``MIN_CORES``
    cores or ``MIN_VIEWS`` views, else the cores less two, at most ``MAX_WORKERS`` and
    within ``MEMORY_BUDGET``."""
    from ..environment import count

    asked = count(AHEAD_ENV)
    if asked is not None:
        return asked
    from ..output import usable_cores

    cores = usable_cores()
    if software or cores < MIN_CORES or views < MIN_VIEWS:
        return 0
    by_memory = MEMORY_BUDGET // max(1, 3 * int(mesh_nbytes))
    return max(0, min(MAX_WORKERS, cores - 2, by_memory))


def view_key(camera, size: tuple[int, int], ssaa: int) -> tuple:
    """What identifies a view's strokes besides the mesh and the parameters."""
    return (repr(sorted(camera.as_dict().items())), tuple(size), int(ssaa))


# --------------------------------------------------------------------------- workers

_STATE: dict = {}


def _init(mesh, source_names, params, render) -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the rendering process's to handle
    _STATE.update(mesh=mesh, names=tuple(source_names), params=params, render=render)


def _view(camera, size, px, ssaa, light):
    st = _STATE
    return view_strokes(st["names"], st["params"], st["render"], st["mesh"], camera, size, px, ssaa, light)


def _shippable(mesh):
    """``mesh`` with what a worker reads: its arrays and the per-mesh analysis built so
    far (so the workers do not build it again); GPU objects never live on a mesh."""
    return replace(mesh, _cache=dict(mesh._cache))


class StrokeAhead:
    """Strokes of the given views computed in ``workers`` processes.

    Where the platform forks (Linux), the workers are forked from the rendering process:
    they start in milliseconds and share its mesh and per-mesh analysis (copy-on-write)
    instead of importing npr and receiving a pickled copy each -- the start-up that made
    the spawned pool slower than no pool for 120-frame turntables.  They run numpy only,
    never GL.  Elsewhere they are spawned with a copy of the mesh.

    ``views``: (camera, size, px, ssaa, light) per view, in drawing order.  ``take``
    gives a view's (settings, lines, strokes), waiting for it, or None for a view not
    given (or when a worker failed: the pass then computes it itself)."""

    def __init__(self, mesh, source_names, params: dict, render: dict, views: list, workers: int) -> None:
        import multiprocessing as mp
        import warnings
        from concurrent.futures import ProcessPoolExecutor

        self.mesh = mesh
        forks = sys.platform.startswith("linux")
        ctx = mp.get_context("fork" if forks else "spawn")
        state = (mesh if forks else _shippable(mesh), tuple(source_names), dict(params), dict(render))
        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init, initargs=state)
        self.futures = {}
        with warnings.catch_warnings():
            # Python 3.12 warns of fork() beside threads (the encoders, the GL driver's):
            # the workers touch neither, only numpy on arrays they inherited
            warnings.filterwarnings("ignore", message=r".*fork\(\) may lead to deadlocks", category=DeprecationWarning)
            for camera, size, px, ssaa, light in views:
                key = view_key(camera, size, ssaa)
                if key not in self.futures:
                    self.futures[key] = self.pool.submit(_view, camera, tuple(size), float(px), int(ssaa),
                                                         tuple(float(x) for x in light))

    def take(self, mesh, camera, size, ssaa):
        if mesh is not self.mesh:
            return None
        fut = self.futures.pop(view_key(camera, size, ssaa), None)
        if fut is None:
            return None
        try:
            return fut.result()
        except Exception:         # a dead or failing worker: the pass computes the view itself
            return None

    def close(self) -> None:
        for fut in self.futures.values():
            fut.cancel()
        self.futures.clear()
        self.pool.shutdown(wait=False, cancel_futures=True)
