"""The plain binary-PLY reader: the same arrays as trimesh for plain files, None for the rest."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import write_mesh

from nprcli import mesh as M
from nprcli.errors import MeshError
from nprcli.plyplain import read_plain_ply


def sphere(unused: int = 0):
    """An icosphere's vertices (with ``unused`` extra ones no face uses) and faces."""
    s = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.default_rng(5)
    v = np.asarray(s.vertices) * rng.uniform(0.5, 2.0, 3)
    f = np.asarray(s.faces)
    if unused:
        v = np.concatenate([v[:7], rng.normal(size=(unused, 3)), v[7:]])
        f = np.where(f >= 7, f + unused, f)
    return v, f


def ply_bytes(v, f, *, order="<", vtype="f4", count="u1", index="i4", normals=False, comment=True,
              extra_vertex=None, extra_element=False, sizes=None, index_name="vertex_indices") -> bytes:
    """A binary PLY written here, property by property, so every header variant can be made."""
    names = {"f4": "float", "f8": "double", "u1": "uchar", "i1": "char", "u2": "ushort", "i4": "int",
             "u4": "uint", "i2": "short"}
    fmt = {"<": "binary_little_endian", ">": "binary_big_endian"}[order]
    head = ["ply", f"format {fmt} 1.0"] + (["comment made by a test"] if comment else [])
    head += [f"element vertex {len(v)}"] + [f"property {names[vtype]} {c}" for c in "xyz"]
    vfields = [(c, order + vtype) for c in "xyz"]
    cols = [v[:, 0], v[:, 1], v[:, 2]]
    if normals:
        head += [f"property {names[vtype]} n{c}" for c in "xyz"]
        vfields += [(f"n{c}", order + vtype) for c in "xyz"]
        nrm = v / np.linalg.norm(v, axis=1, keepdims=True)
        cols += [nrm[:, 0], nrm[:, 1], nrm[:, 2]]
    if extra_vertex:
        head.append(f"property uchar {extra_vertex}")
        vfields.append((extra_vertex, "u1"))
        cols.append(np.full(len(v), 200))
    head += [f"element face {len(f)}", f"property list {names[count]} {names[index]} {index_name}"]
    if extra_element:
        head += ["element edge 0", "property int vertex1", "property int vertex2"]
    head.append("end_header")
    vrec = np.empty(len(v), np.dtype(vfields))
    for (name, _), col in zip(vfields, cols):
        vrec[name] = col
    body = [vrec.tobytes()]
    for k, face in enumerate(np.asarray(f)):
        n = len(face) if sizes is None else sizes[k]
        body.append(np.array([n], order + count).tobytes() + np.asarray(face[:n], order + index).tobytes())
    return ("\n".join(head) + "\n").encode() + b"".join(body)


def trimesh_arrays(path):
    scene = M.trimesh_scene(path)
    (g,) = scene.geometry.values()
    return np.asarray(g.vertices), np.asarray(g.faces)


@pytest.mark.parametrize("variant", [
    {}, {"order": ">"}, {"vtype": "f8"}, {"count": "i1", "index": "u4"}, {"count": "u2", "index": "i2"},
    {"normals": True}, {"comment": False}, {"index_name": "vertex_index"}, {"unused": 5},
])
def test_plain_binary_ply_gives_what_trimesh_gives(tmp_path, variant):
    variant = dict(variant)
    v, f = sphere(variant.pop("unused", 0))
    path = tmp_path / "s.ply"
    path.write_bytes(ply_bytes(v, f, **variant))
    got = read_plain_ply(path.read_bytes())
    assert got is not None
    tv, tf = trimesh_arrays(path)
    assert got[0].dtype == np.float64 and got[1].dtype == np.int64
    assert np.array_equal(got[0], tv) and np.array_equal(got[1], tf)


def test_trimesh_export_is_read_plainly(tmp_path):
    s = trimesh.creation.icosphere(subdivisions=3)
    path = tmp_path / "e.ply"
    write_mesh(s, path)
    got = read_plain_ply(path.read_bytes())
    tv, tf = trimesh_arrays(path)
    assert got is not None and np.array_equal(got[0], tv) and np.array_equal(got[1], tf)


@pytest.mark.parametrize("variant", [
    {"extra_vertex": "red"}, {"extra_vertex": "s"}, {"extra_element": True}, {"quads": True},
    {"truncate": True}, {"ascii": True}, {"bad_index": True},
])
def test_anything_else_is_left_to_trimesh(tmp_path, variant):
    v, f = sphere()
    if variant.get("quads"):
        data = ply_bytes(v, np.column_stack([f, f[:, :1]]), sizes=[4] + [3] * (len(f) - 1))
    elif variant.get("truncate"):
        data = ply_bytes(v, f)[:-5]
    elif variant.get("ascii"):
        path = tmp_path / "a.ply"
        write_mesh(trimesh.Trimesh(v, f), path, encoding="ascii")
        data = path.read_bytes()
    elif variant.get("bad_index"):
        g = f.copy()
        g[3, 1] = len(v)
        data = ply_bytes(v, g)
    else:
        data = ply_bytes(v, f, **variant)
    assert read_plain_ply(data) is None


def test_a_plain_ply_builds_the_mesh_trimesh_builds(tmp_path, monkeypatch):
    monkeypatch.setenv("NPR_CACHE_DIR", "off")
    v, f = sphere(3)
    path = tmp_path / "part.ply"
    path.write_bytes(ply_bytes(v, f))

    def no_trimesh(*a, **k):
        raise AssertionError("read by trimesh")

    monkeypatch.setattr(trimesh, "load_scene", no_trimesh, raising=False)  # absent before trimesh 4.6
    fast = M.load_mesh(path)
    monkeypatch.undo()
    monkeypatch.setenv("NPR_CACHE_DIR", "off")
    monkeypatch.setattr("nprcli.plyplain.read_plain_ply", lambda data: None)
    slow = M.load_mesh(path)
    for k in ("vertices", "faces", "face_object", "face_material", "r_positions", "r_normals", "r_uvs",
              "r_colors", "r_ids", "r_indices"):
        assert np.array_equal(getattr(fast, k), getattr(slow, k)), k
    assert fast.objects == slow.objects and [m.name for m in fast.materials] == [m.name for m in slow.materials]


def test_a_plain_ply_with_nan_coordinates_is_the_same_error(tmp_path, monkeypatch):
    monkeypatch.setenv("NPR_CACHE_DIR", "off")
    v, f = sphere()
    v[4, 1] = np.nan
    path = tmp_path / "nan.ply"
    path.write_bytes(ply_bytes(v, f))
    with pytest.raises(MeshError, match="NaN"):
        M.load_mesh(path)
