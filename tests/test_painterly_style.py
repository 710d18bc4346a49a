"""The painterly style rendered: determinism, stroke counts, colours from the reference
(Hertzmann's planner, ``mode = "planner"``, whose strokes the pass keeps)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import drawn_fraction, two_colour_boxes

from nprcli.errors import StyleError
from nprcli.renderer import Renderer

SIZE = (128, 128)


def _render(sets=(), preset=None, seed=0, mesh=None):
    r = Renderer(mesh, "painterly", preset=preset, size=SIZE, set=['params.mode="planner"', *sets], seed=seed)
    img = r.render_array()
    return img, r.pipeline.passes[0].strokes, r


def test_deterministic_with_seed(engine):
    a, sa, _ = _render(seed=3)
    b, sb, _ = _render(seed=3)
    c, sc, _ = _render(seed=4)
    assert np.array_equal(a, b) and len(sa) == len(sb) and drawn_fraction(a) > 0.1
    assert not np.array_equal(a, c)


def test_stroke_count_grows_as_threshold_falls(engine):
    counts = [len(_render([f"params.threshold={t}"])[1]) for t in (200.0, 100.0, 40.0)]
    assert counts[0] < counts[1] < counts[2], counts


def test_colours_come_from_the_reference(engine):
    img, strokes, r = _render(["params.jitter_value=0.0", "params.opacity=1.0", "params.bristles=0.0",
                               "params.relief=0.0"])
    ref = r.pipeline.passes[0].reference_image() * 255.0
    ref_cols = ref[ref[..., 3] > 250][:, :3].astype(float)
    # every stroke's colour is a colour of the (blurred) reference: near the reference's colour set
    sc = strokes.color[:, :3] * 255.0
    from scipy.spatial import cKDTree

    tree = cKDTree(np.unique(ref_cols, axis=0))
    d, _ = tree.query(sc)
    assert np.percentile(d, 90) < 40
    # painted pixels inside the object are near reference colours too
    inside = ref[..., 3] > 250
    d2, _ = tree.query(img[inside][:, :3].astype(float))
    assert np.median(d2) < 25


def test_paper_presets_render_differently(engine):
    runs = {p: _render(preset=[p]) for p in ("impressionist", "pointillist")}
    imgs = {p: run[0].astype(int) for p, run in runs.items()}
    r = runs["impressionist"][2]
    inside = r.pipeline.passes[0].reference_image()[..., 3] > 0.98
    assert np.mean(np.abs(imgs["impressionist"] - imgs["pointillist"])[inside][:, :3]) > 10
    _, s_pt, _ = _render(preset=["pointillist"])
    assert np.all(s_pt.counts == 1)   # dabs


def test_reference_style_is_configurable_and_checked(engine):
    """The strokes take their colours from the reference style's frame: over a red and a
    blue box, each painted half has the colour of that half in the reference style
    rendered on its own -- shaded, and gooch (whose cool-to-warm blend gives other
    colours), so the painting follows the style named, not the material."""
    mesh = two_colour_boxes()
    cam = dict(azimuth=0.0, elevation=10.0)
    half = SIZE[0] // 2
    painted = {}
    for ref in ("shaded", "gooch"):
        r = Renderer(mesh, "painterly", size=SIZE, seed=0, **cam,
                     set=['params.mode="planner"', f'params.reference="{ref}"', "outline.enabled=false"])
        img = r.render_array()
        assert r.pipeline.passes[0].reference.style.name == ref and len(r.pipeline.passes[0].strokes) > 0
        alone = Renderer(mesh, ref, size=SIZE, background="transparent", **cam).render_array()
        inside = alone[..., 3] > 250
        for side, cols in (("red", slice(0, half)), ("blue", slice(half, None))):
            m = np.zeros_like(inside)
            m[:, cols] = inside[:, cols]
            want = np.median(alone[m][:, :3], axis=0)
            got = np.median(img[m][:, :3].astype(float), axis=0)
            assert np.abs(got - want).max() <= 12, (ref, side, got, want)
            painted[ref, side] = got
        assert painted[ref, "red"][0] > painted[ref, "red"][2] + 60
        assert painted[ref, "blue"][2] > painted[ref, "blue"][0] + 40
    for side in ("red", "blue"):                    # the two references really differ
        assert np.abs(painted["shaded", side] - painted["gooch", side]).max() > 40
    with pytest.raises(StyleError):
        _render(["params.reference=\"painterly\""])
