"""Content fingerprints of files: what ``--resume`` compares (docs/batch.md, Resume).

``file_digest`` hashes a file's contents once per size, modification time and inode;
``fingerprint`` folds ``{label: path}`` into one digest.  Which files count is said by
their owners: the style's and the configuration's in ``stylefiles.py``, a mesh file's
in ``mesh/files.py``.
"""

from __future__ import annotations

import hashlib
import os
import threading
from pathlib import Path

from .fileio import file_sha256

_LOCK = threading.Lock()
_DIGESTS: dict[tuple, str] = {}


def file_digest(path: str | os.PathLike) -> str:
    """sha256 of a file's contents ("missing" / "unreadable" when it cannot be read),
    remembered per (path, size, modification time)."""
    p = os.fspath(path)
    try:
        st = os.stat(p)
    except OSError:
        return "missing"
    key = (os.path.abspath(p), st.st_size, st.st_mtime_ns, st.st_ino)
    with _LOCK:
        hit = _DIGESTS.get(key)
    if hit is not None:
        return hit
    try:
        digest = file_sha256(p)
    except OSError:
        return "unreadable"
    with _LOCK:
        if len(_DIGESTS) > 4096:
            _DIGESTS.clear()
        _DIGESTS[key] = digest
    return digest


def fingerprint(files: dict[str, Path]) -> str:
    """One sha256 over ``{label: path}``: each label with its file's ``file_digest``."""
    h = hashlib.sha256()
    for label in sorted(files):
        h.update(f"{label}\0{file_digest(files[label])}\n".encode("utf-8", "surrogateescape"))
    return h.hexdigest()


_SOURCES: dict[tuple[str, ...], str] = {}


def source_digest(modules: tuple[str, ...]) -> str:
    """sha256 of the package's own source files ``modules`` (paths under ``nprcli/``, in
    order; a missing one counts by its name), once per process: the key part that makes
    a changed rule a new cache entry, never a stale one."""
    hit = _SOURCES.get(modules)
    if hit is None:
        h = hashlib.sha256()
        root = Path(__file__).resolve().parent
        for rel in modules:
            try:
                h.update((root / rel).read_bytes())
            except OSError:
                h.update(rel.encode())
        hit = _SOURCES[modules] = h.hexdigest()
    return hit


def combine(settings: str, mesh: str) -> str:
    """``inputs_fingerprint`` from its two parts (each cached by its user)."""
    return hashlib.sha256(f"{settings}\0{mesh}".encode()).hexdigest()
