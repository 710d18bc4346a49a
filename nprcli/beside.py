"""Values built beside the code that will need them: on a thread, or in a forked child
process where this one may fork (:func:`may_fork`).  :meth:`nprcli.mesh.MeshData.derived`
keeps them until its first call for the value waits for it; the mesh build starts the
framing's convex hull this way while it builds the normals."""

from __future__ import annotations

import os
import pickle
import signal
import sys
import warnings


class Failed:
    """A :meth:`MeshData.derived` build that raised, kept with its error."""
    __slots__ = ("error",)

    def __init__(self, error: Exception) -> None:
        self.error = error


class Building:
    """A :meth:`MeshData.derived` value built on a thread, started where its input is
    ready (the convex hull, while the rest of the mesh is built) and taken by the first
    caller that needs it (callers on two threads, the render and the mesh cache's writer,
    wait for the same value).  A forked process, which has no such thread, builds it
    itself; pickling takes the value."""
    __slots__ = ("_build", "_thread", "_box", "_pid", "_lock")

    def __init__(self, build) -> None:
        import threading

        self._build, self._box, self._pid, self._lock = build, [], os.getpid(), threading.Lock()
        self._thread = threading.Thread(target=self._run, name="npr-derive", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            self._box.append((True, self._build()))
        except Exception as exc:
            self._box.append((False, exc))

    def value(self):
        if os.getpid() != self._pid:
            return self._build()
        self._thread.join()
        ok, value = self._box[0]
        if not ok:
            raise value
        return value

    def __reduce__(self):
        try:
            return (_same, (self.value(),))
        except Exception as exc:
            return (Failed, (exc,))


class Forked(Building):
    """A :class:`Building` whose value is built in a forked child process, for a build
    whose imports would stay in this one: the hull's ``scipy.spatial`` holds 36 MB
    resident once imported, which the first frame's peak would carry.  The child sends the
    value through a pipe, pickled; a child that fails or is killed leaves the value to be
    built here."""
    __slots__ = ("_fd", "_child")

    def __init__(self, build, pid: int, fd: int) -> None:
        import threading

        self._build, self._box, self._pid, self._thread = build, [], os.getpid(), None
        self._lock = threading.Lock()
        self._child, self._fd = pid, fd

    @classmethod
    def start(cls, build) -> Building:
        """A :class:`Forked` running ``build``, or a :class:`Building` where this
        process may not fork now (:func:`may_fork`) or the fork fails."""
        if not may_fork():
            return Building(build)
        r, w = os.pipe()
        try:
            with warnings.catch_warnings():
                # Python 3.12 warns of fork() beside threads (the GL driver's): the child
                # touches none, only numpy and scipy on arrays it inherited
                warnings.filterwarnings("ignore", message=r".*fork\(\) may lead to deadlocks",
                                        category=DeprecationWarning)
                pid = os.fork()
        except OSError:
            os.close(r)
            os.close(w)
            return Building(build)
        if pid == 0:                                    # the child: build, send, leave
            code = 1
            try:
                # Ctrl-C and a batch's SIGTERM handler are the parent's; a parent that drops
                # the value kills the child, one that exits ends it at its write (EPIPE)
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
                os.close(r)
                data = pickle.dumps(build(), protocol=pickle.HIGHEST_PROTOCOL)
                view = memoryview(data)
                while view:
                    view = view[os.write(w, view):]
                code = 0
            except BaseException:
                pass
            os._exit(code)                              # no atexit, no inherited buffers flushed
        os.close(w)
        return cls(build, pid, r)

    def _collect(self):
        """(the child's value,), or None where it sent none whole; reaps the child."""
        if self._fd is None:
            return None
        chunks = []
        try:
            while chunk := os.read(self._fd, 1 << 20):
                chunks.append(chunk)
        finally:
            os.close(self._fd)
            self._fd = None
            try:
                status = os.waitpid(self._child, 0)[1]
            except ChildProcessError:                   # reaped elsewhere: judge by what it sent
                status = 0
        if not chunks or status != 0:
            return None
        try:
            return (pickle.loads(b"".join(chunks)),)
        except Exception:
            return None

    def value(self):
        if os.getpid() != self._pid:
            return self._build()
        with self._lock:
            if not self._box:
                got = self._collect()
                self._box.append(got[0] if got is not None else self._build())
        return self._box[0]

    def __del__(self) -> None:
        if getattr(self, "_fd", None) is not None and os.getpid() == self._pid:
            os.close(self._fd)                          # never collected: stop and reap the child
            self._fd = None
            try:
                os.kill(self._child, signal.SIGKILL)
                os.waitpid(self._child, 0)
            except OSError:
                pass


def may_fork() -> bool:
    """Whether a build may run in a forked process now: on Linux (macOS's frameworks are
    not fork-safe; Windows has no fork), from a process running one Python thread, so that
    no other thread holds a module's import lock the child would wait on forever (``npr
    render`` and ``turntable`` build there; a batch's prefetch thread does not)."""
    import threading

    return sys.platform.startswith("linux") and hasattr(os, "fork") and threading.active_count() == 1


def _same(value):
    return value
