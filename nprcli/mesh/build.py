"""The build of ``MeshData`` from its inputs: normalised to the unit sphere around the
bounding-box centre, welded, degenerate faces dropped, faces sorted by material, normals
split at creases, render vertices made (docs/architecture.md, Meshes).
"""

from __future__ import annotations

import functools

import numpy as np

from ..beside import Forked
from ..errors import MeshError
from ..geometry.creases import MIN_LENGTH
from ..geometry.normals import smooth_normals_with_creases, unit_face_normals
from ..geometry.weld import unique_ints, unique_rows, weld
from .data import HULL_FROM, VIEW_ALL, MeshData, _is_same_id, _rows, constant_rows, hull_points_of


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
           where="mesh", hull_ahead: bool = True) -> MeshData:
    """:func:`build_mesh_data` of ``inputs`` (its arguments by name), which it empties: a
    caller that holds no other reference to the arrays lets the build free the source
    vertices after the weld, and the source faces too where no UVs or colours need them
    (80 MB at two million faces).  ``hull_ahead`` False: the framing's hull is not
    started beside the build (unless a single view needs it: past ``VIEW_ALL``
    vertices) but made where it is first asked for."""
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
    # the framing's convex hull (scipy's import and qhull: large on a large mesh) beside the
    # normals and render vertices: in a forked process, which keeps scipy.spatial out of
    # this one, or on a thread (both mostly outside the GIL)
    hull = None
    if len(wv) > HULL_FROM and (hull_ahead or len(wv) > VIEW_ALL):     # (past VIEW_ALL one view needs it)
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

