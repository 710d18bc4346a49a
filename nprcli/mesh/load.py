"""Reading a mesh file into ``MeshData``: the format checks, the plain OBJ and PLY readers
or trimesh, and the disk cache of loaded meshes (a file read once is read from the cache
after, :mod:`nprcli.meshcache`, which owns the cache's files).
"""

from __future__ import annotations

import os
import stat
import warnings
from pathlib import Path

import numpy as np

from ..errors import MeshError
from ..fileio import file_kind, file_sha256
from ..geometry.creases import MIN_LENGTH
from .build import _build
from .data import MESH_FORMATS, Material, MeshData, constant_row, constant_rows
from .scene import _plain_inputs, _scene_inputs


def load_mesh(path: str | os.PathLike, *, crease_angle: float = 40.0,
              crease_length: float = MIN_LENGTH) -> MeshData:
    """Load a mesh file (OBJ, PLY, STL, OFF, GLB/glTF) into :class:`MeshData` (through the
    disk cache of :mod:`nprcli.meshcache`: a file read before is not parsed again)."""
    from .. import meshcache

    p = Path(path)
    where = str(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise MeshError(f"mesh file not found: {where}", None, "check the path") from None
    except OSError as exc:
        raise MeshError(f"cannot read mesh file {where} ({exc.strerror or exc})", None, "check the file") from None
    if stat.S_ISDIR(st.st_mode):
        raise MeshError(f"mesh path is a folder, not a file: {where}", None, "give a mesh file")
    ext = p.suffix.lower()
    if ext not in MESH_FORMATS:
        raise MeshError(f"unsupported mesh format {ext or '(no extension)'!r}", where,
                        f"use one of {', '.join(MESH_FORMATS)}")
    if not stat.S_ISREG(st.st_mode):
        raise MeshError(f"mesh file {where} is {file_kind(st.st_mode)}, not a regular file", None,
                        "give a mesh file")
    if st.st_size == 0:
        raise MeshError("mesh file is empty", where, "re-export the mesh")
    from .files import mesh_resolver, texture_problems  # trimesh drops these quietly: say which and why

    sha = file_sha256(p)
    blob = _cache_key(p, sha, crease_angle, crease_length) if meshcache.folder() else None
    md = _from_cache(meshcache.load(blob), blob) if blob else None
    if md is not None:
        md.name, md.source, md.sha256 = p.stem, str(p.resolve()), sha
        md.warnings = texture_problems(p)
        return md
    plain = text = None
    if ext == ".obj":       # the plainest OBJs (scans) without trimesh or its per-line reader
        from ..objplain import read_plain_obj

        data = p.read_bytes()
        plain = read_plain_obj(data)
        if plain is None:
            text = _mesh_text(data, ext, where)
        del data
    elif ext == ".ply":     # binary PLY scans: positions and triangles as numpy records
        from ..plyplain import read_plain_ply

        plain = read_plain_ply(p.read_bytes())
    elif ext in (".off", ".stl"):
        text = _mesh_text(p.read_bytes(), ext, where)
    meta = dict(name=p.stem, source=str(p.resolve()), sha256=sha, crease_angle=crease_angle,
                crease_length=crease_length, where=where)
    if plain is not None:
        inputs = _plain_inputs(*plain, object_name=p.name, where=where)
        del plain
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                if text is None:
                    scene = trimesh_scene(p, resolver=mesh_resolver(p))
                else:          # text in another encoding than UTF-8, decoded here
                    import io

                    scene = trimesh_scene(io.StringIO(text), file_type=ext[1:], resolver=mesh_resolver(p))
                    text = None
        except Exception as exc:
            short = _short_vertex_line(p) if ext == ".obj" else None
            if short is not None:      # what an older trimesh fails on without saying
                raise MeshError(f"mesh has a vertex of fewer than three coordinates (line {short}: a 'v' line "
                                "with two numbers?)", where, "repair the mesh: every vertex needs x, y and z") from None
            msg = " ".join(str(exc).split())[:160] or type(exc).__name__
            raise MeshError(f"cannot read mesh ({msg})", where,
                            "check that the file is a valid " + ext[1:].upper() + " file") from None
        inputs = _scene_inputs(scene, where)
        del scene                 # the reader's own copies (PLY's raw elements) go before the build
    # the build is handed the only references to its inputs, so it drops each when done.
    # The hull is built beside it where the cache's writer will take it; with the cache
    # off a single view never asks for it (MeshData.view_points), and a framing over
    # several views builds it when it does -- no child process spending half a CPU-second
    # (scipy.spatial's import) beside a cold single render on a 2-core machine
    md = _build(inputs, hull_ahead=blob is not None, **meta)
    md.format = ext[1:]
    md.warnings = texture_problems(p)
    if blob:
        _to_cache(blob, md)
    return md


def _mesh_text(data: bytes, ext: str, where: str) -> str | None:
    """For the text formats (OBJ, OFF; STL unless it is binary): a MeshError when ``data``
    is not text (binary bytes: a NUL), the text decoded as Latin-1 when it is not UTF-8
    (comments and names written by older tools), None when UTF-8 (trimesh reads the file)."""
    if ext == ".stl" and len(data) >= 84:
        count = int.from_bytes(data[80:84], "little")
        if 84 + 50 * count == len(data):
            return None                           # a binary STL
    nul = data.find(b"\0")
    if nul >= 0:
        kind = ext[1:].upper()
        what = (f"neither a binary STL (its {len(data)} bytes do not fit the triangle count it states) nor a "
                "text STL" if ext == ".stl" else f"not a text {kind} file")
        raise MeshError(f"cannot read mesh ({what}: binary data at byte {nul})", where,
                        f"check that the file is a valid {kind} file")
    try:
        data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")
    return None


def trimesh_scene(source, **kw):
    """The file (a path, or an open text stream with ``file_type``) as a ``trimesh.Scene``,
    unprocessed (``load_scene`` from trimesh 4.6 on, ``load(force="scene")`` before)."""
    import trimesh

    if not hasattr(source, "read"):
        source = str(source)
    load = getattr(trimesh, "load_scene", None)
    if load is not None:
        return load(source, process=False, **kw)
    return trimesh.load(source, force="scene", process=False, **kw)


def _cache_key(p: Path, sha: str, crease_angle: float, crease_length: float) -> str:
    from .. import meshcache
    from .files import mesh_files

    deps = []
    for f, role in mesh_files(p):
        try:
            deps.append([f.name, role, file_sha256(f)])
        except OSError:
            deps.append([f.name, role, None])     # missing now: another key once it is back
    return meshcache.mesh_key(p, sha, deps, crease_angle, crease_length)


def _to_cache(blob: str, md: MeshData) -> None:
    from .. import meshcache

    arrays = {k: getattr(md, k) for k in meshcache.ARRAYS}
    constant = [k for k, a in arrays.items() if isinstance(a, np.ndarray) and constant_row(a) is not None]
    arrays.update({k: constant_row(arrays[k]) for k in constant})     # stored as their one row
    arrays["groups"] = np.asarray(md.material_groups(), dtype=np.int64).reshape(-1, 3)
    arrays["hull"] = md.hull_points          # framing needs it: no scipy import on a cache hit
    #                                           (taken by the writing thread: the render
    #                                            does not wait for the hull's child)
    textures = {i: np.asarray(m.texture.convert("RGBA")) for i, m in enumerate(md.materials)
                if m.texture is not None}
    meta = {"materials": [[m.name, [float(c) for c in m.base_color]] for m in md.materials],
            "objects": list(md.objects), "has_uv": bool(md.has_uv), "scale": float(md.scale),
            "crease_angle": float(md.crease_angle), "crease_length": float(md.crease_length),
            "uv_density": float(md.uv_density), "format": md.format, "constant": constant,
            "upright": md.up_evidence()}       # a few tens of ms at 1 M faces: not again on a hit
    meshcache.store(blob, arrays, textures, meta)


def _index_problem(hit: dict, n_materials: int) -> str | None:
    """What is out of range in a stored mesh (after its constant rows are expanded), or
    None: every render array one row per render vertex, every index inside what it
    indexes, every coordinate finite."""
    n, v = len(hit["r_positions"]), len(hit["vertices"])
    for k in ("r_vertex", "r_normals", "r_uvs", "r_colors", "r_ids"):
        if len(hit[k]) != n:
            return f"{k} has {len(hit[k])} rows for {n} render vertices"
    idx, rv = hit["r_indices"], hit["r_vertex"]
    if idx.size and (int(idx.min()) < 0 or int(idx.max()) >= n):
        return f"r_indices reach {int(idx.max())} of {n} render vertices"
    if rv.size and (int(rv.min()) < 0 or int(rv.max()) >= v):
        return f"r_vertex reaches {int(rv.max())} of {v} vertices"
    mats = hit["r_ids"][:, 1]
    if mats.size and (not np.all(np.isfinite(mats)) or mats.min() < 1 or mats.max() > n_materials):
        return f"a material id outside 1..{n_materials}"
    g = hit["groups"]
    if g.size and (g.min() < 0 or np.any(g[:, 0] + g[:, 1] > len(idx)) or g[:, 2].max() >= n_materials):
        return "a material group outside the faces or materials"
    if any(i < 0 or i >= n_materials for i in hit["textures"]):
        return "a texture of no material"
    for k in ("vertices", "r_positions", "hull", "center"):
        if not np.all(np.isfinite(hit[k])):
            return f"{k} not finite"
    return None


def _from_cache(hit: dict | None, blob: str = "") -> MeshData | None:
    from .. import meshcache

    if hit is None:
        return None
    try:
        meta = hit["meta"]
        n = len(hit["r_positions"])
        for k in meta["constant"]:
            if k not in meshcache.ARRAYS or len(hit[k]) != 1:
                raise ValueError(f"{k} is no constant row")
            hit[k] = constant_rows(hit[k][0], n)
        problem = _index_problem(hit, len(meta["materials"]))
        if problem:
            raise ValueError(problem)
        materials = []
        for i, (name, color) in enumerate(meta["materials"]):
            tex = hit["textures"].get(i)
            if tex is not None:
                from PIL import Image

                tex = Image.fromarray(np.ascontiguousarray(tex), "RGBA")
            materials.append(Material(name=str(name), base_color=tuple(float(c) for c in color), texture=tex))
        md = MeshData(name="", source=None, sha256=None, materials=materials, objects=list(meta["objects"]),
                      has_uv=bool(meta["has_uv"]), scale=float(meta["scale"]),
                      crease_angle=float(meta["crease_angle"]), crease_length=float(meta["crease_length"]),
                      uv_density=float(meta["uv_density"]), format=meta["format"],
                      **{k: hit[k] for k in meshcache.ARRAYS})   # read fresh: no copy
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        if blob:
            meshcache.rejected(blob, str(exc) if isinstance(exc, ValueError) else f"meta lacks {exc}")
        return None
    md._cache["groups"] = [tuple(int(x) for x in g) for g in hit["groups"]]
    md._cache[("hull",)] = np.array(hit["hull"])
    if isinstance(meta.get("upright"), dict):
        md._cache[("upright",)] = meta["upright"]
    return md


def _short_vertex_line(path: Path) -> int | None:
    """The number of the first ``v`` line of an OBJ with fewer than three numbers, or None."""
    try:
        with open(path, "rb") as fh:
            for k, line in enumerate(fh, 1):
                if line.startswith(b"v ") and len(line.split()) < 4:
                    return k
    except OSError:
        return None
    return None

