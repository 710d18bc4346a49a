"""Meshes: files -> GPU-ready arrays.  Knows nothing of OpenGL.

Loading walks the trimesh scene graph (node transforms and instancing applied), so
multi-part assemblies keep an object id per instance and a material id per
material, with each material's base colour and base-colour texture.

Two views of the same surface are kept:

* the *topology* mesh -- vertices welded by position (UV seams and split normals
  merged away), used for every topological computation (feature edges,
  curvature, contours);
* the *render* mesh -- one vertex per distinct (smoothing group, UV, colour), with
  smooth normals split at creases (sharper than ``crease_angle``, see
  :mod:`nprcli.geometry.creases`) and never shared
  across objects.

Everything is normalised to the unit sphere around the bounding-box centre.  A file
read once is read from the disk cache after (:mod:`nprcli.meshcache`).

Long module: reading a file, building its arrays and storing them in the cache are one
path, read top to bottom; the cache's own file handling lives in ``meshcache``.
"""

from __future__ import annotations

import functools
import os
import stat
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..beside import Building, Failed, Forked
from ..errors import MeshError
from ..fileio import file_kind, file_sha256
from ..geometry.creases import MIN_LENGTH
from ..geometry.normals import smooth_normals_with_creases, unit_face_normals
from ..geometry.weld import unique_ints, unique_rows, weld

MESH_FORMATS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
# formats whose up axis is a convention: (axis, why) -- the prior of camera.up = "auto",
# which the geometry overrules on clear evidence (MeshData.up_auto).  PLY, OBJ and OFF
# files come both ways in the wild: +Y (the render frame) is their prior.
UP_CONVENTIONS = {
    "stl": ("z", "STL files are +Z up by the 3D-printing and CAD convention"),
    "glb": ("y", "glTF is +Y up by its specification"),
    "gltf": ("y", "glTF is +Y up by its specification"),
}
#: formats whose convention is a specification: the geometry overrules it only where the
#: object cannot rest that way and another axis is a clear, flat base
STRICT_UP = ("glb", "gltf")
DEFAULT_COLOR = (0.80, 0.80, 0.80, 1.0)
#: meshes with more vertices are framed by their convex hull's vertices
HULL_FROM = 20000


@dataclass
class Material:
    name: str
    base_color: tuple[float, float, float, float] = DEFAULT_COLOR
    texture: object | None = None  # PIL.Image (RGBA), origin top-left as stored in the file


@dataclass
class MeshData:
    name: str
    source: str | None
    sha256: str | None
    # topology (welded)
    vertices: np.ndarray          # (V,3) float64, normalised
    r_vertex: np.ndarray          # (N,) int32: the topology vertex of each render vertex
    # faces (F,3) int64, face_object and face_material (F,) int32 1-based, face_normals (F,3)
    # and vertex_normals (V,3): properties, derived from these arrays when first asked for
    # render arrays (same face order as `faces`)
    r_positions: np.ndarray       # (N,3) float32
    r_normals: np.ndarray         # (N,3) float32
    r_uvs: np.ndarray             # (N,2) float32 (zeros where the mesh has none)
    r_colors: np.ndarray          # (N,4) float32 vertex colour x material colour
    r_ids: np.ndarray             # (N,3) float32 (object id, material id, 1 where the UV is the mesh's own)
    r_indices: np.ndarray         # (F,3) uint32
    materials: list[Material] = field(default_factory=list)
    objects: list[str] = field(default_factory=list)
    has_uv: bool = False
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale: float = 1.0
    crease_angle: float = 40.0
    crease_length: float = MIN_LENGTH
    uv_density: float = 1.0       # model units per UV unit (sqrt of surface area / UV area)
    format: str | None = None     # the file's format ('stl', 'obj', 'glb', ...); None in memory
    warnings: list = field(default_factory=list)   # problems that did not stop loading (textures)
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def n_faces(self) -> int:
        return int(len(self.r_indices))

    @property
    def faces(self) -> np.ndarray:
        """(F,3) int64 faces of the topology mesh: each render face's corners mapped to
        their topology vertices.  Derived when first asked for and kept (line work,
        curvature and the per-mesh analyses use it; a raster frame and the view search do
        not: 27 MB at 1.1 M faces not held for them)."""
        # (indexing, not np.take: no int64 copy of the uint32 indices)
        return self.derived(("faces",), lambda: self.r_vertex[self.r_indices].astype(np.int64))

    @property
    def face_object(self) -> np.ndarray:
        """(F,) int32 1-based object of each face (from its render vertices' ids: a render
        vertex belongs to one object and one material)."""
        return self.derived(("face_object",), lambda: self._face_id(0))

    @property
    def face_material(self) -> np.ndarray:
        """(F,) int32 1-based material of each face; see :attr:`face_object`."""
        return self.derived(("face_material",), lambda: self._face_id(1))

    def _face_id(self, column: int) -> np.ndarray:
        return self.r_ids[:, column][self.r_indices[:, 0]].astype(np.int32)

    def derived(self, key: tuple, build):
        """Data derived from this mesh (feature edges, curvature, ...): ``build()`` once
        per ``key``, kept as long as the mesh.  The one per-mesh cache of npr.  A build
        that raises is not run again for this mesh: every later call raises the same
        error (a batch's frames of a mesh fail at once instead of each repeating the
        analysis)."""
        hit = self._cache.get(key)
        if isinstance(hit, Building):
            try:
                hit = self._cache[key] = hit.value()
            except Exception as exc:
                self._cache[key] = Failed(exc)
                raise
        if hit is None:
            try:
                hit = self._cache[key] = build()
            except Exception as exc:
                self._cache[key] = Failed(exc)
                raise
        if isinstance(hit, Failed):
            raise hit.error
        return hit

    @property
    def face_normals(self) -> np.ndarray:
        """(F,3) float64 unit face normals of the topology mesh.  Computed when first
        asked for: line work, curvature and the view search use them, a raster frame does
        not (40 MB with the vertex normals at 1.1 M faces, not kept or cached unused)."""
        return self._normals()[0]

    @property
    def vertex_normals(self) -> np.ndarray:
        """(V,3) float64 area-weighted smooth normals of the topology mesh (no crease
        split); see :attr:`face_normals`."""
        return self._normals()[1]

    def _normals(self) -> tuple[np.ndarray, np.ndarray]:
        return self.derived(("normals",), lambda: topology_normals(self.vertices, self.faces))

    def one_id(self) -> bool:
        """Whether every face has the same object and the same material id (then no
        G-buffer id edge can exist inside the mesh)."""
        def build():      # every render vertex is some face's: its ids are the faces'
            ids = self.r_ids[:, :2]
            return bool(len(ids) == 0 or (ids == ids[0]).all())
        return self.derived(("one-id",), build)

    def material_groups(self) -> list[tuple[int, int, int]]:
        """(first face, face count, material index) runs, faces sorted by material."""
        return self._cache["groups"]

    def up_convention(self) -> tuple[str, str] | None:
        """(axis, why) when the file format fixes the up axis (:data:`UP_CONVENTIONS`), else None."""
        return UP_CONVENTIONS.get(self.format or "")

    def up_evidence(self) -> dict:
        """{axis: measures} of how the mesh rests with each signed axis up
        (:func:`nprcli.geometry.upright.evidence`; stored with the mesh in the disk cache)."""
        from ..geometry import upright

        return self.derived(("upright",), lambda: upright.evidence(self.vertices, self.r_indices, self.r_vertex))

    def up_auto(self) -> tuple[str, str]:
        """(axis, why) of camera.up = 'auto': the axis the geometry rests on, with the file
        format's convention (else +Y) as the prior it leaves only on clear evidence."""
        from ..geometry import upright

        convention = self.up_convention()
        prior = convention[0] if convention else "y"
        axis, why = upright.choose(self.up_evidence(), prior, strict=self.format in STRICT_UP)
        if axis == prior and convention:
            return axis, f"{convention[1]}; {why}"
        return axis, why

    def hull_points(self) -> np.ndarray:
        """Points whose projection frames the mesh (H, 3), normalised frame: the convex
        hull's vertices, or all vertices for a small or flat mesh (as cheap to project)."""
        return self.derived(("hull",), lambda: hull_points_of(self.vertices))

    def summary(self) -> dict:
        return {
            "name": self.name, "faces": self.n_faces, "vertices": int(len(self.vertices)),
            "render_vertices": int(len(self.r_positions)), "objects": len(self.objects),
            "materials": len(self.materials), "has_uv": self.has_uv, "format": self.format,
        }


# --------------------------------------------------------------------------- loading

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
    # the build is handed the only references to its inputs, so it drops each when done
    md = _build(inputs, **meta)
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
    arrays["hull"] = md.hull_points()        # framing needs it: no scipy import on a cache hit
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


def from_trimesh(obj, *, name: str = "mesh", crease_angle: float = 40.0,
                 crease_length: float = MIN_LENGTH) -> MeshData:
    """Build MeshData from an in-memory trimesh.Trimesh or trimesh.Scene."""
    import trimesh

    scene = obj if isinstance(obj, trimesh.Scene) else trimesh.Scene(obj)
    return from_scene(scene, name=name, source=None, sha256=None, crease_angle=crease_angle,
                      crease_length=crease_length, where=name)


def _material_of(visual) -> tuple[object | None, tuple, object | None]:
    """(identity key, base colour rgba floats, texture PIL image) of a visual."""
    mat = getattr(visual, "material", None)
    if mat is None:
        return None, DEFAULT_COLOR, None
    color, tex = None, None
    factor = getattr(mat, "baseColorFactor", None)
    pbr_tex = getattr(mat, "baseColorTexture", None)
    if factor is not None or pbr_tex is not None:
        # glTF: the factor is optional (default 1) -- a texture alone is the base colour
        color = np.asarray(factor if factor is not None else (1.0, 1.0, 1.0, 1.0), dtype=np.float64)
        if color.max() > 1.0:
            color = color / 255.0
        tex = pbr_tex
    else:
        diffuse = getattr(mat, "diffuse", None)
        if diffuse is not None:
            color = np.asarray(diffuse, dtype=np.float64) / 255.0
        tex = getattr(mat, "image", None)
    if color is None or color.size < 3:
        color = np.asarray(DEFAULT_COLOR)
    if color.size == 3:
        color = np.append(color, 1.0)
    if _is_placeholder(mat, color, tex):
        # trimesh's stand-in for "no material given" (e.g. an OBJ with UVs and no mtllib):
        # a mid grey and a 2x2 grey image -- use npr's neutral default instead
        return mat, DEFAULT_COLOR, None
    return mat, tuple(float(c) for c in color[:4]), tex


def _is_placeholder(mat, color, tex) -> bool:
    if getattr(mat, "baseColorFactor", None) is not None or getattr(mat, "baseColorTexture", None) is not None:
        return False
    if not np.allclose(color[:3], 102 / 255.0, atol=1e-3):
        return False
    if tex is None:
        return True
    try:
        w, h = tex.size
        if w * h > 16:
            return False
        px = np.asarray(tex.convert("RGB")).reshape(-1, 3)
        return bool(np.all(px == px[0]))
    except Exception:
        return False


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


def _check_part(v: np.ndarray, f: np.ndarray, where: str) -> None:
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"mesh has vertices of {v.shape[1] if v.ndim == 2 else v.ndim} coordinates, not three "
                        "(a 'v' line with two numbers?)", where, "repair the mesh: every vertex needs x, y and z")
    if f.ndim != 2 or f.shape[1] != 3:
        raise MeshError("mesh has faces that are not triangles", where, "repair the mesh")
    if not np.all(np.isfinite(v)):
        raise MeshError("mesh has NaN or infinite vertex coordinates", where,
                        "repair the mesh (e.g. remove the broken vertices) and export it again")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError("mesh has faces that index missing vertices", where, "repair the mesh")


def _plain_inputs(v: np.ndarray, f: np.ndarray, *, object_name: str, where: str) -> dict:
    """The build's inputs for one part without materials, UVs or colours
    (:mod:`nprcli.objplain`, :mod:`nprcli.plyplain`): what :func:`_scene_inputs` makes of trimesh's scene of the
    same file."""
    _check_part(v, f, where)
    ones = _same_id(1, len(f))
    return dict(verts=v, faces=f, uvs=None, colors=None, face_object=ones, face_material=ones,
                materials=[Material(name="material0", base_color=DEFAULT_COLOR, texture=None)],
                objects=[object_name], uv_mask=None)


def from_scene(scene, *, name: str, source: str | None, sha256: str | None,
               crease_angle: float, where: str, crease_length: float = MIN_LENGTH) -> MeshData:
    """MeshData of a trimesh.Scene (every triangle mesh of its graph, placed)."""
    return _build(_scene_inputs(scene, where), name=name, source=source, sha256=sha256,
                  crease_angle=crease_angle, crease_length=crease_length, where=where)


def _scene_inputs(scene, where: str) -> dict:
    """The build's inputs of a trimesh.Scene: its parts' vertices and faces joined, with
    per-face object and material ids, UVs, vertex colours and the materials."""
    import trimesh

    pos_parts, face_parts, uv_parts, col_parts, obj_parts, mat_parts = [], [], [], [], [], []
    part_sizes: list[int] = []
    materials: list[Material] = []
    mat_index: dict[int, int] = {}
    objects: list[str] = []
    any_uv = False
    offset = 0
    saw_points = False
    for node in scene.graph.nodes_geometry:
        transform, gname = scene.graph[node]
        geom = scene.geometry.get(gname)
        if not isinstance(geom, trimesh.Trimesh):
            if geom is not None and hasattr(geom, "vertices"):
                saw_points = True
            continue
        v = np.asarray(geom.vertices, dtype=np.float64)
        f = np.asarray(geom.faces, dtype=np.int64)
        if len(f) == 0 or len(v) == 0:
            continue
        _check_part(v, f, where)
        t = np.asarray(transform, dtype=np.float64)
        if not np.array_equal(t, np.eye(4)):     # (no copy of a large mesh placed as it is)
            v = v @ t[:3, :3].T + t[:3, 3]
        if np.linalg.det(t[:3, :3]) < 0:  # mirrored instance: keep faces outward
            f = f[:, ::-1]
        visual = geom.visual
        key, color, tex = (None, DEFAULT_COLOR, None)
        uv = None
        vcol = None
        if getattr(visual, "kind", None) == "texture":
            key, color, tex = _material_of(visual)
            if getattr(visual, "uv", None) is not None and len(visual.uv) == len(v):
                uv = np.asarray(visual.uv, dtype=np.float64)
                if not np.all(np.isfinite(uv)):
                    uv = None
        elif getattr(visual, "kind", None) in ("vertex", "face"):
            try:
                vc = np.asarray(visual.vertex_colors, dtype=np.float64) / 255.0
                if len(vc) == len(v):
                    vcol = vc
            except Exception:
                vcol = None
        mkey = id(key) if key is not None else -1
        if mkey not in mat_index:
            mname = getattr(key, "name", None) or f"material{len(materials)}"
            materials.append(Material(name=str(mname), base_color=color, texture=_to_rgba(tex)))
            mat_index[mkey] = len(materials)
        mid = mat_index[mkey]
        objects.append(str(node))
        oid = len(objects)
        pos_parts.append(v)
        face_parts.append(f + offset if offset else f)
        if uv is not None:
            any_uv = True
            uv_parts.append(uv)
        else:
            uv_parts.append(None)
        col_parts.append(vcol)
        obj_parts.append(_same_id(oid, len(f)))
        mat_parts.append(_same_id(mid, len(f)))
        part_sizes.append(len(v))
        offset += len(v)
    if not pos_parts:
        if saw_points:
            raise MeshError("file holds a point cloud, not a surface (no faces)", where,
                            "give a mesh with triangles; reconstruct a surface from the points first")
        raise MeshError("mesh has no faces", where, "give a file that holds a triangle mesh")
    def joined(parts):
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    verts = joined(pos_parts)
    faces = joined(face_parts)
    del pos_parts[:], face_parts[:]
    uvs = has_uv_vertex = None
    if any_uv:
        uvs = joined([u if u is not None else np.zeros((n, 2)) for u, n in zip(uv_parts, part_sizes)])
        has_uv_vertex = np.concatenate([np.full(n, u is not None) for u, n in zip(uv_parts, part_sizes)])
    colors = None                         # all white unless a part has vertex colours
    if any(c is not None for c in col_parts):
        colors = joined([c if c is not None else np.ones((n, 4)) for c, n in zip(col_parts, part_sizes)])
    return dict(verts=verts, faces=faces, uvs=uvs, colors=colors, face_object=joined(obj_parts),
                face_material=joined(mat_parts), materials=materials, objects=objects,
                uv_mask=has_uv_vertex if any_uv else None)


def _same_id(value: int, n: int) -> np.ndarray:
    """(n,) int32 of one id, as a read-only view of one value (a part's per-face ids:
    the build takes rows of them, and keeps them views while they stay one value)."""
    return np.broadcast_to(np.int32(value), (n,))


def _is_same_id(ids: np.ndarray) -> bool:
    """Whether ``ids`` is a :func:`_same_id` view."""
    return ids.ndim == 1 and ids.strides == (0,)


def constant_rows(row, n: int) -> np.ndarray:
    """(n, k) float32 rows all equal to ``row``, as a read-only view of one row: a render
    array that does not vary over the mesh (no UVs, one material and no vertex colours,
    one object).  The cache stores the row, and the GPU reads it as one constant."""
    return np.broadcast_to(np.asarray(row, np.float32).reshape(1, -1), (n, np.size(row)))


def constant_row(a: np.ndarray) -> np.ndarray | None:
    """The (1, k) row of a :func:`constant_rows` view, else None."""
    return a[:1] if a.ndim == 2 and len(a) and a.strides[0] == 0 else None


def _rows(ids: np.ndarray, sel: np.ndarray) -> np.ndarray:
    """``ids[sel]``, a view of one value again where ``ids`` is one (:func:`_same_id`)."""
    if _is_same_id(ids):
        return _same_id(int(ids[0]) if len(ids) else 0, len(sel))
    return ids[sel]


def _to_rgba(tex):
    if tex is None:
        return None
    try:
        from PIL import Image

        if isinstance(tex, Image.Image):
            return tex.convert("RGBA")
    except Exception:
        pass
    return None


# --------------------------------------------------------------------------- processing

def hull_points_of(vertices: np.ndarray) -> np.ndarray:
    """:meth:`MeshData.hull_points` of these vertices."""
    pts = vertices
    if len(pts) > HULL_FROM:
        from scipy.spatial import ConvexHull, QhullError

        try:
            pts = vertices[ConvexHull(vertices).vertices]
        except (QhullError, ValueError):
            pass
    return np.ascontiguousarray(pts, dtype=np.float64)


def topology_normals(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit face normals (F,3), area-weighted unit vertex normals (V,3)) of the faces ``f``
    over ``v``, float64; every face has a nonzero area (the build drops the others)."""
    fn, area2 = unit_face_normals(v, f)
    vnorm = np.stack([np.bincount(f.reshape(-1), weights=np.repeat(fn[:, j] * area2, 3), minlength=len(v))
                      for j in range(3)], axis=1)
    vnorm /= np.maximum(np.linalg.norm(vnorm, axis=1, keepdims=True), 1e-30)
    return fn, vnorm


def _radius(verts: np.ndarray, center: np.ndarray) -> tuple[float, float]:
    """The largest distance of ``verts`` from ``center`` as (s, k), the distance being
    s * k: coordinates near 1e308 square past the largest float (and the distance itself
    may be past it), so the offsets are divided by their largest component s first."""
    scale = float(np.max(np.abs(verts - center))) if len(verts) else 0.0
    if not np.isfinite(scale) or scale <= 0:
        return scale, 1.0
    return scale, float(np.linalg.norm((verts - center) / scale, axis=1).max())


def build_mesh_data(verts, faces, uvs, colors, face_object, face_material, materials, objects, *,
                    name, source, sha256, crease_angle=40.0, crease_length=MIN_LENGTH, where="mesh",
                    uv_mask=None) -> MeshData:
    """Normalise, weld, drop degenerate faces, split normals; see the module docstring.

    ``uvs`` (V,2) or None; ``uv_mask`` (V,) marks vertices whose UVs are the mesh's
    own (parts without UVs in a mixed scene); ``colors`` (V,4) vertex colours, or None
    (white).
    """
    return _build(dict(verts=verts, faces=faces, uvs=uvs, colors=colors, face_object=face_object,
                       face_material=face_material, materials=materials, objects=objects, uv_mask=uv_mask),
                  name=name, source=source, sha256=sha256, crease_angle=crease_angle,
                  crease_length=crease_length, where=where)


def _build(inputs: dict, *, name, source, sha256, crease_angle=40.0, crease_length=MIN_LENGTH,
           where="mesh") -> MeshData:
    """:func:`build_mesh_data` of ``inputs`` (its arguments by name), which it empties: a
    caller that holds no other reference to the arrays lets the build free the source
    vertices after the weld, and the source faces too where no UVs or colours need them
    (80 MB at two million faces)."""
    verts, faces, uvs, colors, face_object, face_material, materials, objects, uv_mask = (
        inputs.pop(k) for k in ("verts", "faces", "uvs", "colors", "face_object", "face_material",
                                "materials", "objects", "uv_mask"))
    if uvs is not None and uv_mask is None:
        uv_mask = np.ones(len(verts), bool)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    center = lo / 2.0 + hi / 2.0                # (no overflow near the largest floats)
    spread, k = _radius(verts, center)
    if not np.isfinite(spread) or spread <= 0:
        raise MeshError("mesh has zero extent (all vertices coincide)", where, "give a real surface")
    with np.errstate(over="ignore"):
        radius = spread * k                     # (inf past the largest float: kept, never divided by)
    # welded topology
    wv, inv = weld((verts - center) / spread / k, 2.0**-21)   # about 5e-7 of the bounding radius
    del verts
    # topology indices in int32 through the build (half the bytes of every per-corner
    # array); keys that combine two indices are widened where they are made
    itype = np.int32 if len(wv) < 2**31 - 1 else np.int64
    wf = np.take(inv.astype(itype), faces)
    del inv
    # the corners' source vertices are needed later only for UVs and colours
    per_source = uvs is not None or colors is not None or uv_mask is not None
    if not per_source:
        faces = None
    fn, area2 = unit_face_normals(wv, wf)       # zero rows where the area is zero
    keep = (area2 > 1e-14) & (wf[:, 0] != wf[:, 1]) & (wf[:, 1] != wf[:, 2]) & (wf[:, 2] != wf[:, 0])
    if not keep.any():
        raise MeshError("mesh has only zero-area faces", where, "give a mesh with real triangles")
    if uvs is None:
        area2 = None                            # (the UV density's only other use)
    # the faces kept, sorted by material so each material draws as one range (one copy)
    sel = np.flatnonzero(keep)
    del keep
    if not _is_same_id(face_material):
        sel = sel[np.argsort(face_material[sel], kind="stable")]
    if len(sel) < len(wf) or np.any(sel[1:] < sel[:-1]):
        wf = wf[sel]
        if area2 is not None:
            area2 = area2[sel]
        if faces is not None:
            faces = faces[sel]
        fn = fn[sel]
        face_object, face_material = _rows(face_object, sel), _rows(face_material, sel)
    del sel
    # drop welded vertices no face uses
    used = np.zeros(len(wv), bool)
    used[wf.reshape(-1)] = True
    remap = np.cumsum(used, dtype=itype)
    remap -= 1
    wv = wv[used]
    wf = remap[wf]                              # (np.take: an int64 copy of the indices)
    del used, remap
    # the framing's convex hull (scipy's import and qhull, ~0.7 s at 1 M faces) beside the
    # normals and render vertices: in a forked process, which keeps scipy.spatial out of
    # this one, or on a thread (both mostly outside the GIL)
    hull = None
    if len(wv) > HULL_FROM:
        hull = Forked.start(functools.partial(hull_points_of, wv))

    labels, group_normals = smooth_normals_with_creases(wv, wf, fn, face_object, crease_angle, crease_length)

    del fn

    corner_orig = faces.reshape(-1) if faces is not None else None
    # one render vertex per distinct (normal group, material, uv, colour); groups never
    # span objects.  Per-corner values are gathered only where a key needs them.
    # (a group is one object's: face_object follows the render vertices' ids)
    nm = int(face_material.max()) + 1
    key = labels.astype(np.int32 if (int(labels.max()) + 1) * nm < 2**31 else np.int64)
    k3 = key.reshape(-1, 3)                     # per face: no per-corner repeat of its ids
    k3 *= nm
    k3 += face_material[:, None]
    del k3
    cols = [key]
    del key
    if uvs is not None:
        quv = np.round(uvs * 2**20).astype(np.int64)
        cols += [quv[:, 0][corner_orig], quv[:, 1][corner_orig]]
        del quv
    if colors is not None:
        vq = np.round(colors * 255).astype(np.int64)
        if np.any(vq != 255):
            vq = ((vq[:, 0] * 256 + vq[:, 1]) * 256 + vq[:, 2]) * 256 + vq[:, 3]
            cols.append(vq[corner_orig])
        del vq
    if len(cols) == 1:
        first, rinv = unique_ints(cols[0], np.uint32)     # the inverse is r_indices' type
    else:
        first, rinv = unique_rows(np.column_stack(cols))
    del cols
    rinv = rinv.reshape(-1)
    c_first = first
    # the source vertex and face of each render vertex
    c_orig = corner_orig[c_first] if corner_orig is not None else None
    c_face = c_first // 3
    c_mat = _rows(face_material, c_face)         # one value stays one (constant colours, ids)
    r_vertex = np.take(wf.reshape(-1), c_first).astype(np.int32)
    del wf                                      # (MeshData derives the faces from r_vertex)
    r_positions = np.take(wv, r_vertex, axis=0).astype(np.float32)
    r_normals = np.take(group_normals, labels[c_first], axis=0).astype(np.float32)
    del labels, group_normals
    # what does not vary over the mesh is one row (constant_rows): 20 MB of the 47 MB of
    # render arrays at 1.1 M faces of a scan, on the host and again in llvmpipe's copy
    n = len(c_first)
    r_uvs = (np.take(uvs, c_orig, axis=0).astype(np.float32) if uvs is not None
             else constant_rows((0.0, 0.0), n))
    # (float64 only where vertex colours multiply in: the product is rounded once)
    mat_colors = np.array([m.base_color for m in materials], dtype=np.float64 if colors is not None else np.float32)
    if colors is None and _is_same_id(c_mat):
        r_colors = constant_rows(mat_colors[int(c_mat[0]) - 1], n)
    else:
        r_colors = np.take(mat_colors, c_mat - 1, axis=0)
        if colors is not None:
            r_colors = np.take(colors, c_orig, axis=0) * r_colors
        r_colors = r_colors.astype(np.float32, copy=False)
    one_uv = uv_mask is None or bool(uv_mask.all())
    if _is_same_id(face_object) and _is_same_id(c_mat) and one_uv:
        r_ids = constant_rows((face_object[0], c_mat[0], float(uv_mask is not None)), n)
    else:
        c_hasuv = uv_mask[c_orig] if uv_mask is not None else np.zeros(n, bool)
        r_ids = np.column_stack([face_object[c_face], c_mat, c_hasuv]).astype(np.float32)
    r_indices = rinv.reshape(-1, 3).astype(np.uint32, copy=False)
    del rinv

    groups = []
    bounds = (np.flatnonzero(np.diff(face_material)) + 1 if not _is_same_id(face_material)
              else np.zeros(0, np.int64))
    starts = np.concatenate([[0], bounds])
    ends = np.concatenate([bounds, [len(face_material)]])
    for s, e in zip(starts, ends):
        groups.append((int(s), int(e - s), int(face_material[s]) - 1))

    md = MeshData(
        name=name, source=source, sha256=sha256,
        vertices=wv, r_vertex=r_vertex, r_positions=r_positions, r_normals=r_normals, r_uvs=r_uvs,
        r_colors=r_colors, r_ids=r_ids,
        r_indices=r_indices, materials=materials, objects=objects, has_uv=uvs is not None,
        center=center, scale=radius, crease_angle=float(crease_angle), crease_length=float(crease_length),
    )
    md._cache["groups"] = groups
    if hull is not None:
        md._cache[("hull",)] = hull
    if uvs is not None:
        # how large one UV unit is on the surface, so textures applied through the mesh's
        # UVs get the same density in model units whatever the atlas' scale
        ru = r_uvs[r_indices]
        e1, e2 = ru[:, 1] - ru[:, 0], ru[:, 2] - ru[:, 0]
        auv = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        face_uv = uv_mask[faces].all(axis=1)
        a_uv = float(auv[face_uv].sum())
        a_model = float(0.5 * area2[face_uv].sum())
        if a_uv > 1e-12 and a_model > 0:
            md.uv_density = float(np.sqrt(a_model / a_uv))
    return md
