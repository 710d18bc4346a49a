"""A layer's file decodes to the array it was made from (masks: blank and inked alike)."""

import io

import numpy as np
from PIL import Image

from nprcli.output import grey_png, layer_bytes


def test_masks_decode_to_their_pixels_blank_or_not():
    rng = np.random.default_rng(3)
    inked = (rng.random((9, 13)) < 0.2).astype(np.uint8) * rng.integers(1, 256, (9, 13), dtype=np.uint8)
    for arr in (np.zeros((9, 13), np.uint8), inked, np.zeros((9, 13), np.uint8), np.zeros((13, 9), np.uint8)):
        png = Image.open(io.BytesIO(grey_png(arr)))
        assert png.mode == "L" and png.size == (arr.shape[1], arr.shape[0])
        assert np.array_equal(np.asarray(png), arr)


def test_a_map_is_an_npy_of_its_values():
    depth = np.linspace(0, 3, 35, dtype=np.float32).reshape(5, 7)
    back = np.load(io.BytesIO(layer_bytes(depth)))
    assert back.dtype == np.float32 and np.array_equal(back, depth)
