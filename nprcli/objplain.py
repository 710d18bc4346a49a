"""A fast reader for the plainest OBJ files: ``v x y z`` and ``f a b c`` lines only.

Scans and remeshed surfaces are usually written so (MeshLab, trimesh, Open3D without
normals), and they are the files with millions of faces, where trimesh's OBJ reader
spends seconds in per-line Python.  Here the text is checked and parsed a few megabytes
of whole lines at a time (numpy, and a ``split`` for the coordinates: the temporaries
stay small).  Anything else -- texture coordinates, normals, groups, objects, materials,
vertex colours, polygons, slashes, relative, zero or out-of-range indices, vertices
after faces, tabs, other line kinds, a comment after data on a line, more than
``MAX_COMMENTS`` comment lines -- returns None and trimesh reads the file, as it reads
every other format.  What this returns is what trimesh returns for the same file
(``process=False``): the vertices the faces use, in file order, and the faces
re-indexed to them (the tests compare the two).
"""

from __future__ import annotations

import numpy as np

#: more comment lines than this between the data: not plain enough
MAX_COMMENTS = 1000
#: bytes of text parsed at a time (whole lines): parsed at once, a scan's temporaries
#: are several times its size
CHUNK = 1 << 22

_ALLOWED = b"0123456789.+-eE \r\nvf"     # no tabs: trimesh reads "f\t1 2 3" as no face
_FACE_BYTES = b"0123456789 \r\nf"


def _without_comments(data: bytes, allowed: int = MAX_COMMENTS) -> tuple[bytes | None, int]:
    """(``data`` with its comment lines cut out, how many there were); None when more
    than ``allowed``, or a comment follows data on a line."""
    if b"#" not in data:
        return data, 0
    parts, at, n = [], 0, 0
    while True:
        k = data.find(b"#", at)
        if k < 0:
            break
        start = data.rfind(b"\n", 0, k) + 1
        if data[start:k].strip():                 # "v 1 2 3 # note": not plain
            return None, n
        end = data.find(b"\n", k)
        end = len(data) if end < 0 else end + 1
        parts.append(data[at:start])
        at = end
        n += 1
        if n > allowed:
            return None, n
    parts.append(data[at:])
    return b"".join(parts), n


def _keyed_lines(block: bytes, key: bytes):
    """(the block as bytes, its line starts, which lines start with ``key``, how many
    blank lines) when every line of ``block`` is blank or ``key``, a space, and more;
    ``key`` stands nowhere else.  None otherwise."""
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
    if block.count(key) != n:
        return None
    after = arr[np.minimum(starts[keyed] + 1, len(arr) - 1)]
    if not np.all(after == 32):                   # "f1 2 3" is not "f 1 2 3"
        return None
    return arr, starts, keyed, len(other)


def _vertices(block: bytes) -> tuple[np.ndarray, int] | None:
    """(the (n, 3) coordinates of a block of ``v`` and blank lines, its blank lines)."""
    lines = _keyed_lines(block, b"v")
    if lines is None:
        return None
    nv = int(lines[2].sum())
    # every vertex line "v" and three numbers: the split's every fourth word is the key
    words = block.split()
    if len(words) != 4 * nv or words[0::4].count(b"v") != nv:
        return None
    del words[0::4]
    try:
        return np.array(words, dtype=np.float64).reshape(nv, 3), lines[3]
    except ValueError:                            # "1e", "--2": not numbers
        return None


def _faces(block: bytes) -> tuple[np.ndarray, int] | None:
    """(the (n, 3) one-based indices of a block of ``f`` and blank lines, its blank lines)."""
    if block.translate(None, _FACE_BYTES):
        return None
    lines = _keyed_lines(block, b"f")
    if lines is None:
        return None
    # every face line "f" and three indices: count the runs of digits on each line
    arr, starts, keyed, blank = lines
    nf = int(keyed.sum())
    digit = (arr >= 48) & (arr <= 57)
    run = digit.copy()
    run[1:] &= ~digit[:-1]
    runs = np.add.reduceat(run.view(np.uint8), starts, dtype=np.uint8)
    if not (np.all(runs[keyed] == 3) and np.all(runs[~keyed] == 0)):
        return None
    faces = np.fromstring(block.replace(b"f", b" "), dtype=np.int64, sep=" ")
    if len(faces) != 3 * nf:
        return None
    return faces.reshape(nf, 3), blank


def read_plain_obj(data: bytes, chunk: int = CHUNK) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices (V,3) float64, faces (F,3) int64) of a plain OBJ's bytes, or None when
    the file is not plain (see the module's docstring).  The text is read ``chunk``
    bytes (whole lines) at a time, so its temporaries stay a few times that."""
    verts, faces = [], []
    comments = blanks = 0
    in_faces = False                              # the vertices first, then the faces, as scanners write them
    at, n = 0, len(data)
    while at < n:
        end = n if at + chunk >= n else data.find(b"\n", at + chunk) + 1 or n
        body, k = _without_comments(data[at:end], MAX_COMMENTS - comments)
        at, comments = end, comments + k
        if body is None or body.translate(None, _ALLOWED):
            return None
        split = 0 if in_faces or body.startswith(b"f") else body.find(b"\nf") + 1 or len(body)
        vblock, fblock = body[:split], body[split:]
        if b"f" in vblock or b"v" in fblock:
            return None
        for block, read, out in ((vblock, _vertices, verts), (fblock, _faces, faces)):
            if block:
                got = read(block)
                if got is None:
                    return None
                out.append(got[0])
                blanks += got[1]
        if blanks > MAX_COMMENTS:
            return None
        in_faces = in_faces or bool(fblock)
    v = np.concatenate(verts) if verts else np.zeros((0, 3))
    f = np.concatenate(faces) if faces else np.zeros((0, 3), np.int64)
    nv = len(v)
    if nv == 0 or len(f) == 0:
        return None
    del verts, faces
    if f.min() < 1 or f.max() > nv:
        return None                               # zero or missing indices: trimesh decides
    f -= 1
    used = np.zeros(nv, bool)
    used[f] = True
    if not used.all():                            # trimesh keeps only the vertices faces use
        remap = np.cumsum(used) - 1
        v, f = v[used], remap[f]
    return np.ascontiguousarray(v), f
