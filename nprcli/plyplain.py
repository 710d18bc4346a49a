"""A fast reader for the plainest binary PLY files: triangles and vertex positions only.

Scanners, MeshLab, Open3D and trimesh write large scans as binary PLY with a vertex
element of ``x y z`` (sometimes with normals) and a face element of one index list per
triangle.  trimesh reads those well, but its import and its reader's copies cost about a
second and 2.3 times the file in memory before npr's own build starts; here the file's
bytes are viewed as numpy records and the positions and faces copied out once.

Anything else -- ASCII, colours, texture coordinates, any other vertex or face property,
polygons, other elements, a size that does not match the header, indices out of range
-- returns None and trimesh reads the file, as it reads every other format.  What this
returns is what trimesh returns for the same file (``process=False``): every vertex as
float64 in file order and the faces as int64 (the tests compare the two).
"""

from __future__ import annotations

import numpy as np

#: the header is read from the first this many bytes
MAX_HEADER = 1 << 16

_FORMATS = {b"binary_little_endian": "<", b"binary_big_endian": ">"}
_SCALARS = {
    b"char": "i1", b"int8": "i1", b"uchar": "u1", b"uint8": "u1",
    b"short": "i2", b"int16": "i2", b"ushort": "u2", b"uint16": "u2",
    b"int": "i4", b"int32": "i4", b"uint": "u4", b"uint32": "u4",
    b"float": "f4", b"float32": "f4", b"double": "f8", b"float64": "f8",
}
#: vertex properties besides the position that trimesh does not turn into anything npr
#: reads (normals: npr computes its own)
_IGNORED = (b"nx", b"ny", b"nz")
_INDEX_LISTS = (b"vertex_indices", b"vertex_index")


def _header(data: bytes):
    """(byte order, [(element, count, [property words])], data offset), or None."""
    if not data.startswith(b"ply"):
        return None
    end = data.find(b"end_header", 0, MAX_HEADER)
    if end < 0:
        return None
    nl = data.find(b"\n", end)
    if nl < 0:
        return None
    lines = data[:end].split(b"\n")
    if lines[0].strip() != b"ply":
        return None
    order = None
    elements: list = []
    for raw in lines[1:]:
        words = raw.split()
        if not words or words[0] in (b"comment", b"obj_info"):
            continue
        if words[0] == b"format":
            if len(words) != 3 or words[1] not in _FORMATS or words[2] != b"1.0":
                return None
            order = _FORMATS[words[1]]
        elif words[0] == b"element" and len(words) == 3 and words[2].isdigit():
            elements.append((words[1], int(words[2]), []))
        elif words[0] == b"property" and elements:
            elements[-1][2].append(words[1:])
        else:
            return None
    if order is None or data[end:nl].strip() != b"end_header":
        return None
    return order, elements, nl + 1


def _vertex_dtype(props, order: str):
    """The record dtype of a vertex line, or None unless it is x, y, z (+ normals)."""
    names = [p[-1] for p in props]
    if names[:3] != [b"x", b"y", b"z"] or any(n not in _IGNORED for n in names[3:]):
        return None
    fields = []
    for p in props:
        if len(p) != 2 or p[0] not in _SCALARS or _SCALARS[p[0]][0] != "f":
            return None
        fields.append((p[1].decode(), order + _SCALARS[p[0]]))
    return np.dtype(fields)


def _face_dtype(props, order: str):
    """The record dtype of a triangle's face line, or None unless its only property is
    the index list."""
    if len(props) != 1:
        return None
    p = props[0]
    if len(p) != 4 or p[0] != b"list" or p[3] not in _INDEX_LISTS:
        return None
    count, index = _SCALARS.get(p[1]), _SCALARS.get(p[2])
    if count is None or index is None or count[0] == "f" or index[0] == "f":
        return None
    return np.dtype([("n", order + count), ("i", order + index, (3,))])


def read_plain_ply(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices (V,3) float64, faces (F,3) int64) of a plain binary PLY, or None."""
    head = _header(data)
    if head is None:
        return None
    order, elements, start = head
    if [e[0] for e in elements] != [b"vertex", b"face"]:
        return None
    (_, nv, vprops), (_, nf, fprops) = elements
    vdt, fdt = _vertex_dtype(vprops, order), _face_dtype(fprops, order)
    if vdt is None or fdt is None or nv == 0 or nf == 0:
        return None
    if len(data) - start != nv * vdt.itemsize + nf * fdt.itemsize:
        return None                         # polygons, or a truncated or padded file
    rec = np.frombuffer(data, fdt, count=nf, offset=start + nv * vdt.itemsize)
    if np.any(rec["n"] != 3):
        return None
    faces = rec["i"].astype(np.int64)
    del rec
    if faces.min() < 0 or faces.max() >= nv:
        return None
    vrec = np.frombuffer(data, vdt, count=nv, offset=start)
    verts = np.empty((nv, 3), np.float64)
    for k, name in enumerate("xyz"):
        verts[:, k] = vrec[name]
    return verts, faces
