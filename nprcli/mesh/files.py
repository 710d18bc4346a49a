"""The files a mesh file names (an OBJ's material libraries and their images, a glTF's
buffers and images): where trimesh reads them from, what cannot be used and why, and
their fingerprint for ``--resume`` (docs/batch.md).
"""

from __future__ import annotations

import json
import mmap
import os
import re
import stat
import struct
import threading
from pathlib import Path
from urllib.parse import unquote

from ..digests import fingerprint

_LOCK = threading.Lock()
_MESH_FILES: dict[tuple, list] = {}

_MTLLIB = re.compile(rb"^[ \t]*mtllib[ \t]+([^\r\n]+?)[ \t]*\r?$", re.M)
_MAP = re.compile(r"^\s*(map_\w+|bump|disp|decal|norm|refl)\s+(.+?)\s*$", re.M)


def _mtllibs(data) -> list[str]:
    """The ``mtllib`` names of an OBJ's bytes, in order.  The word is found by a plain
    search and only its lines are matched (a line-anchored pattern over a whole scan is
    far slower than a search for the word)."""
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


#: bytes of a file a mesh names (an MTL, a texture, a glTF buffer) read at most
NAMED_LIMIT = 1 << 30


def named_file(folder: Path, name: str) -> tuple[Path, bool]:
    """The file that a mesh file in ``folder`` names ``name`` is read from, as trimesh
    finds it (its ``FilePathResolver``): the first of the name, the name without leading
    slashes and its last component that exists inside ``folder`` (or below).  (path, True)
    for it; (the name as written, False) when there is none -- missing, or outside the
    folder, where trimesh does not read."""
    root = Path(os.path.realpath(folder))
    name = name.strip()
    for candidate in (name, name.lstrip("/"), os.path.split(name)[-1]):
        if not candidate:
            continue
        full = Path(os.path.realpath(root / candidate))
        if (full == root or root in full.parents) and full.exists():
            return Path(folder) / candidate, True
    return Path(folder) / name, False


def _inside(folder: Path, path: Path) -> bool:
    root, full = Path(os.path.realpath(folder)), Path(os.path.realpath(path))
    return root in full.parents


def _obj_files(path: Path) -> list[tuple[Path, str]]:
    from ..errors import NprError
    from ..fileio import read_input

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
        mtl, found = named_file(path.parent, lib)
        out.append((mtl, "material library"))
        if not found:
            continue
        try:
            text = read_input(mtl, "material library").decode("utf-8", "replace")
        except NprError:
            continue
        for m in _MAP.finditer(text):
            name = m.group(2).split()[-1] if m.group(2).split() else ""
            if name:
                out.append((named_file(path.parent, name)[0], f"texture ({m.group(1)} in {mtl.name})"))
    return out


def _gltf_json(path: Path) -> dict | None:
    from ..errors import NprError
    from ..fileio import read_input

    try:
        if path.suffix.lower() == ".gltf":
            return json.loads(read_input(path, "glTF file", limit=64 << 20).decode("utf-8"))
        with open(path, "rb") as fh:
            head = fh.read(20)
            if len(head) < 20 or head[:4] != b"glTF":
                return None
            length, kind = struct.unpack("<II", head[12:20])
            if kind != 0x4E4F534A or length > 64 << 20:
                return None
            return json.loads(fh.read(length).decode("utf-8"))
    except (OSError, NprError, ValueError, UnicodeDecodeError):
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
                out.append((named_file(path.parent, unquote(uri))[0], f"{role} (#{i} in {path.name})"))
    return out


def _glb_bin(path: Path) -> tuple[int, int] | None:
    """(offset, length) of a GLB's binary chunk in its file, or None."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(20)
            if len(head) < 20 or head[:4] != b"glTF":
                return None
            length = struct.unpack("<I", head[12:16])[0]
            fh.seek(20 + length)
            chunk = fh.read(8)
            if len(chunk) < 8:
                return None
            size, kind = struct.unpack("<II", chunk)
            return (28 + length, size) if kind == 0x004E4942 else None
    except OSError:
        return None


def _embedded_images(path: Path):
    """(index, a readable of the image's bytes) of each image a glTF or GLB holds itself
    (in its binary chunk, a buffer or a ``data:`` URI), which trimesh decodes."""
    import base64
    import io

    data = _gltf_json(path)
    if not isinstance(data, dict):
        return
    buffers, views = data.get("buffers") or [], data.get("bufferViews") or []
    glb = _glb_bin(path) if path.suffix.lower() == ".glb" else None
    for i, img in enumerate(data.get("images") or []):
        if not isinstance(img, dict):
            continue
        try:
            uri = img.get("uri")
            if isinstance(uri, str) and uri.startswith("data:"):
                yield i, io.BytesIO(base64.b64decode(uri.partition(",")[2]))
                continue
            view = views[int(img["bufferView"])]
            offset, length = int(view.get("byteOffset", 0)), int(view["byteLength"])
            buf = buffers[int(view.get("buffer", 0))]
            buri = buf.get("uri") if isinstance(buf, dict) else None
            if buri is None and glb is not None:
                src, start = path, glb[0] + offset
            elif isinstance(buri, str) and buri.startswith("data:"):
                yield i, io.BytesIO(base64.b64decode(buri.partition(",")[2])[offset:offset + length])
                continue
            elif isinstance(buri, str):
                src, found = named_file(path.parent, unquote(buri))
                if not found:
                    continue
                start = offset
            else:
                continue
            with open(src, "rb") as fh:
                fh.seek(start)
                yield i, io.BytesIO(fh.read(min(length, NAMED_LIMIT)))
        except (KeyError, IndexError, TypeError, ValueError, OSError):
            continue


def mesh_resolver(path: str | os.PathLike):
    """The trimesh resolver a mesh file's named files are read through: trimesh's own
    rules (:func:`named_file`: inside the mesh's folder only), each file read as a bounded
    regular file (``fileio.read_input``: an MTL linked to ``/dev/zero`` or a pipe is not
    read; :func:`texture_problems` says why it is missing)."""
    import trimesh

    from ..fileio import read_input

    class _Resolver(trimesh.resolvers.FilePathResolver):
        def get(self, name: str) -> bytes:
            f, found = named_file(Path(self.parent), name)
            if not found:
                raise FileNotFoundError(name)
            return read_input(f, "file", limit=NAMED_LIMIT)

    return _Resolver(str(path))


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


def pillow_refusal(exc: BaseException) -> str:
    """Why Pillow would not open an image, in words: its decompression-bomb limit (with
    the pixel count), or the error's type."""
    from PIL import Image

    if isinstance(exc, Image.DecompressionBombError):
        m = re.search(r"\((\d+) pixels\)", str(exc))
        limit = 2 * (Image.MAX_IMAGE_PIXELS or 0)
        size = f"{int(m.group(1)):,} pixels" if m else "more pixels"
        return f"is {size}, more than Pillow opens ({limit:,})"
    return f"cannot be read ({type(exc).__name__})"


def image_problem(source) -> str | None:
    """Why the image at ``source`` (a path or a readable) cannot be used as a texture, or
    None: unreadable, or larger than Pillow opens (its decompression-bomb limit)."""
    import warnings

    from PIL import Image

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(source):      # (reads the header: its size against Pillow's limit)
                pass
    except Exception as exc:
        return pillow_refusal(exc)
    return None


def _named_problem(mesh: Path, f: Path) -> str | None:
    """Why the file ``f`` named by ``mesh`` is not read: outside its folder, missing, not
    a regular file, or larger than ``NAMED_LIMIT``."""
    if not _inside(mesh.parent, f):
        return "lies outside the mesh's folder, where npr does not read"
    try:
        st = f.stat()
    except OSError:
        return "not found"
    if not stat.S_ISREG(st.st_mode):
        from ..fileio import file_kind

        return f"is {file_kind(st.st_mode)}, not a regular file"
    if st.st_size > NAMED_LIMIT:
        return f"is {st.st_size / 2**20:.0f} MB, larger than npr reads ({NAMED_LIMIT >> 20} MB)"
    return None


def texture_problems(path: str | os.PathLike) -> list[str]:
    """One line per file a mesh file names that cannot be used: outside the mesh's folder
    (never read), missing, not a regular file, too large, an image that cannot be read or
    is larger than Pillow opens -- and per image a glTF or GLB holds itself that cannot."""
    p = Path(path)
    problems = []
    mesh = p.name
    for f, role in mesh_files(p):
        kind, paren, rest = role.partition(" (")
        detail = paren.strip() + rest
        problem = _named_problem(p, f)
        if problem is None and kind == "texture":
            problem = image_problem(f)
        if problem is not None:
            tail = "; drawn without it" if kind == "texture" else ""
            problems.append(f"{mesh}: {kind} {f} {detail} {problem}{tail}".replace("  ", " "))
    if p.suffix.lower() in (".glb", ".gltf"):
        for i, data in _embedded_images(p):
            problem = image_problem(data)
            if problem is not None:
                problems.append(f"{mesh}: texture #{i} (embedded in {mesh}) {problem}; drawn without it")
    return problems


def mesh_fingerprint(mesh: str | os.PathLike | None) -> str:
    """The fingerprint of the files a mesh file names (``mesh_dependency_files``)."""
    return fingerprint(mesh_dependency_files(mesh)) if mesh else ""
