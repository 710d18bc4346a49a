"""A fast reader for the plainest OBJ files: ``v x y z`` and ``f a b c`` lines only.

Scans and remeshed surfaces are usually written so (MeshLab, trimesh, Open3D without
normals), and they are the files with millions of faces, where trimesh's OBJ reader
spends seconds in per-line Python.  Here the whole text is checked and parsed at once
(numpy, and one ``split`` for the coordinates).  Anything else -- texture coordinates,
normals, groups, objects, materials, vertex colours, polygons, slashes, relative, zero
or out-of-range indices, vertices after faces, tabs, other line kinds, a comment after
data on a line, more than ``MAX_COMMENTS`` comment lines -- returns None and trimesh
reads the file, as it reads every other format.  What this returns is what trimesh
returns for the same file (``process=False``): the vertices the faces use, in file
order, and the faces re-indexed to them (the tests compare the two).
"""

from __future__ import annotations

import numpy as np

#: more comment lines than this between the data: not plain enough
MAX_COMMENTS = 1000

_ALLOWED = b"0123456789.+-eE \r\nvf"     # no tabs: trimesh reads "f\t1 2 3" as no face
_FACE_BYTES = b"0123456789 \r\nf"


def _without_comments(data: bytes) -> bytes | None:
    """``data`` with its comment lines cut out (None: too many, or a comment after data
    on a line)."""
    if b"#" not in data:
        return data
    parts, at, n = [], 0, 0
    while True:
        k = data.find(b"#", at)
        if k < 0:
            break
        start = data.rfind(b"\n", 0, k) + 1
        if data[start:k].strip():                 # "v 1 2 3 # note": not plain
            return None
        end = data.find(b"\n", k)
        end = len(data) if end < 0 else end + 1
        parts.append(data[at:start])
        at = end
        n += 1
        if n > MAX_COMMENTS:
            return None
    parts.append(data[at:])
    return b"".join(parts)


def _keyed_lines(block: bytes, key: bytes):
    """(the block as bytes, its line starts, which lines start with ``key``) when every
    line of ``block`` is blank or ``key``, a space, and more; ``key`` stands
    nowhere else.  None otherwise."""
    arr = np.frombuffer(block, np.uint8)
    starts = np.r_[0, np.flatnonzero(arr[:-1] == 10) + 1]
    first = arr[starts]
    keyed = first == key[0]
    other = np.flatnonzero(~keyed & (first != 10))
    if len(other) > MAX_COMMENTS:
        return None
    ends = np.r_[starts[1:], len(arr)]
    if any(block[starts[i]:ends[i]].strip() for i in other.tolist()):     # only blank ones
        return None
    n = int(keyed.sum())
    if n == 0 or block.count(key) != n:
        return None
    after = arr[np.minimum(starts[keyed] + 1, len(arr) - 1)]
    if not np.all(after == 32):                   # "f1 2 3" is not "f 1 2 3"
        return None
    return arr, starts, keyed


def read_plain_obj(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices (V,3) float64, faces (F,3) int64) of a plain OBJ's bytes, or None when
    the file is not plain (see the module's docstring)."""
    body = _without_comments(data)
    if body is None:
        return None
    body = body.rstrip().lstrip(b"\r\n")      # blank lines around, not a line's own leading spaces
    if not body or body.translate(None, _ALLOWED):
        return None
    # the vertices first, then the faces, as scanners write them
    split = body.find(b"\nf") + 1
    if split <= 0:
        return None
    vblock, fblock = body[:split], body[split:]
    if b"f" in vblock or b"v" in fblock or fblock.translate(None, _FACE_BYTES):
        return None
    vl, fl = _keyed_lines(vblock, b"v"), _keyed_lines(fblock, b"f")
    if vl is None or fl is None:
        return None
    nv = int(vl[2].sum())
    # every vertex line "v" and three numbers: the split's every fourth word is the key
    words = vblock.split()
    if len(words) != 4 * nv or words[0::4].count(b"v") != nv:
        return None
    del words[0::4]
    try:
        v = np.array(words, dtype=np.float64).reshape(nv, 3)
    except ValueError:                            # "1e", "--2": not numbers
        return None
    # every face line "f" and three indices: count the runs of digits on each line
    arr, starts, keyed = fl
    nf = int(keyed.sum())
    digit = (arr >= 48) & (arr <= 57)
    run = digit.copy()
    run[1:] &= ~digit[:-1]
    runs = np.add.reduceat(run.view(np.uint8), starts, dtype=np.uint8)
    if not (np.all(runs[keyed] == 3) and np.all(runs[~keyed] == 0)):
        return None
    faces = np.fromstring(fblock.replace(b"f", b" "), dtype=np.int64, sep=" ")
    if len(faces) != 3 * nf:
        return None
    faces = faces.reshape(nf, 3)
    if faces.min() < 1 or faces.max() > nv:
        return None                               # zero or missing indices: trimesh decides
    faces -= 1
    used = np.zeros(nv, bool)
    used[faces] = True
    if not used.all():                            # trimesh keeps only the vertices faces use
        remap = np.cumsum(used) - 1
        v, faces = v[used], remap[faces]
    return np.ascontiguousarray(v), faces
