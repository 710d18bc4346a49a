"""Meshes: files -> GPU-ready arrays.  Knows nothing of OpenGL.

Loading walks the trimesh scene graph (node transforms and instancing applied), so
multi-part assemblies keep an object id per instance and a material id per
material, with each material's base colour and base-colour texture.

Two views of the same surface are kept:

* the *topology* mesh -- vertices welded by position (UV seams and split normals
  merged away), used for every topological computation (feature edges,
  curvature, contours);
* the *render* mesh -- one vertex per distinct (smoothing group, UV, colour), with
  smooth normals split at creases sharper than ``crease_angle`` and never shared
  across objects.

Everything is normalised to the unit sphere around the bounding-box centre.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import MeshError

MESH_FORMATS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
DEFAULT_COLOR = (0.80, 0.80, 0.80, 1.0)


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
    faces: np.ndarray             # (F,3) int64
    face_object: np.ndarray       # (F,) int32, 1-based
    face_material: np.ndarray     # (F,) int32, 1-based
    vertex_normals: np.ndarray    # (V,3) area-weighted smooth normals (no crease split)
    face_normals: np.ndarray      # (F,3)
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
    crease_angle: float = 30.0
    uv_density: float = 1.0       # model units per UV unit (sqrt of surface area / UV area)
    warnings: list = field(default_factory=list)   # problems that did not stop loading (textures)
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def n_faces(self) -> int:
        return int(len(self.faces))

    def derived(self, key: tuple, build):
        """Data derived from this mesh (feature edges, curvature, ...): ``build()`` once
        per ``key``, kept as long as the mesh.  The one per-mesh cache of npr."""
        hit = self._cache.get(key)
        if hit is None:
            hit = self._cache[key] = build()
        return hit

    def material_groups(self) -> list[tuple[int, int, int]]:
        """(first face, face count, material index) runs, faces sorted by material."""
        return self._cache["groups"]

    def summary(self) -> dict:
        return {
            "name": self.name, "faces": self.n_faces, "vertices": int(len(self.vertices)),
            "render_vertices": int(len(self.r_positions)), "objects": len(self.objects),
            "materials": len(self.materials), "has_uv": self.has_uv,
        }


def file_sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# --------------------------------------------------------------------------- loading

def load_mesh(path: str | os.PathLike, *, crease_angle: float = 30.0) -> MeshData:
    """Load a mesh file (OBJ, PLY, STL, OFF, GLB/glTF) into :class:`MeshData`."""
    import trimesh

    p = Path(path)
    where = str(path)
    if not p.exists():
        raise MeshError(f"mesh file not found: {where}", None, "check the path")
    if p.is_dir():
        raise MeshError(f"mesh path is a folder, not a file: {where}", None, "give a mesh file")
    ext = p.suffix.lower()
    if ext not in MESH_FORMATS:
        raise MeshError(f"unsupported mesh format {ext or '(no extension)'!r}", where,
                        f"use one of {', '.join(MESH_FORMATS)}")
    if p.stat().st_size == 0:
        raise MeshError("mesh file is empty", where, "re-export the mesh")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = trimesh.load_scene(str(p), process=False)
    except Exception as exc:
        msg = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise MeshError(f"cannot read mesh ({msg})", where,
                        "check that the file is a valid " + ext[1:].upper() + " file") from None
    md = from_scene(scene, name=p.stem, source=str(p.resolve()), sha256=file_sha256(p),
                    crease_angle=crease_angle, where=where)
    from .inputs import texture_problems   # trimesh drops these quietly: say which and why

    md.warnings = texture_problems(p)
    return md


def from_trimesh(obj, *, name: str = "mesh", crease_angle: float = 30.0) -> MeshData:
    """Build MeshData from an in-memory trimesh.Trimesh or trimesh.Scene."""
    import trimesh

    scene = obj if isinstance(obj, trimesh.Scene) else trimesh.Scene(obj)
    return from_scene(scene, name=name, source=None, sha256=None, crease_angle=crease_angle, where=name)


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


def from_scene(scene, *, name: str, source: str | None, sha256: str | None,
               crease_angle: float, where: str) -> MeshData:
    import trimesh

    pos_parts, face_parts, uv_parts, col_parts, obj_parts, mat_parts = [], [], [], [], [], []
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
        if not np.all(np.isfinite(v)):
            raise MeshError("mesh has NaN or infinite vertex coordinates", where,
                            "repair the mesh (e.g. remove the broken vertices) and export it again")
        if f.min() < 0 or f.max() >= len(v):
            raise MeshError("mesh has faces that index missing vertices", where, "repair the mesh")
        t = np.asarray(transform, dtype=np.float64)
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
        face_parts.append(f + offset)
        if uv is not None:
            any_uv = True
            uv_parts.append(uv)
        else:
            uv_parts.append(None)
        col_parts.append(vcol if vcol is not None else np.ones((len(v), 4)))
        obj_parts.append(np.full(len(f), oid, dtype=np.int32))
        mat_parts.append(np.full(len(f), mid, dtype=np.int32))
        offset += len(v)
    if not pos_parts:
        if saw_points:
            raise MeshError("file holds a point cloud, not a surface (no faces)", where,
                            "give a mesh with triangles; reconstruct a surface from the points first")
        raise MeshError("mesh has no faces", where, "give a file that holds a triangle mesh")
    verts = np.concatenate(pos_parts)
    faces = np.concatenate(face_parts)
    uvs = np.concatenate([u if u is not None else np.zeros((len(p), 2))
                          for u, p in zip(uv_parts, pos_parts)])
    has_uv_vertex = np.concatenate([np.full(len(p), u is not None) for u, p in zip(uv_parts, pos_parts)])
    colors = np.concatenate(col_parts)
    face_object = np.concatenate(obj_parts)
    face_material = np.concatenate(mat_parts)
    return build_mesh_data(verts, faces, uvs if any_uv else None, colors, face_object, face_material,
                           materials, objects, name=name, source=source, sha256=sha256,
                           crease_angle=crease_angle, where=where,
                           uv_mask=has_uv_vertex if any_uv else None)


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

def unique_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(index of the first of each distinct row, inverse) for an integer array (N, k).

    A lexsort and a diff: several times faster than ``np.unique(axis=0)`` on millions
    of rows.  Distinct rows are numbered in sorted order.
    """
    a = np.asarray(a)
    if a.ndim == 1:
        a = a[:, None]
    order = np.lexsort(a.T[::-1])
    sa = a[order]
    new = np.ones(len(a), bool)
    if len(a) > 1:
        new[1:] = np.any(sa[1:] != sa[:-1], axis=1)
    ids = np.cumsum(new) - 1
    inverse = np.empty(len(a), np.int64)
    inverse[order] = ids
    return order[new], inverse


def weld(vertices: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than ``tol`` (by quantisation); returns (unique, inverse)."""
    q = np.round(vertices / tol).astype(np.int64)
    q -= q.min(axis=0)
    span = q.max(axis=0) + 1
    if np.prod(span.astype(np.float64)) < 2.0**62:   # one int64 key per vertex: a 1-D unique
        key = (q[:, 0] * span[1] + q[:, 1]) * span[2] + q[:, 2]
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    else:
        first, inverse = unique_rows(q)
    return vertices[first], inverse.reshape(-1)


def _corner_angles(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    p = v[f]  # (F,3,3)
    a = p[:, [1, 2, 0]] - p
    b = p[:, [2, 0, 1]] - p
    na = np.linalg.norm(a, axis=2)
    nb = np.linalg.norm(b, axis=2)
    cos = np.einsum("fij,fij->fi", a, b) / np.maximum(na * nb, 1e-30)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def half_edge_pairs(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of half-edges (as indices f*3+j of the edge starting at corner j) on the same edge.

    Manifold edges give one pair; on non-manifold edges consecutive half-edges in
    sorted order are paired.  Returns (h1, h2).
    """
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(a, b) * (int(faces.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = np.nonzero(ks[1:] == ks[:-1])[0]
    return order[same], order[same + 1]


def smooth_normals_with_creases(v, f, face_normals, face_angle_w, face_object, crease_angle):
    """Per-corner normals: corners around a vertex join across edges flatter than
    ``crease_angle`` (and within one object); each group gets the angle-weighted
    mean of its faces' normals.  Returns (corner group labels (F*3,), group normals)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n_corners = f.size
    h1, h2 = half_edge_pairs(f)
    f1, f2 = h1 // 3, h2 // 3
    cos_lim = np.cos(np.radians(crease_angle))
    smooth = (np.einsum("ij,ij->i", face_normals[f1], face_normals[f2]) >= cos_lim)
    smooth &= face_object[f1] == face_object[f2]
    h1, h2, f1, f2 = h1[smooth], h2[smooth], f1[smooth], f2[smooth]
    # half-edge h = 3f+j runs from corner j to corner (j+1)%3 of face f
    j1, j2 = h1 % 3, h2 % 3
    a1, b1 = f1 * 3 + j1, f1 * 3 + (j1 + 1) % 3
    a2, b2 = f2 * 3 + j2, f2 * 3 + (j2 + 1) % 3
    flat = f.reshape(-1)
    same_dir = flat[a1] == flat[a2]
    # match the corners sharing a vertex
    ca = np.where(same_dir, a2, b2)
    cb = np.where(same_dir, b2, a2)
    rows = np.concatenate([a1, b1])
    cols = np.concatenate([ca, cb])
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n_corners, n_corners))
    _, labels = connected_components(graph, directed=False)
    weights = (face_normals[:, None, :] * face_angle_w[:, :, None]).reshape(-1, 3)
    n_groups = int(labels.max()) + 1
    acc = np.zeros((n_groups, 3))
    np.add.at(acc, labels, weights)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    # a group whose faces cancel out (degenerate): fall back to its first face normal
    fallback = np.zeros((n_groups, 3))
    fallback[labels] = np.repeat(face_normals, 3, axis=0)
    acc = np.where(norm > 1e-12, acc / np.maximum(norm, 1e-30), fallback)
    return labels, acc


def build_mesh_data(verts, faces, uvs, colors, face_object, face_material, materials, objects, *,
                    name, source, sha256, crease_angle=30.0, where="mesh", uv_mask=None) -> MeshData:
    """Normalise, weld, drop degenerate faces, split normals; see the module docstring.

    ``uvs`` (V,2) or None; ``uv_mask`` (V,) marks vertices whose UVs are the mesh's
    own (parts without UVs in a mixed scene); ``colors`` (V,4) vertex colours.
    """
    if uvs is not None and uv_mask is None:
        uv_mask = np.ones(len(verts), bool)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    center = (lo + hi) / 2.0
    radius = float(np.linalg.norm(verts - center, axis=1).max())
    if not np.isfinite(radius) or radius <= 0:
        raise MeshError("mesh has zero extent (all vertices coincide)", where, "give a real surface")
    vn = (verts - center) / radius

    # welded topology
    wv, inv = weld(vn, 2.0**-21)   # about 5e-7 of the bounding radius
    wf = inv[faces]
    fv = wv[wf]
    cross = np.cross(fv[:, 1] - fv[:, 0], fv[:, 2] - fv[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    keep = (area2 > 1e-14) & (wf[:, 0] != wf[:, 1]) & (wf[:, 1] != wf[:, 2]) & (wf[:, 2] != wf[:, 0])
    if not keep.any():
        raise MeshError("mesh has only zero-area faces", where, "give a mesh with real triangles")
    faces, wf, cross, area2 = faces[keep], wf[keep], cross[keep], area2[keep]
    face_object, face_material = face_object[keep], face_material[keep]
    # sort faces by material so each material draws as one range
    order = np.argsort(face_material, kind="stable")
    faces, wf, cross, area2 = faces[order], wf[order], cross[order], area2[order]
    face_object, face_material = face_object[order], face_material[order]
    fn = cross / area2[:, None]
    # drop welded vertices no face uses
    used = np.zeros(len(wv), bool)
    used[wf.reshape(-1)] = True
    remap = np.cumsum(used) - 1
    wv = wv[used]
    wf = remap[wf]

    angles = _corner_angles(wv, wf)
    labels, group_normals = smooth_normals_with_creases(wv, wf, fn, angles, face_object, crease_angle)

    vnorm = np.zeros_like(wv)
    np.add.at(vnorm, wf.reshape(-1), np.repeat(cross, 3, axis=0) * 0.5)
    vnorm /= np.maximum(np.linalg.norm(vnorm, axis=1, keepdims=True), 1e-30)

    corner_orig = faces.reshape(-1)
    corner_uv = uvs[corner_orig] if uvs is not None else np.zeros((len(corner_orig), 2))
    corner_col = colors[corner_orig]
    corner_hasuv = uv_mask[corner_orig] if uv_mask is not None else np.zeros(len(corner_orig), bool)
    corner_mat = np.repeat(face_material, 3)
    corner_obj = np.repeat(face_object, 3)
    # one render vertex per distinct (normal group, uv, colour); groups never span objects
    cols = [labels.astype(np.int64) * (int(corner_mat.max()) + 1) + corner_mat]
    if uvs is not None:
        cols += list(np.round(corner_uv * 2**20).astype(np.int64).T)
    cq = np.round(corner_col * 255).astype(np.int64)
    if np.any(cq != 255):
        cols.append(((cq[:, 0] * 256 + cq[:, 1]) * 256 + cq[:, 2]) * 256 + cq[:, 3])
    if len(cols) == 1:
        _, first, rinv = np.unique(cols[0], return_index=True, return_inverse=True)
    else:
        first, rinv = unique_rows(np.column_stack(cols))
    rinv = rinv.reshape(-1)
    c_first = first
    r_positions = wv[wf.reshape(-1)][c_first].astype(np.float32)
    r_normals = group_normals[labels[c_first]].astype(np.float32)
    r_uvs = corner_uv[c_first].astype(np.float32)
    mat_colors = np.array([m.base_color for m in materials], dtype=np.float64)
    r_colors = (corner_col[c_first] * mat_colors[corner_mat[c_first] - 1]).astype(np.float32)
    r_ids = np.column_stack([corner_obj[c_first], corner_mat[c_first], corner_hasuv[c_first]]).astype(np.float32)
    r_indices = rinv.reshape(-1, 3).astype(np.uint32)

    groups = []
    bounds = np.flatnonzero(np.diff(face_material)) + 1
    starts = np.concatenate([[0], bounds])
    ends = np.concatenate([bounds, [len(face_material)]])
    for s, e in zip(starts, ends):
        groups.append((int(s), int(e - s), int(face_material[s]) - 1))

    md = MeshData(
        name=name, source=source, sha256=sha256,
        vertices=wv, faces=wf.astype(np.int64), face_object=face_object.astype(np.int32),
        face_material=face_material.astype(np.int32), vertex_normals=vnorm, face_normals=fn,
        r_positions=r_positions, r_normals=r_normals, r_uvs=r_uvs, r_colors=r_colors, r_ids=r_ids,
        r_indices=r_indices, materials=materials, objects=objects, has_uv=uvs is not None,
        center=center, scale=radius, crease_angle=float(crease_angle),
    )
    md._cache["groups"] = groups
    if uvs is not None:
        # how large one UV unit is on the surface, so textures applied through the mesh's
        # UVs get the same density in model units whatever the atlas' scale
        ru = r_uvs[r_indices]
        e1, e2 = ru[:, 1] - ru[:, 0], ru[:, 2] - ru[:, 0]
        auv = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        face_uv = corner_hasuv.reshape(-1, 3).all(axis=1)
        a_uv = float(auv[face_uv].sum())
        a_model = float(0.5 * area2[face_uv].sum())
        if a_uv > 1e-12 and a_model > 0:
            md.uv_density = float(np.sqrt(a_model / a_uv))
    return md
