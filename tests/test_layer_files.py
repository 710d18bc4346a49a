"""A layer's file decodes to the array it was made from (masks: blank and inked alike);
a map's file is what np.save writes, written from the array's memory without a join, and
a write that fails part-way replaces nothing."""

import errno
import io
import os

import numpy as np
import pytest
from PIL import Image

from nprcli.errors import OutputError
from nprcli.fileio import Chunks, write_together
from nprcli.output import grey_png, layer_bytes, layer_files


def test_masks_decode_to_their_pixels_blank_or_not():
    rng = np.random.default_rng(3)
    inked = (rng.random((9, 13)) < 0.2).astype(np.uint8) * rng.integers(1, 256, (9, 13), dtype=np.uint8)
    for arr in (np.zeros((9, 13), np.uint8), inked, np.zeros((9, 13), np.uint8), np.zeros((13, 9), np.uint8)):
        png = Image.open(io.BytesIO(grey_png(arr)))
        assert png.mode == "L" and png.size == (arr.shape[1], arr.shape[0])
        assert np.array_equal(np.asarray(png), arr)


def _png_rows(png: bytes) -> bytes:
    """The inflated IDAT of a one-IDAT PNG (zlib checks the stream's Adler-32)."""
    import zlib

    at = png.index(b"IDAT")
    n = int.from_bytes(png[at - 4:at], "big")
    return zlib.decompress(png[at + 4:at + 4 + n])


@pytest.mark.parametrize("level", [0, 1, 6, 9])
def test_masks_with_runs_of_blank_rows_decode_exactly(level):
    """Runs of blank rows are stitched in from blocks made once: the file decodes to the
    mask (Pillow) and its stream to the rows zlib would compress, its checksum right,
    wherever the runs fall (first and last rows, one row short of a run, one row)."""
    from nprcli.output import ZERO_RUN_ROWS

    rng = np.random.default_rng(level)
    k = ZERO_RUN_ROWS
    masks = [np.full((3, 4), 200, np.uint8), np.eye(1, dtype=np.uint8)]
    for h, w in [(k, 5), (k + 1, 5), (3 * k, 1), (70, 33), (257, 64), (513, 512)]:
        for _ in range(4):
            m = np.zeros((h, w), np.uint8)
            for _ in range(rng.integers(1, 5)):
                r0 = int(rng.integers(0, h))
                r1 = min(h, r0 + int(rng.integers(1, 2 * k)))
                m[r0:r1] = rng.integers(1, 256, (r1 - r0, w)) * (rng.random((r1 - r0, w)) < 0.3)
            m[int(rng.integers(0, h)), int(rng.integers(0, w))] = 255
            masks.append(m)
    edge = np.zeros((4 * k, 9), np.uint8)
    edge[0, 0] = edge[-1, -1] = edge[k + 1, 3] = 7      # ink on the first, last and a lone row
    masks.append(edge)
    for m in masks:
        png = grey_png(m, level)
        assert np.array_equal(np.asarray(Image.open(io.BytesIO(png))), m)
        rows = np.zeros((m.shape[0], m.shape[1] + 1), np.uint8)
        rows[:, 1:] = m
        assert _png_rows(png) == rows.tobytes()


def test_a_map_is_an_npy_of_its_values():
    depth = np.linspace(0, 3, 35, dtype=np.float32).reshape(5, 7)
    back = np.load(io.BytesIO(bytes(layer_bytes(depth))))
    assert back.dtype == np.float32 and np.array_equal(back, depth)


def _saved(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def test_map_files_are_np_saves_bytes_written_from_the_arrays_memory(tmp_path):
    rng = np.random.default_rng(5)
    maps = {"depth": rng.random((6, 9), dtype=np.float32),
            "normal": rng.random((6, 9, 3)).astype(np.float16),
            "ids": rng.integers(0, 9, (6, 9, 2), dtype=np.uint16),
            "wide": rng.integers(0, 1 << 20, (6, 9, 2), dtype=np.int32),
            "flipped": rng.random((9, 6), dtype=np.float32)[::-1]}      # not contiguous: copied once
    files, names = layer_files(tmp_path / "f.png", maps)
    assert names["depth"] == "f.depth.npy" and len(files) == 5
    for _, data in files:
        assert isinstance(data, Chunks) and len(data) == 2
        assert data.nbytes == len(bytes(data))
    depth = next(d for p, d in files if p.name == "f.depth.npy")
    assert np.shares_memory(np.frombuffer(depth[1], np.float32), maps["depth"])     # the array's own memory
    write_together(files)
    for name, arr in maps.items():
        assert (tmp_path / f"f.{name}.npy").read_bytes() == _saved(arr), name
        back = np.load(tmp_path / f"f.{name}.npy")
        assert back.dtype == arr.dtype and np.array_equal(back, arr)


def test_a_streamed_write_that_fails_part_way_replaces_no_file(tmp_path, monkeypatch):
    """The array's memory is written after the header: the disk filling up there leaves
    every file of the set as it was, and no temporary file behind."""
    from nprcli import fileio

    for name in ("f.png", "f.depth.npy"):
        (tmp_path / name).write_bytes(b"before")
    depth = np.arange(4096, dtype=np.float32).reshape(64, 64)
    files, _ = layer_files(tmp_path / "f.png", {"depth": depth})
    header = len(files[0][1][0])
    writes = []

    class DiskFillsAfterTheHeader:
        def __init__(self, fh):
            self.fh, self.name, self.written = fh, fh.name, 0

        def write(self, part):
            writes.append(memoryview(part).nbytes)
            self.written += writes[-1]
            if self.written > header:
                raise OSError(errno.ENOSPC, "No space left on device")
            return self.fh.write(part)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    monkeypatch.setattr(fileio, "open", lambda *a, **k: DiskFillsAfterTheHeader(open(*a, **k)), raising=False)
    with pytest.raises(OutputError, match="no space left on device"):
        write_together([(tmp_path / "f.png", b"PNG data"), *files])
    assert writes == [8, header, depth.nbytes]              # the header written, then the array, unjoined
    assert sorted(os.listdir(tmp_path)) == ["f.depth.npy", "f.png"]
    assert (tmp_path / "f.png").read_bytes() == (tmp_path / "f.depth.npy").read_bytes() == b"before"


@pytest.mark.parametrize("ssaa", [1, 2, 3, 4])
def test_the_masks_box_filter_is_the_rounded_mean_of_each_block(ssaa):
    """The masks' box filter (integer sums, a pixel's channels as the lanes of one
    uint64, the mean from a table) is np.round of the block's mean, half to even --
    exact halves included -- with the rows flipped."""
    from nprcli.pipeline.layers import _down

    rng = np.random.default_rng(ssaa)
    h, w = 7, 5
    mask = rng.integers(0, 256, (h * ssaa, w * ssaa, 4)).astype(np.uint8)
    mask[: 2 * ssaa] = 255                                    # the largest sums
    mask[2 * ssaa: 3 * ssaa] = rng.integers(0, 2, (ssaa, w * ssaa, 4)) * 255    # halves where n is even
    mean = mask.reshape(h, ssaa, w, ssaa, 4).astype(np.float64).mean(axis=(1, 3))
    got = _down(mask, ssaa)
    assert got.dtype == np.uint8 and got.shape == (h, w, 4)
    assert np.array_equal(got, np.round(mean).astype(np.uint8)[::-1])
    if ssaa in (2, 4):
        assert (mean % 1 == 0.5).any()                         # the test has exact halves
