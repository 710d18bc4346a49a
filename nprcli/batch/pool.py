"""Local runners: spawned worker processes (one GL context each), a dead worker replaced and
its task retried once; and ``--workers 0`` (render in this process).  See docs/batch.md (Workers and devices).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections import deque
from typing import Callable

from ..errors import BackendError
from .plan import Plan, Task
from .protocol import Dispatcher, RunTask, Stop, WorkerHooks
from .worker import RenderState, worker_entry


def worker_devices(n_workers: int, devices: list) -> list:
    """The device of each worker: round-robin over ``devices`` ([None] = the default one)."""
    devices = list(devices) or [None]
    return [devices[i % len(devices)] for i in range(n_workers)]


#: cores one software-rasterising worker keeps busy (llvmpipe renders on a thread per core)
CORES_PER_SOFTWARE_WORKER = 8


def default_workers(devices: list | None = None, per_gpu: int | None = None) -> int:
    """``CONTEXTS_PER_GPU`` workers per device given (GPUs; :func:`gpu_workers` then keeps
    one per ``FRAMES_PER_GPU_WORKER`` frames beyond one per GPU: one context is bound by
    its own per-frame CPU work); without devices (a software rasteriser, which already
    renders on every core from one process), one per ``CORES_PER_SOFTWARE_WORKER`` cores
    (docs/performance.md, bench/bench_batch.py)."""
    if devices and any(d is not None for d in devices):
        return (per_gpu or CONTEXTS_PER_GPU) * len(devices)
    return max(1, cpu_count() // CORES_PER_SOFTWARE_WORKER)


#: GL contexts (worker processes) one GPU runs well at once: more time-slice it
CONTEXTS_PER_GPU = 4
#: the same for frames whose own CPU work outweighs the GPU's (``--layers``: every map
#: read back, converted and encoded): more contexts keep the GPU fed (bench/bench_dataset.py;
#: docs/performance.md), at most this many, and never more than the cores leave
CONTEXTS_PER_GPU_LAYERS = 12
#: frames that pay for one more worker on a GPU host (its start-up, about a second, is
#: this many frames of one context's rate)
FRAMES_PER_GPU_WORKER = 64


def contexts_per_gpu(layers: bool) -> int:
    """GL contexts one GPU runs well at once for frames with (``layers``) or without the
    layers' CPU work: :data:`CONTEXTS_PER_GPU_LAYERS` (less where the cores are fewer) or
    :data:`CONTEXTS_PER_GPU`."""
    if not layers:
        return CONTEXTS_PER_GPU
    return max(CONTEXTS_PER_GPU, min(CONTEXTS_PER_GPU_LAYERS, cpu_count() - 4))


def gpu_workers(asked: int, devices: list, frames: int, per_gpu: int | None = None) -> int:
    """The workers to start for ``asked`` on the GPUs ``devices`` (ints; software or
    default devices: ``asked`` unchanged) for a batch of ``frames``: at most
    ``per_gpu`` (default ``CONTEXTS_PER_GPU``; :func:`contexts_per_gpu`) per GPU, and one
    per ``FRAMES_PER_GPU_WORKER`` frames beyond one per GPU, so that asking for more
    workers is never slower (docs/batch.md)."""
    gpus = [d for d in devices if d is not None]
    if asked <= 0 or not gpus:
        return asked
    by_frames = max(len(gpus), -(-int(frames) // FRAMES_PER_GPU_WORKER))
    return max(1, min(asked, (per_gpu or CONTEXTS_PER_GPU) * len(gpus), by_frames))


def hardware_devices(backend: str | None = None) -> list[int]:
    """The EGL hardware devices (GPUs) a batch spreads over when none are named; [] where
    there are none, or the backend does not use EGL here."""
    from ..gl.context import may_use_egl

    try:
        if not may_use_egl(backend):
            return []
        from ..gl.devices import egl_devices

        return [d.index for d in egl_devices() if not d.software]
    except Exception:
        return []


def cpu_count() -> int:
    """The cores this process may run on."""
    from ..output import usable_cores

    return usable_cores()


@contextlib.contextmanager
def _signals_held():
    """SIGINT and SIGTERM held back while a worker's message is read and recorded: a Ctrl-C
    or SIGTERM landing between the two would lose a finished frame (taken off the pipe, not
    yet in the report); it is delivered as soon as the message is in."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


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


#: worker processes started before the batch was planned (:func:`prewarm`), not yet given a slot
_WARM: list = []


def _start_process():
    """(process, connection) of a spawned worker: its interpreter and imports start now,
    its GL context once it is told its slot (``worker_entry``)."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=True)
    p = ctx.Process(target=worker_entry, args=(child,), name="npr-batch-worker", daemon=True)
    p.start()
    child.close()
    return p, parent


def prewarm(n: int) -> None:
    """Start ``n`` worker processes now, while the caller plans the batch: a worker's
    start (interpreter, numpy, npr) then overlaps the planning, and the pool
    takes them for its first slots.  :func:`release_warm` ends those left unused."""
    for _ in range(max(0, n) - len(_WARM)):
        try:
            _WARM.append(_start_process())
        except OSError:         # no processes here: the pool will say so when it starts its own
            break


def release_warm() -> None:
    """End the prewarmed workers no pool took (the batch failed before, or needed fewer).
    Such a worker holds nothing yet (no task, no GL context: it is importing, or waiting
    for its slot), so it is stopped at once: waiting for it to see the end of its pipe
    kept a batch that failed on its manifest half a second longer, and its imports ran on."""
    while _WARM:
        p, conn = _WARM.pop()
        try:
            conn.close()        # a worker waiting for its slot sees the end of its pipe and exits
        except OSError:
            pass
        if p.is_alive():
            p.terminate()
        p.join(timeout=5)


class _Slot(WorkerHooks):
    """One worker process of the pool, and what its messages said."""

    def __init__(self, index: int, device) -> None:
        self.index = index
        self.device = device
        self.proc = None
        self.conn = None
        self.ready = False
        self.tasks: deque[Task] = deque()     # sent, oldest (the one rendering) first
        self.finished: set[int] = set()
        self.max_size = 0

    def started(self, pid: int) -> None:
        self.ready = True

    def limits(self, max_size: int) -> None:
        self.max_size = max_size

    def answered(self, item_id: int) -> None:
        self.finished.add(item_id)

    def task_done(self, task_id: int) -> None:
        for t in self.tasks:
            if t.id == task_id:
                self.tasks.remove(t)
                break


class LocalPool:
    """N spawned worker processes; a dead worker is replaced and its task retried once.
    Each worker holds up to ``AHEAD`` tasks: the one it renders and the next, whose mesh
    it loads meanwhile."""

    AHEAD = 2

    def __init__(self, plan: Plan, workers: int, devices: list, on_result: Callable,
                 encode_threads: int | None = None, render: str | None = None,
                 check_limits: Callable[[int], None] | None = None) -> None:
        self.plan = plan
        self.workers = max(1, workers)
        self.devices = worker_devices(self.workers, devices)
        self.on_result = on_result
        self.render = render
        self.dispatch = Dispatcher(on_result)
        cores = cpu_count()
        per = max(1, cores // self.workers)
        # the cores are shared out: on a GPU, encoding is the bound and a worker's threads
        # encode in parallel (zlib releases the GIL); llvmpipe rasterises on as many threads
        self.cfg = {"backend": plan.backend, "encode_threads": encode_threads or per, "lp_threads": per}
        self.crashes = 0
        self.retried = 0
        self.ahead = self.AHEAD
        self.check_limits = check_limits     # called with a worker's GL limit before its first task
        self._checked: set[int] = set()
        self.analysis_procs: int | None = None   # processes analysing meshes ahead (None: by the cores)
        self.analysed_ahead = 0                  # meshes they analysed

    def _spawn(self, slot: _Slot) -> None:
        p, parent = _WARM.pop(0) if _WARM else _start_process()
        try:
            parent.send((slot.index, slot.device, self.cfg))
        except (BrokenPipeError, OSError):
            pass    # it died: found dead (and replaced) by run()
        slot.proc, slot.conn, slot.ready = p, parent, False
        slot.tasks, slot.finished = deque(), set()

    def run(self, tasks: list[Task]) -> None:
        """Render every task; returns when each item is answered (a crash too: ``on_result``
        "failed").  Raises a worker's ``WorkerFatal`` error, or BackendError when workers
        keep dying as they start."""
        import time
        from multiprocessing.connection import wait

        self._started = time.time()
        pending = deque(tasks)
        slots = [_Slot(i, self.devices[i]) for i in range(min(self.workers, len(tasks)))]
        startup_deaths = 0
        analyses = self._analyses(tasks, len(slots))
        try:
            for s in slots:
                self._spawn(s)
            while True:
                # every idle worker gets a task; then each gets one more to hold while it
                # renders (its mesh loads meanwhile), as long as tasks remain -- the first
                # whose mesh is not being analysed ahead (see batch/analysis.py)
                held_back = False
                for depth in range(self.ahead):
                    for s in slots:
                        if s.proc is not None and s.ready and len(s.tasks) == depth and pending:
                            if self.check_limits is not None and s.max_size and s.max_size not in self._checked:
                                self.check_limits(s.max_size)      # a size no worker can render: stop here
                                self._checked.add(s.max_size)
                            task = self._next(pending, analyses)
                            if task is None:
                                held_back = True
                                continue
                            s.tasks.append(task)
                            try:
                                s.conn.send(RunTask(task.payload(self.plan, self.render)))
                            except (BrokenPipeError, OSError):
                                pass   # found dead below
                live = [s for s in slots if s.proc is not None]
                if not pending and all(not s.tasks for s in live):
                    break
                if not live:
                    raise BackendError("every batch worker died", "npr batch", "rerun with --workers 0 --debug")
                waitables = {}
                for s in live:
                    waitables[s.conn] = s
                    waitables[s.proc.sentinel] = s
                for obj in wait(list(waitables), timeout=0.05 if held_back else 1.0):
                    s = waitables[obj]
                    if s.proc is None:
                        continue
                    alive = True
                    try:
                        while s.conn.poll():
                            with _signals_held():         # a message read is a message recorded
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
            if analyses is not None:
                analyses.close(stop=True)
            self._shutdown(slots, graceful=False)
            raise
        if analyses is not None:
            analyses.feed()
            self.analysed_ahead = len(analyses.seconds)
            analyses.close()
        self._shutdown(slots, graceful=True)

    def _analyses(self, tasks: list[Task], workers: int):
        """The pool that analyses meshes ahead (batch/analysis.py), or None where it has
        no cores to use or no cache folder to hand its results through."""
        from ..resources.cache import cache_dir
        from .analysis import Analyses, procs_for

        procs = self.analysis_procs
        if procs is None:
            procs = procs_for(cpu_count(), workers, len({t.mesh for t in tasks}))
            env = os.environ.get("NPR_ANALYSIS_PROCS", "").strip()
            if env.isdigit():             # the count, as NPR_LINE_WORKERS sets its own (0 = off)
                procs = int(env)
        if procs <= 0 or cache_dir() is None:
            return None
        return Analyses(self.plan, tasks, procs, skip=workers)

    @staticmethod
    def _next(pending: deque, analyses) -> Task | None:
        """The first pending task whose mesh a worker may take now (all of them without
        an analysis pool), taken off ``pending``; None while each waits for its analysis."""
        if analyses is None:
            return pending.popleft()
        analyses.feed()
        for k, task in enumerate(pending):
            if analyses.ready(task.mesh):
                del pending[k]
                return task
        return None

    def _dead(self, s: _Slot, pending: deque) -> None:
        code = s.proc.exitcode
        tasks = list(s.tasks)
        try:
            s.conn.close()
        except OSError:
            pass
        s.proc = s.conn = None
        s.ready = False
        s.tasks = deque()
        if not tasks:
            return
        self.crashes += 1
        # the crash may have come from loading the held task's mesh: from now on each worker
        # holds one task, so that a retry runs alone and a crash is put down to its mesh
        self.ahead = 1
        for task in reversed(tasks):       # the one that was rendering goes first again
            remaining = [it for it in task.items if it.id not in s.finished]
            if not remaining:
                continue
            if task is not tasks[0]:       # never started: not a retry
                pending.appendleft(Task(id=task.id, mesh=task.mesh, items=remaining, attempt=task.attempt))
            elif task.attempt < 1:
                self.retried += 1
                pending.appendleft(Task(id=task.id, mesh=task.mesh, items=remaining, attempt=task.attempt + 1))
            else:
                line = (f"worker process crashed ({_exit_description(code)}) while rendering this mesh, "
                        "also on the retry")
                for it in remaining:
                    self.on_result(it.id, "failed", line)

    def _drain(self, s: _Slot) -> None:
        """Hand on the results a worker has sent and no one has read yet (the run stops:
        a frame it finished is reported as finished, not as pending)."""
        try:
            while s.conn.poll():
                self.dispatch(s.conn.recv(), s)
        except Exception:       # its end of the pipe is gone, or a message we cannot use: stop here
            pass

    def _settle(self, s: _Slot) -> None:
        """The items a stopped worker held that no result names: rendered when this run
        wrote them whole (the image and its record, after the run began), as a worker
        killed between writing a frame and saying so leaves them; else left pending."""
        import os

        from .resume import item_done

        for task in s.tasks:
            for it in task.items:
                if it.id in s.finished:
                    continue
                try:
                    fresh = os.stat(it.output).st_mtime >= getattr(self, "_started", 0.0) - 1.0
                except OSError:
                    continue
                if fresh and item_done(it, self.plan.specs[it.spec]):
                    s.finished.add(it.id)
                    self.on_result(it.id, "rendered", {})

    def _shutdown(self, slots: list[_Slot], graceful: bool) -> None:
        for s in slots:
            if s.proc is None:
                continue
            if graceful:
                try:
                    s.conn.send(Stop())
                except (BrokenPipeError, OSError):
                    pass
            else:
                self._drain(s)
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
            if not graceful:
                self._drain(s)          # what it sent before it stopped is still in the pipe
                self._settle(s)
            try:
                s.conn.close()
            except OSError:
                pass
            s.proc = s.conn = None


def run_inprocess(plan: Plan, tasks: list[Task], on_result: Callable, device=None,
                  render: str | None = None) -> None:
    """Render in this process (``--workers 0``): no isolation, easiest to debug."""
    state = RenderState(plan.backend, device, encode_threads=cpu_count())
    dispatch = Dispatcher(on_result)
    payloads = [t.payload(plan, render) for t in tasks]
    try:
        for k, payload in enumerate(payloads):
            if k + 1 < len(payloads):
                state.prefetch(payloads[k + 1])     # the next mesh loads while this one renders
            state.run(payload, dispatch, done=lambda: None)   # written meanwhile; close() waits
    finally:
        state.close()
