"""Mesh globs of a manifest, and the {mesh} label of each file.

See docs/batch.md (The manifest: meshes, output templates).
"""

from __future__ import annotations

import glob as _glob
import os
from pathlib import Path

from ..errors import PresetError
from ..templates import safe_component


def expand_meshes(patterns: list[str], base: Path, where: str) -> list[Path]:
    """The mesh files that ``patterns`` (paths or globs, relative to ``base``) name: absolute,
    each once, in pattern order (a glob's matches sorted).  PresetError for a pattern that
    names nothing, a folder, or an unsupported format."""
    from ..mesh import MESH_FORMATS

    found: dict[str, Path] = {}
    for pat in patterns:
        expanded = os.path.expanduser(pat)
        is_abs = os.path.isabs(expanded)
        if _glob.has_magic(expanded):
            if is_abs:
                hits = _glob.glob(expanded, recursive=True)
            else:
                hits = [str(base / h) for h in _glob.glob(expanded, root_dir=str(base), recursive=True)]
            files = sorted(h for h in hits if os.path.isfile(h) and Path(h).suffix.lower() in MESH_FORMATS)
            if not files:
                raise PresetError(f"meshes pattern {pat!r} matches no mesh files", where,
                                  f"looked in {base}; mesh formats: {', '.join(MESH_FORMATS)}")
        else:
            p = Path(expanded) if is_abs else base / expanded
            if not p.exists():
                raise PresetError(f"mesh file not found: {pat}", where, f"paths are relative to {base}")
            if p.is_dir():
                raise PresetError(f"mesh path is a folder: {pat}", where,
                                  f"use a glob, e.g. '{pat.rstrip('/')}/**/*.obj'")
            if p.suffix.lower() not in MESH_FORMATS:
                raise PresetError(f"unsupported mesh format {p.suffix or '(none)'!r}: {pat}", where,
                                  f"use one of {', '.join(MESH_FORMATS)}")
            files = [str(p)]
        for f in files:
            rp = Path(os.path.abspath(f))
            found.setdefault(str(rp), rp)
    return list(found.values())


def display_path(path: Path, base: Path) -> str:
    """``path`` relative to ``base`` where it lies below it, else absolute (for reports)."""
    try:
        return path.relative_to(base).as_posix()
    except ValueError:
        return str(path)


def mesh_labels(paths: list[Path], base: Path) -> dict[str, str]:
    """{mesh}: the file stem, made unique where two files share one, and safe as a path
    component (``nprcli.templates.safe_component``: ``..`` or ``~`` never reach a path)."""
    labels = {str(p): safe_component(p.stem) for p in paths}

    def clashes():
        seen: dict[str, list[str]] = {}
        for k, v in labels.items():
            seen.setdefault(v, []).append(k)
        return [ks for ks in seen.values() if len(ks) > 1]

    for keep_suffix in (False, True):
        groups = clashes()
        if not groups:
            break
        for keys in groups:
            for k in keys:
                rel = display_path(Path(k), base).lstrip("/")
                suffix = Path(rel).suffix
                if keep_suffix:
                    rel = rel[: -len(suffix)] + "_" + suffix[1:] if suffix else rel
                elif suffix:
                    rel = rel[: -len(suffix)]
                labels[k] = safe_component(rel.replace("/", "_"))
    return labels
