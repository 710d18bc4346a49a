"""Running a batch on a Dask distributed cluster (``--scheduler``): one Dask task per batch
task, rendered by the worker code of ``worker.py``; its messages come back as the task's
result.  The scheduler argument is checked before anything is submitted; Ctrl-C stops
the tasks between frames.  See docs/batch.md (A Dask cluster) and docs/security.md.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable

from ..errors import BackendError, error_line, warn
from ..fileio import read_input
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
    renderer (the mesh stays loaded from task to task).  The task stops between
    frames once the batch's stop event (``task["stop_event"]``) is set.
    """
    global _DASK_GL
    with _DASK_LOCK:
        if _DASK_GL is None:
            from ..heap import keep_freed_memory

            keep_freed_memory()     # a worker process that renders frames (nprcli/heap.py)
            _DASK_GL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="npr-gl")
    stop = _stop_check(task.get("stop_event"))
    if stop is not None and stop():
        return []
    return _DASK_GL.submit(_dask_render_on_gl_thread, task, stop).result()


def _stop_check(name: str | None) -> Callable[[], bool] | None:
    """A ``stop()`` that asks the scheduler's event ``name`` (at most every 0.2 s)."""
    if not name:
        return None
    import distributed

    event = distributed.Event(name)
    if event.client is None:      # not inside a worker task: nothing to ask
        return None
    last = [0.0, False]

    def stop() -> bool:
        now = time.monotonic()
        if not last[1] and now - last[0] >= 0.2:
            last[0] = now
            try:
                last[1] = bool(event.is_set())
            except Exception:
                last[1] = False
        return last[1]

    return stop


def _dask_render_on_gl_thread(task: dict, stop=None) -> list[Message]:
    global _DASK_STATE
    if _DASK_STATE is None:
        _DASK_STATE = RenderState(task.get("backend"), None, encode_threads=2)
    out: list = []
    lock = threading.Lock()

    def emit(msg):
        with lock:
            out.append(msg)

    _DASK_STATE.run(task, emit, stop)
    return out


class _Answered(WorkerHooks):
    """The items a Dask task's messages answered."""

    def __init__(self) -> None:
        self.ids: set[int] = set()

    def answered(self, item_id: int) -> None:
        self.ids.add(item_id)


SCHEMES = ("tcp", "tls", "ucx", "ws", "wss", "inproc")
_ADDRESS = re.compile(r"(?:(?P<scheme>[a-z]+)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(?P<port>\d{1,5})")
_HINT = "start one with `dask scheduler` and workers with `dask worker ADDRESS --nthreads 1`"


def _scheduler_file(path: Path, timeout: float) -> str:
    """The address in a scheduler file, waiting up to ``timeout`` s for it to appear."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            info = json.loads(read_input(path, "scheduler file", error=BackendError, limit=1 << 20))
            address = info["address"]
            if isinstance(address, str) and address:
                return address
            raise ValueError("no address")
        except BackendError as exc:
            if not exc.what.startswith("scheduler file not found"):
                raise
            if time.monotonic() >= deadline:
                raise BackendError(f"scheduler file {path} did not appear within {timeout:g} s", "--scheduler",
                                   "start the scheduler with --scheduler-file first, or give --scheduler-timeout "
                                   "more seconds") from None
        except (OSError, ValueError, KeyError, TypeError) as exc:
            if time.monotonic() >= deadline:
                raise BackendError(f"{path} is not a Dask scheduler file ({error_line(exc)})", "--scheduler",
                                   "give the file `dask scheduler --scheduler-file FILE` writes") from None
        time.sleep(0.2)


def check_address(address: str) -> tuple[str, str, int]:
    """(scheme, host, port) of a scheduler address; BackendError when it is not one."""
    if address.startswith("inproc://"):
        return "inproc", "", 0
    m = _ADDRESS.fullmatch(address.strip())
    scheme = (m.group("scheme") if m else None) or "tcp"
    if m is None or scheme not in SCHEMES or not 0 < int(m.group("port")) < 65536:
        raise BackendError(f"--scheduler {address!r} is not a Dask scheduler address or file", "--scheduler",
                           "give tcp://HOST:PORT (or tls://HOST:PORT), or a scheduler file ending in .json")
    return scheme, m.group("host").strip("[]"), int(m.group("port"))


def probe_scheduler(host: str, port: int, timeout: float, address: str) -> None:
    """Connect to ``host:port`` and read the first frame a Dask endpoint sends (its
    handshake); BackendError naming the address when nothing answers like Dask."""
    import socket
    import struct

    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            head = b""
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    raise ConnectionError("it closed the connection")
                head += chunk
            (n,) = struct.unpack("<Q", head)
            if not 0 < n <= 1 << 16:
                raise ValueError("not a Dask handshake")
            body = b""
            while len(body) < n:
                chunk = sock.recv(n - len(body))
                if not chunk:
                    break
                body += chunk
            if b"pickle-protocol" not in body and b"compression" not in body:
                raise ValueError("not a Dask handshake")
    except socket.timeout:
        raise BackendError(f"{address} does not answer like a Dask scheduler (no handshake within {timeout:g} s)",
                           "--scheduler", _HINT) from None
    except ValueError:
        raise BackendError(f"{address} is not a Dask scheduler (it answers with another protocol)", "--scheduler",
                           _HINT) from None
    except OSError as exc:
        raise BackendError(f"cannot reach the Dask scheduler {address} ({exc.strerror or exc})", "--scheduler",
                           _HINT) from None


def connect(scheduler, timeout: float = 60.0):
    """A ``distributed.Client`` for ``scheduler`` (an address, a scheduler file, or a
    client), checked: a valid address, something that speaks Dask there, a scheduler
    file waited for at most ``timeout`` s.  Returns (client, whether we own it).  Warns
    (``NprWarning``) when the connection is not TLS: Dask's tcp transport has no
    authentication, and whoever reaches the scheduler runs code on its workers."""
    try:
        import distributed
    except ImportError:
        raise BackendError("--scheduler needs Dask distributed", "--scheduler",
                           "pip install 'npr-render[dask]' (dask[distributed]) here and on the workers") from None
    if isinstance(scheduler, distributed.Client):
        address, own = str(getattr(scheduler.scheduler, "address", "") or ""), False
    else:
        text = str(scheduler)
        path = Path(text).expanduser()
        address = _scheduler_file(path, timeout) if text.endswith(".json") or path.is_file() else text
        own = True
    scheme, host, port = check_address(address) if own else (address.partition("://")[0] or "tcp", "", 0)
    if scheme not in ("tls", "inproc"):
        warn(f"the connection to the Dask scheduler {address} is neither authenticated nor encrypted: anyone "
             "who can reach it can run code on its workers (use tls:// with a Dask security configuration, or "
             "keep the cluster on a private network)")
    if not own:
        return scheduler, False
    if scheme == "tcp":
        probe_scheduler(host, port, min(timeout, 10.0), address)
    try:
        client = distributed.Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError, MemoryError) as exc:
        raise BackendError(f"cannot reach the Dask scheduler {address} ({error_line(exc)})", "--scheduler",
                           _HINT) from None
    return client, True


def run_dask(plan: Plan, tasks: list[Task], scheduler, on_result: Callable, render: str | None = None,
             timeout: float = 60.0, grace: float = 60.0) -> None:
    """Run the tasks on a Dask distributed cluster (``scheduler``: an address, a scheduler
    JSON file, or a ``distributed.Client``; see ``connect``).  On Ctrl-C (or SIGTERM) the
    batch's stop event is set and the tasks are waited for (``grace`` s; they stop after
    their current frame, and what they finished is reported) before it re-raises."""
    import distributed

    client, own = connect(scheduler, timeout)
    dispatch = Dispatcher(on_result)
    token = hashlib.sha1(f"{time.time()}:{os.getpid()}".encode()).hexdigest()[:10]
    stop_name = f"npr-batch-{token}-stop"
    futures: dict = {}
    done: set = set()
    stopping = [False]

    def collect(fut) -> None:
        done.add(fut)
        t = futures[fut]
        try:
            msgs = fut.result()
        except Exception as exc:
            line = error_line(exc)
            if type(exc).__name__ == "KilledWorker":
                line = "Dask worker process died while rendering this mesh (KilledWorker)"
            for it in t.items:
                on_result(it.id, "failed", line)
            return
        reported = _Answered()
        for msg in msgs:
            dispatch(msg, reported)
        if stopping[0]:
            return            # told to stop: what it did not start stays pending
        for it in t.items:
            if it.id not in reported.ids:
                on_result(it.id, "failed", "no result from the Dask worker")

    try:
        for t in tasks:
            payload = {**t.payload(plan, render), "stop_event": stop_name}
            fut = client.submit(_dask_render, payload, key=f"npr-batch-{token}-{t.id}", pure=False)
            futures[fut] = t
        for fut in distributed.as_completed(list(futures)):
            collect(fut)
    except KeyboardInterrupt:
        stopping[0] = True
        _stop(client, stop_name, [f for f in futures if f not in done], grace, collect)
        raise
    finally:
        if own:
            client.close()


def _stop(client, stop_name: str, running: list, grace: float, collect: Callable) -> None:
    """Tell the batch's tasks to stop and wait for them (a second Ctrl-C stops waiting);
    tasks that finished meanwhile are collected, so their frames are reported."""
    import distributed

    try:
        distributed.Event(stop_name, client=client).set()
        deadline = time.monotonic() + grace
        pending = list(running)
        while pending and time.monotonic() < deadline:
            finished, pending = distributed.wait(pending, timeout=0.5, return_when="FIRST_COMPLETED")
            for fut in finished:
                if fut.status == "finished":
                    try:
                        collect(fut)
                    except Exception:
                        pass
            pending = list(pending)
    except (KeyboardInterrupt, TimeoutError, distributed.TimeoutError):
        pass
    except Exception:
        pass
    finally:
        try:
            client.cancel(running)
        except Exception:
            pass
