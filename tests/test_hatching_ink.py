"""Hatching in ink: strokes are ink or paper (not grey) along curvature directions and
through the tonal art map, a flat face gets one direction, strokes on a torus follow
its principal direction; the direction field and stripe phases themselves."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy import ndimage

from nprcli.geometry.phases import corner_phases, stripe_phases
from nprcli.geometry.stripes import hatch_field
from nprcli.mesh import from_trimesh
from nprcli.renderer import Renderer

LIGHT = "light.direction=[-0.5, 0.6, 0.7]"


def _render(mesh, size, *sets, **kw):
    kw.setdefault("azimuth", 30.0)
    r = Renderer(mesh, "hatching", size=(size, size), ssaa=kw.pop("ssaa", 2), projection="orthographic",
                 background="transparent", set=[LIGHT, "outline.enabled=false", *sets], **kw)
    img = np.asarray(r.render().convert("RGBA")).astype(np.float64) / 255.0
    return r, img


@pytest.fixture(scope="module")
def box_mesh():
    return from_trimesh(trimesh.creation.box((1.6, 1.0, 1.2)), name="box")


@pytest.fixture(scope="module")
def torus_mesh():
    return from_trimesh(trimesh.creation.torus(1.0, 0.4, major_sections=96, minor_sections=48), name="torus")


@pytest.mark.filterwarnings("ignore:TAM tone")      # 6-texel strokes miss the coarsest level's tone
@pytest.mark.parametrize("direction", ["curvature", "axes"])
@pytest.mark.parametrize("shape", ["sphere", "box"])
def test_strokes_are_ink_or_paper(engine, sphere_mesh, box_mesh, shape, direction):
    mesh = sphere_mesh if shape == "sphere" else box_mesh
    # strokes of 3 output pixels: narrower ones are all antialiased edge at this size
    r, img = _render(mesh, 512, f"params.direction={direction}", "params.stroke_width=6")
    inside = ndimage.binary_erosion(img[..., 3] > 0.99, iterations=2)
    v = img[..., :3].mean(axis=-1)[inside]
    ink = np.mean(v < 0.3)
    assert 0.1 < ink < 0.8, ink                        # there are strokes, and paper
    assert np.mean((v >= 0.3) & (v <= 0.7)) <= 0.15, np.histogram(v, bins=10, range=(0, 1))[0]


def _orientation(d, sigma=2.0):
    """Stroke orientation (radians, along the strokes) and coherence per pixel, from
    the structure tensor of the darkness image ``d``."""
    gy, gx = np.gradient(ndimage.gaussian_filter(d, 0.7))
    jxx, jyy, jxy = (ndimage.gaussian_filter(a, sigma) for a in (gx * gx, gy * gy, gx * gy))
    grad_angle = 0.5 * np.arctan2(2 * jxy, jxx - jyy)        # dominant gradient direction
    coh = np.hypot(jxx - jyy, 2 * jxy) / np.maximum(jxx + jyy, 1e-12)
    return grad_angle + np.pi / 2, coh


@pytest.mark.parametrize("direction", ["curvature", "axes"])
def test_a_lit_box_face_has_one_stroke_direction(engine, box_mesh, direction):
    r, img = _render(box_mesh, 384, f"params.direction={direction}", "light.direction=[-0.9, 0.3, 0.6]",
                     azimuth=20.0, elevation=25.0)
    d = 1.0 - img[..., :3].mean(axis=-1)
    s = 1.0 / np.linalg.norm([0.8, 0.5, 0.6])                  # the mesh is normalised
    front = np.array([[-0.8, -0.5, 0.6], [0.8, -0.5, 0.6], [0.8, 0.5, 0.6], [-0.8, 0.5, 0.6]]) * s
    face = _face_mask(r.camera(20.0, 25.0), front, d.shape)
    ang, coh = _orientation(d)
    inked = face & (d > 0.5)
    assert inked.sum() > 0.05 * face.sum(), (inked.sum(), face.sum())
    # one direction: the doubled orientation angles agree over the whole face
    agree = np.abs(np.mean(np.exp(2j * ang[inked])))
    assert agree > 0.9, agree



def test_a_small_image_is_the_large_one_drawn_smaller(engine, box_mesh):
    """The box's front face at one tone (one stroke family) at 256^2 and at 176^2, where
    6-px strokes are 1.5 and 1.03 output pixels: the same tone and as many strokes across
    the face (ink-paper edges per face pixel x image size).  A spacing floor in pixels
    (8) spaced the small image's strokes wider and made it bolder than the large one: a
    0.55 ratio of strokes and 0.69 of the tone, 0.98 and 0.96 without it."""
    s = 1.0 / np.linalg.norm([0.8, 0.5, 0.6])
    front = np.array([[-0.8, -0.5, 0.6], [0.8, -0.5, 0.6], [0.8, 0.5, 0.6], [-0.8, 0.5, 0.6]]) * s
    tone, strokes = [], []
    for size in (256, 176):
        r, img = _render(box_mesh, size, "light.direction=[-0.9, 0.3, 0.2]", "params.stroke_width=6",
                         "params.cross_from=1", azimuth=20.0, elevation=25.0)
        d = 1.0 - img[..., :3].mean(axis=-1)
        face = _face_mask(r.camera(20.0, 25.0), front, d.shape)
        ink = d > 0.5
        edges = ((ink[:, 1:] != ink[:, :-1]) & face[:, 1:] & face[:, :-1]).sum() \
            + ((ink[1:] != ink[:-1]) & face[1:] & face[:-1]).sum()
        tone.append(d[face].mean())
        strokes.append(edges / face.sum() * size)
    assert tone[0] > 0.3, tone                      # a mid tone: the spacing is at its closest
    assert strokes[1] / strokes[0] > 0.85, strokes
    assert tone[1] / tone[0] > 0.85, tone

def test_strokes_on_a_torus_follow_its_principal_direction(engine, torus_mesh):
    # one stroke family (no cross-hatching), so that the image has one orientation
    r, img = _render(torus_mesh, 384, "params.cross_from=1", "params.stroke_width=4", ssaa=1,
                     azimuth=30.0, elevation=35.0)
    d = 1.0 - img[..., :3].mean(axis=-1)
    cam = r.camera(30.0, 35.0)
    size = (cam.width, cam.height)
    # the curvature strokes' G-buffer has no positions: the same view through a tonal art
    # map (which reads them) renders that target
    _render(torus_mesh, 384, "params.direction=axes", ssaa=1, azimuth=30.0, elevation=35.0)
    pos = np.frombuffer(r.engine.target("gbuffer.position", size, "rgba32f").read(), np.float32)
    pos = pos.reshape(size[1], size[0], 4)[::-1]                  # GL rows run upwards
    cover = pos[..., 3] > 0.5
    p = pos[..., :3].reshape(-1, 3).astype(np.float64)
    # trimesh's torus turns about z: the strokes go around the tube, across the ring
    ring = np.stack([-p[:, 1], p[:, 0], np.zeros(len(p))], -1)
    centre = np.stack([p[:, 0], p[:, 1], np.zeros(len(p))], -1)
    centre *= (1.0 / 1.4) / np.maximum(np.linalg.norm(centre, axis=1, keepdims=True), 1e-9)
    normal = p - centre
    tube = np.cross(normal, ring)
    tube /= np.maximum(np.linalg.norm(tube, axis=1, keepdims=True), 1e-12)
    m = cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix()

    def px(q):
        c = np.c_[q, np.ones(len(q))] @ m.T
        return c[:, :2] / c[:, 3:]
    sd = px(p + 1e-3 * tube) - px(p)
    want = np.arctan2(-sd[:, 1], sd[:, 0]).reshape(d.shape)       # image rows run down
    ang, coh = _orientation(d)
    inked = cover & ndimage.binary_erosion(cover, iterations=4) & (d > 0.5)
    diff = np.abs(np.angle(np.exp(2j * (ang - want)))) / 2
    assert inked.sum() > 2000
    assert np.mean(diff[inked] < np.radians(20)) >= 0.7, np.percentile(np.degrees(diff[inked]), [50, 70, 90])


def _polygon_mask(cam, corners, shape, erode):
    """The pixels of a convex polygon (model corners (N, 3)) on screen, eroded by
    ``erode``, and its corners in pixels."""
    m = cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix()
    c = np.c_[corners, np.ones(len(corners))] @ m.T
    ndc = c[:, :2] / c[:, 3:]
    h, w = shape
    px = np.stack([(ndc[:, 0] + 1) / 2 * w, (1 - ndc[:, 1]) / 2 * h], -1)
    ys, xs = np.mgrid[0:h, 0:w] + 0.5
    inside = np.ones(shape, bool)
    n = len(px)
    area = sum(px[k, 0] * px[(k + 1) % n, 1] - px[(k + 1) % n, 0] * px[k, 1] for k in range(n))
    for k in range(n):
        a, b = px[k], px[(k + 1) % n]
        cross = (b[0] - a[0]) * (ys - a[1]) - (b[1] - a[1]) * (xs - a[0])
        inside &= cross * np.sign(area) > 0
    return ndimage.binary_erosion(inside, iterations=erode), px


def _face_mask(cam, corners, shape):
    return _polygon_mask(cam, corners, shape, 6)[0]


def _quad_mask(cam, corners, shape, erode=2):
    """The pixels of a quad (model corners (4, 3)) on screen, eroded, and its corners in pixels."""
    return _polygon_mask(cam, corners, shape, erode)


def test_a_narrow_dark_strip_gets_strokes_not_one_fat_one(engine):
    """A thin plate's narrow front face (about 12 px tall at 256^2), in shadow: strokes
    along it, each at most a fifth of its width (and never under the base width), with
    paper between -- not one stroke widened to the tone until it fills the strip (a
    solid bar before: 0.77 ink, strokes 39 px 'wide' by area over edge; now 0.56 and 2.9)."""
    ext = np.array([2.0, 0.12, 1.0])
    v, f = trimesh.remesh.subdivide_to_size(trimesh.creation.box(ext).vertices, trimesh.creation.box(ext).faces, 0.04)
    r, img = _render(from_trimesh(trimesh.Trimesh(v, f), name="plate"), 256, "light.direction=[0.3, 0.8, -0.5]",
                     "params.cross_from=1", azimuth=20.0, elevation=15.0)
    d = 1.0 - img[..., :3].mean(axis=-1)
    x, y = 1.0, ext[1] / 2
    front = np.array([[-x, -y, 0.5], [x, -y, 0.5], [x, y, 0.5], [-x, y, 0.5]]) / np.linalg.norm(ext / 2)
    face, px = _quad_mask(r.camera(20.0, 15.0), front, d.shape)
    strip = np.linalg.norm(px[3] - px[0])                       # the strip's width on screen
    ink = d > 0.5
    edges = ((ink[:, 1:] != ink[:, :-1]) & face[:, 1:] & face[:, :-1]).sum() \
        + ((ink[1:] != ink[:-1]) & face[1:] & face[:-1]).sum()
    width = 2 * (ink & face).sum() / max(edges, 1)              # ink area over half its outline
    assert 8.0 < strip < 14.0 and face.sum() > 1000, (strip, face.sum())
    assert d[face].mean() > 0.4, d[face].mean()                 # dark, still
    assert width < strip / 3.0, (width, strip)
    assert np.mean(~ink[face]) > 0.25, np.mean(~ink[face])

# --------------------------------------------------------------------------- field and phases


def _grid_plane(n):
    xs, ys = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n), indexing="ij")
    v = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], -1)
    idx = np.arange(xs.size).reshape(xs.shape)
    a0, a1, a2, a3 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.concatenate([np.stack([a0, a1, a2], -1), np.stack([a0, a2, a3], -1)])


def _phase_gradients(v, f, ph):
    e1, e2 = v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]
    a = np.stack([e1[:, :2], e2[:, :2]], 1)
    b = np.stack([ph[:, 1] - ph[:, 0], ph[:, 2] - ph[:, 0]], -1)
    return np.linalg.solve(a, b[..., None])[..., 0]


def test_stripe_phases_on_a_plane_grow_along_the_field():
    v, f = _grid_plane(21)
    grad = np.tile([1.0, 0.0, 0.0], (len(v), 1))
    freq = 2 * np.pi / 0.25
    ph = corner_phases(v, f, grad, stripe_phases(v, f, grad, freq), freq)
    g = _phase_gradients(v, f, ph)          # per face, from its three corners
    assert np.allclose(g[:, 0], freq, rtol=1e-3) and np.allclose(g[:, 1], 0.0, atol=1e-3 * freq)


def test_stripe_phases_of_a_large_part_from_its_clusters_match_the_full_solve(monkeypatch):
    """A part of more than COARSE_FROM vertices is solved on its clusters, its phases carried
    to each vertex along the field and relaxed: on a plane whose field is the distance to a
    point (its stripes concentric rings), the phase grows at the frequency along the field
    on all but a few faces -- as the full solve's does -- and a small part beside it, an
    unused vertex and a vertex field of any sign change nothing."""
    import nprcli.geometry.phases as S

    v, f = _grid_plane(121)                          # 14,641 vertices in one part
    assert len(v) > S.COARSE_FROM
    c = np.array([-3.0, 0.5, 0.0])
    radial = (v - c) / np.linalg.norm(v - c, axis=1, keepdims=True)
    sign = np.where(np.random.default_rng(5).random(len(v)) < 0.5, -1.0, 1.0)[:, None]
    freq = 2 * np.pi / 0.1
    # a small part (a 21^2 patch, solved as it is) and a vertex on no face
    v2, f2 = _grid_plane(21)
    v_all = np.vstack([v, v2 * 0.2 + [3.0, 0.0, 0.0], [[9.0, 9.0, 9.0]]])
    f_all = np.vstack([f, f2 + len(v)])
    grad = np.vstack([radial * sign, np.tile([0.0, 1.0, 0.0], (len(v2), 1)), [[1.0, 0.0, 0.0]]])

    def fit(psi):
        assert np.isfinite(psi).all()
        ph = corner_phases(v_all, f_all, grad, psi, freq)
        g = _phase_gradients(v_all, f_all, ph)
        # each face's expected gradient: freq along the field at its first corner's sign
        want = freq * grad[f_all[:, 0], :2]
        err = np.linalg.norm(g - want, axis=1) / freq
        return err[: len(f)], err[len(f):]

    big, small = fit(stripe_phases(v_all, f_all, grad, freq))
    monkeypatch.setattr(S, "COARSE_FROM", 10 ** 9)
    big_full, small_full = fit(stripe_phases(v_all, f_all, grad, freq))
    assert np.mean(big_full > 0.05) < 0.01
    assert np.mean(big > 0.05) < 0.01, np.mean(big > 0.05)      # the rings, cluster seams joined
    assert np.median(big) < 0.01
    assert np.mean(small > 0.05) < 0.01 and np.mean(small_full > 0.05) < 0.01


def test_stripe_phases_from_clusters_are_relaxed_to_the_fine_field(monkeypatch):
    """Where the field varies from vertex to vertex (a scan's), the clusters' averaged field
    is not the vertices': the relaxation brings the carried phases to the fine field's
    stripe energy (of unit phases, what is drawn) -- no more than the full solve's."""
    import nprcli.geometry.phases as S

    v, f = _grid_plane(121)
    c = np.array([-2.0, 0.5, 0.0])
    ang = np.arctan2(*(v - c)[:, 1::-1].T) + np.random.default_rng(11).normal(0.0, 0.15, len(v))
    grad = np.stack([np.cos(ang), np.sin(ang), np.zeros(len(v))], -1)
    freq = 2 * np.pi / 0.1
    A, _ = S._stripe_system(v, f, grad, freq)

    def energy(psi):
        u = psi / np.abs(psi)
        z = np.empty(2 * len(v))
        z[0::2], z[1::2] = u.real, u.imag
        return float(z @ (A @ z))

    coarse = energy(stripe_phases(v, f, grad, freq))
    monkeypatch.setattr(S, "COARSE_FROM", 10 ** 9)
    full = energy(stripe_phases(v, f, grad, freq))
    assert coarse < 1.1 * full, (coarse, full)


def test_the_field_of_a_large_part_by_two_levels_is_the_full_solve(monkeypatch):
    """A part of more than COARSE_FROM vertices gets its field from the clusters' solve and
    a few preconditioned steps on the vertices: the same field as the full factorisation's,
    to a small fraction of a degree (where it has a direction), on a bumpy sheet with noisy,
    partly trusted data."""
    import nprcli.geometry.stripes as S

    v, f = _grid_plane(121)
    rng = np.random.default_rng(3)
    v[:, 2] = 0.1 * np.sin(3 * v[:, 0]) * np.cos(2 * v[:, 1])
    n = trimesh.Trimesh(v, f, process=False).vertex_normals
    ang = 1.2 * v[:, 0] + rng.normal(0.0, 0.3, len(v))
    d = np.stack([np.cos(ang), np.sin(ang), np.zeros(len(v))], -1)
    w = np.clip(0.5 + 0.5 * np.sin(4 * v[:, 1]), 0.0, 1.0) * (rng.random(len(v)) < 0.7)
    two = hatch_field(v, n, f, d, w).direction
    monkeypatch.setattr(S, "COARSE_FROM", 10 ** 9)
    full = hatch_field(v, n, f, d, w).direction
    err = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", two, full)), 0.0, 1.0)))
    assert np.percentile(err, 99) < 0.1 and np.median(err) < 0.01, (np.median(err), np.percentile(err, 99))


def test_the_field_goes_around_a_cylinder_and_fills_flat_caps():
    # a cylinder (r 0.5, height 2) with edges of about 0.08: its profile revolved (the same mesh
    # on every trimesh: subdivide_to_size on trimesh 4.0 gave 4x the faces, unmerged)
    r, z = np.linspace(0.0, 0.5, 8), np.linspace(-1.0, 1.0, 26)
    profile = np.vstack([np.c_[r, np.full(8, -1.0)], np.c_[np.full(24, 0.5), z[1:-1]], np.c_[r[::-1], np.full(8, 1.0)]])
    mesh = trimesh.creation.revolve(profile, sections=64)
    v, f, n = mesh.vertices, mesh.faces, mesh.vertex_normals
    side = np.abs(n[:, 2]) < 0.1
    # data: the true principal direction (around) on the side, nothing on the caps
    around = np.cross([0.0, 0.0, 1.0], n)
    field = hatch_field(v, n, f, np.where(side[:, None], around, [1.0, 0.0, 0.0]), side.astype(float))
    assert np.all(np.abs(field.direction[side, 2]) < 0.05)
    assert np.allclose(np.einsum("ij,ij->i", field.direction, n), 0.0, atol=1e-6)


def test_zero_area_slivers_do_not_make_the_solves_singular():
    """CAD exports carry zero-area faces (an edge split by a collinear vertex): their
    cotangents were 1e298 and the factorisation 'exactly singular' (a glTF assembly
    failed every hatching frame)."""
    m = trimesh.creation.icosphere(subdivisions=2)
    v, f = np.asarray(m.vertices).copy(), np.asarray(m.faces).copy()
    extra, new = [], []
    for k in range(0, len(f), 7):
        a, b, c = f[k]
        mid = len(v) + len(extra)
        extra.append(0.5 * (v[a] + v[b]))
        new += [[a, mid, c], [mid, b, c], [a, b, mid]]        # the last: zero area
    v, f = np.vstack([v, extra]), np.vstack([np.delete(f, range(0, len(f), 7), 0), new])
    n = trimesh.Trimesh(v, f, process=False).vertex_normals
    around = np.cross([0.0, 1.0, 0.0], n)
    field = hatch_field(v, n, f, around, np.ones(len(v)))
    psi = stripe_phases(v, f, field.direction, 20.0)
    assert np.isfinite(field.direction).all() and np.isfinite(psi).all()
    ring = np.abs(n[:, 1]) < 0.5                           # away from the poles: the data's rings
    assert np.abs(np.einsum("ij,ij->i", field.direction[ring], around[ring] / np.linalg.norm(
        around[ring], axis=1, keepdims=True))).min() > 0.9


def test_uv_seams_do_not_show(engine):
    """The default strokes ignore the UV atlas: a mesh with UV seams hatches exactly like
    the same surface without UVs."""
    from test_hatching import _uv_tube

    tube = _uv_tube()
    plain = trimesh.Trimesh(tube.vertices, tube.faces, process=False)
    imgs = []
    for m in (tube, plain):
        md = from_trimesh(m, name="tube")
        r = Renderer(md, "hatching", size=(192, 192), ssaa=1, set=[LIGHT, "outline.enabled=false"], azimuth=20.0)
        imgs.append(np.asarray(r.render().convert("L")).astype(float))
    assert from_trimesh(tube).has_uv and not from_trimesh(plain).has_uv
    assert (imgs[0] < 100).sum() > 500
    assert np.mean(np.abs(imgs[0] - imgs[1]) > 60) < 0.002


@pytest.mark.parametrize("style, tam", [("hatching", "params.direction=uv"), ("stipple", "params.method=tam")])
def test_the_ink_paths_render_no_tonal_art_map_targets(engine, box_mesh, style, tam):
    """Choice parameters are compile-time constants (PARAM_NAME): the ink paths compile
    without the tonal art map, so the G-buffer drops the UV, position and object-normal
    targets only it reads (about half of a 512^2 hatching frame on llvmpipe)."""
    tam_only = {"gbuffer.uv", "gbuffer.position", "gbuffer.objnormal"}
    ink = Renderer(box_mesh, style, size=(64, 64))
    ink.render()
    assert not tam_only & set(ink.pipeline.gbuffer_targets)
    tonal = Renderer(box_mesh, style, size=(64, 64), set=[tam])
    tonal.render()
    assert tam_only <= set(tonal.pipeline.gbuffer_targets)


# --------------------------------------------------------------------------- CAD faces

def _grid(o, u, v, h=0.05):
    o, u, v = map(np.asarray, (o, u, v))
    nu, nv = int(round(np.linalg.norm(u) / h)), int(round(np.linalg.norm(v) / h))
    a, b = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    p = o + a.reshape(-1, 1) * u + b.reshape(-1, 1) * v
    idx = np.arange(len(p)).reshape(nu + 1, nv + 1)
    q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    return p, np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])


#: the stepped part's turn about the up axis: its edges are not along the model's axes
STEP_TURN = np.radians(25.0)


def _stepped_part():
    """A two-step block (an L profile in x, y extruded along z, treads at y = 0.4 and 0.8),
    turned by STEP_TURN about y, in faces of 0.05 model units."""
    z0, z = -0.6, np.array([0.0, 0.0, 1.2])
    rects = [((0, 0, z0), (2, 0, 0), (0, 0.4, 0)), ((0, 0.4, z0), (1, 0, 0), (0, 0.4, 0)),
             ((0, 0, -z0), (2, 0, 0), (0, 0.4, 0)), ((0, 0.4, -z0), (1, 0, 0), (0, 0.4, 0)),
             ((0, 0, z0), (2, 0, 0), z), ((2, 0, z0), (0, 0.4, 0), z), ((1, 0.4, z0), (1, 0, 0), z),
             ((1, 0.4, z0), (0, 0.4, 0), z), ((0, 0.8, z0), (1, 0, 0), z), ((0, 0, z0), (0, 0.8, 0), z)]
    parts = [_grid(*r) for r in rects]
    offs = np.cumsum([0] + [len(p) for p, _ in parts])
    m = trimesh.Trimesh(np.vstack([p for p, _ in parts]), np.vstack([f + o for (_, f), o in zip(parts, offs)]))
    m.merge_vertices()
    trimesh.repair.fix_normals(m)
    c, s = np.cos(STEP_TURN), np.sin(STEP_TURN)
    m.apply_transform(np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]]))
    return m


@pytest.fixture(scope="module")
def stepped_render(engine):
    """The stepped part hatched at 1024^2 (ssaa 2, orthographic): (darkness (H, W), camera,
    the part's coordinates -> the normalised mesh's, model -> pixel)."""
    tm = _stepped_part()
    mesh = from_trimesh(tm, name="stepped")
    size, az, el = 1024, 30.0, 35.0
    r = Renderer(mesh, "hatching", size=(size, size), ssaa=2, projection="orthographic", background="white",
                 set=[LIGHT, "outline.enabled=false"], azimuth=az, elevation=el)
    d = 1.0 - np.asarray(r.render().convert("L")).astype(np.float64) / 255.0
    cam = r.camera(az, el)
    lo, hi = tm.vertices.min(0), tm.vertices.max(0)
    centre = (lo + hi) / 2
    radius = np.linalg.norm(tm.vertices - centre, axis=1).max()
    c, s = np.cos(STEP_TURN), np.sin(STEP_TURN)
    turn = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def model(p):
        return (np.asarray(p, np.float64) @ turn.T - centre) / radius

    m = cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix()

    def px(q):
        h = np.c_[q, np.ones(len(q))] @ m.T
        ndc = h[:, :2] / h[:, 3:]
        return np.stack([(ndc[:, 0] + 1) / 2 * size, (1 - ndc[:, 1]) / 2 * size], -1)
    return d, cam, model, px


def test_strokes_on_a_flat_cad_face_follow_its_edges(stepped_render):
    """On the stepped part's upper tread (flat, lit to a light tone) the strokes run along
    the tread's edges or square to them, not along the fallback's axis (a third of the
    inked pixels within 5 degrees of an edge direction before, the rest 25-35 off)."""
    d, cam, model, px = stepped_render
    tread = model([[0, 0.8, -0.6], [1, 0.8, -0.6], [1, 0.8, 0.6], [0, 0.8, 0.6]])
    face = _face_mask(cam, tread, d.shape)
    mid = tread.mean(0)
    edges = []
    for a, b in ((0, 1), (0, 3)):      # the tread's two edge directions on screen
        p = px(np.array([mid, mid + 0.01 * (tread[b] - tread[a])]))
        edges.append(np.arctan2(p[1, 1] - p[0, 1], p[1, 0] - p[0, 0]))
    ang, _ = _orientation(d)
    inked = face & (d > 0.5)
    assert inked.sum() > 1000, inked.sum()
    off = np.min([np.abs(np.angle(np.exp(2j * (ang[inked] - e)))) / 2 for e in edges], axis=0)
    assert np.mean(off < np.radians(5.0)) > 0.9, np.degrees(np.percentile(off, [25, 50, 75]))


def test_a_dark_cad_face_is_not_packed_lines(stepped_render):
    """On the stepped part's shadowed front face the strongest stroke frequencies are at
    periods of at least 3 stroke widths (the next level's half-way lines packed them 2.8
    widths apart before: 4.5 px for 1.6 px strokes at 1024^2)."""
    d, cam, model, px = stepped_render
    front = _face_mask(cam, model([[0, 0, 0.6], [2, 0, 0.6], [2, 0.4, 0.6], [0, 0.4, 0.6]]), d.shape)
    assert d[front].mean() > 0.4, d[front].mean()            # dark: the test is of dark tones
    ys, xs = np.nonzero(front)
    patch = ((d - d[front].mean()) * front)[ys.min():ys.max() + 1, xs.min():xs.max() + 1]
    power = np.abs(np.fft.fft2(patch, s=(256, 256))) ** 2
    fy, fx = np.meshgrid(np.fft.fftfreq(256), np.fft.fftfreq(256), indexing="ij")
    freq = np.hypot(fx, fy)
    power[freq < 1 / 40] = 0.0                                # the face's outline and slow shading
    period = 1.0 / freq[power >= 0.2 * power.max()].max()     # px, of the finest strong frequency
    width = 1.6 * d.shape[0] / 1024
    assert period >= 3.0 * width, (period, width)


def _field_with_borders(tm, name, data=None):
    """The hatch field of ``tm`` with its feature lines, from the curvature-like ``data``
    ((directions, weights) of the hatch mesh's normals) or none: the borders and the
    rings alone."""
    from nprcli.geometry.stripes import crease_borders
    from nprcli.passes.hatch import hatch_mesh

    mesh = from_trimesh(tm, name=name)
    v, n, f, topo = hatch_mesh(mesh)
    d, w = data(n) if data else (np.tile([1.0, 0.0, 0.0], (len(v), 1)), np.zeros(len(v)))
    return v, n, hatch_field(v, n, f, d, w, smooth=0.15, borders=crease_borders(v, n, f, topo, min_length=0.3))


def test_the_field_on_a_flat_cad_face_runs_along_its_borders():
    """The stepped part's treads: the field along their edges (the rings alone run 25
    degrees off them)."""
    tm = _stepped_part()
    v, n, field = _field_with_borders(tm, "stepped")
    top = n[:, 1] > 0.99
    edge = np.array([np.cos(STEP_TURN), 0.0, -np.sin(STEP_TURN)])
    off = np.degrees(np.arccos(np.clip(np.abs(field.direction[top] @ edge), 0.0, 1.0)))
    off = np.minimum(off, 90.0 - off)
    assert top.sum() > 500 and off.max() < 1.0, np.percentile(off, [50, 90, 100])


def test_a_round_caps_rim_does_not_wind_the_field_round_it():
    """A cylinder's flat cap: its rim is one feature line the field meets at every angle,
    so it holds nothing (held, the field would circle the cap round two singular points);
    the cap keeps one direction and the side, its data going around, still goes around."""
    r, z = np.linspace(0.0, 0.5, 8), np.linspace(-1.0, 1.0, 26)
    profile = np.vstack([np.c_[r, np.full(8, -1.0)], np.c_[np.full(24, 0.5), z[1:-1]], np.c_[r[::-1], np.full(8, 1.0)]])
    tm = trimesh.creation.revolve(profile, sections=64)

    def around(n):
        on_side = np.abs(n[:, 2]) < 0.1
        return np.where(on_side[:, None], np.cross([0.0, 0.0, 1.0], n), [1.0, 0.0, 0.0]), on_side.astype(float)
    v, n, field = _field_with_borders(tm, "cylinder", around)
    cap = np.abs(n[:, 2]) > 0.99
    d = field.direction[cap]
    assert np.abs(np.mean(np.exp(2j * np.arctan2(d[:, 1], d[:, 0])))) > 0.95
    side = np.abs(n[:, 2]) < 0.1
    assert np.all(np.abs(field.direction[side, 2]) < 0.05)


def _slab(h=0.05, wave=0.1, fold=2.0, x0=-0.2):
    """A slab whose top (z over [-1, 1]^2, flat bottom at z = -0.6) folds along y = 0,
    deeper towards x = 1: a crease where the fold turns by more than 40 degrees, fading
    out inside the top about a third of the way in; the top on a gentle wave (curvature
    directions that wander, about half trusted)."""
    n = int(round(2 / h))
    t = np.linspace(-1, 1, n + 1)
    a, b = np.meshgrid(t, t, indexing="ij")

    def top(x, y):
        k = fold * np.clip((x - x0) / (1 - x0), 0, 1)
        return -0.5 * k * np.abs(y) + wave * np.sin(1.7 * x + 0.3) * np.cos(1.3 * y + 0.5)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    quads = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    sheets = [np.stack([a, b, top(a, b)], -1), np.stack([a, b, np.full_like(a, -0.6)], -1)]
    up = (a + 1) / 2
    for fixed in (-1.0, 1.0):
        for x, y in ((np.full_like(b, fixed), b), (b, np.full_like(b, fixed))):
            sheets.append(np.stack([x, y, -0.6 + up * (top(x, y) + 0.6)], -1))
    m = trimesh.Trimesh(np.vstack([s.reshape(-1, 3) for s in sheets]),
                        np.vstack([quads + k * (n + 1) ** 2 for k in range(len(sheets))]))
    m.merge_vertices()
    m.update_faces(m.nondegenerate_faces())
    m.remove_unreferenced_vertices()
    trimesh.repair.fix_normals(m)
    return m


def _stripe_singularities(v, f, x, psi, freq):
    """Per face, the stripe pattern's index (Knöppel et al. 2015): the winding of the
    phase psi (V,) against the phase the field x (V, 3; any sign) asks for."""
    x = x / np.linalg.norm(x, axis=1, keepdims=True)
    sign = [np.ones(len(f))] + [np.where(np.einsum("ij,ij->i", x[f[:, 0]], x[f[:, k]]) < 0, -1.0, 1.0)
                                for k in (1, 2)]
    xs = [x[f[:, k]] * sign[k][:, None] for k in range(3)]
    ps = [np.where(sign[k] > 0, psi[f[:, k]], np.conj(psi[f[:, k]])) for k in range(3)]
    total = np.zeros(len(f))
    for k in range(3):
        a, b = k, (k + 1) % 3
        e = v[f[:, b]] - v[f[:, a]]
        om = 0.5 * freq * (np.einsum("ij,ij->i", xs[a], e) + np.einsum("ij,ij->i", xs[b], e))
        total += om + np.angle(ps[b] * np.conj(ps[a]) * np.exp(-1j * om))
    return np.round(total / (2 * np.pi)).astype(int)


def test_a_crease_fading_into_a_wavy_face_leaves_the_stripes_without_singular_points():
    """The slab's top, bounded by creases, with a crease that fades out inside it: its
    field follows the borders where the wave's curvature directions wander, so neither
    stripe pattern has a singular point within 0.4 of the crease's end (following them,
    the field turned faster than the stripes can: 4 and 3 there, like the hooked stroke
    where a crease fades into fandisk's front face)."""
    from nprcli.geometry.stripes import crease_borders
    from nprcli.passes.hatch import EDGES_PER_PERIOD, hatch_mesh, solve_field

    mesh = from_trimesh(_slab(), name="slab")
    field, _, _ = solve_field(mesh, 0.15)
    v, f = field.vertices, field.faces
    hv, hn, hf, topo = hatch_mesh(mesh)
    bt, bw, chain, _ = crease_borders(hv, hn, hf, topo)
    inside = (np.abs(hv[:, 0]) < np.abs(hv[:, 0]).max() - 0.05) & (hn[:, 2] > 0.3)    # the top, off its rim
    fold = (bw > 0) & (np.abs(hv[:, 1]) < 1e-6) & inside
    end = hv[fold][np.argmin(hv[fold, 0])]
    assert fold.sum() > 20 and end[0] > hv[:, 0].min() + 0.5, (fold.sum(), end)   # it ends inside the top
    freq = 2 * np.pi / max(0.08, EDGES_PER_PERIOD * np.linalg.norm(v[f[:, 1]] - v[f[:, 0]], axis=1).mean())
    near = np.linalg.norm(v[f].mean(1) - end, axis=1) < 0.4
    found = []
    for col, grad in ((3, np.cross(field.normals, field.direction)), (4, field.direction)):
        psi = stripe_phases(v, f, grad, freq, seed=col)
        found.append(int(np.count_nonzero(_stripe_singularities(v, f, grad, psi, freq)[near])))
    assert found == [0, 0], found
