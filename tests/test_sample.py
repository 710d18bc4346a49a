"""The built-in sample: a trefoil knot (not a bar), resting on its step, with its own UVs."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import rgba

from nprcli.renderer import Renderer
from nprcli.sample import STEP_TOP, knot_pose, sample_mesh, torus_knot


def _centre_curve(verts: np.ndarray, samples: int, sides: int) -> np.ndarray:
    """The tube's centre at each of its rings (seams dropped)."""
    rings = verts.reshape(samples + 1, sides + 1, 3)[:-1, :-1]
    return rings.mean(axis=1)


def test_the_knot_winds_twice_around_its_axis_and_three_times_through_its_plane():
    samples, sides = 240, 12
    verts, faces, uvs = torus_knot(samples=samples, sides=sides)
    c = _centre_curve(verts, samples, sides)
    # around its axis (+y as made): a (2, 3) torus knot turns twice
    ang = np.unwrap(np.arctan2(c[:, 2], c[:, 0]))
    assert abs((ang[-1] - ang[0]) / (2 * np.pi) - 2.0) < 0.1
    # its distance from the axis stays between the torus' inner and outer radii, never 0:
    # a curve on the axis' diagonal (a bar) has r going through 0
    r = np.hypot(c[:, 0], c[:, 2])
    assert r.min() > 0.25 and r.max() < 1.05
    # and it crosses the mid-plane six times (three times up and three down)
    y = np.sign(c[:, 1])
    assert np.count_nonzero(y != np.roll(y, -1)) == 6
    # each ring is a circle of the tube's radius around the centre curve
    rings = verts.reshape(samples + 1, sides + 1, 3)[:-1, :-1]
    radius = np.linalg.norm(rings - c[:, None, :], axis=2)
    assert np.allclose(radius, 0.28, atol=0.01)


def test_the_knot_spans_a_plane_not_a_line():
    verts, _, _ = torus_knot(samples=240, sides=12)
    s = np.linalg.svd(verts - verts.mean(axis=0), compute_uv=False)
    assert s[1] > 0.8 * s[0] and s[2] > 0.2 * s[0]          # a flat ring with depth, not a bar


def test_uvs_run_along_and_around_the_tube():
    samples, sides = 240, 12
    verts, faces, uvs = torus_knot(samples=samples, sides=sides)
    uv = uvs.reshape(samples + 1, sides + 1, 2)
    assert np.all(np.diff(uv[:, 0, 0]) > 0)                   # u grows along the tube
    assert np.allclose(uv[:, :, 1], np.linspace(0, 1, sides + 1)[None, :])   # v goes once around
    # square texels: u is in units of the tube's circumference
    length = np.linalg.norm(np.diff(_centre_curve(verts, samples, sides), axis=0, append=verts[:1][None, 0]),
                            axis=1).sum()
    assert uv[-1, 0, 0] == pytest.approx(length / (2 * np.pi * 0.28), rel=0.05)


def test_the_knot_rests_on_the_step_not_in_it():
    m = sample_mesh()
    v = m.vertices * m.scale + m.center                       # back in the sample's own units
    knot = v[np.unique(m.faces[m.face_object == 1])]
    step = v[np.unique(m.faces[m.face_object == 3])]
    top = step[:, 1].max()
    assert top == pytest.approx(STEP_TOP)
    assert knot[:, 1].min() == pytest.approx(top, abs=1e-6)  # touching, not sunk in, not floating
    low = knot[knot[:, 1] < top + 0.02]
    assert (np.abs(low[:, 0]) < 0.75).all() and (np.abs(low[:, 2]) < 0.55).all()   # over the step
    # the pose tilts the knot's axis from +y back towards -z
    axis = knot_pose() @ [0.0, 1.0, 0.0]
    assert axis[2] < -0.9 and 0.0 < axis[1] < 0.5          # leaning back: the loops face the front, a little up


def test_the_sample_renders_the_knot_with_holes_through_it(engine):
    """Seen from the front the knot's loops leave holes: background inside its outline."""
    r = Renderer(None, "shaded", size=(160, 160), ssaa=1, background="transparent", azimuth=0.0,
                 elevation=10.0)
    img = rgba(r.render())
    orange = (img[..., 0].astype(int) > img[..., 2].astype(int) + 60) & (img[..., 3] > 0)
    ys, xs = np.nonzero(orange)
    assert xs.max() - xs.min() > 70 and ys.max() - ys.min() > 60    # wide and tall: not a bar
    box = img[ys.min():ys.max() + 1, xs.min():xs.max() + 1]
    from scipy.ndimage import label

    holes, n = label(box[..., 3] == 0)
    inner = [i for i in range(1, n + 1) if not (np.any(holes[0] == i) or np.any(holes[-1] == i)
                                               or np.any(holes[:, 0] == i) or np.any(holes[:, -1] == i))]
    assert len(inner) >= 2, n                                  # the loops' openings


def _parts():
    m = sample_mesh()
    v = m.vertices * m.scale + m.center
    return m, {name: v[np.unique(m.faces[m.face_object == i])] for i, name in enumerate(m.objects, start=1)}


def test_the_knot_is_posed_rigidly():
    """The pose turns and tilts the knot, it does not shear or stretch it: a rotation, and
    the sample's knot has the very shape torus_knot makes."""
    pose = knot_pose()
    assert np.allclose(pose @ pose.T, np.eye(3)) and np.linalg.det(pose) == pytest.approx(1.0)
    made = np.unique(np.round(torus_knot()[0], 9), axis=0)         # the seams' copies welded, as the mesh is
    _, parts = _parts()
    knot = parts["knot"]

    def spread(v):   # the cloud's extent along its principal axes: the same for any rotation of it
        return np.linalg.svd(v - v.mean(axis=0), compute_uv=False)

    assert len(knot) == len(made) and np.allclose(spread(knot), spread(made), rtol=1e-6)


def test_three_parts_in_three_materials():
    """A knot on a stepped plinth of boxes, each part its own opaque material, colours apart."""
    m, parts = _parts()
    assert m.objects == ["knot", "plinth", "step"]
    assert [mat.name for mat in m.materials] == ["knot", "plinth", "step"]
    colours = np.array([mat.base_color for mat in m.materials])
    assert ((colours >= 0) & (colours <= 1)).all() and (colours[:, 3] == 1).all()
    assert min(np.abs(colours[i, :3] - colours[j, :3]).max() for i, j in [(0, 1), (0, 2), (1, 2)]) > 0.1
    assert np.unique(m.face_material).tolist() == [1, 2, 3]


def test_the_plinth_steps_up_centred_under_the_knot():
    """The step stands on the plinth (its bottom is the plinth's top), narrower on both
    axes, both centred on the origin; the plinth is a slab wider than it is thick."""
    _, parts = _parts()
    lo_p, hi_p = parts["plinth"].min(axis=0), parts["plinth"].max(axis=0)
    lo_s, hi_s = parts["step"].min(axis=0), parts["step"].max(axis=0)
    for lo, hi in ((lo_p, hi_p), (lo_s, hi_s)):
        assert len(np.unique(np.round(np.c_[lo, hi], 9))) == 6      # a box with six distinct faces
        assert np.allclose(lo[[0, 2]], -hi[[0, 2]])                   # centred in x and z
    assert lo_s[1] == pytest.approx(hi_p[1]) and hi_s[1] == pytest.approx(STEP_TOP) and hi_p[1] < STEP_TOP
    assert (hi_s[[0, 2]] < hi_p[[0, 2]]).all()                       # a step up, narrower than the plinth
    thick = hi_p[1] - lo_p[1]
    assert 0 < thick < 0.2 * (hi_p[0] - lo_p[0])
    knot = parts["knot"]
    assert (np.abs(knot[:, [0, 2]]).max(axis=0) < hi_p[[0, 2]] + 0.3).all()   # the plinth is under the knot


def test_the_tube_is_a_closed_surface_wound_outwards():
    """Welded at its seams, the tube is watertight, its faces wound one way, outwards (a
    positive volume), and its volume is the tube's: its length times a ring's area (Pappus)."""
    import trimesh

    samples, sides = 240, 12
    verts, faces, _ = torus_knot(samples=samples, sides=sides)
    assert len(faces) == 2 * samples * sides and faces.min() == 0 and faces.max() == len(verts) - 1
    tm = trimesh.Trimesh(verts, faces, process=True)              # merges the seams' copies
    assert len(tm.vertices) == samples * sides
    assert tm.is_watertight and tm.is_winding_consistent
    length = np.linalg.norm(np.diff(_centre_curve(verts, samples, sides), axis=0, append=verts[:1]), axis=1).sum()
    polygon = sides / 2 * np.sin(2 * np.pi / sides) * 0.28**2           # a ring's area
    assert tm.volume == pytest.approx(length * polygon, rel=0.03)


def test_rings_are_round_square_on_to_the_tube_and_untwisted():
    """Each ring stands square on to the curve (its points in the plane normal to the
    tangent), and side j of one ring runs to side j of the next along the tube, with no
    twist jump at the seam: every lengthwise edge is about as long as the others."""
    samples, sides = 240, 12
    verts, _, _ = torus_knot(samples=samples, sides=sides)
    grid = verts.reshape(samples + 1, sides + 1, 3)
    c = grid[:-1, :-1].mean(axis=1)
    tang = np.roll(c, -1, axis=0) - np.roll(c, 1, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    offsets = grid[:-1, :-1] - c[:, None, :]
    assert np.abs(np.einsum("sjk,sk->sj", offsets, tang)).max() < 0.01 * 0.28
    along = np.linalg.norm(np.diff(grid[:, :-1], axis=0), axis=2)          # (samples, sides), seam included
    centre_step = np.linalg.norm(np.diff(np.vstack([c, c[:1]]), axis=0), axis=1)
    # on a curved tube the outside edges are longer than the inside ones, never more than the
    # tube's radius of curvature allows; a twist adds a sideways part that this bound leaves out
    assert (along < centre_step[:, None] * 1.9).all()
    assert np.allclose(grid[-1], grid[0]) and np.allclose(grid[:, -1], grid[:, 0])   # the seams, duplicated


def test_u_is_the_arc_length_along_the_tube_in_circumferences():
    samples, sides = 240, 12
    verts, _, uvs = torus_knot(samples=samples, sides=sides)
    c = _centre_curve(verts, samples, sides)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(np.vstack([c, c[:1]]), axis=0), axis=1))])
    u = uvs.reshape(samples + 1, sides + 1, 2)[:, 0, 0]
    assert np.allclose(u, arc / (2 * np.pi * 0.28), rtol=0, atol=1e-9)


def test_the_knot_has_the_handedness_of_the_pictures():
    """A trefoil and its mirror image are different knots: the sample's is the one the
    README's pictures show (its writhe, the Gauss linking integral of the curve with itself,
    is negative; the mirror's is positive)."""
    samples = 240
    verts, _, _ = torus_knot(samples=samples, sides=12)
    c = _centre_curve(verts, samples, 12)
    d = np.roll(c, -1, axis=0) - c
    m = c + 0.5 * d
    r = m[:, None, :] - m[None, :, :]
    dist = np.linalg.norm(r, axis=2)
    np.fill_diagonal(dist, np.inf)
    writhe = np.einsum("ijk,ijk->ij", np.cross(d[:, None, :], d[None, :, :]), r) / dist**3
    writhe = writhe.sum() / (4 * np.pi)
    assert writhe < -2.0


def test_the_closing_twist_is_spread_evenly_with_no_jump_at_the_seam():
    """The frame turns about the tube by the same small angle at every step, the step
    across the seam too (a twist left at the seam shows as a kink in hatching along v)."""
    samples = 240
    verts, _, _ = torus_knot(samples=samples, sides=12)
    grid = verts.reshape(samples + 1, 13, 3)[:, :-1]
    c = grid[:-1].mean(axis=1)
    tang = np.roll(c, -1, axis=0) - np.roll(c, 1, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    tang, c = np.vstack([tang, tang[:1]]), np.vstack([c, c[:1]])
    side = grid[:, 0] - c                                       # side 0 of each ring, from its centre
    steps = []
    for i in range(samples):
        t = tang[i + 1]
        p = side[i] - (side[i] @ t) * t                         # carried to the next ring's plane
        steps.append(np.degrees(np.arctan2(np.cross(p, side[i + 1]) @ t, p @ side[i + 1])))
    steps = np.array(steps)
    assert np.abs(steps - np.median(steps)).max() < 0.4 and np.abs(steps).max() < 3.0


def test_the_knot_has_its_uvs_and_the_boxes_none():
    m = sample_mesh()
    assert m.name == "sample" and m.has_uv
    obj, has_uv = m.r_ids[:, 0].astype(int), m.r_ids[:, 2]
    assert (has_uv[obj == 1] == 1).all() and (has_uv[obj != 1] == 0).all()
    knot_uv = m.r_uvs[obj == 1]
    assert knot_uv[:, 0].max() > 3 and knot_uv[:, 1].min() == 0 and knot_uv[:, 1].max() == pytest.approx(1.0)


def test_the_sample_takes_the_crease_settings():
    """--set render.crease_angle / crease_length reach the sample as any mesh: boxes split
    their normals at 90-degree edges under an 80-degree crease angle, not under a 100-degree one."""
    sharp, smooth = sample_mesh(crease_angle=80.0), sample_mesh(crease_angle=100.0)
    assert sharp.crease_angle == 80.0 and smooth.crease_angle == 100.0
    assert len(smooth.r_positions) < len(sharp.r_positions)
    assert sample_mesh(crease_length=0.3).crease_length == 0.3
