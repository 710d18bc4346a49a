"""Resume records: what ``--resume`` trusts to skip a finished frame.

Every image's record (its sidecar, or a hidden ``.NAME.npr.json``) holds the
configuration hash, the mesh's sha256 (with size and mtime) and the view; see
docs/batch.md (Resume).
"""

from __future__ import annotations

import hashlib
import json
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .plan import Item, Plan, Spec


RECORD_KEY = "batch"    # the record's section in a frame's metadata


def config_hash(config) -> str:
    """sha256 of a resolved configuration (every section, as JSON with sorted keys)."""
    from ..output import _json_default

    text = json.dumps(config.as_dict(), sort_keys=True, separators=(",", ":"), default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()


def record_path(output: str | Path, sidecar: bool) -> Path:
    """Where the resume record of ``output`` lives: its sidecar, or a hidden file."""
    p = Path(output)
    return p.with_name(p.name + ".json") if sidecar else p.with_name(f".{p.name}.npr.json")


class _MeshHashes:
    """sha256 of mesh files, each hashed once (shared by the resume checking threads)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._cache: dict[str, str | None] = {}

    def get(self, path: str) -> str | None:
        with self._lock:
            if path in self._cache:
                return self._cache[path]
        from ..mesh import file_sha256

        try:
            h = file_sha256(path)
        except OSError:
            h = None
        with self._lock:
            self._cache[path] = h
        return h


def _image_ok(path: str, size: tuple[int, int]) -> bool:
    from PIL import Image

    try:
        with Image.open(path) as im:
            if tuple(im.size) != tuple(size):
                return False
            im.verify()
        return True
    except Exception:
        return False


def item_done(item: Item, spec: Spec, hashes: _MeshHashes | None = None) -> bool:
    """True when ``item``'s image exists, is a valid image of the right size, and its
    record matches the configuration, the mesh and the view."""
    try:
        rec = json.loads(record_path(item.output, spec.sidecar).read_text())[RECORD_KEY]
        if rec["config_sha256"] != spec.config_hash or int(rec["frame"]) != item.frame:
            return False
        if abs(float(rec["azimuth"]) - item.azimuth) > 1e-6 or abs(float(rec["elevation"]) - item.elevation) > 1e-6:
            return False
        if rec.get("file") not in (None, Path(item.output).name):
            return False
        st = os.stat(item.mesh)
        if not (rec.get("mesh_size") == st.st_size and rec.get("mesh_mtime_ns") == st.st_mtime_ns):
            if (hashes or _MeshHashes()).get(item.mesh) != rec.get("mesh_sha256"):
                return False
    except (OSError, ValueError, KeyError, TypeError):
        return False
    return _image_ok(item.output, spec.size)


def completed_items(plan: Plan, items: list[Item], threads: int = 8) -> set[int]:
    """Ids of the items that ``--resume`` skips."""
    hashes = _MeshHashes()

    def check(it):
        return it.id if item_done(it, plan.specs[it.spec], hashes) else None

    if not items:
        return set()
    with ThreadPoolExecutor(max_workers=max(1, min(threads, len(items)))) as ex:
        return {i for i in ex.map(check, items) if i is not None}


def clean_partials(plan: Plan, items: list[Item]) -> int:
    """Remove temporary ``.NAME.*.part`` files (``nprcli.fileio.atomic_path``'s) left by a
    killed run (only this run's items)."""
    by_dir: dict[str, set[str]] = {}
    for it in items:
        out = Path(it.output)
        names = by_dir.setdefault(str(out.parent), set())
        names.add(out.name)
        names.add(record_path(out, plan.specs[it.spec].sidecar).name)
    removed = 0
    for folder, names in by_dir.items():
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for e in entries:
            n = e.name
            if n.startswith(".") and n.endswith(".part") and n[1:-5].rsplit(".", 1)[0] in names:
                try:
                    os.unlink(e.path)
                    removed += 1
                except OSError:
                    pass
    return removed
