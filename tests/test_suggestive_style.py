"""The suggestive style rendered: nothing beyond the silhouette on a sphere, inner saddle only
on a torus, steady across turntable frames."""

from __future__ import annotations

import numpy as np
from conftest import analytic_sphere_radius_px

from nprcli.lines.types import SUGGESTIVE
from nprcli.mesh import from_trimesh
from nprcli.renderer import Renderer


def torus(R=1.0, r=0.4, nu=96, nv=48):
    import trimesh

    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, nu, endpoint=False),
                       np.linspace(0, 2 * np.pi, nv, endpoint=False), indexing="ij")
    pts = np.stack([(R + r * np.cos(v)) * np.cos(u), r * np.sin(v), (R + r * np.cos(v)) * np.sin(u)], -1)
    idx = np.arange(nu * nv).reshape(nu, nv)
    a, b = idx, np.roll(idx, -1, 0)
    c, d = np.roll(b, -1, 1), np.roll(a, -1, 1)
    faces = np.concatenate([np.stack([a, d, c], -1).reshape(-1, 3), np.stack([a, c, b], -1).reshape(-1, 3)])
    return from_trimesh(trimesh.Trimesh(pts.reshape(-1, 3), faces, process=False), name="torus")


def test_sphere_has_nothing_beyond_the_silhouette(sphere_mesh, engine):
    r = Renderer(sphere_mesh, "suggestive", size=(192, 192), ssaa=1,
                 set=["params.threshold=0.0", "render.pixel_sizes=absolute"])
    img = np.asarray(r.render().convert("L")).astype(float)
    ys, xs = np.nonzero(img < 128)
    d = np.hypot(xs + 0.5 - 96, ys + 0.5 - 96)
    expected = analytic_sphere_radius_px(r.camera())
    assert len(d) > 2 * np.pi * expected            # the contour is drawn
    assert np.abs(d - expected).max() < 3.0          # and nothing else
    segs = r.pipeline.passes[-1].last
    assert not np.any(segs.types == SUGGESTIVE)


def test_torus_suggestive_lines_on_inner_saddle_only(engine):
    m = torus()
    r = Renderer(m, "suggestive", size=(256, 256), ssaa=1, elevation=35.0, azimuth=20.0,
                 set=["params.smooth_contours=false", "params.silhouette=false", "params.boundary=false",
                      "params.threshold=0.005"])
    img = np.asarray(r.render().convert("L")).astype(float)
    last = r.pipeline.passes[-1].last
    sel = last.types == SUGGESTIVE
    assert sel.sum() > 10
    pts = last.segments[sel].reshape(-1, 3)
    # undo the normalisation: distance from the torus axis (y) below R means the inner part
    rho = np.hypot(pts[:, 0], pts[:, 2]) * m.scale
    assert np.all(rho < 1.0 + 1e-3)
    assert (img < 200).sum() > 10                     # and they are drawn


def test_turntable_frames_are_steady(engine):
    import trimesh

    bumpy = trimesh.creation.icosphere(subdivisions=5)
    v = bumpy.vertices
    v *= (1 + 0.2 * np.sin(5 * v[:, [0]]) * np.cos(4 * v[:, [1]]))
    m = from_trimesh(trimesh.Trimesh(v, bumpy.faces), name="bumpy")
    r = Renderer(m, "suggestive", size=(160, 160), ssaa=1, set=["params.threshold=0.005"])
    lengths = []
    for az in (0.0, 1.0, 2.0):
        r.render_frame(az, over="turn")             # as a turntable: one framing
        last = r.pipeline.passes[-1].last
        sel = last.types == SUGGESTIVE
        seg = last.segments[sel]
        lengths.append(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1).sum())
    assert lengths[0] > 0
    # no flicker between nearby frames (the contour grows smoothly here, ~5 % a degree)
    assert all(max(a, b) / min(a, b) < 1.1 for a, b in zip(lengths, lengths[1:]))


def test_threshold_is_scale_independent(engine):
    import trimesh

    base = trimesh.creation.icosphere(subdivisions=4)
    v = base.vertices * (1 + 0.1 * np.sin(5 * base.vertices[:, [0]]))
    counts = []
    for s in (0.01, 100.0):
        m = from_trimesh(trimesh.Trimesh(v * s, base.faces), name="s")
        r = Renderer(m, "suggestive", size=(128, 128), ssaa=1, set=["params.threshold=0.005"])
        r.render()
        last = r.pipeline.passes[-1].last
        counts.append(int((last.types == SUGGESTIVE).sum()))
    assert counts[0] > 0 and counts[0] == counts[1]


def _suggestive_near_contour(mesh, size=256, **cam):
    """(suggestive stroke length, of it within 4 px at 1024 of the contour), output px."""
    from scipy.spatial import cKDTree

    from nprcli.lines.types import CONTOUR

    r = Renderer(mesh, "suggestive", size=(size, size), ssaa=1, **cam)
    r.render_frame()
    st = r.pipeline.passes[-1].last.strokes
    t = st.types[st.point_stroke()]
    seg = st.segment_index()
    length = np.linalg.norm(st.points[seg + 1] - st.points[seg], axis=1)
    sug = t[seg] == SUGGESTIVE
    if not (t == CONTOUR).any():
        return float(length[sug].sum()), 0.0
    d, _ = cKDTree(st.points[t == CONTOUR]).query(0.5 * (st.points[seg] + st.points[seg + 1]))
    return float(length[sug].sum()), float(length[sug & (d < 4.0 * size / 1024)].sum())


def test_suggestive_contours_do_not_double_a_scans_rim():
    """Near a rim the suggestive contour and the contour are one line, drawn once."""
    import trimesh

    m = trimesh.creation.torus(1.0, 0.4, major_sections=96, minor_sections=48)
    m.vertices = m.vertices + np.random.default_rng(3).normal(0.0, 0.004, m.vertices.shape)
    total, near = _suggestive_near_contour(from_trimesh(m, name="noisy"), 512, azimuth=20.0, elevation=35.0)
    assert total > 0
    assert near <= 0.2 * total, (near, total)          # 0.32 of it without

