"""Resume records: what ``--resume`` trusts to skip a finished frame.

Every image's record (its sidecar, or a hidden ``.NAME.npr.json``) holds the
configuration hash, the mesh's sha256 (with size and mtime), the fingerprint of every
other file the frame read (``nprcli.stylefiles``, ``nprcli.mesh.files``), the view and
the image's own sha256; see docs/batch.md (Resume).
"""

from __future__ import annotations

import hashlib
import json
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import NprError
from ..fileio import file_sha256, read_input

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


def svg_path(output: str | Path) -> Path:
    """Where ``output.svg = true`` writes a frame's vector lines: the image's name with ``.svg``."""
    return Path(output).with_suffix(".svg")


class _MeshHashes:
    """sha256 of mesh files, each hashed once (shared by the resume checking threads)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._cache: dict[str, str | None] = {}

    def get(self, path: str) -> str | None:
        with self._lock:
            if path in self._cache:
                return self._cache[path]
        try:
            h = file_sha256(path)
        except OSError:
            h = None
        with self._lock:
            self._cache[path] = h
        return h


def _image_sha256(path: str) -> str | None:
    try:
        return file_sha256(path)
    except OSError:
        return None


class _Inputs:
    """The inputs fingerprint (``stylefiles``, ``mesh.files``) of each (spec, mesh), as a worker records
    it: the settings part once per spec, the mesh part once per mesh."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self._lock = threading.Lock()
        self._settings: dict[int, str | None] = {}
        self._meshes: dict[str, str] = {}

    def _settings_of(self, spec_index: int) -> str | None:
        from ..registry import registry
        from ..renderer import resolve_config
        from ..stylefiles import settings_fingerprint

        spec = self.plan.specs[spec_index]
        try:
            style, config, _ = resolve_config(spec.style, spec.presets, spec.sets, spec.options, self.plan.style_path)
            return settings_fingerprint(style, config, registry(self.plan.style_path).get)
        except Exception:
            return None

    def get(self, spec_index: int, mesh: str) -> str | None:
        from ..digests import combine
        from ..mesh.files import mesh_fingerprint

        with self._lock:
            if spec_index not in self._settings:
                self._settings[spec_index] = self._settings_of(spec_index)
            settings = self._settings[spec_index]
        if settings is None:
            return None
        with self._lock:
            part = self._meshes.get(mesh)
        if part is None:
            part = mesh_fingerprint(mesh)
            with self._lock:
                self._meshes[mesh] = part
        return combine(settings, part)


def item_done(item: Item, spec: Spec, hashes: _MeshHashes | None = None, inputs: str | None = None) -> bool:
    """True when ``item``'s record matches the configuration, the mesh, the view and (given
    ``inputs``) the fingerprint of the other files it reads, and the image is the very file
    the record describes (its sha256)."""
    try:
        full = json.loads(read_input(record_path(item.output, spec.sidecar), "record", follow=False))
        rec = full[RECORD_KEY]
        # the layers it lists (--layers) are all there
        if not all(Path(item.output).with_name(f).is_file() for f in (full.get("layers") or {}).values()):
            return False
        if rec["config_sha256"] != spec.config_hash or int(rec["frame"]) != item.frame:
            return False
        if abs(float(rec["azimuth"]) - item.azimuth) > 1e-6 or abs(float(rec["elevation"]) - item.elevation) > 1e-6:
            return False
        if abs(float(rec.get("zoom", 1.0)) - item.zoom) > 1e-9:
            return False
        if rec.get("file") not in (None, Path(item.output).name):
            return False
        if inputs is not None and rec.get("inputs_sha256") != inputs:
            return False
        st = os.stat(item.mesh)
        if not (rec.get("mesh_size") == st.st_size and rec.get("mesh_mtime_ns") == st.st_mtime_ns):
            if (hashes or _MeshHashes()).get(item.mesh) != rec.get("mesh_sha256"):
                return False
        want = rec["image_sha256"]
        want_svg = rec.get("svg_sha256")
    except (OSError, NprError, ValueError, KeyError, TypeError):
        return False
    if want_svg is not None and _image_sha256(svg_path(item.output)) != want_svg:
        return False
    return isinstance(want, str) and _image_sha256(item.output) == want


def completed_items(plan: Plan, items: list[Item], threads: int = 8) -> set[int]:
    """Ids of the items that ``--resume`` skips."""
    hashes = _MeshHashes()
    inputs = _Inputs(plan)

    def check(it):
        fp = inputs.get(it.spec, it.mesh)
        return it.id if fp is not None and item_done(it, plan.specs[it.spec], hashes, fp) else None

    if not items:
        return set()
    with ThreadPoolExecutor(max_workers=max(1, min(threads, len(items)))) as ex:
        return {i for i in ex.map(check, items) if i is not None}


def clean_partials(plan: Plan, items: list[Item]) -> int:
    """Remove temporary ``.NAME.*.part`` files (``nprcli.fileio.atomic_path``'s) left by a
    killed run (only this run's items)."""
    from ..fileio import cut_name, temp_owner

    by_dir: dict[str, set[str]] = {}
    for it in items:
        out = Path(it.output)
        names = by_dir.setdefault(str(out.parent), set())
        names.add(cut_name(out.name))
        names.add(cut_name(svg_path(out).name))
        names.add(cut_name(record_path(out, plan.specs[it.spec].sidecar).name))
    removed = 0
    for folder, names in by_dir.items():
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for e in entries:
            n = e.name
            if temp_owner(n) in names:
                try:
                    os.unlink(e.path)
                    removed += 1
                except OSError:
                    pass
    return removed
