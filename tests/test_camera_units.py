"""The camera's pieces against their conventions (nprcli.camera, docs/architecture.md
"Camera and framing"): axes and the model rotation, the orbit, the view and projection
matrices, the unit-sphere framing, the fit's root finder and candidate pruning, axes
resolution and the framing cache.  No rendering."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import trimesh

from nprcli.camera import (
    AXES,
    NATURAL_FRONT,
    ORTHO_DISTANCE,
    TURN,
    Camera,
    _cross,
    _extents,
    _outermost_candidates,
    _projected,
    _smallest_fitting,
    axis_label,
    axis_vector,
    camera_matrices,
    fit_camera,
    framed,
    look_at,
    model_rotation,
    normalisation,
    orbit_direction,
    orbit_side,
    orthographic,
    perspective,
    project_points,
    resolve_axes,
    turntable_azimuths,
    view_basis,
)
from nprcli.errors import PresetError


def ndc(m, p):
    q = m @ np.append(np.asarray(p, np.float64), 1.0)
    return q[:3] / q[3]


# ------------------------------------------------------------------------- axes

def test_axis_vectors_and_labels():
    assert axis_vector("x").tolist() == [1.0, 0.0, 0.0]
    assert axis_vector("-y").tolist() == [0.0, -1.0, 0.0]
    assert axis_vector("z").tolist() == [0.0, 0.0, 1.0]
    assert [axis_label(a) for a in AXES] == ["+X", "+Y", "+Z", "-X", "-Y", "-Z"]


@pytest.mark.parametrize("up", AXES)
def test_model_rotation_takes_up_to_y_and_front_to_z(up):
    for front in [None, "auto", *(a for a in AXES if a[-1] != up[-1])]:
        m = model_rotation(up, front)
        f = NATURAL_FRONT[up] if front in (None, "auto") else front
        r = m[:3, :3]
        assert np.allclose(r @ axis_vector(up), [0, 1, 0]) and np.allclose(r @ axis_vector(f), [0, 0, 1])
        assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
        assert np.array_equal(m[3], [0, 0, 0, 1]) and np.array_equal(m[:3, 3], [0, 0, 0])


@pytest.mark.parametrize("up", AXES)
def test_the_natural_front_is_where_the_shortest_rotation_takes_z(up):
    """The rotation taking +y to ``up`` by the shortest arc takes +z to NATURAL_FRONT[up]
    (about any axis across y for -y: the convention picks x, taking +z to -z)."""
    y, u = np.array([0.0, 1.0, 0.0]), axis_vector(up)
    axis = np.cross(y, u)
    if np.linalg.norm(axis) < 1e-9:
        axis = np.array([1.0, 0.0, 0.0])
    axis /= np.linalg.norm(axis)
    angle = math.acos(float(np.clip(y @ u, -1, 1)))
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
    assert np.allclose(rot @ [0, 0, 1], axis_vector(NATURAL_FRONT[up]))


def test_a_front_along_the_up_axis_is_refused():
    for up, front in (("y", "y"), ("y", "-y"), ("-z", "z")):
        with pytest.raises(PresetError) as e:
            model_rotation(up, front)
        assert e.value.what == f"camera.front {front!r} is parallel to the up axis {axis_label(up)}"
        assert e.value.where == "camera.front / --front"
    with pytest.raises(PresetError) as e:
        model_rotation("z", "-z")
    assert e.value.hint == "give a front axis across the up axis: x, y, -x, -y"


def test_cross_is_the_cross_product():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        assert np.allclose(_cross(a, b), np.cross(a, b), rtol=0, atol=1e-15)


# ------------------------------------------------------------------------- projections

def test_perspective_maps_the_frustum_to_the_unit_cube():
    fov, aspect, near, far = 40.0, 1.5, 0.5, 7.0
    m = perspective(fov, aspect, near, far)
    t = math.tan(math.radians(fov) / 2)
    for d in (near, 2.0, far):
        assert ndc(m, [t * aspect * d, t * d, -d])[:2] == pytest.approx([1.0, 1.0])
        assert ndc(m, [-t * aspect * d, 0, -d])[:2] == pytest.approx([-1.0, 0.0])
    assert ndc(m, [0, 0, -near])[2] == pytest.approx(-1.0) and ndc(m, [0, 0, -far])[2] == pytest.approx(1.0)
    assert (m @ [1, 2, -3, 1])[3] == pytest.approx(3.0)                   # w = -z


def test_orthographic_maps_the_box_to_the_unit_cube():
    hh, aspect, near, far = 1.5, 2.0, 1.0, 9.0
    m = orthographic(hh, aspect, near, far)
    assert ndc(m, [hh * aspect, hh, -near]) == pytest.approx([1.0, 1.0, -1.0])
    assert ndc(m, [-hh * aspect, -hh, -far]) == pytest.approx([-1.0, -1.0, 1.0])
    assert m[3].tolist() == [0.0, 0.0, 0.0, 1.0]


# ------------------------------------------------------------------------- the orbit

def test_orbit_directions():
    assert orbit_direction(0, 0) == pytest.approx([0, 0, 1])       # azimuth 0 looks at the front (+z)
    assert orbit_direction(90, 0) == pytest.approx([1, 0, 0])      # counter-clockwise seen from above
    assert orbit_direction(0, 90) == pytest.approx([0, 1, 0])      # elevation above the equator
    assert orbit_direction(180, -30) == pytest.approx([0, -0.5, -math.cos(math.radians(30))])
    assert orbit_direction(30, 50) == pytest.approx([math.sin(math.radians(30)) * math.cos(math.radians(50)),
                                                     math.sin(math.radians(50)),
                                                     math.cos(math.radians(30)) * math.cos(math.radians(50))])


def test_look_at_puts_the_eye_at_the_origin_looking_down_minus_z():
    eye, target = np.array([1.0, 2.0, 3.0]), np.array([0.5, -0.5, 0.0])
    m = look_at(eye, target, np.array([0.0, 1.0, 0.0]))
    assert np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3))
    assert ndc(m, eye) == pytest.approx([0, 0, 0], abs=1e-12)
    q = ndc(m, target)
    assert q[:2] == pytest.approx([0, 0], abs=1e-12) and q[2] == pytest.approx(-np.linalg.norm(target - eye))
    assert (m[:3, :3] @ [0, 1, 0])[1] > 0                             # up is drawn upwards
    assert abs((m[:3, :3] @ [0, 1, 0])[0]) < 1e-12


def test_look_at_straight_along_up_uses_the_side_given():
    eye = np.array([0.0, 3.0, 0.0])
    side = np.array([0.0, 0.0, -2.0])
    m = look_at(eye, np.zeros(3), np.array([0.0, 1.0, 0.0]), side)
    assert m[0, :3] == pytest.approx([0, 0, -1])                      # the side, normalised, drawn right
    assert np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3))
    for e in (eye, -eye):                                             # no side: some frame, still orthonormal
        m = look_at(e, np.zeros(3), np.array([0.0, 1.0, 0.0]))
        assert np.all(np.isfinite(m)) and np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3))
        assert ndc(m, np.zeros(3))[2] == pytest.approx(-3.0)


def test_look_at_straight_along_another_up_axis_still_makes_a_frame():
    """Looking along an ``up`` other than +y, with no side given: some right axis across
    the view, the frame orthonormal and looking at the target."""
    for up in ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]):
        up = np.array(up)
        for e in (2.0 * up, -2.0 * up):
            m = look_at(e, np.zeros(3), up)
            assert np.all(np.isfinite(m)) and np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3))
            assert np.linalg.det(m[:3, :3]) == pytest.approx(1.0)
            assert ndc(m, np.zeros(3)) == pytest.approx([0, 0, -2.0])


def test_a_view_from_straight_above_or_below_turns_with_its_azimuth():
    """At elevation +-90 the camera keeps the right axis of the views just below the pole
    (orbit_side), so a turn seen from the pole still turns."""
    for az in (0.0, 90.0, 200.0):
        for el in (90.0, -90.0):
            cam = Camera(azimuth=az, elevation=el, distance=3.0)
            v = cam.view_matrix()
            assert v[0, :3] == pytest.approx(orbit_side(az), abs=1e-12)
            assert np.allclose(v[:3, :3] @ v[:3, :3].T, np.eye(3))
            assert ndc(v, [0, 0, 0]) == pytest.approx([0, 0, -3.0])
            near = Camera(azimuth=az, elevation=math.copysign(89.999, el), distance=3.0).view_matrix()
            assert v[:3, :3] == pytest.approx(near[:3, :3], abs=1e-4)


def test_the_side_is_the_same_at_every_elevation():
    for az in (0.0, 35.0, 90.0, 200.0):
        side = orbit_side(az)
        assert side == pytest.approx([math.cos(math.radians(az)), 0, -math.sin(math.radians(az))])
        for el in (-89.0, 0.0, 20.0, 89.9, 90.0, -90.0):
            b = view_basis(az, el)
            assert b[0] == pytest.approx(side, abs=1e-9)
            assert b[2] == pytest.approx(orbit_direction(az, el), abs=1e-12)
            assert np.allclose(b @ b.T, np.eye(3), atol=1e-12)
            assert np.linalg.det(b) == pytest.approx(1.0)
            if abs(el) < 90:
                assert b[1][1] > 0                                    # up drawn upwards


# ------------------------------------------------------------------------- the camera

def test_camera_basics():
    c = Camera(width=300, height=200)
    assert c.aspect == 1.5 and not c.orthographic
    assert Camera(projection="orthographic").orthographic
    assert np.allclose(c.model_matrix(), model_rotation("y", None))
    assert np.allclose(Camera(up="z", front="x").model_matrix(), model_rotation("z", "x"))


@pytest.mark.parametrize("w,h", [(100, 100), (300, 100), (100, 300)])
def test_an_unfitted_camera_frames_the_unit_sphere(w, h):
    """Unfitted, the unit sphere fills ``1 - margin`` of the frame along its tighter axis."""
    for margin in (0.0, 0.1, 0.5):
        cam = Camera(azimuth=30, elevation=10, fov=40, width=w, height=h, margin=margin)
        d, _ = cam._fit()
        half_v = math.radians(40) / 2
        half_h = math.atan(math.tan(half_v) * w / h)
        # the sphere's tangent cone from the eye (half-angle asin(1/d)) spans 1 - margin of the
        # narrower half-angle of the view: sin(half) * d = 1 / (1 - margin)
        assert d * math.sin(min(half_v, half_h)) == pytest.approx(1 / (1 - margin))
        assert np.linalg.norm(cam.eye()) == pytest.approx(d)
        assert cam.eye() / d == pytest.approx(orbit_direction(30, 10))
        o = Camera(projection="orthographic", width=w, height=h, margin=margin)
        d, hh = o._fit()
        assert d == ORTHO_DISTANCE and hh * min(1.0, w / h) == pytest.approx(1 / (1 - margin))
    assert Camera(margin=1.0)._fit()[0] == pytest.approx(1000 / math.sin(math.radians(17.5)))


def test_a_fitted_camera_keeps_its_distance():
    cam = Camera(distance=5.0, half_height=None)
    assert cam._fit() == (5.0, 0.0)
    assert Camera(distance=5.0, half_height=2.0, projection="orthographic")._fit() == (5.0, 2.0)


def test_the_clip_range_holds_the_unit_sphere():
    for d in (1.01, 1.5, 3.0, 40.0):
        near, far = Camera(distance=d).clip_range()
        assert 0 < near < d - 1 or near == pytest.approx(1e-3 * d)
        assert near == pytest.approx(max(d - 1 - 0.05 * d, 1e-3 * d))
        assert far == pytest.approx(d + 1 + 0.05 * d) and far > d + 1


def test_the_view_matrix_looks_from_the_eye_at_the_centre():
    cam = Camera(azimuth=70, elevation=-25, distance=3.0)
    v = cam.view_matrix()
    assert ndc(v, cam.eye()) == pytest.approx([0, 0, 0], abs=1e-12)
    assert ndc(v, [0, 0, 0]) == pytest.approx([0, 0, -3.0])
    assert v[0, :3] == pytest.approx(orbit_side(70))


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_the_lens_shift_moves_the_centre_in_ndc(projection):
    cam = Camera(projection=projection, distance=3.0, half_height=1.2, shift=(0.25, -0.1), width=200, height=100)
    p = cam.projection_matrix() @ cam.view_matrix()
    assert ndc(p, [0, 0, 0])[:2] == pytest.approx([0.25, -0.1])
    near, far = cam.clip_range()
    front = cam.eye() * (1 - near / 3.0)                              # on the axis, at the near plane
    assert ndc(p, front)[2] == pytest.approx(-1.0)
    back = cam.eye() * (1 - far / 3.0)
    assert ndc(p, back)[2] == pytest.approx(1.0)
    if projection == "orthographic":                                   # the half-height it was given
        up = cam.view_matrix()[1, :3]
        assert ndc(p, 1.2 * up)[1] == pytest.approx(1.0 - 0.1)
        right = cam.view_matrix()[0, :3]
        assert ndc(p, 1.2 * 2.0 * right)[0] == pytest.approx(1.0 + 0.25)

def test_the_eye_and_view_direction_in_the_models_frame():
    cam = Camera(azimuth=40, elevation=15, up="z", front="-y", distance=4.0)
    r = model_rotation("z", "-y")[:3, :3]
    assert r @ cam.eye_in_model() == pytest.approx(cam.eye())
    assert r @ cam.view_dir_in_model() == pytest.approx(-orbit_direction(40, 15))
    assert np.linalg.norm(cam.view_dir_in_model()) == pytest.approx(1.0)


def test_as_dict():
    d = Camera(azimuth=10.0, up="z", width=64, height=32).as_dict()
    assert d["front"] == "-y" and d["size"] == [64, 32] and d["fit"] == "sphere" and "half_height" not in d
    assert d["distance"] == round(Camera(width=64, height=32)._fit()[0], 6)
    assert {k: d[k] for k in ("azimuth", "elevation", "fov", "projection", "up", "margin")} == {
        "azimuth": 10.0, "elevation": 20.0, "fov": 35.0, "projection": "perspective", "up": "z", "margin": 0.1}
    o = Camera(projection="orthographic", distance=4.0, half_height=1.23456789, shift=(0.1234567, -2e-7),
               fit="turn", front="x").as_dict()
    assert o["half_height"] == 1.234568 and o["shift"] == [0.123457, -0.0] and o["fit"] == "turn"
    assert o["front"] == "x" and o["distance"] == 4.0


# ------------------------------------------------------------------------- file coordinates

def test_normalisation():
    m = normalisation([1.0, 2.0, 3.0], 2.0)
    assert ndc(m, [1, 2, 3]) == pytest.approx([0, 0, 0])
    assert ndc(m, [3, 2, 3]) == pytest.approx([1, 0, 0])
    assert ndc(m, [1, 0, 3]) == pytest.approx([0, -1, 0])


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_camera_matrices_agree_with_the_render_matrices(projection):
    """A file point's pixel from K and world_to_camera is the one the GL matrices give it
    (NDC to pixels: +y is the image's top), in the file's units."""
    center, scale = np.array([10.0, -4.0, 2.0]), 3.0
    cam = Camera(azimuth=25, elevation=30, projection=projection, width=160, height=100, up="z",
                 distance=3.2 if projection == "perspective" else ORTHO_DISTANCE, half_height=1.1,
                 shift=(0.05, -0.1))
    m = camera_matrices(cam, center, scale)
    rng = np.random.default_rng(5)
    pts = center + scale * rng.uniform(-0.5, 0.5, size=(20, 3))
    uvz = project_points(m, pts)
    clip = np.asarray(m["projection"]) @ np.asarray(m["gl_world_to_camera"])
    for p, (u, v, z) in zip(pts, uvz):
        q = ndc(clip, p)
        assert u == pytest.approx((q[0] + 1) / 2 * 160, abs=1e-9)
        assert v == pytest.approx((1 - q[1]) / 2 * 100, abs=1e-9)
        gl = ndc(np.asarray(m["gl_world_to_camera"]), p)
        assert z == pytest.approx(-gl[2])                              # depth in the file's units
        norm = ndc(cam.view_matrix() @ cam.model_matrix() @ normalisation(center, scale), p)
        assert z == pytest.approx(-norm[2] * scale)
    assert m["model"] == ("pinhole" if projection == "perspective" else "orthographic")
    assert m["image_size"] == [160, 100] and m["units"] == "file"
    eye = np.asarray(m["position"])
    assert ndc(np.asarray(m["world_to_camera"]), eye) == pytest.approx([0, 0, 0], abs=1e-9)
    if projection == "perspective":
        assert np.linalg.norm(eye - center) == pytest.approx(3.2 * scale)


def test_camera_matrices_default_to_the_normalised_frame():
    """Without a centre and scale the file's coordinates are npr's normalised ones."""
    cam = Camera(azimuth=40, elevation=10, distance=3.5, width=120, height=90)
    m = camera_matrices(cam)
    assert m == camera_matrices(cam, (0.0, 0.0, 0.0), 1.0)
    assert np.linalg.norm(m["position"]) == pytest.approx(3.5)
    assert np.asarray(m["gl_world_to_camera"]) == pytest.approx(cam.view_matrix() @ cam.model_matrix())


def test_k_is_the_intrinsic_matrix_as_opencv_applies_it():
    """K's last row is (0, 0, 1): ``K @ (x, y, z)`` divided by its third element is the
    pixel, as cv2.projectPoints computes it."""
    cam = Camera(azimuth=25, elevation=30, width=160, height=100, distance=3.2, shift=(0.05, -0.1))
    m = camera_matrices(cam, (1.0, 2.0, 3.0), 2.0)
    k, w2c = np.asarray(m["K"]), np.asarray(m["world_to_camera"])
    assert k[2].tolist() == [0.0, 0.0, 1.0] and k[0, 1] == 0.0 and k[1, 0] == 0.0
    pts = np.array([1.0, 2.0, 3.0]) + np.random.default_rng(4).uniform(-1, 1, size=(10, 3))
    for p, (u, v, _) in zip(pts, project_points(m, pts)):
        q = k @ (w2c @ np.append(p, 1.0))[:3]
        assert q[:2] / q[2] == pytest.approx([u, v], abs=1e-9)


# ------------------------------------------------------------------------- the fit

def test_smallest_fitting_finds_the_root_of_a_decreasing_function():
    for g, root in ((lambda d: 5.0 - d, 5.0), (lambda d: 2.0 / d - 1.0, 2.0), (lambda d: 8.0 / d ** 3 - 1.0, 2.0)):
        got = _smallest_fitting(g, 0.5, g(0.5), 64.0, g(64.0))
        assert got == pytest.approx(root, rel=1e-11) and g(got) <= 0
    assert _smallest_fitting(lambda d: -1.0, 1.0, -1.0, 2.0, -2.0) == 1.0       # fits already at lo
    seen = []
    g = lambda d: 3.0 / d - 1.0                                                 # noqa: E731
    got = _smallest_fitting(g, 0.1, g(0.1), 1000.0, g(1000.0), lambda lo, hi: seen.append((lo, hi)))
    assert got == pytest.approx(3.0, rel=1e-11) and seen
    assert all(lo <= 3.0 <= hi and hi - lo < 0.01 * 1000.0 for lo, hi in seen)
    # a step: the first d where it fits, to 1e-12 of d
    got = _smallest_fitting(lambda d: 1.0 if d < 2.5 else -1.0, 1.0, 1.0, 4.0, -1.0)
    assert 2.5 <= got <= 2.5 * (1 + 1e-11)
    got = _smallest_fitting(lambda d: 2.0 - d if d != 2.0 else 0.0, 1.0, 1.0, 3.0, -1.0)
    assert got == pytest.approx(2.0, rel=1e-11)


def counted(g):
    """``g`` and the list of the points it was evaluated at."""
    seen = []

    def f(d):
        seen.append(d)
        return g(d)
    return f, seen


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
@pytest.mark.parametrize("r", [1e-3, 1.0, 1e4])
def test_smallest_fitting_converges_in_fewer_steps_than_bisection(r, scale):
    """Convex and concave decreasing functions, roots from 1e-3 to 1e4, any scale of g:
    the root to 1e-12 of d in fewer evaluations than bisection's 40 (two of them have
    roots no float hits exactly, so only the tolerance ends the search)."""
    shapes = ((lambda d: r / d - 1.0, r), (lambda d: (r / d) ** 3 - 1.0, r), (lambda d: 1.0 - (d / r) ** 2, r),
              (lambda d: 2.0 - (d / r) ** 2, r * math.sqrt(2.0)), (lambda d: 3.0 - math.exp(d / r), r * math.log(3.0)),
              (lambda d: 2.0 - math.sqrt(4.0 * d / r), r))
    for shape, root in shapes:
        g = lambda d, shape=shape: scale * shape(d)                            # noqa: E731
        f, seen = counted(g)
        lo, hi = r / 4.0, r * 5.0
        got = _smallest_fitting(f, lo, g(lo), hi, g(hi))
        assert got == pytest.approx(root, rel=1e-11) and g(got) <= 0
        assert len(seen) < 40


def test_smallest_fitting_returns_an_exact_answer_as_it_is():
    """Where g is exactly 0 (at lo, or where a step lands) that d is the smallest that fits."""
    f, seen = counted(lambda d: 2.0 - d)
    assert _smallest_fitting(f, 2.0, 0.0, 8.0, -6.0) == 2.0 and seen == []
    f, seen = counted(lambda d: 5.0 - d)
    assert _smallest_fitting(f, 0.5, 4.5, 64.0, -59.0) == 5.0 and seen == [5.0]


@pytest.mark.parametrize("g,lo,hi", [(lambda d: 3.0 / d - 1.0, 0.1, 1000.0),
                                     (lambda d: (1005.0 / d) ** 3 - 1.0, 1000.0, 1010.0),
                                     (lambda d: 1.0 - (d / 2.0) ** 2, 1.0, 50.0)])
def test_narrowed_is_called_each_time_the_bracket_has_shrunk_100_fold(g, lo, hi):
    """Replaying the steps: ``narrowed(lo, hi)`` comes exactly when the bracket has become
    narrower than a hundredth of what it was at the last call (or at the start)."""
    events = []

    def f(d):
        v = g(d)
        events.append(("g", d, v))
        return v
    _smallest_fitting(f, lo, g(lo), hi, g(hi), lambda a, b: events.append(("narrowed", a, b)))
    a, b, width, calls = lo, hi, hi - lo, 0
    for kind, x, y in events:
        if kind == "narrowed":
            assert (x, y) == (a, b) and b - a < 0.01 * width
            width, calls = b - a, calls + 1
        else:
            assert not b - a < 0.01 * width                                     # a call was due first
            a, b = (x, b) if y > 0 else (a, x)
    assert calls >= 1


def test_outermost_candidates_keep_every_extreme_in_the_bracket():
    rng = np.random.default_rng(7)
    cam = Camera(azimuth=20, elevation=15, fov=35)
    pts = rng.normal(size=(4000, 3)) * (0.5, 0.3, 0.4)
    pts /= np.linalg.norm(pts, axis=1).max()
    suw = _projected(cam, pts, [0.0, 45.0, 90.0])
    lo, hi = 2.0, 3.0
    kept = _outermost_candidates(suw, lo, hi)
    assert kept.shape[0] == 3 and 0 < kept.shape[1] < suw.shape[1] * suw.shape[2] // 20
    for d in np.linspace(lo, hi, 7):
        assert _extents(cam, kept, d) == pytest.approx(_extents(cam, suw.reshape(3, -1), d), abs=0, rel=0)


def test_outermost_candidates_near_the_points():
    """A bracket just in front of the nearest points (closer than a unit to them): still
    every extreme kept."""
    rng = np.random.default_rng(8)
    cam = Camera(azimuth=20, elevation=15, fov=35)
    pts = rng.normal(size=(3000, 3))
    pts /= np.linalg.norm(pts, axis=1).max()
    suw = _projected(cam, pts, [0.0, 60.0])
    nearest = float(suw[2].max())
    for lo, hi in ((nearest + 0.01, nearest + 0.05), (nearest + 0.05, nearest + 0.5), (nearest + 0.2, nearest + 3)):
        kept = _outermost_candidates(suw, lo, hi)
        for d in np.linspace(lo, hi, 9):
            assert _extents(cam, kept, d) == pytest.approx(_extents(cam, suw.reshape(3, -1), d), abs=0, rel=0)


def test_outermost_candidates_keep_an_extreme_on_the_axis_and_drop_the_middle():
    """A silhouette on one side of the view axis, its outermost point on the axis (x = 0 at
    every distance) is kept; the point nearest the eye, in the middle of the view, can never
    be outermost and is dropped."""
    cam = Camera(fov=35)
    for sign in (1.0, -1.0):
        #                 on the axis  left  top   bottom
        suw = np.array([[0.0, -1.0, -0.5, -0.5],
                        [0.1, 0.0, 1.0, -1.0],
                        [0.0, 0.0, 0.0, 0.0]])[:, None, :] * np.array([sign, 1.0, 1.0])[:, None, None]
        kept = _outermost_candidates(suw, 2.0, 3.0)
        for d in (2.0, 2.5, 3.0):
            assert _extents(cam, kept, d) == _extents(cam, suw.reshape(3, -1), d)
    suw = np.array([[1.0, -1.0, 0.0, 0.0, 0.0],
                    [0.0, 0.0, 1.0, -1.0, 0.0],
                    [0.0, 0.0, 0.0, 0.0, 0.9]])[:, None, :]
    assert _outermost_candidates(suw, 1.5, 3.0).tolist() == suw[:, 0, :4].tolist()


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
@pytest.mark.parametrize("w,h", [(120, 80), (80, 120)])
def test_a_fit_frames_the_points_with_the_margin_and_centres_them(projection, w, h):
    rng = np.random.default_rng(11)
    pts = rng.normal(size=(500, 3)) * (0.6, 0.25, 0.4) + (0.1, 0.05, 0.0)
    pts /= np.linalg.norm(pts, axis=1).max()
    cam = Camera(azimuth=35, elevation=25, fov=30, projection=projection, width=w, height=h, margin=0.2, up="z")
    got = fit_camera(cam, pts)
    assert got.fit == "view" and got.distance is not None
    assert (got.half_height is None) == (projection == "perspective")
    model = got.model_matrix()
    p = got.projection_matrix() @ got.view_matrix() @ model
    q = np.array([ndc(p, x) for x in pts])
    x0, x1, y0, y1 = q[:, 0].min(), q[:, 0].max(), q[:, 1].min(), q[:, 1].max()
    assert max(x1 - x0, y1 - y0) == pytest.approx(2 * 0.8, rel=1e-6)          # 1 - margin, the tighter axis
    assert (x0 + x1) / 2 == pytest.approx(0, abs=1e-6) and (y0 + y1) / 2 == pytest.approx(0, abs=1e-6)
    assert np.all(np.abs(q[:, 2]) < 1)                                          # inside the clip range
    if projection == "orthographic":
        assert got.distance == ORTHO_DISTANCE


def test_a_point_cloud_farther_than_the_sphere_fit_still_fits():
    """Points right at the unit sphere and a wide frame: the fit grows its bracket as needed."""
    pts = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [0, 0, 1.0], [0, 0, -1.0]])
    cam = Camera(azimuth=0, elevation=0, fov=60, width=400, height=100, margin=0.0)
    got = fit_camera(cam, pts)
    sphere = cam._fit()[0]
    assert got.distance <= sphere * (1 + 1e-9)
    p = got.projection_matrix() @ got.view_matrix()
    q = np.array([ndc(p, x) for x in pts])
    assert np.abs(q[:, :2]).max() == pytest.approx(1.0, rel=1e-6)


def framing(cam, pts):
    """NDC (x0, x1, y0, y1) box of ``pts`` (the normalised model frame) under ``cam``."""
    p = cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix()
    q = np.array([ndc(p, x) for x in pts])
    return q[:, 0].min(), q[:, 0].max(), q[:, 1].min(), q[:, 1].max()


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_points_on_the_view_axis_get_a_finite_fit(projection):
    """A silhouette of no size (points along the view axis: a needle seen end on) still
    gives a finite camera, not a division by zero."""
    pts = np.array([[0.0, 0.0, z] for z in (-0.8, -0.2, 0.4)])
    got = fit_camera(Camera(azimuth=0, elevation=0, projection=projection), pts)
    assert all(math.isfinite(v) for v in (got.distance, *got.shift))
    assert got.half_height is None or 0 < got.half_height < 1e-3
    assert got.distance > 0.4


def test_a_margin_past_half_the_frame():
    """margin 0.7: the silhouette's box spans 0.3 of the frame along its tighter axis."""
    rng = np.random.default_rng(12)
    pts = rng.normal(size=(200, 3)) * (0.5, 0.3, 0.4)
    pts /= np.linalg.norm(pts, axis=1).max()
    for margin in (0.7, 0.95):
        got = fit_camera(Camera(azimuth=10, elevation=20, margin=margin, width=90, height=60), pts)
        x0, x1, y0, y1 = framing(got, pts)
        assert max(x1 - x0, y1 - y0) == pytest.approx(2 * (1 - margin), rel=1e-6)


def test_points_beyond_the_unit_sphere_are_framed_too():
    """Points outside the unit sphere (where the sphere's distance does not hold them):
    the fit grows its bracket until they fit."""
    rng = np.random.default_rng(13)
    pts = rng.normal(size=(200, 3))
    pts *= 3.0 / np.linalg.norm(pts, axis=1).max()
    for azimuths in (None, (0.0, 120.0, 240.0)):
        cam = Camera(azimuth=0, elevation=15, margin=0.1)
        got = fit_camera(cam, pts, azimuths)
        assert got.distance > cam._fit()[0]
        for az in azimuths or (0.0,):
            x0, x1, y0, y1 = framing(replace(got, azimuth=az), pts)
            assert max(x1 - x0, y1 - y0) <= 2 * 0.9 * (1 + 1e-9)
        if azimuths is None:
            assert max(x1 - x0, y1 - y0) == pytest.approx(2 * 0.9, rel=1e-6)


def test_points_all_behind_the_centre_are_framed():
    """A shape entirely on the far side of the model's centre (every point farther from the
    eye than the centre): framed with the margin like any other."""
    rng = np.random.default_rng(14)
    pts = rng.normal(size=(200, 3)) * 0.15 + (0.1, 0.0, -0.6)
    cam = Camera(azimuth=0, elevation=0, margin=0.1)
    got = fit_camera(cam, pts)
    x0, x1, y0, y1 = framing(got, pts)
    assert max(x1 - x0, y1 - y0) == pytest.approx(2 * 0.9, rel=1e-6)


def test_the_eye_stays_in_front_of_a_point_aimed_at_it():
    """A needle pointing at the eye never fills the frame: the eye stops just in front of
    its tip, never inside or behind it."""
    pts = np.array([[0.0, 0.0, 0.9], [0.01, 0.01, -0.9], [-0.01, -0.01, -0.9], [0.01, -0.01, -0.9]])
    got = fit_camera(Camera(azimuth=0, elevation=0), pts)
    assert 0.9 < got.distance < 0.91


def test_a_turn_fit_frames_every_view():
    rng = np.random.default_rng(2)
    pts = rng.normal(size=(300, 3)) * (0.9, 0.2, 0.3)
    pts /= np.linalg.norm(pts, axis=1).max()
    cam = Camera(elevation=10, width=100, height=100, margin=0.1)
    turn = fit_camera(cam, pts, TURN)
    assert turn.fit == "turn"
    worst = 0.0
    for az in TURN[::6]:
        c = Camera(azimuth=az, elevation=10, width=100, height=100, margin=0.1, distance=turn.distance,
                   shift=turn.shift)
        p = c.projection_matrix() @ c.view_matrix()
        q = np.array([ndc(p, x) for x in pts])
        worst = max(worst, np.abs(q[:, :2]).max())
        assert np.abs(q[:, :2]).max() <= 1.0
    single = fit_camera(cam, pts)
    assert single.distance < turn.distance


# ------------------------------------------------------------------------- resolution and cache

def test_resolve_axes():
    assert resolve_axes("z", "auto") == ("z", None, "set")
    assert resolve_axes("z", "x") == ("z", "x", "set")
    assert resolve_axes("auto", "auto", lambda: ("-x", "a flat base")) == ("-x", None, "auto: a flat base")
    assert resolve_axes("auto", "z") == ("y", "z", "auto: +Y up by default")
    with pytest.raises(PresetError):
        resolve_axes("y", "-y")
    with pytest.raises(PresetError):
        resolve_axes("auto", "y", lambda: ("y", "why"))


def test_framed_fits_the_mesh_once_per_view():
    from nprcli.mesh import from_trimesh

    mesh = from_trimesh(trimesh.creation.box(extents=(1.0, 0.4, 0.2)))
    cam = Camera(azimuth=30, width=64, height=64)
    a = framed(cam, mesh)
    assert a.fit == "view" and a.azimuth == 30 and a.distance == fit_camera(cam, mesh.view_points()).distance
    assert framed(cam, mesh) == a and len(mesh._cache["views"]) == 1
    b = framed(Camera(azimuth=120, width=64, height=64), mesh)
    assert b.distance != a.distance and len(mesh._cache["views"]) == 2
    t1 = framed(cam, mesh, "turn")
    t2 = framed(Camera(azimuth=200, width=64, height=64), mesh, "turn")
    assert t1.fit == t2.fit == "turn" and t1.distance == t2.distance and t2.azimuth == 200
    assert t1.distance == fit_camera(cam, mesh.hull_points(), TURN).distance
    few = framed(cam, mesh, [0, 90])
    assert few.distance == fit_camera(cam, mesh.hull_points(), (0.0, 90.0)).distance
    wide = framed(Camera(azimuth=30, width=128, height=64), mesh)
    assert wide.distance != a.distance
    other = framed(Camera(azimuth=30, width=64, height=64, margin=0.3), mesh)
    assert other.distance > a.distance


def test_framed_fits_a_turn_once_for_all_its_azimuths():
    from nprcli.mesh import from_trimesh

    mesh = from_trimesh(trimesh.creation.box(extents=(1.0, 0.4, 0.2)))
    for az in (0.0, 35.0, 200.0):
        framed(Camera(azimuth=az, width=64, height=64), mesh, "turn")
    assert len(mesh._cache["views"]) == 1


def test_framing_one_view_does_not_wait_for_the_hull():
    """While the mesh's convex hull is still being built, one view frames its vertices (the
    same extremes) instead of waiting; a turn waits for the hull."""
    import threading

    from nprcli.beside import Building
    from nprcli.mesh import from_trimesh

    mesh = from_trimesh(trimesh.creation.icosphere(subdivisions=2))
    hull = mesh.hull_points()
    go = threading.Event()
    mesh._cache[("hull",)] = building = Building(lambda: (go.wait(10), hull)[1])
    try:
        cam = Camera(azimuth=30, width=64, height=64)
        got = framed(cam, mesh)
        assert mesh._cache[("hull",)] is building and not go.is_set()
        assert got.distance == fit_camera(cam, mesh.vertices).distance
    finally:
        go.set()
    assert framed(cam, mesh, "turn").distance == fit_camera(cam, hull, TURN).distance
    assert mesh._cache[("hull",)] is not building


def test_turntable_azimuths():
    assert turntable_azimuths(4) == [0.0, 90.0, 180.0, 270.0]
    assert turntable_azimuths(3, 10.0) == [10.0, 130.0, 250.0]
    assert turntable_azimuths(1, 5.0) == [5.0]
    assert TURN[:3] == (0.0, 5.0, 10.0) and len(TURN) == 72
