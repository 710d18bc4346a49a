"""`npr gallery` contact sheets and animated turntables (GIF, WebP, MP4)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from cliutil import run
from conftest import drawn_fraction, ring, size_args, write_mesh
from PIL import Image

TINY = size_args(48)


@pytest.fixture
def ring_path(tmp_path):
    p = tmp_path / "ring.obj"
    write_mesh(ring(), p)
    return p


def test_gallery_tiles_are_the_styles_renders_with_labels(tmp_path, ring_path, engine):
    out = tmp_path / "sheet.png"
    res = run(["gallery", str(ring_path), "--styles", "toon,shaded", "--presets", "cartoon", *TINY,
               "--columns", "2", "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    sheet = np.asarray(Image.open(out).convert("RGBA"))
    meta = json.loads((tmp_path / "sheet.png.json").read_text())
    tiles = meta["tiles"]
    assert [t["label"] for t in tiles] == ["toon", "shaded", "cartoon"]
    assert [t["style"] for t in tiles] == ["toon", "shaded", "toon"] and not any(t["error"] for t in tiles)
    boxes = [t["box"] for t in tiles]
    assert boxes[0][1] == boxes[1][1] < boxes[2][1] and boxes[0][0] == boxes[2][0] < boxes[1][0]  # 2 columns
    assert sheet.shape[1] >= 2 * 48 and sheet.shape[0] >= 2 * 48
    from nprcli.renderer import Renderer

    r = Renderer(str(ring_path), "toon", options={"size": (48, 48), "ssaa": 1})
    for t in tiles:
        x, y, w, h = t["box"]
        r.restyle(t["style"], preset=[t["preset"]] if t["preset"] else None, options={"size": (48, 48), "ssaa": 1})
        expect = np.asarray(r.render().convert("RGBA"))
        assert np.array_equal(sheet[y:y + h, x:x + w], expect) and drawn_fraction(expect) > 0.05, t["label"]
        strip = sheet[y + h + 2: y + h + 20, x: x + w, :3]               # the label below the tile
        assert (strip.min(axis=-1) < 100).sum() > 15, t["label"]
    # the cartoon preset (outlines, highlight) is not the plain toon default
    a, c = (sheet[b[1]:b[1] + 48, b[0]:b[0] + 48] for b in (boxes[0], boxes[2]))
    assert not np.array_equal(a, c)


def test_gallery_draws_a_failing_tile_and_exits_1(tmp_path, ring_path, engine):
    bad = tmp_path / "three.toml"
    bad.write_text('style = "toon"\n[params]\nthresholds = [0.5]\n')   # 2 bands' thresholds
    out = tmp_path / "sheet.png"
    res = run(["gallery", str(ring_path), "--styles", "shaded", "--presets", str(bad), "--set", "params.bands=4",
               *TINY, "-o", str(out), "-q"])
    assert res.exit_code == 1
    assert "tile 'three' failed" in res.stderr
    meta = json.loads((tmp_path / "sheet.png.json").read_text())
    assert meta["tiles"][0]["error"] is None and "threshold" in meta["tiles"][1]["error"]
    x, y, w, h = meta["tiles"][1]["box"]
    tile = np.asarray(Image.open(out).convert("RGB"))[y:y + h, x:x + w]
    assert abs(float(tile[h // 2, w // 2].mean()) - 224) < 40       # the grey error tile
    res = run(["gallery", str(ring_path), "--set", "params.nope=1", "-o", str(out)])
    assert res.exit_code == 2 and "params.nope" in res.output


def _frames(path: Path) -> list[np.ndarray]:
    im = Image.open(path)
    out = []
    for k in range(im.n_frames):
        im.seek(k)
        out.append(np.asarray(im.convert("RGBA")).copy())
    return out


def test_turntable_gif_and_webp(tmp_path, ring_path, engine):
    # the ring stood on its rim (+Y up; by itself it lies flat, and every frame would match)
    pngs = tmp_path / "frames"
    up = ["--up", "y"]
    assert run(["turntable", str(ring_path), "--frames", "6", *TINY, *up, "-o", str(pngs), "-q"]).exit_code == 0
    ref = [np.asarray(Image.open(pngs / f"frame_{k:04d}.png").convert("RGBA")) for k in range(6)]
    for suffix in ("gif", "webp"):
        out = tmp_path / f"spin.{suffix}"
        res = run(["turntable", str(ring_path), "--frames", "6", *TINY, *up, "-o", str(out), "--fps", "10", "-q"])
        assert res.exit_code == 0, res.output
        im = Image.open(out)
        assert im.n_frames == 6 and im.info.get("loop") == 0
        im.seek(1)
        im.load()
        assert im.info["duration"] == 100
        frames = _frames(out)
        assert not np.array_equal(frames[0], frames[1])
        for got, want in zip(frames, ref):
            diff = np.abs(got[..., :3].astype(int) - want[..., :3].astype(int))
            if suffix == "webp":
                assert diff.max() == 0                          # lossless
            else:
                assert diff.mean() < 3.0                        # one shared palette, no dithering
        meta = json.loads(Path(str(out) + ".json").read_text())
        assert meta["fps"] == 10 and [f["azimuth"] for f in meta["frames"]] == [60.0 * k for k in range(6)]
    out = tmp_path / "clear.gif"
    assert run(["turntable", str(ring_path), "--frames", "2", *TINY, "--background", "transparent", "-o", str(out),
                "-q"]).exit_code == 0
    first = _frames(out)[0]
    assert first[0, 0, 3] == 0 and first[24, 4:44, 3].max() == 255
    res = run(["turntable", str(ring_path), "-o", str(tmp_path / "spin.avi")])
    assert res.exit_code == 2 and ".gif" in res.output


def test_turntable_mp4(tmp_path, ring_path, engine):
    ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "spin.mp4"
    res = run(["turntable", str(ring_path), "--frames", "5", "--size", "49x48", "--ssaa", "1", "-o", str(out),
               "--fps", "15", "-q"])
    assert res.exit_code == 0, res.output
    gen = ffmpeg.read_frames(str(out))
    info = next(gen)
    frames = [np.frombuffer(f, np.uint8).reshape(48, 50, 3) for f in gen]
    assert len(frames) == 5 and tuple(info["size"]) == (50, 48) and abs(info["fps"] - 15) < 0.01
    pngs = tmp_path / "frames"
    assert run(["turntable", str(ring_path), "--frames", "5", "--size", "49x48", "--ssaa", "1", "-o", str(pngs),
                "-q"]).exit_code == 0
    want = np.asarray(Image.open(pngs / "frame_0002.png").convert("RGB")).astype(float)
    mse = ((frames[2][:, :49].astype(float) - want) ** 2).mean()
    assert 10 * np.log10(255.0 ** 2 / max(mse, 1e-9)) > 28          # PSNR in dB
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".part")]
