"""Chaining segments into polylines, and the SVG writer."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from nprcli.errors import OutputError
from nprcli.geometry.chains import chain_segments, clip_polylines_by_mask, is_closed
from nprcli.svg import svg_polylines, svg_text, write_svg

SQUARE = np.array([[[0, 0], [1, 0]], [[1, 0], [1, 1]], [[1, 1], [0, 1]], [[0, 1], [0, 0]]], float)


def same(a, b):
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


def scramble(segs, seed):
    rng = np.random.default_rng(seed)
    s = segs[rng.permutation(len(segs))].copy()
    flip = rng.random(len(s)) < 0.5
    s[flip] = s[flip][:, ::-1]
    return s


# ------------------------------------------------------------------ chaining


def test_square_is_one_closed_polyline():
    out = chain_segments(SQUARE)
    assert len(out) == 1
    p = out[0]
    assert p.shape == (5, 2) and is_closed(p)
    assert {tuple(q) for q in p[:-1].tolist()} == {(0, 0), (1, 0), (1, 1), (0, 1)}
    # consecutive points are the segments' ends
    steps = np.abs(np.diff(p, axis=0)).sum(axis=1)
    np.testing.assert_array_equal(steps, 1.0)


def test_order_and_direction_of_the_input_do_not_matter():
    rng = np.random.default_rng(0)
    segs = [SQUARE, SQUARE + (5, 0)]
    path = np.cumsum(rng.standard_normal((30, 2)), axis=0) + (20, 20)
    segs.append(np.stack([path[:-1], path[1:]], axis=1))
    segs.append(np.array([[[0, 0], [-1, -1]], [[0, 0], [-1, 1]]], float))  # T at (0,0)
    segs = np.concatenate(segs)
    ref = chain_segments(segs)
    for seed in range(5):
        assert same(chain_segments(scramble(segs, seed)), ref)
    assert same(chain_segments(segs[::-1, ::-1]), ref)
    # every input segment appears exactly once
    pieces = {tuple(sorted(map(tuple, (p[i], p[i + 1])))) for p in ref for i in range(len(p) - 1)}
    assert pieces == {tuple(sorted(map(tuple, s))) for s in segs.tolist()}
    assert sum(len(p) - 1 for p in ref) == len(segs)


def test_t_junction_splits():
    t = np.array([[[0, 0], [1, 0]], [[1, 0], [2, 0]], [[1, 0], [1, 1]]], float)
    out = chain_segments(t)
    assert len(out) == 3 and all(len(p) == 2 for p in out)
    assert all((1, 0) in map(tuple, p.tolist()) for p in out)
    # a path through degree-2 nodes stays whole
    path = np.array([[[0, 0], [1, 0]], [[2, 0], [1, 0]], [[2, 0], [3, 1]]], float)
    (p,) = chain_segments(path)
    assert p.tolist() in ([[0, 0], [1, 0], [2, 0], [3, 1]], [[3, 1], [2, 0], [1, 0], [0, 0]])
    # figure eight: two loops meeting at a degree-4 node
    eight = np.array(
        [[[0, 0], [1, 1]], [[1, 1], [0, 2]], [[0, 2], [0, 0]],
         [[0, 0], [-1, -1]], [[-1, -1], [0, -2]], [[0, -2], [0, 0]]],
        float,
    )
    out = chain_segments(eight)
    assert len(out) == 2
    assert all(is_closed(p) and len(p) == 4 and tuple(p[0]) == (0, 0) for p in out)


def test_tolerance_duplicates_and_3d():
    segs = SQUARE.copy()
    segs[1, 0] += 1e-9  # within tol of (1, 0)
    (closed,) = chain_segments(segs, tol=1e-6)
    assert is_closed(closed) and len(closed) == 5
    (opened,) = chain_segments(segs, tol=1e-12)  # the corner no longer joins
    assert not is_closed(opened) and len(opened) == 5
    dup = np.concatenate([SQUARE, SQUARE[:1, ::-1], [[[3, 3], [3, 3]]]])  # duplicate, zero length
    (p,) = chain_segments(dup)
    assert len(p) == 5
    sq3 = np.concatenate([SQUARE, np.full((4, 2, 1), 2.0)], axis=2)
    (p3,) = chain_segments(sq3)
    assert p3.shape == (5, 3) and np.all(p3[:, 2] == 2.0)
    assert chain_segments(np.zeros((0, 2, 3))) == []
    with pytest.raises(ValueError):
        chain_segments(np.zeros((4, 3, 2)))


def test_many_segments():
    # 200 circles of 1000 segments, shuffled and randomly reversed
    th = np.linspace(0, 2 * np.pi, 1001)[:-1]
    rings = []
    for r in range(1, 201):
        p = np.c_[np.cos(th), np.sin(th)] * r
        rings.append(np.stack([p, np.roll(p, -1, axis=0)], axis=1))
    segs = scramble(np.concatenate(rings), 1)
    out = chain_segments(segs)
    assert len(out) == 200
    assert all(len(p) == 1001 and is_closed(p) for p in out)
    radii = sorted(round(float(np.linalg.norm(p[0]))) for p in out)
    assert radii == list(range(1, 201))
    # one long open path of 100k segments
    t = np.linspace(0, 200 * np.pi, 100_001)
    p = np.c_[t * np.cos(t), t * np.sin(t)]
    (q,) = chain_segments(scramble(np.stack([p[:-1], p[1:]], axis=1), 2), tol=1e-9)
    assert len(q) == len(p)
    assert np.array_equal(q, p) or np.array_equal(q, p[::-1])


def test_both_rankings_chain_alike(monkeypatch):
    """Short inputs are ranked by pointer jumping, which also roots each pure cycle at
    its lowest half-edge; long ones by random splitters after labelling components.
    Open paths, closed loops and T-junctions of 30 random drawings chain the same both
    ways, point for point."""
    import nprcli.geometry.chains as C

    for seed in range(30):
        rng = np.random.default_rng(seed)
        parts = []
        for _ in range(int(rng.integers(1, 30))):
            n = int(rng.integers(3, 300))
            t = np.linspace(0, 2 * np.pi, n, endpoint=bool(rng.integers(0, 2)))
            p = np.c_[np.cos(t), np.sin(t)] * rng.uniform(0.5, 2.0) + rng.random(2) * 10
            if rng.random() < 0.5:
                p = np.r_[p, p[:1]]
            parts.append(np.stack([p[:-1], p[1:]], axis=1))
        seg = np.concatenate(parts)
        ends = seg.reshape(-1, 2)
        seg = np.concatenate([seg, ends[rng.integers(0, len(ends), (int(rng.integers(0, 8)), 2))]])
        seg = scramble(seg, seed)
        monkeypatch.setattr(C, "JUMP_BELOW", 1 << 16)
        jumped = C.chain_flat(seg, 1e-9)
        monkeypatch.setattr(C, "JUMP_BELOW", 0)
        split = C.chain_flat(seg, 1e-9)
        for f in ("points", "offsets", "point_node", "endpoint_node"):
            assert np.array_equal(getattr(jumped, f), getattr(split, f)), (seed, f)


def test_clip_polylines_by_mask():
    line = np.arange(10.0)[:, None] * (1, 0)
    mask = np.array([1, 1, 0, 1, 1, 1, 0, 0, 1, 0], bool)
    out = clip_polylines_by_mask([line], [mask])
    assert [p[:, 0].tolist() for p in out] == [[0, 1], [3, 4, 5]]
    # a closed loop visible across its seam stays one piece
    (loop,) = chain_segments(SQUARE)
    m = np.array([1, 1, 0, 1, 1], bool)
    (piece,) = clip_polylines_by_mask([loop], [m])
    assert len(piece) == 3 and np.array_equal(piece[1], loop[0])
    assert clip_polylines_by_mask([loop], [np.ones(5, bool)])[0] is loop
    assert clip_polylines_by_mask([loop], [np.zeros(5, bool)]) == []


# ------------------------------------------------------------------ SVG


def test_svg_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    lines = [rng.random((n, 2)) * (640, 480) for n in (2, 5, 40)]
    (loop,) = chain_segments(SQUARE * 100 + 10)
    lines.append(loop)
    path = tmp_path / "lines.svg"
    write_svg(path, lines, 640, 480, background="#ffffff")
    root = ET.parse(path).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert root.get("viewBox") == "0 0 640 480" and root.get("version") == "1.1"
    back = svg_polylines(path)
    assert len(back) == len(lines)
    for a, b in zip(lines, back):
        assert a.shape == b.shape and np.abs(a - b).max() <= 0.005 + 1e-9
    assert is_closed(back[-1])
    text = path.read_text()
    assert 'stroke-linecap="round"' in text and 'stroke-linejoin="round"' in text and 'fill="none"' in text
    assert "<rect" in text and "-0.00" not in text
    assert os.listdir(tmp_path) == ["lines.svg"]  # no temporary file left
    # coordinates have two decimals
    pts = root.find(".//{http://www.w3.org/2000/svg}polyline").get("points").split()
    assert all(len(c.split(".")[1]) == 2 for p in pts for c in p.split(","))


def test_svg_groups_colours_and_widths(tmp_path):
    a = np.array([[0, 0], [10, 10]], float)
    b = np.array([[5, 0], [5, 10], [0, 10]], float)
    c = np.array([[1, 1], [2, 2]], float)
    path = tmp_path / "g.svg"
    write_svg(
        path,
        [a, b, c],
        100,
        50,
        stroke=["#ff0000", (0, 0, 1), "#ff0000"],
        stroke_width=[1.0, 2.5, 1.0],
        groups=["silhouette", "crease", "silhouette"],
    )
    ns = {"s": "http://www.w3.org/2000/svg"}
    root = ET.parse(path).getroot()
    groups = root.findall("s:g", ns)
    assert [g.get("id") for g in groups] == ["silhouette", "crease"]
    assert groups[0].get("stroke") == "#ff0000" and groups[0].get("stroke-width") == "1"
    assert groups[1].get("stroke") == "#0000ff" and groups[1].get("stroke-width") == "2.5"
    assert len(svg_polylines(path, group="silhouette")) == 2
    (cb,) = svg_polylines(path, group="crease")
    np.testing.assert_allclose(cb, b)
    # mixed styles inside one group go on the elements
    text = svg_text([a, b], 100, 50, stroke=["red", "blue"], stroke_width=[1, 2])
    root = ET.fromstring(text)
    pl = root.findall(".//s:polyline", ns)
    assert [p.get("stroke") for p in pl] == ["red", "blue"]
    assert [p.get("stroke-width") for p in pl] == ["1", "2"]
    assert len(svg_polylines(text)) == 2


def test_svg_rejects_bad_input(tmp_path):
    a = np.array([[0, 0], [1, 1]], float)
    with pytest.raises(ValueError):
        write_svg(tmp_path / "x.svg", [a], 10, 10, stroke=["red", "blue"])
    with pytest.raises(ValueError):
        write_svg(tmp_path / "x.svg", [np.array([[0, np.nan], [1, 1]])], 10, 10)
    with pytest.raises(ValueError):
        write_svg(tmp_path / "x.svg", [a], 0, 10)
    with pytest.raises(OutputError):
        write_svg(tmp_path / "missing" / "x.svg", [a], 10, 10)
    assert not (tmp_path / "x.svg").exists()
    # empty drawings and single points are valid files
    write_svg(tmp_path / "e.svg", [np.zeros((1, 2))], 10, 10, groups=["1 bad id"])
    assert svg_polylines(tmp_path / "e.svg") == []
