"""GLSL source text, GL-free: a shader file with its ``#include``s inlined.

``#include "name.glsl"`` is resolved against the including file's folder, then the
search folders (the shared include folder, ``styles/_include``), and must stay inside
the style's folder, the shared include folder or a folder of ``$NPR_INCLUDE_PATH``
(docs/security.md).  :func:`expand` gives every line of the result with the file and
line it came from (a :class:`SourceTable` names the files), which the program loader
(``gl/program.py``) uses to map driver messages back, and which the registry and the
style fingerprint (``stylefiles.py``) read without a GL context.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from .errors import StyleError
from .paths import include_dir

_INCLUDE_RE = re.compile(r'^\s*#\s*include\s+[<"]([^>"]+)[>"]\s*$')

_SOURCE_CACHE: dict[tuple, str] = {}


def _read(path: Path) -> str:
    """A shader file's text, re-read when the file changes (long-lived processes render
    what is on disk now)."""
    try:
        st = path.stat()
        key = (path, st.st_mtime_ns, st.st_size)
    except OSError:
        key = (path, None, None)
    text = _SOURCE_CACHE.get(key)
    if text is None:
        from .fileio import read_input

        try:
            text = read_input(path, "shader", error=StyleError).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise StyleError(f"cannot read shader {path}: not UTF-8 text (byte {exc.start})", str(path),
                             "save it as UTF-8") from None
        if len(_SOURCE_CACHE) > 2048:
            _SOURCE_CACHE.clear()
        _SOURCE_CACHE[key] = text
    return text


class SourceTable:
    """Where each line of an assembled source came from: (file, line) per line."""

    def __init__(self) -> None:
        self.paths: list[Path] = []

    def id_of(self, path: Path) -> int:
        if path not in self.paths:
            self.paths.append(path)
        return self.paths.index(path)

    def name(self, index: int) -> str:
        if 0 <= index < len(self.paths):
            return display_path(self.paths[index])
        return f"<source {index}>"


def display_path(path: Path) -> str:
    """A short, stable name for a shader file: relative to its styles folder."""
    parts = path.parts
    if "styles" in parts:
        i = len(parts) - 1 - parts[::-1].index("styles")
        return "/".join(parts[i:])
    return str(path)


INCLUDE_PATH_ENV = "NPR_INCLUDE_PATH"


def extra_include_dirs() -> list[Path]:
    """Folders the user allows ``#include`` to read from besides the style's folder and the
    shared include folder (``$NPR_INCLUDE_PATH``, separated like ``$PATH``)."""
    return [Path(p).expanduser() for p in os.environ.get(INCLUDE_PATH_ENV, "").split(os.pathsep) if p.strip()]


def _style_root(path: Path) -> Path:
    """The style folder a shader file belongs to (the nearest folder above it with a
    ``style.toml``, within three levels), else its own folder."""
    for folder in list(path.parents)[:3]:
        if (folder / "style.toml").is_file():
            return folder
    return path.parent


def include_roots(path: Path) -> list[Path]:
    """Where the includes of the program file ``path`` may come from: its style folder,
    the shared include folder and ``$NPR_INCLUDE_PATH`` (docs/security.md)."""
    return [r.resolve() for r in (_style_root(path.resolve()), include_dir(), *extra_include_dirs())]


_EXPANDED: dict[tuple, tuple[tuple, list[Path], list[tuple[str, int, int]]]] = {}


def _states(paths: list[Path]) -> tuple:
    out = []
    for p in paths:
        try:
            st = os.stat(p)
            out.append((st.st_mtime_ns, st.st_size, st.st_ino))
        except OSError:
            out.append(None)
    return tuple(out)


def expand(path: Path, table: SourceTable, search: list[Path], stack: tuple[Path, ...] = (),
           roots: list[Path] | None = None) -> list[tuple[str, int, int]]:
    """The file with its includes inlined: (text, file id, line number) per line.  An
    include that resolves outside ``roots`` (default: ``include_roots(path)``) is an error:
    a style reads only its own files and the shared ones unless the user allows more.

    Remembered per process while none of the files read changes (size, modification
    time, inode): a batch builds a pipeline per task, and resolving every include again
    is a walk of the file system per pipeline."""
    if stack:
        return _expand(path, table, search, stack, roots)
    key = (os.path.abspath(path), tuple(search), None if roots is None else tuple(roots),
           os.environ.get(INCLUDE_PATH_ENV, ""))
    hit = _EXPANDED.get(key)
    if hit is None or _states(hit[1]) != hit[0]:
        local = SourceTable()
        lines = _expand(path, local, search, (), roots)
        if len(_EXPANDED) > 1024:
            _EXPANDED.clear()
        hit = _EXPANDED[key] = (_states(local.paths), list(local.paths), lines)
    ids = [table.id_of(p) for p in hit[1]]
    return [(text, ids[fid], line) for text, fid, line in hit[2]]


def _expand(path: Path, table: SourceTable, search: list[Path], stack: tuple[Path, ...] = (),
            roots: list[Path] | None = None) -> list[tuple[str, int, int]]:
    path = path.resolve()
    if path in stack:
        chain = " -> ".join(display_path(p) for p in stack + (path,))
        raise StyleError(f"circular #include: {chain}", display_path(path), "remove the cycle")
    roots = include_roots(path) if roots is None else roots
    sid = table.id_of(path)
    out: list[tuple[str, int, int]] = []
    for lineno, line in enumerate(_read(path).splitlines(), start=1):
        m = _INCLUDE_RE.match(line)
        if not m:
            out.append((line, sid, lineno))
            continue
        name = m.group(1)
        for folder in [path.parent, *search, *extra_include_dirs()]:
            candidate = folder / name
            if candidate.is_file():
                break
        else:
            raise StyleError(f"#include {name!r} not found", f"{display_path(path)}:{lineno}",
                             f"looked in {path.parent} and {', '.join(map(str, search))}")
        real = candidate.resolve()
        if not any(real == r or r in real.parents for r in roots):
            raise StyleError(f"#include {name!r} in {display_path(path)}:{lineno} reads {real}, outside the "
                             f"style's folder and the shared include folder (allow its folder with "
                             f"{INCLUDE_PATH_ENV})", f"{display_path(path)}:{lineno}",
                             f"keep the file in the style's folder or {include_dir()}")
        out.append((f"// (included: {name})", sid, lineno))
        out.extend(_expand(candidate, table, search, stack + (path,), roots))
    return out
