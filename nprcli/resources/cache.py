"""Cache for procedurally generated resources (TAMs, screens, CETs, ramps).

Resources are pure functions of their parameters, so they are cached twice:
in memory for the life of the process, and on disk under the user cache
directory (``$NPR_CACHE_DIR``, else ``$XDG_CACHE_HOME/npr``, else ``~/.cache/npr``)
as ``.npz`` files keyed by a hash of the kind, the parameters and a format version.
Set ``NPR_CACHE_DIR=off`` to disable the disk cache.  Disk writes are atomic; a file
holds its key and an HMAC of its key and arrays under this user's key (``.key-UID`` in
the cache folder, readable by this user only), so a corrupt file, one another user wrote,
or a valid one whose contents are not what its name says is a miss: rebuilt, and said so
once.  Sizes are checked from the archive's headers before any array is read.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

_MEMORY: dict[str, dict[str, np.ndarray]] = {}

#: Bump when any generator's output changes for the same parameters (2: files hold their
#: key and a sha256 of their arrays; 3: an HMAC under the user's key instead).
CACHE_FORMAT = 3


def cache_dir() -> Path | None:
    env = os.environ.get("NPR_CACHE_DIR")
    if env:
        if env.lower() in ("off", "0", "none", "false"):
            return None
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME")
    root = Path(base) if base else Path.home() / ".cache"
    return root / "npr"


def _blob(kind: str, params: Mapping) -> str:
    return json.dumps({"kind": kind, "v": CACHE_FORMAT, "p": params}, sort_keys=True, default=str)


def cache_key(kind: str, params: Mapping) -> str:
    return f"{kind}-{hashlib.sha256(_blob(kind, params).encode()).hexdigest()[:20]}"


_KEY, _MAC = "__npr_key__", "__npr_mac__"
#: members an entry may hold, and the bytes of its key and signature members
_MAX_MEMBERS, _SMALL = 256, 1 << 16
_SECRETS: dict[str, bytes | None] = {}
_SAID: set[str] = set()


class BadEntry(Exception):
    """A cache file that is there but is not the entry its name says (damaged, written by
    another user or an older npr, or forged): a miss, rebuilt."""


def _load_secret(path: Path) -> bytes | None:
    """This user's signing key in the cache folder (``.key-UID``: 32 random bytes, a regular
    file of this user that no one else can read), made when missing; None when there is a
    file of that name that is not one (the disk cache is then not used)."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    for _ in range(3):
        try:
            fd = os.open(path, flags)
        except FileNotFoundError:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f"{path.name}.{os.getpid()}.{os.urandom(4).hex()}.part")
                fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600)
                try:
                    os.write(fd, os.urandom(32))
                finally:
                    os.close(fd)
                try:
                    os.link(tmp, path)           # whole or not there (another run may make it first)
                except FileExistsError:
                    pass
                finally:
                    os.unlink(tmp)
            except OSError:
                return None
            continue
        except OSError:
            return None
        try:
            st = os.fstat(fd)
            ok = (stat.S_ISREG(st.st_mode) and st.st_uid == os.getuid() and not st.st_mode & 0o077
                  and st.st_size == 32 and st.st_nlink == 1)
            data = os.read(fd, 33) if ok else b""
        finally:
            os.close(fd)
        if ok and len(data) == 32:
            return data
        try:
            os.unlink(path)                  # not a key of ours: made anew (its entries miss)
        except OSError:
            return None
    return None


def secret() -> bytes | None:
    """The key that signs this user's entries in the cache folder (None: no disk cache)."""
    base = cache_dir()
    if base is None:
        return None
    k = str(base)
    if k not in _SECRETS:
        _SECRETS[k] = _load_secret(base / f".key-{os.getuid()}")
        if _SECRETS[k] is None:
            _say(f"the disk cache in {base} is not used: its key file .key-{os.getuid()} cannot be made, or is not "
                 "a private file of this user (see docs/security.md)")
    return _SECRETS[k]


def _say(message: str) -> None:
    if message not in _SAID:
        _SAID.add(message)
        from ..errors import warn

        warn(message)


def rejected(path: Path, why: str) -> None:
    """Say (once per file) that the cache file ``path`` was not used and is rebuilt."""
    _say(f"cache file {path} is not a valid entry ({why}); rebuilt")


def layout(spec: Mapping[str, tuple[str, tuple]]) -> Callable[[dict], str | None]:
    """A ``check`` for :func:`cached_arrays`: exactly the arrays of ``spec``, each
    ``name: (dtype kinds, shape)`` with ``None`` for a dimension of any length."""
    def check(shapes: dict) -> str | None:
        if set(shapes) != set(spec):
            return f"arrays {sorted(shapes)}, not {sorted(spec)}"
        for name, (kinds, want) in spec.items():
            dtype, shape = shapes[name]
            if dtype.kind not in kinds or len(shape) != len(want) or any(
                    w is not None and w != n for w, n in zip(want, shape)):
                return f"{name} is {shape} of {dtype}"
        return None
    return check


def _mac(key: bytes, blob: str, arrays: Mapping[str, np.ndarray]) -> str:
    import hmac

    h = hmac.new(key, blob.encode("utf-8", "surrogateescape") + b"\0", hashlib.sha256)
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.reshape(-1).view(np.uint8) if a.size else b"")     # the bytes, not a copy of them
    return h.hexdigest()


#: bytes of an array handed to the archive at a time (:func:`write_npz`)
_WRITE_CHUNK = 1 << 20


def write_npz(path: Path, blob: str, arrays: Mapping[str, np.ndarray]) -> None:
    """Write ``arrays`` with ``blob`` and their signature (an HMAC under this user's key,
    :func:`secret`) to ``path`` (an .npz, as ``np.savez`` writes it, uncompressed),
    atomically, streamed into the file from the arrays' own bytes: no in-memory copy of
    the archive (for a mesh of a million faces that copy, and the bytes taken of it, were
    two transients of ~130 MB each), nor of an array (``np.savez`` copies 16 MB at a
    time, beside the first frame of a large mesh).  Nothing is written without a key."""
    import zipfile

    from ..fileio import atomic_path

    key = secret()
    if key is None:
        return
    arrays = {k: np.asarray(a) for k, a in arrays.items()}
    extra = {_KEY: np.array(blob), _MAC: np.array(_mac(key, blob, arrays))}
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
            for name, a in {**arrays, **extra}.items():
                if not a.flags.c_contiguous:
                    a = a.copy(order="C")           # (np.ascontiguousarray makes 0-d arrays 1-d)
                with zf.open(name + ".npy", "w", force_zip64=True) as fh:
                    np.lib.format.write_array_header_1_0(fh, np.lib.format.header_data_from_array_1_0(a))
                    data = memoryview(a.reshape(-1).view(np.uint8)) if a.size else memoryview(b"")
                    for s in range(0, len(data), _WRITE_CHUNK):
                        fh.write(data[s:s + _WRITE_CHUNK])


def _header(fh, name: str, size: int) -> tuple[np.dtype, tuple]:
    """The dtype and shape of an ``.npy`` member from its header alone: plain numbers or
    text (no objects), C order, and exactly ``size`` bytes with its data."""
    fmt = np.lib.format
    try:
        version = fmt.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = fmt.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, fortran, dtype = fmt.read_array_header_2_0(fh)
        else:
            raise BadEntry(f"{name}: npy version {version}")
    except BadEntry:
        raise
    except Exception:
        raise BadEntry(f"{name}: not an npy array") from None
    if fortran or dtype.hasobject or dtype.kind not in "biufU" or any(int(n) < 0 for n in shape):
        raise BadEntry(f"{name}: {dtype} {'Fortran ' if fortran else ''}array")
    nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if fh.tell() + nbytes != size:
        raise BadEntry(f"{name}: {shape} of {dtype} does not fit its {size} bytes")
    return dtype, tuple(int(n) for n in shape)


def _member(zf, info, name: str, dtype: np.dtype, shape: tuple) -> np.ndarray:
    with zf.open(info) as fh:
        _header(fh, name, info.file_size)
        nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
        buf = bytearray(nbytes)
        if nbytes and fh.readinto(buf) != nbytes:
            raise BadEntry(f"{name}: cut short")
    return np.frombuffer(buf, dtype=dtype, count=int(np.prod(shape, dtype=object))).reshape(shape)


def _read(path: Path, blob: str, check: Callable[[dict], str | None] | None = None) -> dict[str, np.ndarray] | None:
    """The arrays of the cache file ``path``: None when there is none (or no disk cache);
    ``BadEntry`` unless it is whole and holds exactly what this user wrote for ``blob``.

    Bounded before anything is read: every member stored (not deflated: a small file
    cannot declare gigabytes), its header's shape and dtype plain and fitting its bytes,
    the key compared first; ``check`` (the dtypes and shapes by name) may refuse the
    layout from the headers alone.  The arrays are then read and their signature
    compared (an HMAC under this user's key: an entry written by anyone else is refused)."""
    import hmac
    import zipfile

    key = secret()
    if key is None:
        return None
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise BadEntry(exc.strerror or str(exc)) from None
    if not stat.S_ISREG(st.st_mode):
        raise BadEntry("not a regular file")
    try:
        zf = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile, ValueError):
        raise BadEntry("not an npz archive") from None
    with zf:
        infos = zf.infolist()
        if len(infos) > _MAX_MEMBERS:
            raise BadEntry(f"{len(infos)} members")
        members = {}
        for info in infos:
            if info.compress_type != zipfile.ZIP_STORED or info.compress_size != info.file_size:
                raise BadEntry(f"{info.filename}: compressed")
            if not info.filename.endswith(".npy") or info.filename[:-4] in members:
                raise BadEntry(f"{info.filename}: not an array")
            members[info.filename[:-4]] = info
        if sum(i.file_size for i in infos) > st.st_size:
            raise BadEntry("its members are larger than the file")
        if _KEY not in members or _MAC not in members:
            raise BadEntry("no key")
        try:
            layout = {}
            for name, info in members.items():
                if name in (_KEY, _MAC) and info.file_size > _SMALL:
                    raise BadEntry(f"{name}: {info.file_size} bytes")
                with zf.open(info) as fh:
                    layout[name] = _header(fh, name, info.file_size)
            for name in (_KEY, _MAC):
                if layout[name][0].kind != "U" or layout[name][1] != ():
                    raise BadEntry(f"{name}: not text")
            if str(_member(zf, members[_KEY], _KEY, *layout[_KEY])) != blob:
                raise BadEntry("it holds another key")
            shapes = {k: v for k, v in layout.items() if k not in (_KEY, _MAC)}
            problem = check(shapes) if check is not None else None
            if problem:
                raise BadEntry(problem)
            arrays = {name: _member(zf, members[name], name, *shapes[name]) for name in shapes}
            mac = str(_member(zf, members[_MAC], _MAC, *layout[_MAC]))
        except BadEntry:
            raise
        except (OSError, zipfile.BadZipFile, ValueError, EOFError) as exc:
            raise BadEntry(f"damaged ({type(exc).__name__})") from None
    if not hmac.compare_digest(mac, _mac(key, blob, arrays)):
        raise BadEntry("its signature is not this user's: written by someone else, or changed")
    return arrays


def cached_arrays(
    kind: str,
    params: Mapping,
    build: Callable[[], Mapping[str, np.ndarray]],
    memory: bool = True,
    check: Callable[[dict], str | None] | None = None,
    verify: Callable[[dict], str | None] | None = None,
) -> dict[str, np.ndarray]:
    """Return ``build()`` (a dict of named arrays), cached by ``(kind, params)``.

    ``params`` must be JSON-serialisable and must include every input that changes
    the result (seed included).  The returned arrays must not be modified.  ``memory``
    False keeps them out of the process-wide memory cache (per-mesh data, which the
    mesh itself keeps: a batch over many meshes must not hold every mesh's).  ``check``
    (``{name: (dtype, shape)}`` -> a problem or None) refuses a stored layout before its
    data is read, ``verify`` (the arrays -> a problem or None) the values read (index
    ranges); a file that is not a valid entry is rebuilt, and said so once.
    """
    key = cache_key(kind, params)
    hit = _MEMORY.get(key)
    if hit is not None:
        return hit
    remember = _MEMORY.__setitem__ if memory else (lambda k, v: None)
    folder = cache_dir()
    path = folder / f"{key}.npz" if folder else None
    blob = _blob(kind, params)
    if path is not None:
        try:
            arrays = _read(path, blob, check)
            problem = verify(arrays) if arrays is not None and verify is not None else None
            if problem:
                raise BadEntry(problem)
        except BadEntry as exc:
            rejected(path, str(exc))
            arrays = None
        if arrays is not None:
            for a in arrays.values():
                a.setflags(write=False)
            remember(key, arrays)
            return arrays
    arrays = {name: np.asarray(a) for name, a in build().items()}
    for a in arrays.values():
        a.setflags(write=False)
    remember(key, arrays)
    if path is not None:

        from ..errors import OutputError

        try:
            write_npz(path, blob, arrays)
        except (OSError, OutputError):  # read-only home, full disk: the memory cache still works
            pass
    return arrays


def cached_array(kind: str, params: Mapping, build: Callable[[], np.ndarray]) -> np.ndarray:
    """Single-array convenience wrapper around :func:`cached_arrays`."""
    return cached_arrays(kind, params, lambda: {"data": build()})["data"]


def clear_memory() -> None:
    _MEMORY.clear()
