"""Cache for procedurally generated resources (TAMs, screens, CETs, ramps).

Resources are pure functions of their parameters, so they are cached twice:
in memory for the life of the process, and on disk under the user cache
directory (``$NPR_CACHE_DIR``, else ``$XDG_CACHE_HOME/npr``, else ``~/.cache/npr``)
as ``.npz`` files keyed by a hash of the kind, the parameters and a format version.
Set ``NPR_CACHE_DIR=off`` to disable the disk cache.  Disk writes are atomic; a file
holds its key and a sha256 of its arrays, so a corrupt file, or a valid one whose
contents are not what its name says, is ignored and rebuilt.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

_MEMORY: dict[str, dict[str, np.ndarray]] = {}

#: Bump when any generator's output changes for the same parameters (2: files hold their
#: key and a sha256 of their arrays).
CACHE_FORMAT = 2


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


_KEY, _SUM = "__npr_key__", "__npr_sha256__"


def _digest(arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.reshape(-1).view(np.uint8) if a.size else b"")     # the bytes, not a copy of them
    return h.hexdigest()


#: bytes of an array handed to the archive at a time (:func:`write_npz`)
_WRITE_CHUNK = 1 << 20


def write_npz(path: Path, blob: str, arrays: Mapping[str, np.ndarray]) -> None:
    """Write ``arrays`` with ``blob`` and their digest to ``path`` (an .npz, as
    ``np.savez`` writes it), atomically, streamed into the file from the arrays' own bytes:
    no in-memory copy of the archive (for a mesh of a million faces that copy, and the
    bytes taken of it, were two transients of ~130 MB each), nor of an array (``np.savez``
    copies 16 MB at a time, beside the first frame of a large mesh)."""
    import zipfile

    from ..fileio import atomic_path

    extra = {_KEY: np.array(blob), _SUM: np.array(_digest(arrays))}
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
            for name, a in {**arrays, **extra}.items():
                a = np.asarray(a)
                if not a.flags.c_contiguous:
                    a = a.copy(order="C")           # (np.ascontiguousarray makes 0-d arrays 1-d)
                with zf.open(name + ".npy", "w", force_zip64=True) as fh:
                    np.lib.format.write_array_header_1_0(fh, np.lib.format.header_data_from_array_1_0(a))
                    data = memoryview(a.reshape(-1).view(np.uint8)) if a.size else memoryview(b"")
                    for s in range(0, len(data), _WRITE_CHUNK):
                        fh.write(data[s:s + _WRITE_CHUNK])


def _read(path: Path, blob: str) -> dict[str, np.ndarray] | None:
    """The arrays of a cache file, or None unless it is whole and holds exactly what was
    written for ``blob`` (its key and a sha256 of its arrays are stored in it)."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    key, digest = arrays.pop(_KEY, None), arrays.pop(_SUM, None)
    if key is None or digest is None or str(key) != blob or str(digest) != _digest(arrays):
        return None
    return arrays


def cached_arrays(
    kind: str,
    params: Mapping,
    build: Callable[[], Mapping[str, np.ndarray]],
    memory: bool = True,
) -> dict[str, np.ndarray]:
    """Return ``build()`` (a dict of named arrays), cached by ``(kind, params)``.

    ``params`` must be JSON-serialisable and must include every input that changes
    the result (seed included).  The returned arrays must not be modified.  ``memory``
    False keeps them out of the process-wide memory cache (per-mesh data, which the
    mesh itself keeps: a batch over many meshes must not hold every mesh's).
    """
    key = cache_key(kind, params)
    hit = _MEMORY.get(key)
    if hit is not None:
        return hit
    remember = _MEMORY.__setitem__ if memory else (lambda k, v: None)
    folder = cache_dir()
    path = folder / f"{key}.npz" if folder else None
    blob = _blob(kind, params)
    if path is not None and path.is_file():
        try:
            arrays = _read(path, blob)
        except Exception:  # corrupt or truncated file: rebuild below
            arrays = None
        if arrays is not None:  # else another key's file, or changed contents: rebuild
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
