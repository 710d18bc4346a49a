"""The engine's resource lifetime: render targets stay within a budget over many sizes,
and a closed Renderer leaves none behind."""

from __future__ import annotations

import numpy as np

from nprcli.renderer import Renderer


def test_targets_stay_within_the_budget_over_many_sizes(engine, sphere_mesh, monkeypatch):
    r = Renderer(sphere_mesh, "toon", size=(64, 64))
    engine = r.engine    # the renderer's own (another test may have made a context of its own device)
    monkeypatch.setattr(engine, "target_budget", 2 * 2**20)
    held, made = [], 0
    for k in range(16):
        w, h = 96 + 7 * k, 80 + 5 * k            # a new size every frame
        r.restyle("toon", size=(w, h))
        img = r.render_array()
        assert img.shape == (h, w, 4) and img[..., 3].max() == 255
        one_frame = sum(b for key, b in engine._target_bytes.items()
                        if engine._target_used[key] == engine._tick - 1)
        made += one_frame
        held.append(engine.target_bytes())
        assert engine.target_bytes() <= max(engine.target_budget, 3 * one_frame)
    assert held[-1] < 0.5 * made                 # without eviction: every size's targets


def test_close_releases_the_targets_and_rendering_goes_on(engine, sphere_mesh):
    with Renderer(sphere_mesh, "toon", size=(64, 64)) as r:
        engine = r.engine
        first = r.render_array()
        assert engine.target_bytes() > 0
    assert engine.target_bytes() == 0
    again = Renderer(sphere_mesh, "toon", size=(64, 64)).render_array()
    assert np.array_equal(first, again)
