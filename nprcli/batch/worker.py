"""The worker side of a batch: a renderer kept across tasks, threaded frame writing, the
render function (an injection point), the loop of a spawned worker process.  See
docs/batch.md (Workers and devices; Wrapping the render function).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import json
import os
import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable

from ..errors import NprError, PresetError, error_line
from .protocol import FrameDone, ItemFailed, Message, Ready, RunTask, Stop, TaskDone, WorkerFatal
from .resume import RECORD_KEY, config_hash, record_path, svg_path

RENDER_ENV = "NPR_BATCH_RENDER"
DEFAULT_RENDER = "nprcli.batch.worker:render_frame"


def render_frame(renderer, azimuth: float, elevation: float, frame: int, *, over="turn", zoom: float = 1.0):
    """The render function of a batch worker: ``renderer.render_frame`` (a ``FrameResult``:
    image (H, W, 4) uint8, camera, seconds).  ``run_batch(render="module:function")`` or
    ``$NPR_BATCH_RENDER`` name another with this signature (to wrap or instrument it);
    ``over`` and ``zoom`` are passed only for random views (``over=None``: framed for
    itself; ``zoom``: its distance jitter)."""
    return renderer.render_frame(azimuth, elevation, frame, over=over, zoom=zoom)   # a turn's views framed alike


class _Done:
    """A frame rendered synchronously, shaped like ``Renderer.submit_frame``'s answer."""

    def __init__(self, frame) -> None:
        self.camera, self._frame = frame.camera, frame

    def result(self):
        return self._frame


def submitter(render: Callable) -> Callable:
    """``submit(renderer, azimuth, elevation, frame, view)`` -> an object with ``camera``
    and ``result()``: the default render function pipelined (the next frame renders while
    this one is read back and encoded), any other one called synchronously.  ``view``
    (random views: ``{"zoom": z, "framing": "view"}``; else empty) goes to the render
    function as keywords ``zoom`` and ``over`` only where it is not the default."""
    def keywords(view: dict) -> dict:
        kw = {}
        if view.get("framing", "turn") != "turn":
            kw["over"] = None
        if float(view.get("zoom", 1.0)) != 1.0:
            kw["zoom"] = float(view["zoom"])
        return kw

    if render is render_frame:
        return lambda r, az, el, k, view={}: r.submit_frame(az, el, k, **{"over": "turn", **keywords(view)})
    return lambda r, az, el, k, view={}: _Done(render(r, az, el, k, **keywords(view)))


@functools.lru_cache(maxsize=16)
def load_render(name: str | None) -> Callable:
    """The render function named ``"module:function"`` (None or "": ``render_frame``)."""
    if not name:
        return render_frame
    module, sep, attr = str(name).partition(":")
    where = f"{RENDER_ENV} / run_batch(render=)"
    if not sep or not module or not attr:
        raise PresetError(f"render function {name!r} is not module:function", where, f"e.g. {DEFAULT_RENDER}")
    try:
        fn = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise PresetError(f"cannot load the render function {name!r} ({error_line(exc)})", where,
                          "name a function that this process and every worker can import") from None
    if not callable(fn):
        raise PresetError(f"render function {name!r} is not callable", where, f"e.g. {DEFAULT_RENDER}")
    return fn


def max_target_size() -> int:
    """The largest render target side this process's OpenGL allows (0: unknown)."""
    try:
        from ..renderer import gl_size_limit

        return gl_size_limit()
    except Exception:
        return 0


class _FrameWriter:
    """Encodes and writes frames (then their records) on threads; reports each item."""

    def __init__(self, threads: int, emit: Callable[[Message], None]) -> None:
        self.threads = max(1, threads)
        self.pool = ThreadPoolExecutor(max_workers=self.threads, thread_name_prefix="npr-encode")
        self.slots = threading.BoundedSemaphore(2 * self.threads + 1)
        self.futures: list = []
        self.emit = emit
        self._lock = threading.Lock()
        self._pending: dict[int, int] = {}          # task id -> frames not yet written
        self._when_done: dict[int, Callable[[], None]] = {}

    def submit(self, task_id: int, item: dict, image, meta: dict, spec_cfg: dict, seconds: float,
               warnings: tuple = (), svg: str | None = None,
               layers: dict | None = None) -> None:
        from ..fileio import write_together
        from ..output import image_bytes, json_bytes, layer_files

        self.slots.acquire()
        with self._lock:
            self._pending[task_id] = self._pending.get(task_id, 0) + 1

        def job():
            try:
                t = time.perf_counter()
                out = Path(item["output"])
                data = image_bytes(image, out, **spec_cfg["write"])
                meta[RECORD_KEY]["image_sha256"] = hashlib.sha256(data).hexdigest()
                files = [(out, data)]
                if svg is not None:
                    svg_data = svg.encode("utf-8")
                    meta[RECORD_KEY]["svg_sha256"] = hashlib.sha256(svg_data).hexdigest()
                    files.append((svg_path(out), svg_data))
                extra, names = layer_files(out, layers, spec_cfg["write"]["compress_level"])
                if layers is not None:
                    meta["layers"] = names
                # all written before any replaces its file: a full disk keeps the old set
                # (the record of the other kind, left by a run with the other output.sidecar, goes)
                write_together([*files, *extra, (record_path(out, spec_cfg["sidecar"]), json_bytes(meta))],
                               stale=[record_path(out, not spec_cfg["sidecar"])])
                self.emit(FrameDone(task_id, item["id"], {"render": seconds, "encode": time.perf_counter() - t},
                                    tuple(warnings)))
            except Exception as exc:
                self.emit(ItemFailed(task_id, item["id"], error_line(exc)))
            finally:
                self.slots.release()
                self._written(task_id)

        self.futures.append(self.pool.submit(job))
        if len(self.futures) > 4 * self.threads:
            self.futures = [f for f in self.futures if not f.done()]

    def _written(self, task_id: int) -> None:
        with self._lock:
            left = self._pending[task_id] - 1
            if left:
                self._pending[task_id] = left
                return
            del self._pending[task_id]
            then = self._when_done.pop(task_id, None)
        if then is not None:
            then()

    def when_written(self, task_id: int, then: Callable[[], None]) -> None:
        """Call ``then()`` once every frame of ``task_id`` submitted so far is written (or
        failed) -- now, if none is left -- from the thread that writes the last one."""
        with self._lock:
            if self._pending.get(task_id):
                self._when_done[task_id] = then
                return
        then()

    def flush(self) -> None:
        for f in self.futures:
            f.exception()
        self.futures.clear()

    def close(self) -> None:
        self.flush()
        self.pool.shutdown(wait=True)


class RenderState:
    """What one worker holds: a renderer for its current mesh, reused across tasks."""

    def __init__(self, backend: str | None = None, device: int | None = None, encode_threads: int = 2,
                 depth: int = 2) -> None:
        self.backend = backend
        self.depth = depth          # frames in flight: submitted, not yet handed to the writer
        self.device = device
        self.renderer = None
        self.mesh_key: tuple | None = None
        self.spec_key: str | None = None
        self.spec_cfg: dict = {}
        self.writer: _FrameWriter | None = None
        self.encode_threads = encode_threads
        self._emit: Callable = lambda msg: None
        self._inputs_key: str | None = None
        self._inputs_value = ""
        self._mesh_inputs: tuple = (None, "")
        self._loader: ThreadPoolExecutor | None = None
        self._prefetched: dict[str, object] = {}     # mesh path -> future of its loading
        self._prefetch_lock = threading.Lock()

    def _emit_proxy(self, msg) -> None:
        self._emit(msg)

    def prefetch(self, task: dict) -> None:
        """Start loading the mesh of a task that will run after the current one, the
        per-mesh analysis each of its styles needs (``pipeline.prepare_mesh``) and the camera
        fit of its views (the convex hull and the turn's framing at each elevation) on a
        background thread, so that all are ready when its task starts (errors are left
        for the task itself to report)."""
        mesh = task["mesh"]
        if (self.mesh_key is not None and self.mesh_key[0] == mesh) or mesh in self._prefetched:
            return
        specs = {int(k): v for k, v in task["specs"].items()}
        order = list(dict.fromkeys(int(it["spec"]) for it in task["items"]))   # as the items use them
        style_path = tuple(task.get("style_path") or ())
        elevations = sorted({float(it["elevation"]) for it in task["items"]})

        def load() -> None:     # every style of the task: the second's analysis not on the GPU's time
            from .analysis import prepare

            prepare(mesh, [specs[sid] for sid in order], style_path, elevations)

        if self._loader is None:
            self._loader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="npr-prefetch")
        with self._prefetch_lock:
            self._prefetched[mesh] = self._loader.submit(load)

    def _wait_prefetch(self, mesh: str) -> None:
        with self._prefetch_lock:
            fut = self._prefetched.pop(mesh, None)
        if fut is not None:
            fut.result()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        if self._loader is not None:
            self._loader.shutdown(wait=True, cancel_futures=True)
            self._loader = None

    @staticmethod
    def _spec_args(spec: dict) -> dict:
        return {k: spec[k] for k in ("style", "preset", "set", "options")}

    def _use_spec(self, spec: dict, fresh: bool = False) -> None:
        args = self._spec_args(spec)
        key = json.dumps(args, sort_keys=True, default=str)
        if key == self.spec_key:
            return
        self.spec_key = None
        if not fresh:
            self.renderer.restyle(**args)
        cfg = self.renderer.config
        self.spec_cfg = {
            "hash": config_hash(cfg), "sidecar": bool(cfg.output["sidecar"]),
            "svg": bool(cfg.output["svg"]) and self.renderer.pipeline.has_vector_output,
            "write": {"compress_level": cfg.output["compress_level"], "grayscale": cfg.output["grayscale"],
                      "transparent": self.renderer.transparent},
        }
        self.spec_key = key

    def _inputs(self, mesh: str, style_path: tuple) -> str:
        """The fingerprint of the files the current renderer reads (``stylefiles``, ``mesh.files``; the
        settings part once per spec, the mesh part once per mesh)."""
        from ..digests import combine
        from ..mesh.files import mesh_fingerprint
        from ..registry import registry
        from ..stylefiles import settings_fingerprint

        if self._inputs_key != self.spec_key:
            r = self.renderer
            self._inputs_value = settings_fingerprint(r.style, r.config, registry(style_path).get)
            self._inputs_key = self.spec_key
        if self._mesh_inputs[0] != self.mesh_key:
            self._mesh_inputs = (self.mesh_key, mesh_fingerprint(mesh))
        return combine(self._inputs_value, self._mesh_inputs[1])

    def run(self, task: dict, emit: Callable[[Message], None], stop: Callable[[], bool] | None = None,
            done: Callable[[], None] | None = None) -> None:
        """Render ``task`` (a ``Task.payload``), answering each item to ``emit`` as ``FrameDone``
        (from the encoding threads) or ``ItemFailed``; returns when every item is answered, or
        when ``stop()`` says so (the items not begun stay unanswered).

        With ``done``, returns once every item is rendered or failed, and ``done()`` is
        called when the last frame is written: the next task's frames render while this
        one's are still being encoded (a batch's GPU does not wait at each mesh)."""
        finished = False
        try:
            self._run(task, emit, stop)
            finished = True
        finally:
            if finished and done is not None:
                self.writer.when_written(task["id"], done)
            elif self.writer is not None:
                self.writer.flush()

    def _run(self, task: dict, emit: Callable[[Message], None], stop: Callable[[], bool] | None) -> None:
        import warnings as _warnings

        from ..errors import NprWarning
        from ..renderer import Renderer

        self._emit = emit
        self._inputs_key, self._mesh_inputs = None, (None, "")   # fingerprints as the files are now
        if self.writer is None:
            self.writer = _FrameWriter(self.encode_threads, self._emit_proxy)
        tid = task["id"]
        items = task["items"]
        mesh = task["mesh"]
        specs = {int(k): v for k, v in task["specs"].items()}
        style_path = tuple(task.get("style_path") or ())
        with _warnings.catch_warnings():
            _warnings.simplefilter("ignore", NprWarning)     # they go into the report instead
            try:
                render = load_render(task.get("render"))
                st = os.stat(mesh)
                key = (mesh, st.st_size, st.st_mtime_ns, style_path)
                if self.renderer is None or self.mesh_key != key:
                    self.renderer = None
                    self.spec_key = None
                    self._wait_prefetch(mesh)
                    first = specs[int(items[0]["spec"])]
                    self.renderer = Renderer(mesh, **self._spec_args(first), style_path=style_path,
                                             backend=task.get("backend") or self.backend, device=self.device)
                    self.mesh_key = key
                    self._use_spec(first, fresh=True)
                r = self.renderer
            except Exception as exc:
                line = error_line(exc)
                for it in items:
                    emit(ItemFailed(tid, it["id"], line))
                return
            bad_spec: dict[int, str] = {}
            submit = submitter(render)
            in_flight: deque = deque()      # (item, ticket, meta, spec settings, warnings), oldest first

            def finish(entry) -> None:
                item, ticket, meta, spec_cfg, warnings, svg = entry
                try:
                    fr = ticket.result()
                except Exception as exc:
                    emit(ItemFailed(tid, item["id"], error_line(exc)))
                    return
                self.writer.submit(tid, item, fr.image, meta, spec_cfg, fr.seconds, warnings, svg, fr.layers)

            for it in items:
                if stop is not None and stop():
                    break
                sid = int(it["spec"])
                if sid in bad_spec:
                    emit(ItemFailed(tid, it["id"], bad_spec[sid]))
                    continue
                try:
                    self._use_spec(specs[sid])
                except Exception as exc:
                    bad_spec[sid] = error_line(exc)
                    emit(ItemFailed(tid, it["id"], bad_spec[sid]))
                    continue
                try:
                    fr = submit(r, it["azimuth"], it["elevation"], it["frame"], it)
                    meta = r.metadata(fr.camera)
                    meta["file"] = Path(it["output"]).name
                    meta[RECORD_KEY] = {
                        "config_sha256": self.spec_cfg["hash"], "mesh_sha256": r.mesh.sha256,
                        "mesh_size": st.st_size, "mesh_mtime_ns": st.st_mtime_ns, "file": meta["file"],
                        "inputs_sha256": self._inputs(mesh, style_path),
                        "job": it["job"], "style": it["style"], "frame": it["frame"],
                        "azimuth": it["azimuth"], "elevation": it["elevation"], "device": self.device,
                        "zoom": it.get("zoom", 1.0),
                    }
                    # the lines of the frame just submitted, before the next one replaces them
                    vector = r.vector_lines(fr.camera) if self.spec_cfg["svg"] else None
                    svg = vector.svg_text() if vector is not None else None
                except Exception as exc:
                    emit(ItemFailed(tid, it["id"], error_line(exc)))
                    continue
                in_flight.append((it, fr, meta, self.spec_cfg, tuple(r.warnings), svg))
                if len(in_flight) > self.depth:
                    finish(in_flight.popleft())
            while in_flight:
                finish(in_flight.popleft())


def worker_entry(conn) -> None:  # pragma: no cover - runs in a child
    """Entry point of a spawned worker process: waits for its (index, device, config) --
    the process may start before the batch is planned (``pool.prewarm``) -- then runs
    :func:`worker_main`; exits when the pipe closes first."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the parent's to handle
    import moderngl  # noqa: F401  -- what rendering imports, while the parent plans

    from .. import renderer  # noqa: F401

    try:
        index, device, cfg = conn.recv()
    except (EOFError, OSError):
        return
    worker_main(conn, index, device, cfg)


def worker_main(conn, index: int, device, cfg: dict) -> None:  # pragma: no cover - runs in a child
    """Entry point of a local worker process (started with the "spawn" method): creates its GL
    context (``WorkerFatal`` if it cannot), says ``Ready``, then renders each ``RunTask``
    (answering ``TaskDone``) until ``Stop``."""
    import signal

    from ..heap import keep_freed_memory

    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent decides when to stop
    keep_freed_memory()
    if device is not None:
        os.environ["NPR_EGL_DEVICE"] = str(device)
    if cfg.get("lp_threads") and "LP_NUM_THREADS" not in os.environ:
        os.environ["LP_NUM_THREADS"] = str(cfg["lp_threads"])   # Mesa llvmpipe: share the cores
    lock = threading.Lock()

    def send(msg):
        with lock:
            try:
                conn.send(msg)
            except (BrokenPipeError, EOFError, OSError):
                os._exit(0)   # the parent is gone

    try:
        from ..gl.context import get_context

        get_context(cfg.get("backend"), device)
    except NprError as exc:
        send(WorkerFatal.of(exc))
        return
    except Exception as exc:
        send(WorkerFatal("BackendError", f"cannot create an OpenGL context ({error_line(exc)})"))
        return
    import queue

    state = RenderState(cfg.get("backend"), device, cfg.get("encode_threads", 2))
    inbox: queue.Queue = queue.Queue()

    def read() -> None:
        # the parent may send the next task while this one renders: its mesh loads meanwhile
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                msg = Stop()
            if isinstance(msg, RunTask):
                state.prefetch(msg.payload)
            inbox.put(msg)
            if isinstance(msg, Stop):
                return

    threading.Thread(target=read, name="npr-inbox", daemon=True).start()
    send(Ready(os.getpid(), max_target_size()))
    while True:
        msg = inbox.get()
        if isinstance(msg, Stop):
            break
        if isinstance(msg, RunTask):
            task = msg.payload
            try:
                # answered once its last frame is written, while the next task renders
                state.run(task, send, done=functools.partial(send, TaskDone(task["id"])))
            except Exception as exc:  # never leave a task without an answer
                for it in task["items"]:
                    send(ItemFailed(task["id"], it["id"], error_line(exc)))
                send(TaskDone(task["id"]))
    state.close()
    from .. import meshcache

    meshcache.flush()
    os._exit(0)   # skip interpreter teardown (GL driver atexit handlers)
