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
