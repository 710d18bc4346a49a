"""The messages between a batch and its workers, and the one dispatcher every runner uses.

A worker (a spawned process, this process with ``--workers 0``, or a Dask task) reports
each item as ``FrameDone`` or ``ItemFailed``; a spawned process also says ``Ready``,
``TaskDone`` and, when it cannot start, ``WorkerFatal``.  Messages are small frozen
dataclasses, so they pickle across spawned processes and Dask.  See docs/batch.md (Workers and devices).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any, Callable, Union

from ..errors import NprError

# ----------------------------------------------------------------- batch -> worker


@dataclass(frozen=True)
class RunTask:
    """Render a task: ``payload`` is ``Task.payload(plan)`` (plain data)."""

    payload: dict


@dataclass(frozen=True)
class Stop:
    """Finish the current work and exit."""


# ----------------------------------------------------------------- worker -> batch


@dataclass(frozen=True)
class Ready:
    """A worker process has its GL context and takes tasks; ``max_size`` is the largest
    render target side its OpenGL allows (0: unknown)."""

    pid: int
    max_size: int = 0


@dataclass(frozen=True)
class FrameDone:
    """An item's image and record are written; ``seconds`` = {"render": s, "encode": s};
    ``warnings``: one line per problem that did not stop it (a texture drawn without)."""

    task: int
    item: int
    seconds: dict
    warnings: tuple = ()


@dataclass(frozen=True)
class ItemFailed:
    """An item failed; ``error`` is the report's one-line description (``error_line``)."""

    task: int
    item: int
    error: str


@dataclass(frozen=True)
class TaskDone:
    """Every item of the task has been answered (FrameDone or ItemFailed)."""

    task: int


@dataclass(frozen=True)
class WorkerFatal:
    """A worker process cannot start (no GL context): the batch stops with this error."""

    error: str              # the NprError subclass's name
    what: str
    where: str | None = None
    hint: str | None = None

    @classmethod
    def of(cls, exc: NprError) -> WorkerFatal:
        return cls(type(exc).__name__, exc.what, exc.where, exc.hint)

    def exception(self) -> NprError:
        from .. import errors

        kind = getattr(errors, self.error, None)
        if not (isinstance(kind, type) and issubclass(kind, NprError)):
            kind = errors.BackendError
        return kind(self.what, self.where, self.hint)


Message = Union[Ready, FrameDone, ItemFailed, TaskDone, WorkerFatal]


class WorkerHooks:
    """What a runner learns about one worker from its messages (no-ops here)."""

    def started(self, pid: int) -> None:
        """The worker sent ``Ready``."""

    def limits(self, max_size: int) -> None:
        """The worker's OpenGL allows render targets up to ``max_size`` pixels a side."""

    def answered(self, item_id: int) -> None:
        """The worker answered item ``item_id`` (before it is reported)."""

    def task_done(self, task_id: int) -> None:
        """The worker answered every item of its task."""


_NO_HOOKS = WorkerHooks()


class Dispatcher:
    """Routes worker messages: item results to ``on_result(item_id, status, info)`` (status
    "rendered" with the timings dict (and its "warnings"), or "failed" with the error line), worker events to
    the runner's ``WorkerHooks``; a ``WorkerFatal`` is raised as its error.  Thread-safe
    (frames are reported from the encoding threads)."""

    def __init__(self, on_result: Callable[[int, str, Any], None]) -> None:
        self.on_result = on_result
        self._lock = threading.Lock()

    def __call__(self, msg: Message, worker: WorkerHooks | None = None) -> None:
        hooks = worker or _NO_HOOKS
        with self._lock:
            # recorded first, then marked answered: an item marked answered is in the report
            if isinstance(msg, FrameDone):
                info = dict(msg.seconds)
                if msg.warnings:
                    info["warnings"] = list(msg.warnings)
                self.on_result(msg.item, "rendered", info)
                hooks.answered(msg.item)
            elif isinstance(msg, ItemFailed):
                self.on_result(msg.item, "failed", msg.error)
                hooks.answered(msg.item)
            elif isinstance(msg, Ready):
                hooks.started(msg.pid)
                if msg.max_size:
                    hooks.limits(msg.max_size)
            elif isinstance(msg, TaskDone):
                hooks.task_done(msg.task)
            elif isinstance(msg, WorkerFatal):
                raise msg.exception()
            else:
                raise TypeError(f"not a batch worker message: {msg!r}")
