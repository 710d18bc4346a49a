"""Mesh globs of a manifest, and the {mesh} label of each file.

See docs/batch.md (The manifest: meshes, output templates).
"""

from __future__ import annotations

import glob as _glob
import os
import re
from pathlib import Path

from ..errors import PresetError
from ..templates import safe_component


def _component_regex(part: str) -> str:
    out, i = [], 0
    while i < len(part):
        c = part[i]
        if c == "*":
            out.append("[^/]*")
        elif c == "?":
            out.append("[^/]")
        elif c == "[":
            j = i + 1
            j += 1 if part[j:j + 1] == "!" else 0
            j += 1 if part[j:j + 1] == "]" else 0
            k = part.find("]", j)
            if k < 0:
                out.append(re.escape(c))
            else:
                body = part[i + 1:k]
                body = "^" + body[1:] if body.startswith("!") else body
                out.append("[" + body.replace("\\", "\\\\") + "]")
                i = k
        else:
            out.append(re.escape(c))
        i += 1
    return "".join(out)


def _glob_regex(pattern: str) -> re.Pattern:
    """A glob pattern (``*``, ``?``, ``[...]`` within one folder, ``**`` any depth) as a regex."""
    parts = pattern.split("/")
    rx = ""
    for k, part in enumerate(parts):
        last = k == len(parts) - 1
        if part == "**":
            rx += ".*" if last else "(?:[^/]*/)*"
        else:
            rx += _component_regex(part) + ("" if last else "/")
    return re.compile(rx + r"\Z", re.S)


def walk_glob(pattern: str, base: Path) -> list[str]:
    """The files ``pattern`` (relative to ``base``, or absolute) matches, following
    symlinked folders but each real folder once: a symlink loop cannot repeat or hang it.
    Names starting with ``.`` match only a pattern part that starts with ``.``."""
    pattern = pattern.replace(os.sep, "/")
    parts = pattern.split("/")
    fixed = []
    for part in parts[:-1]:
        if _glob.has_magic(part):
            break
        fixed.append(part)
    root_rel = "/".join(fixed)
    start = Path(root_rel) if os.path.isabs(pattern) else base / root_rel
    rx = _glob_regex(pattern)
    hidden = any(p.startswith(".") and p not in (".", "..") for p in parts)
    seen: set[tuple[int, int]] = set()
    hits = []
    for folder, dirs, files in os.walk(start, followlinks=True):
        try:
            st = os.stat(folder)
        except OSError:
            dirs[:] = []
            continue
        if (st.st_dev, st.st_ino) in seen:
            dirs[:] = []
            continue
        seen.add((st.st_dev, st.st_ino))
        if not hidden:
            dirs[:] = [d for d in dirs if not d.startswith(".")]
        dirs.sort()
        rel_folder = Path(folder).relative_to(start).as_posix()
        for f in sorted(files):
            if f.startswith(".") and not hidden:
                continue
            rel = "/".join(x for x in (root_rel, "" if rel_folder == "." else rel_folder, f) if x)
            if rx.match(rel):
                hits.append(os.path.join(folder, f))
    return hits


def expand_meshes(patterns: list[str], base: Path, where: str) -> list[Path]:
    """The mesh files that ``patterns`` (paths or globs, relative to ``base``) name: absolute,
    each file once (by identity: a symlink or hard link to a file already found is the
    same file), in pattern order (a glob's matches sorted).  PresetError for a pattern that
    names nothing, a folder, or an unsupported format."""
    from ..mesh import MESH_FORMATS

    found: dict[tuple[int, int] | str, Path] = {}
    for pat in patterns:
        expanded = os.path.expanduser(pat)
        is_abs = os.path.isabs(expanded)
        if _glob.has_magic(expanded):
            hits = walk_glob(expanded, base)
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
            try:
                st = os.stat(rp)
                key: tuple[int, int] | str = (st.st_dev, st.st_ino)
            except OSError:
                key = os.path.realpath(rp)
            found.setdefault(key, rp)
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
