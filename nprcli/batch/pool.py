"""Local runners: spawned worker processes (one GL context each), a dead worker replaced and
its task retried once; and ``--workers 0`` (render in this process).  See docs/batch.md (Workers and devices).
"""

from __future__ import annotations

import os
from collections import deque
from typing import Callable

from ..errors import BackendError
from .plan import Plan, Task
from .protocol import Dispatcher, RunTask, Stop, WorkerHooks
from .worker import RenderState, worker_main


def worker_devices(n_workers: int, devices: list) -> list:
    """The device of each worker: round-robin over ``devices`` ([None] = the default one)."""
    devices = list(devices) or [None]
    return [devices[i % len(devices)] for i in range(n_workers)]


def default_workers(devices: list | None = None) -> int:
    """One worker per core; with an explicit device list, one per device."""
    if devices and any(d is not None for d in devices):
        return len(devices)
    return cpu_count()


def cpu_count() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover
        return max(1, os.cpu_count() or 1)


def _exit_description(code: int | None) -> str:
    import signal

    if code is None:
        return "unknown exit status"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class _Slot(WorkerHooks):
    """One worker process of the pool, and what its messages said."""

    def __init__(self, index: int, device) -> None:
        self.index = index
        self.device = device
        self.proc = None
        self.conn = None
        self.ready = False
        self.task: Task | None = None
        self.finished: set[int] = set()
        self.max_size = 0

    def started(self, pid: int) -> None:
        self.ready = True

    def limits(self, max_size: int) -> None:
        self.max_size = max_size

    def answered(self, item_id: int) -> None:
        self.finished.add(item_id)

    def task_done(self, task_id: int) -> None:
        self.task = None


class LocalPool:
    """N spawned worker processes; a dead worker is replaced and its task retried once."""

    def __init__(self, plan: Plan, workers: int, devices: list, on_result: Callable,
                 encode_threads: int | None = None, render: str | None = None,
                 check_limits: Callable[[int], None] | None = None) -> None:
        import multiprocessing as mp

        self.ctx = mp.get_context("spawn")
        self.plan = plan
        self.workers = max(1, workers)
        self.devices = worker_devices(self.workers, devices)
        self.on_result = on_result
        self.render = render
        self.dispatch = Dispatcher(on_result)
        cores = cpu_count()
        per = max(1, cores // self.workers)
        self.cfg = {"backend": plan.backend, "encode_threads": encode_threads or max(1, min(4, per)),
                    "lp_threads": per}
        self.crashes = 0
        self.retried = 0
        self.check_limits = check_limits     # called with a worker's GL limit before its first task
        self._checked: set[int] = set()

    def _spawn(self, slot: _Slot) -> None:
        parent, child = self.ctx.Pipe(duplex=True)
        p = self.ctx.Process(target=worker_main, args=(child, slot.index, slot.device, self.cfg),
                             name=f"npr-batch-worker-{slot.index}", daemon=True)
        p.start()
        child.close()
        slot.proc, slot.conn, slot.ready, slot.task = p, parent, False, None
        slot.finished = set()

    def run(self, tasks: list[Task]) -> None:
        """Render every task; returns when each item is answered (a crash too: ``on_result``
        "failed").  Raises a worker's ``WorkerFatal`` error, or BackendError when workers
        keep dying as they start."""
        from multiprocessing.connection import wait

        pending = deque(tasks)
        slots = [_Slot(i, self.devices[i]) for i in range(min(self.workers, len(tasks)))]
        startup_deaths = 0
        try:
            for s in slots:
                self._spawn(s)
            while True:
                for s in slots:
                    if s.proc is not None and s.ready and s.task is None and pending:
                        if self.check_limits is not None and s.max_size and s.max_size not in self._checked:
                            self.check_limits(s.max_size)      # a size no worker can render: stop here
                            self._checked.add(s.max_size)
                        s.task = pending.popleft()
                        s.finished = set()
                        try:
                            s.conn.send(RunTask(s.task.payload(self.plan, self.render)))
                        except (BrokenPipeError, OSError):
                            pass   # found dead below
                live = [s for s in slots if s.proc is not None]
                if not pending and all(s.task is None for s in live):
                    break
                if not live:
                    raise BackendError("every batch worker died", "npr batch", "rerun with --workers 0 --debug")
                waitables = {}
                for s in live:
                    waitables[s.conn] = s
                    waitables[s.proc.sentinel] = s
                for obj in wait(list(waitables), timeout=1.0):
                    s = waitables[obj]
                    if s.proc is None:
                        continue
                    alive = True
                    try:
                        while s.conn.poll():
                            self.dispatch(s.conn.recv(), s)   # raises a worker's WorkerFatal
                    except (EOFError, OSError):
                        alive = False
                    if not alive or obj is s.proc.sentinel or not s.proc.is_alive():
                        s.proc.join(timeout=5)
                        if s.proc.is_alive():
                            continue
                        was_ready = s.ready
                        self._dead(s, pending)
                        if not was_ready:
                            startup_deaths += 1
                            if startup_deaths > 2 * len(slots) + 2:
                                raise BackendError("batch workers die while starting", "npr batch",
                                                   "check `npr doctor`; rerun with --workers 0 --debug")
                        if pending:
                            self._spawn(s)
        except BaseException:
            self._shutdown(slots, graceful=False)
            raise
        self._shutdown(slots, graceful=True)

    def _dead(self, s: _Slot, pending: deque) -> None:
        code = s.proc.exitcode
        task = s.task
        try:
            s.conn.close()
        except OSError:
            pass
        s.proc = s.conn = None
        s.ready = False
        s.task = None
        if task is None:
            return
        self.crashes += 1
        remaining = [it for it in task.items if it.id not in s.finished]
        if not remaining:
            return
        if task.attempt < 1:
            self.retried += 1
            pending.appendleft(Task(id=task.id, mesh=task.mesh, items=remaining, attempt=task.attempt + 1))
        else:
            line = (f"worker process crashed ({_exit_description(code)}) while rendering this mesh, "
                    "also on the retry")
            for it in remaining:
                self.on_result(it.id, "failed", line)

    def _shutdown(self, slots: list[_Slot], graceful: bool) -> None:
        for s in slots:
            if s.proc is None:
                continue
            if graceful:
                try:
                    s.conn.send(Stop())
                except (BrokenPipeError, OSError):
                    pass
        for s in slots:
            if s.proc is None:
                continue
            if graceful:
                s.proc.join(timeout=10)
            if s.proc.is_alive():
                s.proc.terminate()
                s.proc.join(timeout=5)
            if s.proc.is_alive():  # pragma: no cover
                s.proc.kill()
                s.proc.join(timeout=5)
            try:
                s.conn.close()
            except OSError:
                pass
            s.proc = s.conn = None


def run_inprocess(plan: Plan, tasks: list[Task], on_result: Callable, device=None,
                  render: str | None = None) -> None:
    """Render in this process (``--workers 0``): no isolation, easiest to debug."""
    state = RenderState(plan.backend, device, encode_threads=max(1, min(4, cpu_count())))
    dispatch = Dispatcher(on_result)
    try:
        for t in tasks:
            state.run(t.payload(plan, render), dispatch)
    finally:
        state.close()
