"""Every file npr writes goes through here: atomic writes, write errors, checks before writing.

A write goes to a temporary file in the destination folder, which is renamed over the
destination when complete, so an interrupted run never leaves a truncated file and a
failed write leaves the previous file as it was.  Finished files get the usual
permissions (``0o666`` minus the umask), not the temporary file's ``0o600``.  Several
files that belong together (an image and its record) are staged first and renamed
after, so a full disk never replaces one without the other.  A failed write is an
``OutputError`` naming the file and the cause (disk full, read-only, ...).

The advisory lock of an output folder is :mod:`nprcli.locks`.

Two helpers open files of fixed names: ``open_own_file`` (a file npr writes in place
inside a user's folder, such as the lock: never through a symbolic link, only a regular
file of one link) and ``read_input`` (an input file read whole: a regular file of a
bounded size, so a link to ``/dev/zero`` or a named pipe is an error naming it, not a
hang or a ``MemoryError``).
"""

from __future__ import annotations

import errno
import hashlib
import os
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

from .errors import NprError, OutputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


FILE_MODE = 0o666 & ~_umask()

#: bytes of a file's name kept in the name of its temporary file (names near the
#: filesystem's limit still get a temporary file)
TEMP_NAME_KEEP = 200

_CAUSES = {
    errno.ENOSPC: ("no space left on device (the disk is full)", "free some space or write somewhere else"),
    errno.EDQUOT: ("disk quota exceeded", "free some space or write somewhere else"),
    errno.EROFS: ("read-only file system", "choose a writable output folder"),
    errno.EACCES: ("permission denied", "choose a folder you can write to"),
    errno.EPERM: ("operation not permitted", "choose a folder you can write to"),
    errno.ENAMETOOLONG: ("file name too long", "shorten the file name"),
    errno.EISDIR: ("it is a folder", "give a file name"),
}


def write_error(exc: OSError, path: str | os.PathLike, action: str = "write") -> OutputError:
    """An ``OSError`` while writing ``path`` as the one-line ``OutputError`` naming the
    file and the cause."""
    cause, hint = _CAUSES.get(exc.errno, (exc.strerror or str(exc) or type(exc).__name__,
                                          "check the output folder"))
    return OutputError(f"cannot {action} {path} ({cause})", None, hint)


def ensure_parent(path: Path) -> None:
    """Create ``path``'s folder; an error naming the path if it cannot be made, or if
    ``path`` itself is a folder."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(exc, path.parent, "create the folder") from None
    if path.is_dir():
        raise OutputError(f"output path is a folder: {path}", str(path), "give a file name")


def _cut(name: str, keep: int) -> str:
    raw = name.encode("utf-8", "surrogateescape")
    return raw[:keep].decode("utf-8", "ignore") if len(raw) > keep else name


def temp_prefix(name: str) -> str:
    """The prefix of the temporary files of a file called ``name``: ``.NAME.`` (the name
    cut to ``TEMP_NAME_KEEP`` bytes)."""
    return f".{_cut(name, TEMP_NAME_KEEP)}."


def temp_owner(entry: str) -> str | None:
    """The (possibly cut) name whose temporary file ``entry`` is, or None: the inverse of
    ``temp_prefix`` for ``.NAME.XXXXXXXX.part``."""
    if not (entry.startswith(".") and entry.endswith(".part")):
        return None
    owner, sep, _ = entry[1:-5].rpartition(".")
    return owner if sep else None


def cut_name(name: str) -> str:
    """``name`` as ``temp_owner`` gives it back for ``name``'s temporary files."""
    return _cut(name, TEMP_NAME_KEEP)


def _make_temp(path: Path) -> str:
    ensure_parent(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_prefix(path.name), suffix=".part", dir=path.parent)
    except OSError as exc:
        raise write_error(exc, path) from None
    os.close(fd)
    return tmp


def _discard(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except OSError:
        pass


def _place(tmp: str, path: Path) -> None:
    try:
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except OSError as exc:
        _discard(tmp)
        raise write_error(exc, path) from None


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary file name beside ``path``; rename it into place on success,
    remove it on any failure.  An ``OSError`` (also one raised while writing the
    temporary file) becomes an ``OutputError`` naming ``path``."""
    path = Path(path)
    tmp = _make_temp(path)
    try:
        yield tmp
    except OSError as exc:
        _discard(tmp)
        raise write_error(exc, path) from None
    except BaseException:
        _discard(tmp)
        raise
    _place(tmp, path)


class Chunks(tuple):
    """A file's contents as the buffers that make it, in order (bytes, memoryviews):
    written one after another, never joined into one bytes object -- a layer's map is
    an ``.npy`` header and the array's own memory, 0.5-2 MB a map that a join would copy."""

    __slots__ = ()

    @property
    def nbytes(self) -> int:
        return sum(memoryview(part).nbytes for part in self)

    def __bytes__(self) -> bytes:
        return b"".join(self)


def _write_all(fh, data: bytes | Chunks) -> None:
    """Write ``data`` to the open file ``fh`` (the one place bytes reach the disk)."""
    if isinstance(data, Chunks):
        for part in data:
            fh.write(part)
    else:
        fh.write(data)


def atomic_write_bytes(path: str | os.PathLike, data: bytes | Chunks) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            _write_all(fh, data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """``atomic_write_bytes`` of UTF-8 text with ``\\n`` line ends."""
    atomic_write_bytes(path, text.encode("utf-8"))


class Staged:
    """A file written to its temporary name and not yet renamed into place."""

    def __init__(self, path: str | os.PathLike, data: bytes | Chunks) -> None:
        self.path = Path(path)
        self.tmp: str | None = _make_temp(self.path)
        try:
            with open(self.tmp, "wb") as fh:
                _write_all(fh, data)
        except OSError as exc:
            self.abort()
            raise write_error(exc, self.path) from None
        except BaseException:
            self.abort()
            raise

    def commit(self) -> None:
        """Rename the file into place (an ``OutputError`` naming it on failure)."""
        tmp, self.tmp = self.tmp, None
        if tmp is not None:
            _place(tmp, self.path)

    def abort(self) -> None:
        """Remove the temporary file; the destination stays as it was."""
        tmp, self.tmp = self.tmp, None
        if tmp is not None:
            _discard(tmp)


def file_sha256(path: str | os.PathLike) -> str:
    """sha256 of a file's contents, read in 1 MiB chunks (``OSError`` when it cannot be
    read, or is not a regular file: a named pipe must not block, ``/dev/zero`` not run on)."""
    h = hashlib.sha256()
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    with open(fd, "rb", closefd=True) as fh:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise OSError(errno.EINVAL, f"{file_kind(st.st_mode)}, not a regular file", str(path))
        os.set_blocking(fd, True)
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def remove_file(path: str | os.PathLike, action: str = "remove") -> None:
    """Remove ``path`` if it exists; any other failure is the ``OutputError`` naming it.
    Nothing there is nothing to do, also where nothing could be removed (a read-only disk
    answers ``unlink`` of a missing file with "read-only", not "missing")."""
    try:
        os.lstat(path)
    except FileNotFoundError:
        return
    except OSError:
        pass
    try:
        Path(path).unlink()
    except FileNotFoundError:
        pass
    except OSError as exc:
        raise write_error(exc, path, action) from None


def file_states(files: Iterable[str | os.PathLike]) -> tuple:
    """``(path, size, mtime_ns)`` of each file (``None``s where it cannot be read): what
    a cache compares to see whether its sources changed."""
    out = []
    for f in files:
        try:
            st = os.stat(f)
            out.append((str(f), st.st_size, st.st_mtime_ns))
        except OSError:
            out.append((str(f), None, None))
    return tuple(out)


@contextmanager
def staged_alongside(path: str | os.PathLike, data: bytes | Chunks | None) -> Iterator[None]:
    """Stage ``data`` for ``path``, run the block (which writes the file it belongs with),
    then rename it into place; if the block fails, the staged file is removed and ``path``
    stays as it was.  Staging first means a full disk replaces neither file.  ``data``
    None: no file belongs with it any more, so one left at ``path`` by an earlier run (a
    sidecar that would describe the new file) is removed once the block has written."""
    staged = Staged(path, data) if data is not None else None
    try:
        yield
    except BaseException:
        if staged is not None:
            staged.abort()
        raise
    if staged is not None:
        staged.commit()
    else:
        remove_file(path, "remove the earlier")


def write_together(files: Iterable[tuple[str | os.PathLike, bytes | Chunks]],
                   stale: Iterable[str | os.PathLike] = ()) -> None:
    """Write several files that belong together: all are written to temporary files
    first (a full disk fails here, replacing none), then renamed in the given order; then
    the ``stale`` files (companions an earlier run wrote that no longer belong, such as a
    sidecar when sidecars are off) are removed."""
    staged: list[Staged] = []
    try:
        for path, data in files:
            staged.append(Staged(path, data))
    except BaseException:
        for s in staged:
            s.abort()
        raise
    for i, s in enumerate(staged):
        try:
            s.commit()
        except BaseException:
            for rest in staged[i + 1:]:
                rest.abort()
            raise
    for path in stale:
        remove_file(path, "remove the earlier")


# --------------------------------------------------------------------------- files of fixed names

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a named pipe"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link"))


def file_kind(mode: int) -> str:
    """What a ``st_mode`` is, in words ("a regular file", "a named pipe", ...)."""
    for test, name in _KINDS:
        if test(mode):
            return name
    return "a regular file" if stat.S_ISREG(mode) else "not a regular file"


def open_own_file(path: str | os.PathLike, what: str = "file") -> int:
    """Open (creating it if missing) ``path``, a file of a fixed name that npr writes in
    place inside a user's folder, for reading and writing; returns the descriptor.

    Never through a symbolic link (``O_NOFOLLOW``: a planted ``.npr-lock`` link must not
    truncate the file it points to), created with ``O_EXCL`` when missing, and only a
    regular file with one link (a hard link to another file is refused too).  Anything
    else is an ``OutputError`` naming the file."""
    path = Path(path)
    nofollow = getattr(os, "O_NOFOLLOW", 0)
    base = os.O_RDWR | nofollow | getattr(os, "O_CLOEXEC", 0)
    while True:
        try:
            return os.open(path, base | os.O_CREAT | os.O_EXCL, FILE_MODE)
        except FileExistsError:
            pass
        except OSError as exc:
            raise write_error(exc, path, f"create the {what}") from None
        try:
            fd = os.open(path, base | getattr(os, "O_NONBLOCK", 0))
        except FileNotFoundError:
            continue             # removed meanwhile: create it
        except OSError as exc:
            try:
                kind = file_kind(os.lstat(path).st_mode)
            except OSError:
                kind = None
            if exc.errno in (errno.ELOOP, errno.EMLINK) or kind == "a symbolic link":
                raise _not_own(path, what, "a symbolic link") from None
            if kind not in (None, "a regular file"):
                raise _not_own(path, what, kind) from None
            raise write_error(exc, path, f"open the {what}") from None
        st = os.fstat(fd)
        if stat.S_ISREG(st.st_mode) and st.st_nlink == 0:
            os.close(fd)         # removed between the open and this look (a lock released): again
            continue
        problem = None
        if not stat.S_ISREG(st.st_mode):
            problem = file_kind(st.st_mode)
        elif st.st_nlink != 1:
            problem = f"a file with {st.st_nlink} hard links"
        if problem is not None:
            os.close(fd)
            raise _not_own(path, what, problem)
        try:
            os.set_blocking(fd, True)
        except OSError:
            pass
        return fd


def _not_own(path: Path, what: str, kind: str) -> OutputError:
    return OutputError(f"{what} {path} is {kind}, not a file npr made", None,
                       "npr never writes through a link; remove it, or write somewhere else")


#: bytes of a text input (TOML, JSON, MTL, GLSL, records) read at most
TEXT_LIMIT = 32 << 20


def read_input(path: str | os.PathLike, what: str = "file", *, limit: int = TEXT_LIMIT, follow: bool = True,
               error: type[NprError] = NprError, where: str | None = None) -> bytes:
    """The bytes of ``path``, an input read whole: a regular file (a folder, a named pipe
    or a device such as ``/dev/zero`` is refused before anything is read, without
    blocking) of at most ``limit`` bytes; ``follow`` False refuses a symbolic link (files
    of fixed names npr finds in its output folders).  Every refusal is an ``error``
    (``NprError`` subclass) naming the file and what it is."""
    path = Path(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    if not follow:
        flags |= getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise error(f"{what} not found: {path}", where, "check the path") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP and not follow:
            raise error(f"{what} {path} is a symbolic link", where, "npr does not read such files through links; "
                        "remove it") from None
        if exc.errno == errno.EISDIR:
            raise error(f"{what} {path} is a folder, not a file", where, "give a file") from None
        raise error(f"cannot read {what} {path} ({exc.strerror or exc})", where, "check the file") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{what} {path} is {file_kind(st.st_mode)}, not a regular file", where,
                        "give a regular file")
        if st.st_size > limit:
            raise error(f"{what} {path} is {_mb(st.st_size)}, larger than npr reads ({_mb(limit)})", where,
                        "check that it is the right file")
        os.set_blocking(fd, True)
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:          # grew while read
                raise error(f"{what} {path} is larger than npr reads ({_mb(limit)})", where,
                            "check that it is the right file")
        return b"".join(chunks)
    except OSError as exc:
        raise error(f"cannot read {what} {path} ({exc.strerror or exc})", where, "check the file") from None
    finally:
        os.close(fd)


def _mb(n: int) -> str:
    return f"{n / 2**20:.1f} MB" if n >= 2**20 else f"{n} bytes"


# --------------------------------------------------------------------------- checks before writing

def _existing_ancestor(path: Path) -> Path:
    p = Path(os.path.abspath(path))
    while not p.exists() and p.parent != p:
        p = p.parent
    return p


def name_max(folder: str | os.PathLike) -> int:
    """The longest file name (bytes) the filesystem of ``folder`` (or of its nearest
    existing ancestor) allows."""
    try:
        return int(os.pathconf(_existing_ancestor(Path(folder)), "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def check_name_length(path: str | os.PathLike, companions: Iterable[str] = (), where: str | None = None,
                      limit: int | None = None) -> None:
    """An ``OutputError`` if a component of ``path``, or a companion file's name
    (``companions``: format strings of ``{name}``, e.g. ``"{name}.json"``), is longer than
    the filesystem allows."""
    path = Path(path)
    limit = name_max(path.parent) if limit is None else limit
    folders = path.parts[1:-1] if path.is_absolute() else path.parts[:-1]
    names = [*folders, path.name, *(c.format(name=path.name) for c in companions)]
    for n in names:
        size = len(n.encode("utf-8", "surrogateescape"))
        if size > limit:
            raise OutputError(f"file name too long ({size} bytes; the filesystem allows {limit}): {n}",
                              where or str(path), "shorten the name (templates, labels, mesh file names)")


def free_bytes(folder: str | os.PathLike) -> int | None:
    """Bytes available to this user on the filesystem of ``folder`` (None: unknown)."""
    try:
        st = os.statvfs(_existing_ancestor(Path(folder)))
    except (OSError, AttributeError):
        return None
    return int(st.f_bavail) * int(st.f_frsize)


def check_writable(folder: str | os.PathLike, need_bytes: int = 0, what: str = "the output folder") -> Path:
    """Make ``folder`` and prove it writable (a probe file, removed) with at least
    ``need_bytes`` free; an ``OutputError`` naming the folder (``what`` it is) and the
    cause otherwise."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(exc, folder, f"create {what}") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".npr-probe.", suffix=".part", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise write_error(exc, folder, f"write in {what}") from None
    free = free_bytes(folder)
    if free is not None and free < need_bytes:
        raise write_error(OSError(errno.ENOSPC, "no space"), folder, f"write {need_bytes} bytes in")
    return folder
