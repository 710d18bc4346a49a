"""Marks linked into lines (the link pass, the outline's minimum stroke) and toon bands
without islands on a bumpy surface -- measured on synthetic maps and procedural meshes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy import ndimage

from nprcli.mesh import from_trimesh
from nprcli.passes.link import link_marks
from nprcli.renderer import Renderer


def test_link_joins_dashes_drops_specks_and_keeps_candidates_that_continue_a_line():
    m = np.zeros((40, 120), np.float32)
    m[10, 5:100] = 1.0
    m[10, 30:32] = 0.0                 # a gap of two pixels in a line
    m[10, 60:70] = 0.4                 # candidates continuing it
    m[20, 5:100:6] = 1.0               # a dot train: dots six pixels apart
    m[30, 10:40] = 0.4                 # a line of candidates only
    m[35, 50:53] = 1.0                 # a speck
    out = link_marks(m, gap=2, min_length=8)
    assert out[10, 5:100].all()        # one line: the gap closed, the candidates kept
    assert not out[20].any()           # dots farther apart than the gap stay dots, and go
    assert not out[30].any()           # no certain mark: not a line
    assert not out[35].any()           # shorter than a stroke
    assert out.sum() == 95


def bumpy_sphere() -> trimesh.Trimesh:
    """A sphere with a scan's bumps: a low sine relief plus vertex noise."""
    s = trimesh.creation.icosphere(subdivisions=6)
    v = s.vertices
    bump = 0.015 * np.sin(9 * v[:, 0]) * np.sin(11 * v[:, 1]) * np.sin(7 * v[:, 2] + 1.0)
    s.vertices = v * (1 + bump)[:, None] + np.random.default_rng(7).normal(0.0, 0.002, v.shape)
    return s


@pytest.mark.gl
def test_toon_bands_have_no_islands_on_a_bumpy_surface():
    """The bands come from a shading smoothed on the surface: no islands of a few pixels
    where the bumps cross a band's threshold (124 of them without, 20 with)."""
    r = Renderer(from_trimesh(bumpy_sphere(), name="bumpy"), "toon", size=(256, 256), azimuth=20.0,
                 elevation=20.0)
    im = np.asarray(r.render().convert("RGBA")).astype(np.float64)
    g = np.round(im[..., :3].mean(axis=-1))
    interior = ndimage.binary_erosion(im[..., 3] > 127, iterations=3)
    levels, counts = np.unique(g[interior], return_counts=True)
    bands = levels[counts > 0.02 * interior.sum()]
    islands = 0
    for level in bands:
        lab, _ = ndimage.label((np.abs(g - level) < 1.5) & interior)
        islands += int((np.bincount(lab.ravel())[1:] < 4).sum())     # under 2 x 2 pixels
    assert islands <= 25, islands
