"""Disk cache of loaded meshes: a mesh file read once is a single ``.npz`` read after.

Reading a file means importing trimesh (most of a cold start), parsing and splitting
normals (the most of a large mesh's load); the result depends only on the file's
bytes, the files it names (MTL, textures, glTF buffers), the crease settings and the
code that builds it.  The key holds all four: sha256 of the mesh file and of each file it
names, ``crease_angle``/``crease_length``, and a sha256 of the source of the modules that
build :class:`~nprcli.mesh.MeshData`, so an edit to any of them misses the cache.
Files live in ``<resource cache>/meshes`` (docs/performance.md), hold their key and an
HMAC of it and their arrays under the user's key (``nprcli.resources.cache``); their
layout is checked from the headers before reading, their index ranges after (in
``nprcli.mesh``), and a damaged, foreign or forged file is a miss, rebuilt and said
once.  They are pruned oldest first past ``$NPR_MESH_CACHE_MB`` (default 2048).  ``NPR_CACHE_DIR=off`` turns it off.
"""

from __future__ import annotations

import hashlib
import json
import os
import threading
from pathlib import Path

import numpy as np

#: bump when the stored layout changes (5: entries signed with the user's key)
FORMAT = 5
DEFAULT_BUDGET_MB = 2048
#: the modules whose code shapes a loaded mesh (their source is part of the key)
_BUILDERS = ("mesh/data.py", "mesh/load.py", "mesh/scene.py", "mesh/build.py", "mesh/files.py",
             "geometry/normals.py", "geometry/creases.py", "geometry/components.py", "geometry/weld.py",
             "geometry/upright.py", "objplain.py", "plyplain.py")
ARRAYS = ("vertices", "r_vertex", "r_positions", "r_normals", "r_uvs", "r_colors", "r_ids", "r_indices", "center")
def _code_digest() -> str:
    from .digests import source_digest

    return source_digest(_BUILDERS)


def folder() -> Path | None:
    from .resources.cache import cache_dir

    base = cache_dir()
    return None if base is None else base / "meshes"


def mesh_key(path: Path, sha256: str, deps: list, crease_angle: float, crease_length: float) -> str:
    """The key blob of a mesh file whose bytes hash to ``sha256`` and whose named files
    are ``deps`` ([name, role, sha256 or None] each)."""
    return json.dumps({"v": FORMAT, "sha256": sha256, "deps": deps, "ext": path.suffix.lower(),
                       "crease": [float(crease_angle), float(crease_length)], "code": _code_digest()},
                      sort_keys=True)


def sample_key(crease_angle: float, crease_length: float) -> str:
    """The key blob of the built-in sample (``nprcli/sample.py`` builds it: its source is
    part of the key, as the builders' is)."""
    from .digests import source_digest

    return json.dumps({"v": FORMAT, "sample": source_digest(("sample.py",)),
                       "crease": [float(crease_angle), float(crease_length)], "code": _code_digest()},
                      sort_keys=True)


def _file(blob: str) -> Path | None:
    base = folder()
    return None if base is None else base / f"{hashlib.sha256(blob.encode()).hexdigest()[:24]}.npz"


#: (dtype kinds, trailing dimensions) of each stored array (a first dimension of 1: a
#: constant row, see ``meta["constant"]``)
_LAYOUT = {"vertices": ("f", (3,)), "r_vertex": ("iu", ()), "r_positions": ("f", (3,)), "r_normals": ("f", (3,)),
           "r_uvs": ("f", (2,)), "r_colors": ("f", (4,)), "r_ids": ("f", (3,)), "r_indices": ("iu", (3,)),
           "groups": ("iu", (3,)), "hull": ("f", (3,))}


def _layout_problem(shapes: dict) -> str | None:
    """What is wrong with a stored entry's names, dtypes and shapes (from the headers,
    before any data is read), or None."""
    names = set(shapes)
    missing = [k for k in (*ARRAYS, "groups", "hull", "meta") if k not in names]
    if missing:
        return f"no {missing[0]}"
    for name, (dtype, shape) in shapes.items():
        if name in _LAYOUT:
            kinds, tail = _LAYOUT[name]
            if dtype.kind not in kinds or len(shape) != 1 + len(tail) or tuple(shape[1:]) != tail:
                return f"{name} is {shape} of {dtype}"
        elif name == "center":
            if dtype.kind != "f" or shape != (3,):
                return f"center is {shape} of {dtype}"
        elif name == "meta":
            if dtype.kind != "U" or shape != () or dtype.itemsize > 4 << 20:
                return "meta is not text"
        elif name.startswith("texture") and name[7:].isdigit():
            if dtype != np.uint8 or len(shape) != 3 or shape[2] != 4:
                return f"{name} is {shape} of {dtype}"
        else:
            return f"an array {name!r} no mesh has"
    return None


def load(blob: str) -> dict | None:
    """The stored fields for ``blob``: ``ARRAYS`` by name, "groups" (G,3), "hull" (H,3),
    "textures" {material index: (H,W,4) uint8} and "meta" (the scalar fields, materials'
    names and colours, objects); None when there is no valid file for it (one that is
    there but is not a valid entry is said once: :func:`rejected`)."""
    from .resources.cache import BadEntry, _read

    path = _file(blob)
    if path is None:
        return None
    try:
        a = _read(path, blob, _layout_problem)
        if a is None:
            return None
        out = {k: a[k] for k in (*ARRAYS, "groups", "hull")}
        meta = json.loads(str(a["meta"]))
        if not isinstance(meta, dict):
            raise BadEntry("meta is not a table")
        out["meta"] = meta
        out["textures"] = {int(k[7:]): a[k] for k in a if k.startswith("texture")}
    except BadEntry as exc:
        rejected(blob, str(exc))
        return None
    except ValueError:
        rejected(blob, "meta is not JSON")
        return None
    try:
        os.utime(path)       # recently used: pruned last
    except OSError:
        pass
    return out


def rejected(blob: str, why: str) -> None:
    """Say once that the entry of ``blob`` is not valid (``why``): the caller rebuilds it
    and writes it anew."""
    from .resources.cache import rejected as say

    say(_file(blob), why)


_pending: list = []
_pending_lock = threading.Lock()


def store(blob: str, arrays: dict, textures: dict, meta: dict, background: bool = True) -> None:
    """Write the fields (as :func:`load` returns them) under ``blob``, atomically (a
    read-only or full disk is not an error), then prune the folder to its budget.  In
    the background by default: the render goes on while a large mesh is written (the
    interpreter waits for the write at exit; :func:`flush` waits for it now).  A field
    may be a callable, called by the writer (a value still being built elsewhere)."""
    if not background:
        _store(blob, arrays, textures, meta)
        return
    t = threading.Thread(target=_store, args=(blob, arrays, textures, meta), name="npr-mesh-cache")
    with _pending_lock:
        _pending[:] = [p for p in _pending if p.is_alive()] + [t]
    t.start()


def flush() -> None:
    """Wait for the cache writes still running (before ``os._exit``, or to read them)."""
    with _pending_lock:
        pending, _pending[:] = list(_pending), []
    for t in pending:
        t.join()


def _store(blob: str, arrays: dict, textures: dict, meta: dict) -> None:
    from .errors import OutputError
    from .resources.cache import write_npz

    path = _file(blob)
    if path is None:
        return
    try:
        arrays = {k: np.asarray(v() if callable(v) else v) for k, v in arrays.items()}
    except Exception:                       # a field that could not be built: not stored
        return
    arrays.update({f"texture{i}": np.asarray(t) for i, t in textures.items()})
    arrays["meta"] = np.array(json.dumps(meta))
    try:
        write_npz(path, blob, arrays)
    except (OSError, OutputError):
        return
    prune(path.parent)


def budget_bytes() -> int:
    from .environment import SettingError, size

    try:
        mb = size("NPR_MESH_CACHE_MB")
    except SettingError:     # pruned on a background thread: the CLI has said so at its start
        mb = None
    return int((DEFAULT_BUDGET_MB if mb is None else mb) * 2**20)


def prune(base: Path, budget: int | None = None) -> None:
    """Delete the least recently used cache files until the folder fits ``budget`` bytes."""
    budget = budget_bytes() if budget is None else budget
    try:
        files = [(f.stat().st_mtime, f.stat().st_size, f) for f in base.glob("*.npz")]
    except OSError:
        return
    total = sum(s for _, s, _ in files)
    for _, size, f in sorted(files):
        if total <= budget:
            break
        try:
            f.unlink()
            total -= size
        except OSError:
            pass
