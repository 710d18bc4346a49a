"""Running a batch on a Dask distributed cluster (``--scheduler``): one Dask task per batch
task, rendered by the worker code of ``worker.py``; its messages come back as the task's
result.  See docs/batch.md (A Dask cluster).
"""

from __future__ import annotations

import hashlib
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

from ..errors import BackendError, error_line
from .plan import Plan, Task
from .protocol import Dispatcher, Message, WorkerHooks
from .worker import RenderState

_DASK_LOCK = threading.Lock()
_DASK_GL: ThreadPoolExecutor | None = None      # the Dask worker process's GL thread
_DASK_STATE: RenderState | None = None          # ... and what it holds


def _dask_render(task: dict) -> list[Message]:
    """Runs on a Dask worker: renders one task on the process's single GL thread.

    An EGL context is current on one thread only, so every task of the worker
    process goes through one dedicated thread that owns the context and the
    renderer (the mesh stays loaded from task to task).
    """
    global _DASK_GL
    with _DASK_LOCK:
        if _DASK_GL is None:
            _DASK_GL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="npr-gl")
    return _DASK_GL.submit(_dask_render_on_gl_thread, task).result()


def _dask_render_on_gl_thread(task: dict) -> list[Message]:
    global _DASK_STATE
    if _DASK_STATE is None:
        _DASK_STATE = RenderState(task.get("backend"), None, encode_threads=2)
    out: list = []
    lock = threading.Lock()

    def emit(msg):
        with lock:
            out.append(msg)

    _DASK_STATE.run(task, emit)
    return out


class _Answered(WorkerHooks):
    """The items a Dask task's messages answered."""

    def __init__(self) -> None:
        self.ids: set[int] = set()

    def answered(self, item_id: int) -> None:
        self.ids.add(item_id)


def run_dask(plan: Plan, tasks: list[Task], scheduler, on_result: Callable, render: str | None = None) -> None:
    """Run the tasks on a Dask distributed cluster (``scheduler``: an address,
    a scheduler JSON file, or a ``distributed.Client``)."""
    try:
        import distributed
    except ImportError:
        raise BackendError("--scheduler needs Dask distributed", "--scheduler",
                           "pip install 'npr[dask]' (dask[distributed]) here and on the workers") from None
    own = False
    if isinstance(scheduler, distributed.Client):
        client = scheduler
    else:
        kw = {"scheduler_file": str(scheduler)} if str(scheduler).endswith(".json") else {"address": str(scheduler)}
        try:
            client = distributed.Client(timeout="30s", **kw)
        except (OSError, TimeoutError, ValueError) as exc:
            raise BackendError(f"cannot reach the Dask scheduler {scheduler} ({error_line(exc)})", "--scheduler",
                               "start one with `dask scheduler` and workers with `dask worker ADDRESS "
                               "--nthreads 1`") from None
        own = True
    dispatch = Dispatcher(on_result)
    try:
        token = hashlib.sha1(f"{time.time()}:{os.getpid()}".encode()).hexdigest()[:10]
        futures = {}
        for t in tasks:
            fut = client.submit(_dask_render, t.payload(plan, render), key=f"npr-batch-{token}-{t.id}", pure=False)
            futures[fut] = t
        for fut in distributed.as_completed(list(futures)):
            t = futures[fut]
            try:
                msgs = fut.result()
            except Exception as exc:
                line = error_line(exc)
                if type(exc).__name__ == "KilledWorker":
                    line = "Dask worker process died while rendering this mesh (KilledWorker)"
                for it in t.items:
                    on_result(it.id, "failed", line)
                continue
            reported = _Answered()
            for msg in msgs:
                dispatch(msg, reported)
            for it in t.items:
                if it.id not in reported.ids:
                    on_result(it.id, "failed", "no result from the Dask worker")
    finally:
        if own:
            client.close()
