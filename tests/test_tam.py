"""Tests of the tonal art map generator (nprcli.resources.tam).

Each property of Praun et al.'s TAMs is checked pixel-wise on the generated arrays:
tone nesting, resolution nesting, constant stroke width / dot size in texels, tone
targets, toroidal wrap, antialiasing, cross-hatching, determinism, caching, packing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from nprcli.errors import PresetError
from nprcli.resources import cache
from nprcli.resources.tam import TAM, generate_tam, render_dots, render_strokes, tam

TOLERANCE = 0.03  # documented bound on |mean ink - target| of every (level, tone)


@pytest.fixture(scope="module")
def hatch() -> TAM:
    return generate_tam()


@pytest.fixture(scope="module")
def stipple() -> TAM:
    return generate_tam(kind="stipple")


@pytest.fixture(params=["hatch", "stipple"])
def default_tam(request, hatch, stipple) -> TAM:
    return hatch if request.param == "hatch" else stipple


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path / "cache"))
    cache.clear_memory()
    yield
    cache.clear_memory()


def _ink_radius(t: TAM) -> float:
    """Distance (texels) within which a texel centre gets ink from a stroke or dot."""
    if t.params["kind"] == "hatch":
        return 0.5 * t.params["stroke_width"] + 0.5
    return t.params["dot_radius"] + 0.5


# --------------------------------------------------------------------------- layout


def test_layout(default_tam):
    t = default_tam
    assert len(t.levels) == 4
    for k, lv in enumerate(t.levels):
        assert lv.dtype == np.float32
        assert lv.shape == (6, 256 >> k, 256 >> k)
        assert lv.min() >= 0.0 and lv.max() <= 1.0
        assert not lv[0].any(), "tone 0 is blank paper"
    assert t.darkness().shape == (4, 6)


# --------------------------------------------------------------------------- 4. tone targets


def test_tone_targets_at_every_level(default_tam):
    t = default_tam
    targets = np.arange(6) / 5 * 0.9
    assert np.allclose(t.targets(), targets)
    err = np.abs(t.darkness() - targets[None, :])
    assert err.max() <= TOLERANCE
    # measured: < 0.003 at 256^2 and 128^2, < 0.01 at 32^2 (one stroke there is ~1.5 %)
    assert err[:2].max() <= 0.005
    assert err.max() <= 0.015


@pytest.mark.parametrize("kw", [
    dict(size=64, levels=3, tones=4),
    dict(size=128, levels=3, tones=8, max_darkness=0.7, kind="stipple"),
    dict(size=64, levels=2, stroke_width=2.5, length=(0.5, 0.8)),
])
def test_tone_targets_other_parameters(kw):
    t = generate_tam(**kw)
    assert t.tones == kw.get("tones", 6)
    assert np.abs(t.darkness() - t.targets()[None, :]).max() <= TOLERANCE


def test_unreachable_tolerance_warns():
    with pytest.warns(RuntimeWarning, match="target"):
        generate_tam(size=32, levels=2, tones=3, tolerance=1e-6)


# --------------------------------------------------------------------------- 1. tone nesting


def test_tone_nesting_is_exact(default_tam):
    # every stroke of tone i is in tone i+1: ink never decreases, texel by texel
    for lv in default_tam.levels:
        assert (np.diff(lv, axis=0) >= 0.0).all()
        assert (np.diff(lv, axis=0).sum(axis=(1, 2)) > 0).all()


def test_tone_nesting_survives_packing(hatch):
    a, b = hatch.packed()
    for k in range(4):
        inten = np.concatenate([a[k], b[k]], axis=2).astype(int)  # (h, w, 6)
        assert (np.diff(inten, axis=2) <= 0).all()


# --------------------------------------------------------------------------- 2. resolution nesting


def test_resolution_nesting(default_tam):
    """Every stroke of level k+1 is drawn at level k, at level k's resolution.

    Exact statement tested: where level k+1 has solid ink (coverage 1, i.e. a texel
    centre within R - 1 coarse texels of a stroke, R = ink radius), the 2x2 block of
    level k under it (nearest upsampling) holds a texel of ink >= bound, where
    bound = R - sqrt(D^2 - D + 1/2) with D = 2(R - 1) fine texels: the nearest of
    the block's four texel centres lies within sqrt(D^2 - D + 1/2) of the stroke.
    Strokes are half as wide in tile units at level k (same width in texels), so
    the rims cannot nest and only the solid core is compared.
    Bound: 0.79 for 1.6-texel strokes, 0.59 for 1.3-texel dots.
    """
    t = default_tam
    r = _ink_radius(t)
    d = 2.0 * (r - 1.0)
    bound = min(1.0, r - math.sqrt(d * d - d + 0.5)) - 1e-4
    for k in range(len(t.levels) - 1):
        fine, coarse = t.levels[k], t.levels[k + 1]
        tones, h, w = fine.shape
        block_max = fine.reshape(tones, h // 2, 2, w // 2, 2).max(axis=(2, 4))
        solid = coarse >= 1.0
        assert solid.sum() > 500  # the test is not vacuous
        assert block_max[solid].min() >= bound, (k, block_max[solid].min(), bound)


def test_resolution_nesting_of_a_single_stroke():
    # the same stroke (tile units) rendered at 32^2 and 64^2: the bound above is tight
    stroke = [(0.41, 0.37, 0.55, math.radians(3.0))]
    coarse = render_strokes(stroke, 32)
    fine = render_strokes(stroke, 64)
    block_max = fine.reshape(32, 2, 32, 2).max(axis=(1, 3))
    assert block_max[coarse >= 1.0].min() >= 0.79


# --------------------------------------------------------------------------- 3. stroke width


def _column_run_sums(img: np.ndarray) -> np.ndarray:
    """Ink summed over every vertical run of inked texels (cross-sections of strokes)."""
    sums = []
    for col in img.T:
        lab, n = ndimage.label(col > 0)
        if n:
            sums.append(np.asarray(ndimage.sum(col, lab, range(1, n + 1))))
    return np.concatenate(sums)


@pytest.mark.parametrize("width", [1.6, 2.4])
def test_constant_stroke_width_in_texels(width, hatch):
    # cross-section ink of a stroke = its width (exactly w / cos(angle) for the
    # antialiased profile); the median over all cross-sections of tone 1 (sparse,
    # horizontal) is the stroke width at every level
    t = hatch if width == 1.6 else generate_tam(stroke_width=width, tones=3)
    for k, lv in enumerate(t.levels):
        runs = _column_run_sums(lv[1])
        assert len(runs) > 50
        assert abs(np.median(runs) - width) < 0.02, (k, np.median(runs))


def test_single_stroke_profile():
    # a column through a stroke sums to w / cos(theta) whatever the sub-texel offset
    theta = math.radians(2.0)
    for n in (32, 64, 128, 256):
        for y in (0.3, 0.3 + 0.37 / n, 0.3 + 0.5 / n):
            img = render_strokes([(0.5, y, 0.5, theta)], n, stroke_width=1.6)
            mid = img[:, n // 2 - n // 8: n // 2 + n // 8].sum(axis=0)
            assert np.allclose(mid, 1.6 / math.cos(theta), atol=0.01)


def test_strokes_are_antialiased(hatch):
    lv = hatch.levels[0][2]
    inked = lv > 0
    partial = (lv > 0) & (lv < 1)
    assert partial.sum() > 0.3 * inked.sum()  # soft rims, not aliased pixels
    assert (lv >= 1.0).sum() > 0.2 * inked.sum()  # solid cores


# --------------------------------------------------------------------------- 5. stroke layout


def _anisotropy(img: np.ndarray, paper: np.ndarray) -> float:
    """> 1: structure along u (horizontal strokes); < 1: along v (vertical strokes).

    Mean ink step between u-neighbours vs v-neighbours, counted only where both
    texels were blank before (``paper``), so older strokes do not count.
    """
    def steps(axis):
        d = np.abs(img - np.roll(img, -1, axis=axis))
        both = paper & np.roll(paper, -1, axis=axis)
        return d[both].mean()
    return steps(0) / steps(1)


def test_hatching_direction_and_cross_hatching(hatch):
    targets = hatch.targets()
    for k, lv in enumerate(hatch.levels):
        for i in range(1, 6):
            a = _anisotropy(lv[i] - lv[i - 1], lv[i - 1] == 0)
            if targets[i] > hatch.params["cross_from"]:
                assert a < 0.25, (k, i, a)  # new strokes run along v (rotated 90 deg)
            else:
                assert a > 4.0, (k, i, a)  # strokes run along u


def test_strokes_wrap_around_the_tile(hatch):
    # a stroke crossing the border is the same as a rolled one in the middle
    n = 64
    centre = render_strokes([(0.5, 0.5, 0.7, 0.05)], n)
    wrapped = render_strokes([(0.0, 0.25, 0.7, 0.05)], n)
    assert np.allclose(np.roll(centre, (-n // 4, -n // 2), axis=(0, 1)), wrapped, atol=1e-5)
    # and the TAM is seamless: the seam columns/rows differ like any neighbours do
    for lv in (hatch.levels[0][2], hatch.levels[2][4]):
        for axis in (0, 1):
            steps = np.abs(np.diff(lv, axis=axis, append=np.take(lv, [0], axis=axis)))
            seam = np.take(steps, [-1], axis=axis).mean()
            assert seam < 2.0 * steps.mean() + 0.02


def test_candidates_spread_the_strokes():
    # best-of-many candidates fill the tile more evenly than random placement
    def unevenness(c):
        t = generate_tam(size=128, levels=2, tones=3, candidates=c, spacing=0.0, seed=3)
        return t.levels[0][1].mean(axis=1).std()  # per-row ink, strokes run along rows
    assert unevenness(16) < 0.8 * unevenness(1)


def test_stroke_lengths_vary_within_range():
    # exactly horizontal strokes (no jitter): every stroke leaves, in the row nearest
    # its axis, a run of ink >= 0.5 that is its length plus 0 to 1.6 texels
    n = 256
    t = generate_tam(size=n, levels=1, tones=2, max_darkness=0.2, angle_jitter=0.0, seed=1)
    runs = []
    for row in t.levels[0][1] >= 0.5:
        if row.all():
            runs.append(n)
            continue
        lab, count = ndimage.label(np.roll(row, -int(np.argmin(row))))  # unwrap the torus
        runs.extend(np.bincount(lab)[1:count + 1])
    lengths = (np.array(runs) - 1.6) / n
    assert len(lengths) > 50
    assert lengths.max() <= 1.0 + 0.01
    assert np.percentile(lengths, 10) >= 0.29  # (rare shorter runs: rims of two strokes)
    assert np.percentile(lengths, 90) - np.percentile(lengths, 10) > 0.3  # lengths vary


# --------------------------------------------------------------------------- 6. stipple


def test_stipple_dot_size_constant_in_texels(stipple):
    single = math.pi * 1.3 ** 2 + math.pi / 12  # ink of one antialiased dot
    for k, lv in enumerate(stipple.levels):
        img = lv[1]
        lab, n = ndimage.label(img > 0)
        sums = np.asarray(ndimage.sum(img, lab, range(1, n + 1)))
        assert n > 20
        assert abs(np.median(sums) - single) < 0.25, (k, np.median(sums))


def test_stipple_dots_stay_separate(stipple):
    # visible dot cores (ink >= 0.5) of one dot hold 4-7 texels; at tone 1 (18 %)
    # nearly every core is a single dot
    for k, lv in enumerate(stipple.levels):
        lab, n = ndimage.label(lv[1] >= 0.5)
        sizes = np.bincount(lab.ravel())[1:]
        assert (sizes <= 7).mean() >= 0.95, k


def test_stipple_spacing_helps():
    def separate(spacing):
        t = generate_tam(kind="stipple", size=128, levels=1, tones=2, max_darkness=0.18,
                         spacing=spacing, seed=5)
        lab, _ = ndimage.label(t.levels[0][1] >= 0.5)
        return (np.bincount(lab.ravel())[1:] <= 7).mean()
    assert separate(1.0) >= 0.98 > separate(0.0)


def test_single_dot_render():
    img = render_dots([(0.5, 0.5)], 32, dot_radius=1.3)
    assert abs(img.sum() - (math.pi * 1.3 ** 2 + math.pi / 12)) < 0.25
    assert img.max() == 1.0 and ((img > 0) & (img < 1)).any()


# --------------------------------------------------------------------------- 7. determinism


def test_seeded_and_deterministic():
    kw = dict(size=64, levels=3, tones=4)
    a, b = generate_tam(**kw), generate_tam(**kw)
    c = generate_tam(seed=1, **kw)
    for x, y, z in zip(a.levels, b.levels, c.levels):
        assert np.array_equal(x, y)
        assert not np.array_equal(x, z)
    s1 = generate_tam(kind="stipple", **kw)
    s2 = generate_tam(kind="stipple", **kw)
    assert all(np.array_equal(x, y) for x, y in zip(s1.levels, s2.levels))


# --------------------------------------------------------------------------- 8. cache


def test_cached(tmp_path, monkeypatch):
    import nprcli.resources.tam as T

    kw = dict(size=128, levels=3, kind="stipple", seed=7)
    first = tam(**kw)
    assert list((tmp_path / "cache").glob("tam-*.npz"))
    fresh = generate_tam(**kw)
    real_build = T._build

    def not_again(*a, **k):
        raise AssertionError("the TAM was generated again although it is cached")

    monkeypatch.setattr(T, "_build", not_again)
    second = tam(**kw)
    assert second.levels[0] is first.levels[0]  # memory cache

    cache.clear_memory()
    third = tam(**kw)  # disk cache
    for x, y, z in zip(first.levels, third.levels, fresh.levels):
        assert np.array_equal(x, z) and np.array_equal(y, z)
        assert not x.flags.writeable
    assert third.params == first.params
    assert third.params["kind"] == "stipple" and third.params["seed"] == 7
    monkeypatch.setattr(T, "_build", real_build)
    assert tam(**dict(kw, seed=8)).levels[0] is not first.levels[0]


@pytest.mark.gl
def test_a_second_render_is_served_from_the_disk_cache(tmp_path, monkeypatch, engine, sphere_mesh):
    """A hatching frame that samples its TAM (``direction = "axes"``: the curvature
    default draws strokes without one) builds it once and stores it; a later render whose process
    holds neither the arrays nor the uploaded textures (a new process, as a batch
    worker is) reads the stored file -- the builder is not called -- and draws the same
    frame."""
    import nprcli.resources.tam as T
    from nprcli.renderer import Renderer

    built, read = [], []
    real_build, real_read = T._build, cache._read
    monkeypatch.setattr(T, "_build", lambda *a, **k: built.append(1) or real_build(*a, **k))
    monkeypatch.setattr(cache, "_read", lambda *a, **k: read.append(a[0]) or real_read(*a, **k))

    def frame():
        r = Renderer(sphere_mesh, "hatching", size=(64, 64), ssaa=1, seed=9173,
                     set=["params.tam_size=64", "params.direction=axes"])
        return r.render_array()

    first = frame()
    assert built == [1] and list((tmp_path / "cache").glob("tam-*.npz"))
    assert (first[..., :3] < 128).any() and (first[..., :3] > 200).any()      # hatched, not blank
    # forget the arrays and the textures made of them, as a fresh process would
    cache.clear_memory()
    for key in [k for k in engine.textures if k[0] == "tam"]:
        engine.textures.pop(key).release()
    read.clear()
    monkeypatch.setattr(T, "_build", lambda *a, **k: pytest.fail("the TAM was built again although stored"))
    second = frame()
    assert [p.name for p in read] and all(p.name.startswith("tam-") for p in read)
    assert np.array_equal(first, second)


def test_bad_parameters():
    with pytest.raises(PresetError):
        generate_tam(kind="crayon")
    with pytest.raises(PresetError):
        generate_tam(size=48, levels=4)
    with pytest.raises(PresetError):
        generate_tam(length=(0.8, 0.2))
    with pytest.raises(PresetError):
        tam(colour="red")


# --------------------------------------------------------------------------- packing


def test_packed_six_tones(hatch):
    a, b = hatch.packed()
    for k, lv in enumerate(hatch.levels):
        n = 256 >> k
        for tex, first in ((a, 0), (b, 3)):
            assert tex[k].dtype == np.uint8 and tex[k].shape == (n, n, 3)
            expect = np.rint((1.0 - lv[first:first + 3]) * 255).astype(np.uint8)
            assert np.array_equal(tex[k], np.moveaxis(expect, 0, -1))
    assert (a[0][..., 0] == 255).all()  # tone 0: paper
    assert a[0][..., 1].mean() > b[0][..., 2].mean()


def test_packed_other_tone_counts():
    t = generate_tam(size=64, levels=3, tones=4)
    textures = t.packed()
    assert len(textures) == 2 and all(len(tex) == 3 for tex in textures)
    assert (textures[1][0][..., 1:] == 255).all()  # unused channels are paper
    t7 = generate_tam(size=32, levels=1, tones=7)
    assert len(t7.packed()) == 3
    chain = t.packed(complete_chain=True)[0]
    assert [m.shape[0] for m in chain] == [64, 32, 16, 8, 4, 2, 1]
    assert abs(chain[-1][0, 0, 2] / 255 - (1 - t.darkness()[-1, 2])) < 0.01
