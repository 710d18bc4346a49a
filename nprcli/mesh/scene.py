"""A trimesh scene as the build's inputs: the scene graph walked (node transforms and
instancing applied, mirrored instances flipped), an object id per instance, a material id
per material with its base colour and base-colour texture, UVs and vertex colours.
"""

from __future__ import annotations

import numpy as np

from ..errors import MeshError
from ..geometry.creases import MIN_LENGTH
from .build import _build
from .data import DEFAULT_COLOR, Material, MeshData, _same_id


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

