"""Smooth contours and suggestive contours on procedural shapes."""

import numpy as np
import pytest
import trimesh
from test_curvature import R_BIG, R_SMALL, torus

from nprcli.geometry.chains import chain_segments
from nprcli.geometry.curvature import compute_curvature
from nprcli.geometry.suggestive import (
    Lines,
    ViewPoint,
    as_viewpoint,
    contour_segments,
    radial_curvature,
    suggestive_segments,
)


def rot_z(vec, degrees):
    a = np.radians(degrees)
    m = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    return m @ np.asarray(vec, float)


@pytest.fixture(scope="module")
def sphere():
    m = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    return m.vertices, m.faces, compute_curvature(m.vertices, m.faces)


@pytest.fixture(scope="module")
def ring():
    verts, faces, u, v = torus(R_BIG, R_SMALL, 120, 60)
    return verts, faces, compute_curvature(verts, faces)


@pytest.fixture(scope="module")
def bumpy():
    """A sphere with smooth bumps: many concave folds, hence suggestive contours."""
    m = trimesh.creation.icosphere(subdivisions=5)
    p = m.vertices
    rad = 1 + 0.1 * np.sin(5 * p[:, 0] + 0.3) * np.sin(5 * p[:, 1] + 1) * np.sin(5 * p[:, 2] + 2)
    verts = p * rad[:, None]
    return verts, m.faces, compute_curvature(verts, m.faces)


def end_point_multiplicity(lines: Lines) -> np.ndarray:
    ends = lines.points.reshape(-1, 3)
    _, counts = np.unique(ends, axis=0, return_counts=True)
    return counts


# --------------------------------------------------------------------------- contours


@pytest.mark.parametrize("d", [2.0, 5.0])
@pytest.mark.parametrize("direction", [(0, 0, 1), (1, 2, -0.5), (0, -1, 0.1)])
def test_sphere_contour_is_the_tangent_cone_circle(sphere, d, direction):
    verts, faces, curv = sphere
    e = np.asarray(direction, float) / np.linalg.norm(direction)
    lines = contour_segments(verts, faces, curv.normals, ViewPoint(d * e))
    pts = lines.points.reshape(-1, 3).astype(np.float64)
    assert len(lines) > 50
    # The tangent cone from an eye at distance d touches the unit sphere on the circle
    # p·e = 1/d, |p| = 1.  End points lie on mesh edges (chords), hence the tolerance.
    assert np.abs(np.linalg.norm(pts, axis=1) - 1).max() < 3e-3
    assert np.abs(pts @ e - 1 / d).max() < 3e-3
    # one closed loop: every end point shared by exactly two segments
    assert len(chain_segments(lines.points, tol=0)) == 1
    assert np.all(end_point_multiplicity(lines) == 2)
    # orientation: seen from outside, the front-facing side is on the left
    mid = pts.reshape(-1, 2, 3).mean(1)
    left = np.cross(mid, pts.reshape(-1, 2, 3)[:, 1] - pts.reshape(-1, 2, 3)[:, 0])
    assert np.all(left @ e > 0)


def test_orthographic_contour_is_the_great_circle(sphere):
    verts, faces, curv = sphere
    e = np.array([0.3, -0.2, 0.9])
    e /= np.linalg.norm(e)
    cam = ViewPoint(5 * e, direction=-e, orthographic=True)
    pts = contour_segments(verts, faces, curv.normals, cam).points.reshape(-1, 3)
    assert np.abs(pts @ e).max() < 3e-3
    # a dict camera means the same
    same = contour_segments(verts, faces, curv.normals,
                            {"position": 5 * e, "direction": -e, "orthographic": True})
    assert np.array_equal(same.points, contour_segments(verts, faces, curv.normals, cam).points)


# --------------------------------------------------------------------------- suggestive


@pytest.mark.parametrize("eye", [(0, 0, 4), (2, 2, 1), (0, -3, -1), (10, 0, 0)])
def test_sphere_has_no_suggestive_contours(sphere, eye):
    verts, faces, curv = sphere
    for ortho in (False, True):
        cam = ViewPoint(np.array(eye, float), orthographic=ortho)
        assert len(suggestive_segments(verts, faces, curv, cam)) == 0
        assert len(suggestive_segments(verts, faces, curv, cam, threshold=0.0)) == 0


@pytest.mark.parametrize("eye", [(0, -10, 3), (5, -5, 3), (0, -8, 6)])
def test_torus_suggestive_contours_only_on_the_saddle_part(ring, eye):
    verts, faces, curv = ring
    cam = ViewPoint(np.array(eye, float))
    for thr in (None, 0.0):
        lines = suggestive_segments(verts, faces, curv, cam, threshold=thr)
        if thr is None and eye == (0, -8, 6):
            continue  # the default threshold removes this view's weak lines
        assert len(lines) > 10
        p = lines.points.reshape(-1, 3).astype(np.float64)
        cos_v = (np.hypot(p[:, 0], p[:, 1]) - R_BIG) / R_SMALL  # cos of the tube angle
        assert np.all(cos_v < 0)  # inner part, negative Gaussian curvature
        assert np.all((lines.alpha >= 0) & (lines.alpha <= 1))
        # front-facing: the eye sees every end point from the normal's side
        normal_dir = p - R_BIG * np.c_[p[:, :2] / np.hypot(p[:, 0], p[:, 1])[:, None],
                                       np.zeros(len(p))]
        assert np.all(np.einsum("ij,ij->i", normal_dir, np.array(eye) - p) > 0)


def test_derivative_test_sign_matches_finite_differences(ring):
    """num/den = tanθ · D_w κ_r: compare its sign with κ_r differenced along w."""
    verts, faces, curv = ring
    eye = np.array([4.0, -8.0, 5.0])
    cam = ViewPoint(eye)
    from nprcli.geometry.suggestive import _per_vertex, _view

    ndotv, kr, num, _ = _per_vertex(curv, _view(verts, cam))
    kr_field = radial_curvature(curv, verts, cam)
    # analytic κ_r at p ± h w on the torus, for a direct finite difference
    u = np.arctan2(verts[:, 1], verts[:, 0])
    v = np.arctan2(verts[:, 2], np.hypot(verts[:, 0], verts[:, 1]) - R_BIG)

    def kappa_r(uu, vv):
        rho = R_BIG + R_SMALL * np.cos(vv)
        p = np.stack([rho * np.cos(uu), rho * np.sin(uu), R_SMALL * np.sin(vv)], -1)
        e_u = np.stack([-np.sin(uu), np.cos(uu), 0 * uu], -1)
        e_v = np.stack([-np.sin(vv) * np.cos(uu), -np.sin(vv) * np.sin(uu), np.cos(vv)], -1)
        view = eye - p
        a, b = np.einsum("ij,ij->i", view, e_u), np.einsum("ij,ij->i", view, e_v)
        k_u = np.cos(vv) / rho
        return (k_u * a * a + b * b / R_SMALL) / (a * a + b * b), a, b, rho

    k0, a, b, rho = kappa_r(u, v)
    s = np.hypot(a, b)
    h = 1e-4
    kp = kappa_r(u + h * a / s / rho, v + h * b / s / R_SMALL)[0]
    km = kappa_r(u - h * a / s / rho, v - h * b / s / R_SMALL)[0]
    dw = (kp - km) / (2 * h)
    front = ndotv > 0.2
    assert np.abs(kr_field - k0)[front].max() < 0.01
    strong = front & (np.abs(dw) > 0.05)
    assert np.all(np.sign(num[strong]) == np.sign(dw[strong]))


def test_highlights_have_the_opposite_derivative_sign(ring):
    verts, faces, curv = ring
    cam = ViewPoint(np.array([5.0, -5.0, 3.0]))
    sc = suggestive_segments(verts, faces, curv, cam, threshold=0.0)
    hl = suggestive_segments(verts, faces, curv, cam, threshold=0.0, highlights=True)
    assert len(hl) > 10
    p = hl.points.reshape(-1, 3).astype(np.float64)
    assert np.all(np.hypot(p[:, 0], p[:, 1]) < R_BIG)
    # the zero set of κ_r is split between the two: no segment is in both
    a = {tuple(x) for x in sc.points.reshape(-1, 6).round(6)}
    b = {tuple(x) for x in hl.points.reshape(-1, 6).round(6)}
    assert not (a & b)


def test_curves_are_long_and_connected(bumpy):
    verts, faces, curv = bumpy
    lines = suggestive_segments(verts, faces, curv, ViewPoint(np.array([0.0, -4.0, 1.5])))
    n_curves = len(chain_segments(lines.points, tol=0))
    assert len(lines) > 150
    assert len(lines) / n_curves > 10  # measured: 261 segments in 10 curves
    # shared end points: most end points are used by two segments (interior points)
    mult = end_point_multiplicity(lines)
    assert mult.max() <= 2
    assert np.mean(mult == 2) > 0.85


def test_deterministic_and_stable_between_nearby_views(bumpy):
    verts, faces, curv = bumpy
    eye = np.array([0.0, -4.0, 1.5])
    a = suggestive_segments(verts, faces, curv, ViewPoint(eye))
    again = suggestive_segments(verts, faces, curv, ViewPoint(eye.copy()))
    assert np.array_equal(a.points, again.points) and np.array_equal(a.alpha, again.alpha)
    b = suggestive_segments(verts, faces, curv, ViewPoint(rot_z(eye, 1.0)))
    # 1° apart: total length within 5 % (measured about 2 %), and so is the
    # alpha-weighted ("ink") length within 8 % (measured about 4 %).
    la, lb = a.total_length(), b.total_length()
    assert abs(la - lb) / la < 0.05
    ink_a = (a.alpha.mean(1) * a.lengths()).sum()
    ink_b = (b.alpha.mean(1) * b.lengths()).sum()
    assert abs(ink_a - ink_b) / ink_a < 0.08


def test_threshold_and_fade_are_scale_independent(bumpy):
    verts, faces, curv = bumpy
    big = compute_curvature(verts * 10, faces)
    eye = np.array([0.0, -4.0, 1.5])
    small = suggestive_segments(verts, faces, curv, ViewPoint(eye))
    large = suggestive_segments(verts * 10, faces, big, ViewPoint(eye * 10))
    assert len(small) == len(large)
    assert large.total_length() == pytest.approx(10 * small.total_length(), rel=1e-4)
    assert np.allclose(small.alpha, large.alpha, atol=1e-4)


def test_threshold_trims_and_fade_off_gives_full_alpha(bumpy):
    verts, faces, curv = bumpy
    cam = ViewPoint(np.array([0.0, -4.0, 1.5]))
    loose = suggestive_segments(verts, faces, curv, cam, threshold=0.0)
    default = suggestive_segments(verts, faces, curv, cam)
    strict = suggestive_segments(verts, faces, curv, cam, threshold=0.05)
    assert loose.total_length() > default.total_length() > strict.total_length()
    flat = suggestive_segments(verts, faces, curv, cam, fade=0.0)
    assert np.all((flat.alpha == 0) | (flat.alpha == 1))
    assert default.points.dtype == np.float32 and default.alpha.dtype == np.float32
    assert default.points.shape[1:] == (2, 3) and default.alpha.shape[1:] == (2,)


def test_as_viewpoint_accepts_common_forms():
    assert as_viewpoint([1, 2, 3]).orthographic is False
    vp = as_viewpoint({"eye": (0, 0, 5), "projection": "orthographic"})
    assert vp.orthographic and np.allclose(vp.position, [0, 0, 5])

    class Cam:
        position = np.array([1.0, 0, 0])
        forward = np.array([-1.0, 0, 0])
        orthographic = True

    vp = as_viewpoint(Cam())
    assert vp.orthographic and np.allclose(vp.direction, [-1, 0, 0])
    with pytest.raises(TypeError):
        as_viewpoint({"up": (0, 1, 0)})


# --------------------------------------------------------------------------- CAD faces


_STEPS = ((-0.45, 0.15), (0.15, 0.15))          # (start, width) of each step down, in x


def _stepped_block(nx=120, ny=60, seed=0):
    """A CAD-like stepped part: three planar terraces joined by filleted steps (a convex
    and a concave fillet each), on a jittered grid (irregular triangles, as a CAD
    tessellation has); the terraces stay exactly planar.  Returns (trimesh, flat vertex mask)."""
    rng = np.random.default_rng(seed)
    xs, ys = np.meshgrid(np.linspace(-1, 1, nx), np.linspace(-0.5, 0.5, ny), indexing="ij")
    j = rng.uniform(-0.3, 0.3, (nx, ny, 2)) * np.array([2 / nx, 1 / ny])
    j[[0, -1], :, 0] = 0
    j[:, [0, -1], 1] = 0
    x, y = xs + j[..., 0], ys + j[..., 1]
    h = np.full_like(x, 0.5)
    for x0, w in _STEPS:
        t = np.clip((x - x0) / w, 0, 1)
        h -= 0.2 * (3 * t * t - 2 * t ** 3)
    idx = np.arange(nx * ny).reshape(nx, ny)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, d, c], -1).reshape(-1, 3), np.stack([a, c, b], -1).reshape(-1, 3)])
    m = trimesh.Trimesh(np.stack([x, h, y], -1).reshape(-1, 3), faces, process=False)
    xv = m.vertices[:, 0]
    flat = np.ones(len(xv), bool)
    for x0, w in _STEPS:                 # a few rings of margin: the curvature is smoothed
        flat &= (xv < x0 - 0.08) | (xv > x0 + w + 0.08)
    return m, flat


def _flat_face_length(min_curvature):
    """(suggestive length, of it on the terraces) over 27 views of the stepped block."""
    from scipy.spatial import cKDTree

    from nprcli.lines.sources import mesh_curvature
    from nprcli.mesh import from_trimesh

    tm, flat = _stepped_block()
    mesh = from_trimesh(tm, name="stepped")
    v, f = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    assert len(v) == len(tm.vertices)
    curv = mesh_curvature(mesh, 5)                 # the style's default smoothing
    tree = cKDTree(v)
    total = on_flat = 0.0
    for az in range(-60, 61, 15):
        for el in (15, 30, 50):
            a, e = np.radians(az), np.radians(el)
            eye = 5.0 * np.array([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)])
            lines = suggestive_segments(v, f, curv, eye, min_curvature=min_curvature)
            if not len(lines.points):
                continue
            _, k = tree.query(lines.points.mean(axis=1))
            length = np.linalg.norm(lines.points[:, 1] - lines.points[:, 0], axis=1)
            total += length.sum()
            on_flat += length[flat[k]].sum()
    return total, on_flat


def test_no_suggestive_lines_on_the_planar_faces_of_a_cad_part():
    """The flat-face rule (min_curvature, the style's 0.3): the radial curvature's zero set
    on a planar face is noise of the smoothed curvature; none of it is drawn, though most
    of the part's vertices are on its planes (the rule's scale is the median curvedness of
    the vertices that curve)."""
    total, on_flat = _flat_face_length(0.3)
    assert on_flat == 0.0, (on_flat, total)
    off_total, off_flat = _flat_face_length(0.0)       # without the rule the terraces draw lines
    assert off_flat > 0.5, (off_flat, off_total)
