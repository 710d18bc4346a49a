"""Ridges and valleys of curvature (Ohtake et al. 2004), apparent ridges (Judd et al.
2007), principal highlights (DeCarlo & Rusinkiewicz 2007) and isophotes on shapes whose
answer is known, and on noisy copies of them."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import write_mesh

from nprcli.geometry.curvature import compute_curvature
from nprcli.geometry.ridges import (
    apparent_ridge_segments,
    isophote_segments,
    principal_highlight_segments,
    ridge_segments,
)
from nprcli.geometry.suggestive import ViewPoint


def noisy(mesh, sigma: float, seed: int = 0):
    out = mesh.copy()
    out.vertices = out.vertices + np.random.default_rng(seed).normal(size=out.vertices.shape) * sigma
    return out


def ellipsoid():
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=4)
    m.vertices = m.vertices * [1.0, 0.7, 0.45]
    return m


def sheet():
    """z = 0.5 sin x over three periods: crests (ridges) at x = pi/2 mod 2 pi, troughs
    (valleys) at 3 pi / 2."""
    import trimesh

    nx, ny = 160, 40
    x, y = np.meshgrid(np.linspace(-3 * np.pi, 3 * np.pi, nx), np.linspace(-3, 3, ny))
    v = np.c_[x.ravel(), y.ravel(), 0.5 * np.sin(x).ravel()]
    k = (np.arange(ny - 1)[:, None] * nx + np.arange(nx - 1)[None]).ravel()
    f = np.concatenate([np.c_[k, k + 1, k + nx + 1], np.c_[k, k + nx + 1, k + nx]])
    return trimesh.Trimesh(v, f, process=False)


def lines_of(m, radius=1.0, **kw):
    c = compute_curvature(m.vertices, m.faces, smooth=8)
    return (ridge_segments(m.vertices, m.faces, c, radius=radius, **kw),
            ridge_segments(m.vertices, m.faces, c, valleys=True, radius=radius, **kw))


@pytest.mark.parametrize("sigma", [0.0, 0.001, 0.002])
def test_an_ellipsoids_ridges_are_its_principal_sections(sigma):
    ridges, valleys = lines_of(noisy(ellipsoid(), sigma))
    p = ridges.points.reshape(-1, 3).astype(np.float64)
    assert len(p) > 50
    assert np.abs(p).min(axis=1).max() < 0.05          # each point on a coordinate plane
    assert ridges.total_length() == pytest.approx(5.38, rel=0.05)   # the same lines as the clean one
    assert len(valleys) == 0                            # convex: k_max > 0 everywhere


@pytest.mark.parametrize("sigma", [0.0, 0.004])
def test_a_corrugated_sheets_crests_are_ridges_and_troughs_valleys(sigma):
    ridges, valleys = lines_of(noisy(sheet(), sigma), radius=10.0)
    for lines, at in ((ridges, np.pi / 2), (valleys, 1.5 * np.pi)):
        x = lines.points.reshape(-1, 3)[:, 0].astype(np.float64)
        off = np.abs(np.mod(x - at + np.pi, 2 * np.pi) - np.pi)
        assert off.max() < 0.2
        assert lines.total_length() == pytest.approx(3 * 6.0, rel=0.1)     # three lines across


@pytest.mark.parametrize("sigma", [0.0, 0.0015])
def test_a_torus_ties_on_its_equators(sigma):
    """k_max = 1/r, the tube's, is constant: the equators are ridges only as ties, which
    the sharpness test drops (noise breaks ties anywhere: a noisy tube draws nothing) and
    ``sharpness = 0`` keeps on the clean torus: the outer and inner equator (no valleys:
    k_max > 0 everywhere)."""
    import trimesh

    tor = noisy(trimesh.creation.torus(1.0, 0.35, major_sections=64, minor_sections=32), sigma)
    ridges, valleys = lines_of(tor, radius=1.35)
    assert len(ridges) == 0 and len(valleys) == 0
    if sigma:
        return
    ridges, valleys = lines_of(tor, radius=1.35, sharpness=0.0)
    p = ridges.points.reshape(-1, 3).astype(np.float64)
    rad = np.hypot(p[:, 0], p[:, 1])
    assert np.abs(p[:, 2]).max() < 0.03
    assert np.all((np.abs(rad - 0.65) < 0.02) | (np.abs(rad - 1.35) < 0.02))
    assert ridges.total_length() == pytest.approx(2 * np.pi * (0.65 + 1.35), rel=0.05)
    assert len(valleys) == 0


@pytest.mark.parametrize("sigma", [0.0, 0.002])
@pytest.mark.parametrize("orthographic", [False, True])
def test_a_spheres_apparent_ridges_are_its_contour(sigma, orthographic):
    import trimesh

    m = noisy(trimesh.creation.icosphere(subdivisions=4), sigma)
    c = compute_curvature(m.vertices, m.faces, smooth=5)
    eye = np.array([0.0, 1.0, 4.0])
    view = ViewPoint(eye, -eye, orthographic)
    ar = apparent_ridge_segments(m.vertices, m.faces, c, view)
    p = ar.points.reshape(-1, 3).astype(np.float64)
    n = p / np.linalg.norm(p, axis=1)[:, None]
    towards = -view.direction / np.linalg.norm(view.direction) if orthographic else eye - p
    towards = np.broadcast_to(towards, p.shape)
    ndotv = (n * towards).sum(axis=1) / np.linalg.norm(towards, axis=1)
    assert np.abs(ndotv).max() < 0.1
    d = np.linalg.norm(eye)
    contour = 2 * np.pi * (1.0 if orthographic else np.sqrt(1 - 1 / d**2))
    assert 0.85 * contour < ar.total_length() < 1.25 * contour


@pytest.mark.gl
def test_new_line_types_by_name_in_any_line_style(tmp_path):
    import json

    from cliutil import one_error_line, run

    path = tmp_path / "ell.obj"
    write_mesh(ellipsoid(), path)
    for style in ("lines", "suggestive"):
        out = tmp_path / f"{style}.png"
        res = run(["render", str(path), "--style", style, "--size", "96x96", "--layers", "--quiet", "-o", str(out),
                   "--set", "params.curvature_ridges=true", "--set", "params.apparent_ridges=true",
                   "--set", "output.line_layers=curvature_ridge,apparent_ridge,curvature_valley"])
        assert res.exit_code == 0, res.output
        meta = json.loads((tmp_path / f"{style}.png.json").read_text())
        names = [n for n in meta["layers"] if n.startswith("line-")]
        assert sorted(names) == ["line-apparent_ridge", "line-curvature_ridge", "line-curvature_valley"]
        from PIL import Image

        ridge = np.asarray(Image.open(tmp_path / meta["layers"]["line-curvature_ridge"]))
        assert ridge.max() > 128
        assert not meta.get("layer_notes")
    res = run(["render", str(path), "--style", "lines", "--layers", "--set", "output.line_layers=ridges"])
    assert res.exit_code == 2 and "curvature_ridge" in one_error_line(res)


def tube(length: float = 3.0, radius: float = 0.25, sections: int = 96, rings: int = 40):
    """An open cylinder along z (no caps: only the tube's curvature)."""
    import trimesh

    a = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    z = np.linspace(-length / 2, length / 2, rings)
    v = np.array([[radius * np.cos(t), radius * np.sin(t), h] for h in z for t in a])
    k = (np.arange(rings - 1)[:, None] * sections + np.arange(sections)[None]).ravel()
    nxt = (k // sections) * sections + (k + 1) % sections
    f = np.concatenate([np.c_[k, nxt, nxt + sections], np.c_[k, nxt + sections, k + sections]])
    return trimesh.Trimesh(v, f, process=False)


@pytest.mark.parametrize("sigma", [0.0, 0.002])
@pytest.mark.parametrize("orthographic", [True, False])
def test_a_tubes_principal_highlight_runs_along_it_facing_the_eye(sigma, orthographic):
    """Seen across its axis, a cylinder's n.v is largest on the line facing the eye: the
    highlight runs the tube's length there, on the near side, and nowhere else (a thin
    tube: rtsc's threshold, in 1 / feature size^2, keeps the lines of parts curved more
    than about a quarter of the model's size)."""
    m = noisy(tube(), sigma)
    c = compute_curvature(m.vertices, m.faces, smooth=5)
    eye = np.array([6.0, 0.0, 0.0])
    view = ViewPoint(eye, -eye, orthographic)
    ph = principal_highlight_segments(m.vertices, m.faces, c, view)
    p = ph.points.reshape(-1, 3).astype(np.float64)
    assert len(p) > 20
    assert np.all(p[:, 0] > 0.24)                        # the near side
    # on the line facing the eye (y = 0; the noise turns the principal directions a little)
    assert np.abs(p[:, 1]).max() < (0.03 if sigma == 0 else 0.08)
    assert np.ptp(p[:, 2]) > 0.9 * 3.0                  # the tube's length
    assert 0.85 * 3.0 < ph.total_length() < (1.15 if sigma == 0 else 1.5) * 3.0    # one line (noise: zig-zags)


def test_an_umbilic_sphere_has_no_principal_highlights():
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=4)
    c = compute_curvature(m.vertices, m.faces, smooth=5)
    view = ViewPoint(np.array([0.0, 1.0, 4.0]), None, False)
    assert len(principal_highlight_segments(m.vertices, m.faces, c, view)) == 0


def test_a_grooves_principal_highlight_is_a_valley_at_its_bottom():
    """The corrugated sheet seen from above: n.v is largest on the crests and in the
    troughs; the troughs' lines are the concave kind (dropped without ``valleys``)."""
    m = sheet()
    c = compute_curvature(m.vertices, m.faces, smooth=5)
    view = ViewPoint(np.array([0.0, 0.0, 40.0]), np.array([0.0, 0.0, -1.0]), True)
    both = principal_highlight_segments(m.vertices, m.faces, c, view)
    crests = principal_highlight_segments(m.vertices, m.faces, c, view, valleys=False)
    x = both.points.reshape(-1, 3)[:, 0].astype(np.float64)
    off = np.abs(np.mod(x - np.pi / 2 + np.pi / 2, np.pi) - np.pi / 2)   # distance to the nearest crest or trough
    assert off.max() < 0.2
    xc = crests.points.reshape(-1, 3)[:, 0].astype(np.float64)
    assert np.abs(np.mod(xc - np.pi / 2 + np.pi, 2 * np.pi) - np.pi).max() < 0.2     # crests only
    assert both.total_length() == pytest.approx(2 * crests.total_length(), rel=0.15)


@pytest.mark.parametrize("orthographic", [True, False])
def test_a_spheres_isophotes_are_circles_of_their_level(orthographic):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=5)
    eye = np.array([0.0, 1.5, 4.0])
    view = ViewPoint(eye, -eye, orthographic)
    normals = m.vertices / np.linalg.norm(m.vertices, axis=1)[:, None]
    for level in (0.3, 0.8):
        iso = isophote_segments(m.vertices, m.faces, normals, view, [level])
        p = iso.points.reshape(-1, 3).astype(np.float64)
        n = p / np.linalg.norm(p, axis=1)[:, None]
        towards = np.broadcast_to(eye / np.linalg.norm(eye), p.shape) if orthographic else eye - p
        ndotv = (n * towards).sum(axis=1) / np.linalg.norm(towards, axis=1)
        assert np.abs(ndotv - level).max() < 0.01
        if orthographic:                                 # a circle of radius sqrt(1 - c^2)
            assert iso.total_length() == pytest.approx(2 * np.pi * np.sqrt(1 - level**2), rel=0.02)
    both = isophote_segments(m.vertices, m.faces, normals, view, [0.3, 0.8])
    assert len(both) == len(isophote_segments(m.vertices, m.faces, normals, view, [0.3])) + \
        len(isophote_segments(m.vertices, m.faces, normals, view, [0.8]))


@pytest.mark.gl
def test_principal_highlights_and_isophotes_by_name_in_a_render(tmp_path):
    """Both line types switch on by name in a line style, with layers of their own that hold
    the lines where the geometry puts them: the highlight down the tube's middle."""
    import json

    from cliutil import run
    from PIL import Image

    path = tmp_path / "tube.obj"
    write_mesh(tube(), path)
    out = tmp_path / "t.png"
    res = run(["render", str(path), "--style", "lines", "--size", "96x96", "--layers", "--quiet", "-o", str(out),
               "--up", "z", "--front", "x", "--azimuth", "0", "--elevation", "0",
               "--set", "params.principal_highlights=true", "--set", "params.isophotes=true",
               "--set", "output.line_layers=principal_highlight,isophote"])
    assert res.exit_code == 0, res.output
    meta = json.loads((tmp_path / "t.png.json").read_text())
    ph = np.asarray(Image.open(tmp_path / meta["layers"]["line-principal_highlight"])).astype(float)
    iso = np.asarray(Image.open(tmp_path / meta["layers"]["line-isophote"])).astype(float)
    assert ph.max() > 128 and iso.max() > 128
    cols = np.flatnonzero(ph.max(axis=0) > 128)
    assert abs(cols.mean() - 47.5) < 4 and np.ptp(cols) < 8            # one vertical line, mid image
    rows = np.flatnonzero(ph.max(axis=1) > 128)
    assert np.ptp(rows) > 40                                          # along the tube
    # the isophotes at n.v = 0.25, 0.5, 0.75: pairs of vertical lines either side of it
    icols = np.flatnonzero(iso.max(axis=0) > 128)
    assert (icols < 44).any() and (icols > 52).any()
