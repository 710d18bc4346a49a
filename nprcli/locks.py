"""Output folder locks: one writer per folder (``.npr-lock``), see docs/security.md.

A run that writes into a folder holds its advisory lock (``flock`` of ``.npr-lock``,
which notes the holder's pid, host and command); a second writer is refused with who
holds it, and a lock left by a killed run is no lock.  The lock file is opened with
``fileio.open_own_file``: never through a link.

A run that writes a whole tree (a batch's root, a turntable's folder) also refuses a
root inside or above one in use: the folders above are seen through their own lock
files (on any host), the folders below through this user's registry of the trees in
use (``$XDG_RUNTIME_DIR/npr-locks``, else ``npr-locks-UID`` in the temporary folder;
a file per tree, held with ``flock`` while it is written).
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import socket
import stat
import tempfile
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


def _registry() -> Path | None:
    """This user's folder of the trees in use (private: created 0700, owned by this user,
    writable by no one else), or None where there is none to be had."""
    bases = [Path(os.environ["XDG_RUNTIME_DIR"]) / "npr-locks"] if os.environ.get("XDG_RUNTIME_DIR") else []
    bases.append(Path(tempfile.gettempdir()) / f"npr-locks-{os.getuid()}")
    for d in bases:
        try:
            d.mkdir(mode=0o700, exist_ok=True)
            st = os.lstat(d)
        except OSError:
            continue
        if stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and not st.st_mode & 0o022:
            return d
    return None


def _open_plain(path: str | os.PathLike, flags: int = os.O_RDONLY) -> int | None:
    """A descriptor of the regular file ``path`` (never through a link, never blocking on
    a pipe), or None."""
    try:
        fd = os.open(path, flags | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
                     | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        return None
    return fd


def _held(fd: int) -> bool:
    """Whether another open file holds a ``flock`` on the file of ``fd`` (tried, and let go)."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    fcntl.flock(fd, fcntl.LOCK_UN)
    return False


def _tree_holder(folder: Path) -> str | None:
    """Who writes the tree ``folder`` (its lock held, noted as a tree's), or None."""
    fd = _open_plain(folder / LOCK_NAME)
    if fd is None:
        return None
    try:
        if not _held(fd):
            return None
    finally:
        os.close(fd)
    info = _lock_info(folder / LOCK_NAME)
    return _holder(folder / LOCK_NAME) if info.get("tree", True) else None


def registered_trees(registry: Path, skip: str = "") -> list[Path]:
    """The trees in use in ``registry`` (entries no one holds are removed), but ``skip``."""
    out = []
    try:
        names = sorted(e.name for e in os.scandir(registry))
    except OSError:
        return out
    for name in names:
        if name == skip:
            continue
        fd = _open_plain(registry / name)
        if fd is None:
            continue
        try:
            if _held(fd):
                text = os.pread(fd, 4096, 0).decode("utf-8", "replace")
                if text:
                    out.append(Path(text))
            else:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)       # a killed run's: gone
                    st, own = os.lstat(registry / name), os.fstat(fd)
                    if (st.st_ino, st.st_dev) == (own.st_ino, own.st_dev):
                        os.unlink(registry / name)
                except OSError:
                    pass
        finally:
            os.close(fd)
    return out


def shards_in_use(root: str | os.PathLike, n: int) -> list[str]:
    """The shard lock files in ``root`` held by shards of another count than ``n``."""
    out = []
    prefix = f"{LOCK_NAME}.shard-"
    try:
        names = sorted(e.name for e in os.scandir(root) if e.name.startswith(prefix))
    except OSError:
        return out
    for name in names:
        if name.endswith(f"-of-{n}"):
            continue
        fd = _open_plain(Path(root) / name)
        if fd is None:
            continue
        try:
            if _held(fd):
                out.append(name)
        finally:
            os.close(fd)
    return out


class FolderLock:
    """The advisory lock of an output folder: ``folder/.npr-lock`` (``name``), held with
    ``flock`` while a run writes there, released when it ends or dies.

    ``shared`` locks (the shards of one batch) may be held together; an exclusive lock
    excludes every other.  ``wait`` seconds are spent retrying before a busy lock is an
    ``OutputError`` naming the folder and its holder.  A lock file left by a killed run
    is not held by anyone, so it is taken over.  On a filesystem without ``flock`` an
    exclusive lock falls back to a pid file (stale when its process is gone).

    Every lock of the default name is refused inside a tree another run writes; a
    ``tree`` lock (a run that writes the folders below too) is also refused above one,
    and is registered for the runs that come later to see (``_registry``).
    """

    def __init__(self, folder: str | os.PathLike, *, shared: bool = False, name: str = LOCK_NAME,
                 purpose: str = "npr", wait: float = 0.0, tree: bool = False) -> None:
        self.folder = Path(folder)
        self.path = self.folder / name
        self.shared = shared
        self.purpose = purpose
        self.wait = wait
        self.tree = tree
        self.fd: int | None = None
        self._pidfile = False
        self._entry: tuple[int, Path] | None = None

    def _info(self) -> bytes:
        return json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "purpose": self.purpose,
                           "since": time.strftime("%Y-%m-%d %H:%M:%S"), "tree": self.tree}).encode()

    def _nested(self, root: Path, holder: str, above: bool) -> OutputError:
        where = "lies inside" if above else "holds"
        return OutputError(f"output folder {self.folder} {where} {root}, which {holder} is writing",
                           str(root / LOCK_NAME),
                           "one run's output folder may not lie inside or above another's: wait for that "
                           "run to finish or write somewhere else (-o)")

    def _register(self, real: Path, registry: Path, key: str) -> None:
        """Hold this tree's entry in the registry (shared: the shards of one batch)."""
        path = registry / key
        deadline = time.monotonic() + max(self.wait, 1.0)
        while True:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
                             | getattr(os, "O_CLOEXEC", 0), 0o600)
            except OSError:
                return                      # no registry entry: the folders above still see the lock
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:          # being looked at (or removed) by another run
                os.close(fd)
                if time.monotonic() < deadline:
                    time.sleep(0.01)
                    continue
                return
            except OSError:
                os.close(fd)
                return
            try:
                st, own = os.lstat(path), os.fstat(fd)
            except OSError:
                st = own = None
            if st is None or (st.st_ino, st.st_dev) != (own.st_ino, own.st_dev):
                os.close(fd)
                continue
            if own.st_size == 0:
                os.pwrite(fd, str(real).encode(), 0)
            self._entry = (fd, path)
            return

    def _check_nesting(self) -> None:
        """OutputError when this folder lies inside a tree in use, or (a tree lock) above one."""
        try:
            real = self.folder.resolve()
        except OSError:
            return
        for up in real.parents:                      # through their lock files: any host, any user
            holder = _tree_holder(up)
            if holder is not None:
                raise self._nested(up, holder, True)
        registry = _registry()
        if registry is None:
            return
        key = hashlib.sha256(str(real).encode()).hexdigest()[:32]
        if self.tree:
            self._register(real, registry, key)
        for root in registered_trees(registry, skip=key):
            above = root in real.parents
            if above or (self.tree and real in root.parents):
                raise self._nested(root, _holder(root / LOCK_NAME), above)

    def _busy(self) -> OutputError:
        return OutputError(f"output folder {self.folder} is in use by {_holder(self.path)}", str(self.path),
                           "wait for that run to finish or write somewhere else (-o); a lock left by a "
                           "killed run is taken over by the next run")

    def acquire(self) -> "FolderLock":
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
                if exc.errno in _NO_FLOCK:
                    # the empty file just opened is no pid file: without it the pid file can be made
                    if self._same(fd) and os.fstat(fd).st_size == 0:
                        try:
                            os.unlink(self.path)
                        except OSError:
                            pass
                    os.close(fd)
                    return self._acquire_pidfile(deadline)
                os.close(fd)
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
            break
        if self.path.name == LOCK_NAME:
            try:
                self._check_nesting()
            except OutputError:
                self.release()
                raise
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
        entry, self._entry = self._entry, None
        if entry is not None:
            try:
                fcntl.flock(entry[0], fcntl.LOCK_EX | fcntl.LOCK_NB)   # the last of its holders
                st, own = os.lstat(entry[1]), os.fstat(entry[0])
                if (st.st_ino, st.st_dev) == (own.st_ino, own.st_dev):
                    os.unlink(entry[1])
            except OSError:
                pass
            finally:
                os.close(entry[0])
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
