"""Every file a render reads, and their fingerprint: what ``--resume`` compares.

Besides the mesh file and the configuration, a frame depends on the style's files
(``style.toml``, its GLSL and everything they ``#include``, the pipeline's shared
shaders, a painterly style's reference style), on image files the configuration names
(``render.texture``, image screens) and on the files a mesh file names (an OBJ's MTL
libraries and their images, a glTF's buffers and images).  ``fingerprint`` hashes their
contents (each file hashed once per size and modification time).  See docs/batch.md (Resume).
"""

from __future__ import annotations

import hashlib
import json
import mmap
import os
import re
import stat
import struct
import threading
from pathlib import Path
from typing import Callable
from urllib.parse import unquote

from .fileio import file_sha256
from .paths import include_dir, styles_dir

#: pass kind -> the parameter naming another style its pipeline renders
STYLE_REFERENCES = {"painterly": "reference"}

_LOCK = threading.Lock()
_DIGESTS: dict[tuple, str] = {}
_MESH_FILES: dict[tuple, list] = {}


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


# --------------------------------------------------------------------------- styles

def _glsl_closure(path: Path) -> list[Path]:
    """``path`` and every file it includes (as the program loader resolves them)."""
    from .errors import NprError
    from .gl.program import SourceTable, expand

    table = SourceTable()
    try:
        expand(path, table, [path.parent, include_dir()])
    except NprError:
        pass              # a broken include fails the render; the files read so far count
    return list(table.paths) or [path.resolve()]


def _label(path: Path, roots: list[tuple[str, Path]]) -> str:
    """``path`` (resolved, as ``_glsl_closure`` gives it) named relative to the first of
    ``roots`` (resolved) that holds it."""
    for name, root in roots:
        try:
            return f"{name}/{path.relative_to(root).as_posix()}"
        except ValueError:
            continue
    return str(path)


def style_files(style, params: dict | None = None, lookup: Callable | None = None) -> dict[str, Path]:
    """The files ``style`` (a registry ``Style``) renders with, ``{label: path}``: its
    ``style.toml``, every GLSL file of its folder with what it includes, the shared include
    and pipeline shaders, and (through ``lookup(name) -> Style``) the styles its passes
    render, as named by ``params`` (``STYLE_REFERENCES``).  Labels do not depend on where
    npr is installed."""
    out: dict[str, Path] = {}
    seen: set[str] = set()
    shared = [("shared", styles_dir().resolve())]

    def add_style(st) -> None:
        if st.name in seen:
            return
        seen.add(st.name)
        folder = Path(st.path)
        roots = [(f"style:{st.name}", folder.resolve()), *shared]
        out[f"style:{st.name}/style.toml"] = folder / "style.toml"
        for glsl in sorted(folder.rglob("*.glsl")):
            for f in _glsl_closure(glsl):
                out[_label(f, roots)] = f
        for spec in st.passes:
            ref = STYLE_REFERENCES.get(spec.kind)
            name = (params or {}).get(ref) if ref else None
            if name and lookup is not None and st is style:
                try:
                    add_style(lookup(name))
                except Exception:     # an unknown reference fails the render itself
                    pass

    add_style(style)
    for folder in (include_dir(), styles_dir() / "_passes"):
        for glsl in sorted(folder.glob("*.glsl")):
            for f in _glsl_closure(glsl):
                out[_label(f, shared)] = f
    return out


def config_files(config, params_schema: dict) -> dict[str, Path]:
    """Image files a configuration names: ``render.texture`` and image screens."""
    from .resources.screens import _builtin_name

    out: dict[str, Path] = {}
    tex = config.render.get("texture")
    if tex:
        out[f"file:{tex}"] = Path(tex).expanduser()
    for name, f in params_schema.items():
        v = config.params.get(name)
        if f.type == "screen" and isinstance(v, str) and _builtin_name(v) is None:
            out[f"file:{v}"] = Path(v).expanduser()
    return out


# --------------------------------------------------------------------------- meshes

_MTLLIB = re.compile(rb"^[ \t]*mtllib[ \t]+([^\r\n]+?)[ \t]*\r?$", re.M)
_MAP = re.compile(r"^\s*(map_\w+|bump|disp|decal|norm|refl)\s+(.+?)\s*$", re.M)


def _mtllibs(data) -> list[str]:
    """The ``mtllib`` names of an OBJ's bytes, in order.  The word is found by a plain
    search and only its lines are matched (the line-anchored pattern over a whole scan of
    a million faces took half a second; a search for the word takes milliseconds)."""
    libs, at = [], data.find(b"mtllib")
    while at >= 0:
        start = data.rfind(b"\n", 0, at) + 1
        end = data.find(b"\n", at)
        end = len(data) if end < 0 else end
        m = _MTLLIB.match(data[start:end])
        if m:
            libs.append(m.group(1).decode("utf-8", "replace"))
        at = data.find(b"mtllib", end)
    return libs


def _obj_files(path: Path) -> list[tuple[Path, str]]:
    out: list[tuple[Path, str]] = []
    try:
        with open(path, "rb") as fh:
            if os.fstat(fh.fileno()).st_size == 0:
                return out
            with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                libs = _mtllibs(mm)
    except (OSError, ValueError):
        return out
    for lib in libs:
        mtl = path.parent / lib
        out.append((mtl, "material library"))
        try:
            text = mtl.read_text(encoding="utf-8", errors="replace")
        except OSError:
            continue
        for m in _MAP.finditer(text):
            name = m.group(2).split()[-1] if m.group(2).split() else ""
            if name:
                out.append((mtl.parent / name, f"texture ({m.group(1)} in {mtl.name})"))
    return out


def _gltf_json(path: Path) -> dict | None:
    try:
        if path.suffix.lower() == ".gltf":
            return json.loads(path.read_text(encoding="utf-8"))
        with open(path, "rb") as fh:
            head = fh.read(20)
            if len(head) < 20 or head[:4] != b"glTF":
                return None
            length, kind = struct.unpack("<II", head[12:20])
            if kind != 0x4E4F534A or length > 64 << 20:
                return None
            return json.loads(fh.read(length).decode("utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None


def _gltf_files(path: Path) -> list[tuple[Path, str]]:
    data = _gltf_json(path)
    out: list[tuple[Path, str]] = []
    if not isinstance(data, dict):
        return out
    for key, role in (("buffers", "buffer"), ("images", "texture")):
        for i, entry in enumerate(data.get(key) or []):
            uri = entry.get("uri") if isinstance(entry, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:"):
                out.append((path.parent / unquote(uri), f"{role} (#{i} in {path.name})"))
    return out


def mesh_files(path: str | os.PathLike) -> list[tuple[Path, str]]:
    """The files a mesh file names, with what each is: an OBJ's ``mtllib`` files and their
    texture maps, a glTF's (or GLB's) external buffers and images."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return []
    if not stat.S_ISREG(st.st_mode):      # (a named pipe must not block; load_mesh says what it is)
        return []
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    with _LOCK:
        hit = _MESH_FILES.get(key)
    if hit is None:
        ext = p.suffix.lower()
        hit = _obj_files(p) if ext == ".obj" else _gltf_files(p) if ext in (".gltf", ".glb") else []
        with _LOCK:
            if len(_MESH_FILES) > 1024:
                _MESH_FILES.clear()
            _MESH_FILES[key] = hit
    return list(hit)


def mesh_dependency_files(path: str | os.PathLike) -> dict[str, Path]:
    """``mesh_files`` as ``{label: path}`` (labels relative to the mesh's folder)."""
    base = Path(path).parent
    out = {}
    for f, _role in mesh_files(path):
        try:
            label = f.relative_to(base).as_posix()
        except ValueError:
            label = str(f)
        out[f"mesh:{label}"] = f
    return out


def texture_problems(path: str | os.PathLike) -> list[str]:
    """One line per texture a mesh file names that cannot be used: missing, unreadable,
    or larger than Pillow opens (its decompression-bomb limit)."""
    from PIL import Image

    problems = []
    mesh = Path(path).name
    for f, role in mesh_files(path):
        kind, paren, rest = role.partition(" (")
        detail = paren.strip() + rest
        if kind != "texture":
            if not f.is_file():
                problems.append(f"{mesh}: {kind} {f} {detail} not found".replace("  ", " "))
            continue
        if not f.is_file():
            problems.append(f"{mesh}: texture {f} {detail} not found; drawn without it")
            continue
        try:
            with Image.open(f) as im:
                w, h = im.size
        except Exception as exc:
            problems.append(f"{mesh}: texture {f} {detail} cannot be read ({type(exc).__name__}); drawn without it")
            continue
        limit = Image.MAX_IMAGE_PIXELS
        if limit and w * h > 2 * limit:
            problems.append(f"{mesh}: texture {f} {detail} is {w}x{h}, more pixels than Pillow opens "
                            f"({2 * limit}); drawn without it")
    return problems


def settings_fingerprint(style, config, lookup: Callable | None = None) -> str:
    """The fingerprint of the files a style and a configuration read (``style_files``,
    ``config_files``), whatever the mesh."""
    return fingerprint({**style_files(style, config.params, lookup), **config_files(config, style.params)})


def mesh_fingerprint(mesh: str | os.PathLike | None) -> str:
    """The fingerprint of the files a mesh file names (``mesh_dependency_files``)."""
    return fingerprint(mesh_dependency_files(mesh)) if mesh else ""


def combine(settings: str, mesh: str) -> str:
    """``inputs_fingerprint`` from its two parts (each cached by its user)."""
    return hashlib.sha256(f"{settings}\0{mesh}".encode()).hexdigest()


def inputs_fingerprint(style, config, mesh: str | None, lookup: Callable | None = None) -> str:
    """The fingerprint of everything a frame of ``mesh`` in ``style`` with ``config`` reads
    besides the mesh file and the configuration values: ``combine(settings_fingerprint,
    mesh_fingerprint)``."""
    return combine(settings_fingerprint(style, config, lookup), mesh_fingerprint(mesh))
