"""``pipeline.prepare_mesh``: the per-mesh analysis a batch worker does on a thread for
the next mesh is exactly what the first frame would build, so that frame builds nothing."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from nprcli.mesh import from_trimesh
from nprcli.pipeline import prepare_mesh
from nprcli.renderer import Renderer, resolve_config


def _part():
    box = trimesh.creation.box((1.2, 0.8, 0.6))
    ball = trimesh.creation.icosphere(3, radius=0.45)
    ball.apply_translation((0.0, 0.55, 0.0))
    return trimesh.util.concatenate([box, ball])


def _fail(*_a, **_k):
    raise AssertionError("built during the frame, not by prepare_mesh")


@pytest.mark.parametrize("style", ["lines", "suggestive", "hatching"])
def test_prepared_mesh_renders_the_same_without_building_anything(style, engine, monkeypatch):
    plain = from_trimesh(_part(), name="plain")
    ref = np.asarray(Renderer(plain, style, size=(128, 128), ssaa=1).render_array(azimuth=30))

    prepared = from_trimesh(_part(), name="prepared")
    st, cfg, _ = resolve_config(style)
    prepare_mesh(st, cfg, prepared)
    built = set(prepared._cache)
    assert ("hull",) in built
    if style in ("lines", "suggestive"):
        assert any(k[0] == "feature-edges" for k in built)
        assert any(k[0] == "corner-normals" for k in built)
    if style == "suggestive":
        assert any(k[0] == "curvature" for k in built)
    if style == "hatching":
        assert any(k[0] == "hatch-phases" for k in built)

    import nprcli.geometry.curvature as C
    import nprcli.lines.sources as S
    import nprcli.passes.hatch as H

    monkeypatch.setattr(S.F, "extract_feature_edges", _fail)
    monkeypatch.setattr(C, "compute_curvature", _fail)
    monkeypatch.setattr(H, "_build_stream", _fail)
    out = np.asarray(Renderer(prepared, style, size=(128, 128), ssaa=1).render_array(azimuth=30))
    assert np.array_equal(out, ref)
    assert (out[..., :3].min(axis=-1) < 100).sum() > 50      # something was drawn
