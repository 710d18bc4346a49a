"""Output folder locks: one writer per folder (``.npr-lock``), see docs/security.md.

A run that writes into a folder holds its advisory lock (``flock`` of ``.npr-lock``,
which notes the holder's pid, host and command); a second writer is refused with who
holds it, and a lock left by a killed run is no lock.  The lock file is opened with
``fileio.open_own_file``: never through a link.
"""

from __future__ import annotations

import errno
import json
import os
import socket
import time
from pathlib import Path

from .errors import NprError, OutputError
from .fileio import FILE_MODE, open_own_file, read_input, write_error

LOCK_NAME = ".npr-lock"
_NO_FLOCK = (errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS)


def _lock_info(path: Path) -> dict:
    """The note in a lock file (``{}`` when there is none, or it is not one npr wrote)."""
    try:
        info = json.loads(read_input(path, "lock file", limit=1 << 16, follow=False) or b"{}")
    except (NprError, ValueError, UnicodeDecodeError):
        return {}
    return info if isinstance(info, dict) else {}


def _holder(path: Path) -> str:
    try:
        info = _lock_info(path)
        text = f"pid {info['pid']} on {info['host']}"
        if info.get("purpose"):
            text += f" ({info['purpose']}"
            text += f", since {info['since']})" if info.get("since") else ")"
        return text
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class FolderLock:
    """The advisory lock of an output folder: ``folder/.npr-lock`` (``name``), held with
    ``flock`` while a run writes there, released when it ends or dies.

    ``shared`` locks (the shards of one batch) may be held together; an exclusive lock
    excludes every other.  ``wait`` seconds are spent retrying before a busy lock is an
    ``OutputError`` naming the folder and its holder.  A lock file left by a killed run
    is not held by anyone, so it is taken over.  On a filesystem without ``flock`` an
    exclusive lock falls back to a pid file (stale when its process is gone).
    """

    def __init__(self, folder: str | os.PathLike, *, shared: bool = False, name: str = LOCK_NAME,
                 purpose: str = "npr", wait: float = 0.0) -> None:
        self.folder = Path(folder)
        self.path = self.folder / name
        self.shared = shared
        self.purpose = purpose
        self.wait = wait
        self.fd: int | None = None
        self._pidfile = False

    def _info(self) -> bytes:
        return json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "purpose": self.purpose,
                           "since": time.strftime("%Y-%m-%d %H:%M:%S")}).encode()

    def _busy(self) -> OutputError:
        return OutputError(f"output folder {self.folder} is in use by {_holder(self.path)}", str(self.path),
                           "wait for that run to finish or write somewhere else (-o); a lock left by a "
                           "killed run is taken over by the next run")

    def acquire(self) -> "FolderLock":
        import fcntl

        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise write_error(exc, self.folder, "create the output folder") from None
        deadline = time.monotonic() + self.wait
        while True:
            fd = open_own_file(self.path, "lock file")
            try:
                fcntl.flock(fd, (fcntl.LOCK_SH if self.shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                if time.monotonic() < deadline:
                    time.sleep(0.05)
                    continue
                raise self._busy() from None
            except OSError as exc:
                os.close(fd)
                if exc.errno in _NO_FLOCK:
                    return self._acquire_pidfile(deadline)
                raise write_error(exc, self.path, "lock") from None
            if not self._same(fd):     # removed by the holder that released it: lock the new one
                os.close(fd)
                continue
            if not self.shared or os.fstat(fd).st_size == 0:
                try:
                    os.ftruncate(fd, 0)
                    os.pwrite(fd, self._info(), 0)
                except OSError:
                    pass       # the lock holds; its note is informational
            self.fd = fd
            return self

    def _acquire_pidfile(self, deadline: float) -> "FolderLock":
        if self.shared:
            return self          # shards on such a filesystem: each shard's own lock still holds
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0),
                             FILE_MODE)
            except FileExistsError:
                os.close(open_own_file(self.path, "lock file"))     # a link or a device: refused here
                info = _lock_info(self.path)
                try:
                    stale = info.get("host") == socket.gethostname() and not _pid_alive(int(info["pid"]))
                except (ValueError, KeyError, TypeError):
                    stale = False
                if stale:
                    try:
                        os.unlink(self.path)
                    except OSError:
                        pass
                    continue
                if time.monotonic() < deadline:
                    time.sleep(0.05)
                    continue
                raise self._busy() from None
            except OSError as exc:
                raise write_error(exc, self.path, "create the lock file") from None
            os.write(fd, self._info())
            self.fd, self._pidfile = fd, True
            return self

    def release(self) -> None:
        """Release the lock (and remove the lock file when no one else holds it)."""
        import fcntl

        fd, self.fd = self.fd, None
        if fd is None:
            return
        try:
            if self.shared and not self._pidfile:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    return   # other shards still hold it
            if self._same(fd):   # the file this run locked, not whatever is at its name now
                os.unlink(self.path)
        except OSError:
            pass
        finally:
            os.close(fd)

    def _same(self, fd: int) -> bool:
        """Whether the lock file's name still names the open file ``fd``."""
        try:
            st, own = os.lstat(self.path), os.fstat(fd)
        except OSError:
            return False
        return (st.st_ino, st.st_dev) == (own.st_ino, own.st_dev)

    def __enter__(self) -> "FolderLock":
        return self.acquire() if self.fd is None else self

    def __exit__(self, *exc) -> None:
        self.release()
