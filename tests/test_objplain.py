"""The plain-OBJ reader: the same arrays as trimesh for plain files, None for the rest."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from nprcli import mesh as M
from nprcli import objplain
from nprcli.errors import MeshError
from nprcli.objplain import read_plain_obj


def sphere_text(unused: int = 0, comments: bool = False, crlf: bool = False, blank: bool = False) -> bytes:
    """An icosphere as a plain OBJ: ``v`` lines (``unused`` extra ones no face uses) then
    ``f`` lines; comments between the blocks, CRLF line ends and blank lines on request."""
    s = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.default_rng(3)
    v = np.asarray(s.vertices) * rng.uniform(0.5, 2.0)
    f = np.asarray(s.faces) + 1
    if unused:
        extra = rng.normal(size=(unused, 3))
        v = np.concatenate([v[:10], extra, v[10:]])
        f = np.where(f > 10, f + unused, f)
    lines = ["# made by a test"] if comments else []
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
    if blank:
        lines.append("")
    if comments:
        lines += ["#", "# faces"]
    lines += [f"f {a} {b} {c}" for a, b, c in f.tolist()]
    return (("\r\n" if crlf else "\n").join(lines) + "\n").encode()


def trimesh_arrays(path):
    scene = M.trimesh_scene(path)
    (g,) = scene.geometry.values()
    return np.asarray(g.vertices), np.asarray(g.faces)


@pytest.mark.parametrize("chunk", [objplain.CHUNK, 700, 1])     # the text at once, in pieces, a line at a time
@pytest.mark.parametrize("kw", [{}, {"unused": 7}, {"comments": True}, {"crlf": True}, {"blank": True},
                                {"unused": 3, "comments": True, "crlf": True, "blank": True}])
def test_plain_files_read_as_trimesh_reads_them(tmp_path, kw, chunk):
    p = tmp_path / "s.obj"
    p.write_bytes(sphere_text(**kw))
    got = read_plain_obj(p.read_bytes(), chunk=chunk)
    assert got is not None
    v, f = trimesh_arrays(p)
    assert np.array_equal(got[0], v) and np.array_equal(got[1], f)
    assert len(got[0]) == 162                   # the unused vertices went, as trimesh drops them


NOT_PLAIN = [
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1 2 3\n",                 # texture coordinates
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n",      # normals, slashes
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\n",              # a quad
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n",                      # relative indices
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",                         # index 0
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n",                         # a missing vertex
    b"v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n",        # vertex colours
    b"o part\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",                 # an object
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\ng side\nf 1 2 3\n",                 # a group
    b"mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n",
    b"v 0 0 0\nv 1 0 0 # here\nv 0 1 0\nf 1 2 3\n",                  # a comment after data
    b"v 0 0\nv 1 0 0\nv 0 1 0 5\nf 1 2 3\n",                         # 2 and 4 coordinates
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\nf 1 2 3 1\n",                # 2 and 4 indices
    b" v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",                        # a line led by a space
    b"v 0 0 0\nv 1f 0 0\nv 0 1 0\nf 1 2 3\n",                        # a keyword inside a number
    b"v 0 0 0\nv 1.0.0 0 0\nv 0 1 0\nf 1 2 3\n",                     # not a number
    b"v 0 0 0\nv 1e 0 0\nv 0 1 0\nf 1 2 3\n",
    b"v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\nf 1 2 3\n",                # vertices after faces
    b"v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1.5 2 3\n",
    b"v\t0 0 0\nv 1 0 0\nv 0 1 0\nf\t1 2 3\n",                     # tabs (trimesh reads no face)
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\n",                                  # no faces
    b"",
]


@pytest.mark.parametrize("chunk", [objplain.CHUNK, 9, 1])
@pytest.mark.parametrize("text", NOT_PLAIN)
def test_anything_else_is_left_to_trimesh(text, chunk):
    assert read_plain_obj(text, chunk=chunk) is None


def test_too_many_comments_or_blank_lines_in_all_the_pieces_are_not_plain():
    body = sphere_text().split(b"\n")
    many = b"\n".join(body[:5] + [b"# note"] * (objplain.MAX_COMMENTS + 1) + body[5:])
    blank = b"\n".join(body[:5] + [b" "] * (objplain.MAX_COMMENTS + 1) + body[5:])     # each looked at in Python
    for chunk in (objplain.CHUNK, 64):
        assert read_plain_obj(many, chunk=chunk) is None and read_plain_obj(blank, chunk=chunk) is None
        assert read_plain_obj(b"\n".join(body[:5] + [b"# note"] * 10 + body[5:]), chunk=chunk) is not None


def test_load_mesh_gives_the_same_mesh_either_way(tmp_path, monkeypatch):
    """Every array of the MeshData is the same whether the file went through the plain
    reader or through trimesh; an out-of-range index still gets trimesh's one-line error."""
    monkeypatch.setenv("NPR_CACHE_DIR", "off")
    p = tmp_path / "ball.obj"
    p.write_bytes(sphere_text(unused=4, comments=True))
    plain = M.load_mesh(p)
    monkeypatch.setattr(objplain, "read_plain_obj", lambda data: None)
    other = M.load_mesh(p)
    for k, a in vars(plain).items():
        b = getattr(other, k)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), k
        elif k != "_cache":
            assert a == b, k
    monkeypatch.undo()
    monkeypatch.setenv("NPR_CACHE_DIR", "off")
    bad = tmp_path / "bad.obj"
    bad.write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(MeshError) as e:
        M.load_mesh(bad)
    assert "bad.obj" in e.value.line()
