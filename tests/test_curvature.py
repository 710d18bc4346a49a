"""Curvature and curvature-derivative estimates against analytic shapes.

Every mesh is built here (no files).  Errors are relative to the largest curvature of
the shape (1/r) so that they are meaningful where a curvature crosses zero.
"""

import numpy as np
import pytest
import trimesh

from nprcli.geometry.curvature import (
    _sym3_in_frame,
    compute_curvature,
    corner_areas,
    vertex_normals,
)

# --------------------------------------------------------------------------- shapes


def tube(r, length, nu, nz):
    """Open cylinder of radius r about the z axis, a regular (u, z) grid."""
    u = np.arange(nu) * 2 * np.pi / nu
    z = np.linspace(-length / 2, length / 2, nz)
    uu, zz = np.meshgrid(u, z, indexing="ij")
    verts = np.stack([r * np.cos(uu), r * np.sin(uu), zz], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(nu), np.arange(nz - 1), indexing="ij")
    a = i * nz + j
    b = ((i + 1) % nu) * nz + j
    c, d = b + 1, a + 1
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    return verts, faces


def torus(big_r, r, nu, nv, jitter=0.0, seed=0):
    """Torus about the z axis as a (u, v) grid; ``jitter`` moves the samples along
    the surface by up to ±jitter/2 cells, giving an irregular triangulation.

    p = ((R + r cos v) cos u, (R + r cos v) sin u, r sin v); the outward normal is
    (cos v cos u, cos v sin u, sin v).  Returns vertices, faces, u, v per vertex.
    """
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    rng = np.random.default_rng(seed)
    uu = (i + jitter * rng.uniform(-0.5, 0.5, i.shape)) * 2 * np.pi / nu
    vv = (j + jitter * rng.uniform(-0.5, 0.5, j.shape)) * 2 * np.pi / nv
    rho = big_r + r * np.cos(vv)
    verts = np.stack([rho * np.cos(uu), rho * np.sin(uu), r * np.sin(vv)], -1).reshape(-1, 3)
    a = i * nv + j
    b = ((i + 1) % nu) * nv + j
    c = ((i + 1) % nu) * nv + (j + 1) % nv
    d = i * nv + (j + 1) % nv
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    return verts, faces, uu.ravel(), vv.ravel()


def torus_truth(big_r, r, u, v):
    """Analytic principal curvatures, directions, normals and C2 of the torus."""
    k_tube = np.full_like(v, 1.0 / r)  # along the meridian (around the tube)
    k_ring = np.cos(v) / (big_r + r * np.cos(v))  # along the parallel
    e_v = np.stack([-np.sin(v) * np.cos(u), -np.sin(v) * np.sin(u), np.cos(v)], -1)
    normal = np.stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)], -1)
    # dk_ring / ds along e_v (arc length s = r v); all other components vanish.
    c2 = -big_r * np.sin(v) / (r * (big_r + r * np.cos(v)) ** 2)
    return k_tube, k_ring, e_v, normal, c2


R_BIG, R_SMALL = 3.0, 1.0


def torus_errors(nu, nv, **kw):
    verts, faces, u, v = torus(R_BIG, R_SMALL, nu, nv, **kw)
    k_tube, k_ring, e_v, normal, c2 = torus_truth(R_BIG, R_SMALL, u, v)
    normals = normal if kw.get("jitter") else None
    c = compute_curvature(verts, faces, normals=normals)
    scale = 1.0 / R_SMALL
    align = np.einsum("ij,ij->i", c.d1, e_v)
    return dict(
        k1=np.abs(c.k1 - k_tube).max() / scale,
        k2=np.abs(c.k2 - k_ring).max() / scale,
        dir=1.0 - np.abs(align).min(),
        c2=np.abs(c.dcurv[:, 2] * np.sign(align) - c2).max() / np.abs(c2).max(),
        c013=np.abs(c.dcurv[:, [0, 1, 3]]).max() / np.abs(c2).max(),
        c_rms=np.sqrt(np.mean(np.c_[c.dcurv[:, [0, 1, 3]],
                                    c.dcurv[:, 2] * np.sign(align) - c2] ** 2))
        / np.abs(c2).max(),
        curv=c, v=v,
    )


# --------------------------------------------------------------------------- sphere


@pytest.mark.parametrize("subdivisions", [3, 5])
def test_sphere_curvature_is_one_over_r(subdivisions):
    r = 2.0
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=r)
    c = compute_curvature(m.vertices, m.faces)
    # With Max-weighted normals the estimate is exact on a sphere, at any resolution.
    assert np.abs(c.k1 * r - 1).max() < 1e-9
    assert np.abs(c.k2 * r - 1).max() < 1e-9
    assert np.abs(c.dcurv).max() * r * r < 1e-9
    assert np.all(c.k1 >= c.k2)
    # directions: unit, tangent, orthogonal, right-handed with the normal
    n = m.vertices / r
    assert np.allclose(np.linalg.norm(c.d1, axis=1), 1)
    assert np.abs(np.einsum("ij,ij->i", c.d1, n)).max() < 1e-9
    assert np.abs(np.einsum("ij,ij->i", c.d1, c.d2)).max() < 1e-9
    assert np.allclose(np.cross(c.d1, c.d2), c.normals, atol=1e-9)
    assert np.allclose(c.normals, n, atol=1e-9)


def test_sign_convention_convex_positive_inverted_negative():
    r = 1.5
    m = trimesh.creation.icosphere(subdivisions=3, radius=r)
    out = compute_curvature(m.vertices, m.faces)
    inward = compute_curvature(m.vertices, m.faces[:, ::-1])  # normals point inside
    assert np.all(out.k1 > 0) and np.all(out.k2 > 0)
    assert np.allclose(inward.k1, -1 / r) and np.allclose(inward.k2, -1 / r)
    assert np.allclose(inward.normals, -out.normals)


# --------------------------------------------------------------------------- cylinder


@pytest.mark.parametrize("nu,nz", [(32, 40), (64, 80)])
def test_cylinder_principal_curvatures_and_directions(nu, nz):
    r = 1.5
    verts, faces = tube(r, 6.0, nu, nz)
    c = compute_curvature(verts, faces)
    inner = np.abs(verts[:, 2]) < 2.5  # the open rims see only half a neighbourhood
    axis = np.array([0.0, 0.0, 1.0])
    circ = np.stack([-verts[:, 1], verts[:, 0], 0 * verts[:, 0]], -1) / r
    assert np.abs(c.k1[inner] * r - 1).max() < 1e-9  # around the tube
    assert np.abs(c.k2[inner] * r).max() < 1e-9  # along the axis
    assert np.abs(np.abs(c.d1[inner] @ axis)).max() < 1e-9
    assert np.abs(np.abs(np.einsum("ij,ij->i", c.d1, circ))[inner] - 1).max() < 1e-9
    assert np.abs(np.abs(c.d2[inner] @ axis) - 1).max() < 1e-9
    assert np.abs(c.dcurv[inner]).max() * r * r < 1e-9


# --------------------------------------------------------------------------- torus


def test_torus_curvature_converges():
    coarse = torus_errors(60, 30)
    fine = torus_errors(120, 60)
    # measured: k1 2.7e-3 -> 6.8e-4, k2 5.1e-3 -> 1.3e-3 (second order)
    assert coarse["k1"] < 5e-3 and coarse["k2"] < 1e-2
    assert fine["k1"] < 1.5e-3 and fine["k2"] < 3e-3
    assert fine["k1"] < 0.35 * coarse["k1"]
    assert fine["k2"] < 0.35 * coarse["k2"]
    # d1 runs around the tube (meridian)
    assert coarse["dir"] < 1e-4 and fine["dir"] < coarse["dir"]


def test_torus_sign_outside_positive_inside_saddle():
    e = torus_errors(120, 60)
    c, v = e["curv"], e["v"]
    assert np.all(c.k1 > 0)
    outer = np.cos(v) > 0.1
    inner = np.cos(v) < -0.1
    assert np.all(c.k2[outer] > 0)
    assert np.all(c.k2[inner] < 0)  # negative Gaussian curvature on the inner part
    assert np.all(c.gaussian[inner] < 0)


def test_torus_derivative_tensor_converges():
    coarse = torus_errors(60, 30)
    fine = torus_errors(120, 60)
    # measured: C2 2.0e-2 -> 5.0e-3, C0/C1/C3 1.2e-2 -> 3.1e-3
    assert coarse["c2"] < 0.04 and fine["c2"] < 0.01
    assert coarse["c013"] < 0.03 and fine["c013"] < 0.008
    assert fine["c2"] < 0.35 * coarse["c2"]
    assert fine["c013"] < 0.35 * coarse["c013"]


def test_irregular_torus_with_exact_normals():
    """Irregular triangles exercise the frame rotations (faces not aligned with the
    principal directions).  With exact normals the curvature converges; the
    derivative tensor, a difference of curvatures, stays within a bounded error."""
    coarse = torus_errors(60, 30, jitter=0.3)
    fine = torus_errors(120, 60, jitter=0.3)
    assert fine["k1"] < 0.006 and fine["k2"] < 0.015
    assert fine["k2"] < 0.7 * coarse["k2"]
    assert fine["dir"] < 0.01
    assert fine["c_rms"] < 0.05  # measured about 0.03
    assert fine["c2"] < 0.3 and fine["c013"] < 0.3


VASE_A, VASE_B = 1.0, 0.3


def vase(nu, nz):
    """Open surface of revolution about z with radius 1 + 0.3 cos z, z in [-π, π]."""
    i, j = np.meshgrid(np.arange(nu), np.arange(nz), indexing="ij")
    u = i * 2 * np.pi / nu
    z = -np.pi + j * 2 * np.pi / (nz - 1)
    rho = VASE_A + VASE_B * np.cos(z)
    verts = np.stack([rho * np.cos(u), rho * np.sin(u), z], -1).reshape(-1, 3)
    ii, jj = np.meshgrid(np.arange(nu), np.arange(nz - 1), indexing="ij")
    a = ii * nz + jj
    b = ((ii + 1) % nu) * nz + jj
    faces = np.concatenate([np.stack([a, b, b + 1], -1).reshape(-1, 3),
                            np.stack([a, b + 1, a + 1], -1).reshape(-1, 3)])
    return verts, faces, u.ravel(), z.ravel()


def vase_truth(u, z):
    """Parallel and meridian curvatures, their derivatives along the meridian."""
    def k_par(z):
        return 1 / ((VASE_A + VASE_B * np.cos(z)) * np.sqrt(1 + (VASE_B * np.sin(z)) ** 2))

    def k_mer(z):
        return VASE_B * np.cos(z) / (1 + (VASE_B * np.sin(z)) ** 2) ** 1.5

    g = np.sqrt(1 + (VASE_B * np.sin(z)) ** 2)  # ds/dz along the meridian
    h = 1e-5
    dk_par = (k_par(z + h) - k_par(z - h)) / (2 * h) / g
    dk_mer = (k_mer(z + h) - k_mer(z - h)) / (2 * h) / g
    e_s = np.stack([-VASE_B * np.sin(z) * np.cos(u), -VASE_B * np.sin(z) * np.sin(u),
                    np.ones_like(z)], -1) / g[:, None]
    e_par = np.stack([-np.sin(u), np.cos(u), 0 * u], -1)
    return k_par(z), k_mer(z), dk_par, dk_mer, e_s, e_par


def vase_errors(nu, nz):
    verts, faces, u, z = vase(nu, nz)
    c = compute_curvature(verts, faces)
    k_par, k_mer, dk_par, dk_mer, e_s, e_par = vase_truth(u, z)
    inner = np.abs(z) < 2.6  # away from the open rims
    # Here k_par > k_mer everywhere: d1 runs along the parallels, d2 along the
    # meridian, so C1 = dk1/dd2 and C3 = dk2/dd2 are the non-zero components.
    s2 = np.sign(np.einsum("ij,ij->i", c.d2, e_s))
    err = np.c_[c.dcurv[:, 0], c.dcurv[:, 1] - s2 * dk_par, c.dcurv[:, 2],
                c.dcurv[:, 3] - s2 * dk_mer][inner]
    return dict(
        k=max(np.abs(c.k1 - k_par)[inner].max(), np.abs(c.k2 - k_mer)[inner].max()),
        dir=1 - np.abs(np.einsum("ij,ij->i", c.d1, e_par))[inner].min(),
        c=np.abs(err).max(0) / np.abs(dk_par).max(),
    )


def test_surface_of_revolution_all_derivative_components():
    coarse = vase_errors(64, 65)
    fine = vase_errors(128, 129)
    # measured: k 1.3e-3 -> 3.2e-4; C0..C3 below 6e-3 -> 1.5e-3 (relative)
    assert coarse["k"] < 3e-3 and fine["k"] < 8e-4 and fine["k"] < 0.35 * coarse["k"]
    assert fine["dir"] < 1e-6
    assert np.all(coarse["c"] < 0.012) and np.all(fine["c"] < 0.003)
    assert np.all(fine["c"] < 0.35 * coarse["c"])


def test_symmetric_tensor_rotation_matches_direct_evaluation():
    rng = np.random.default_rng(3)
    t = rng.normal(size=(7, 4))
    phi = rng.uniform(0, 2 * np.pi, size=(7, 3))
    p = np.stack([np.cos(phi), np.sin(phi)], -1)
    q = np.stack([-p[..., 1], p[..., 0]], -1)

    def direct(x, y, z):
        full = np.zeros((7, 2, 2, 2))
        a, b, c, d = t.T
        full[:, 0, 0, 0] = a
        full[:, 0, 0, 1] = full[:, 0, 1, 0] = full[:, 1, 0, 0] = b
        full[:, 0, 1, 1] = full[:, 1, 0, 1] = full[:, 1, 1, 0] = c
        full[:, 1, 1, 1] = d
        return np.einsum("fijk,fci,fcj,fck->fc", full, x, y, z)

    expect = np.stack([direct(p, p, p), direct(p, p, q), direct(p, q, q),
                       direct(q, q, q)], -1)
    assert np.allclose(_sym3_in_frame(t[:, None, :], p), expect, atol=1e-12)


# --------------------------------------------------------------------------- robustness


def test_degenerate_faces_and_lonely_vertices_give_no_nans():
    m = trimesh.creation.icosphere(subdivisions=3)
    verts = np.vstack([m.vertices, [[5.0, 5.0, 5.0]]])  # an unreferenced vertex
    f = m.faces
    a, b, c = f[0]
    mid = len(verts)
    verts = np.vstack([verts, 0.5 * (verts[a] + verts[b])])  # collinear with a, b
    extra = np.array([[a, a, b], [a, b, mid], [c, c, c]])
    ref = compute_curvature(m.vertices, f)
    got = compute_curvature(verts, np.vstack([f, extra]))
    for arr in (got.k1, got.k2, got.d1, got.d2, got.dcurv, got.normals):
        assert np.all(np.isfinite(arr))
    assert np.allclose(got.k1[: len(m.vertices)], ref.k1, atol=1e-9)
    assert np.allclose(got.dcurv[: len(m.vertices)], ref.dcurv, atol=1e-9)
    assert got.k1[len(m.vertices)] == 0 and np.isfinite(got.feature_size)


def test_scale_behaviour_and_feature_size():
    verts, faces, _, _ = torus(R_BIG, R_SMALL, 60, 30)
    a = compute_curvature(verts, faces)
    b = compute_curvature(verts * 10.0, faces)
    assert np.allclose(b.k1, a.k1 / 10) and np.allclose(b.k2, a.k2 / 10)
    assert np.allclose(b.dcurv, a.dcurv / 100, atol=1e-12)
    assert b.feature_size == pytest.approx(10 * a.feature_size)
    # rule: min(0.01 / 10th percentile of |k1|, |k2|, 0.05 * bounding radius)
    p10 = np.percentile(np.abs(np.concatenate([a.k1, a.k2])), 10)
    radius = np.linalg.norm(verts, axis=1).max()
    assert a.feature_size == pytest.approx(min(0.01 / p10, 0.05 * radius))


def test_corner_areas_sum_to_face_area_and_obtuse_rule():
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 0.2, 0]], float)
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    ca = corner_areas(verts, faces)
    area = 0.5 * np.linalg.norm(np.cross(verts[faces[:, 1]] - verts[faces[:, 0]],
                                         verts[faces[:, 2]] - verts[faces[:, 0]]), axis=1)
    assert np.allclose(ca.sum(1), area)
    # right angle at corner 0 of face 0: circumcentre on the hypotenuse
    assert np.allclose(ca[0], [0.25, 0.125, 0.125])
    # face 1 is obtuse at vertex 1 (corner 0): half the area there, a quarter elsewhere
    assert np.allclose(ca[1], area[1] * np.array([0.5, 0.25, 0.25]))


def test_vertex_normals_exact_on_sphere():
    m = trimesh.creation.icosphere(subdivisions=2, radius=3.0)
    assert np.allclose(vertex_normals(m.vertices, m.faces), m.vertices / 3.0, atol=1e-12)


def test_smoothing_reduces_noise_and_keeps_sphere():
    m = trimesh.creation.icosphere(subdivisions=4)
    rng = np.random.default_rng(0)
    noisy = m.vertices * (1 + 0.003 * rng.standard_normal(len(m.vertices)))[:, None]
    plain = compute_curvature(noisy, m.faces)
    smooth = compute_curvature(noisy, m.faces, smooth=3)
    assert np.std(smooth.k1) < 0.5 * np.std(plain.k1)
    assert np.std(smooth.dcurv) < 0.5 * np.std(plain.dcurv)
    # Tensors are carried between tangent planes by rotation: a sphere stays exact.
    clean = compute_curvature(m.vertices, m.faces, smooth=4)
    assert np.abs(clean.k1 - 1).max() < 1e-9 and np.abs(clean.k2 - 1).max() < 1e-9
    assert np.abs(clean.dcurv).max() < 1e-9


def test_smoother_steps_are_the_pairwise_rotations():
    """The smoother's sparse harmonic steps give what rotating every one-ring pair's
    tensor into the vertex's frame and averaging gives (the estimator's definition)."""
    from nprcli.geometry.curvature import _Smoother, _tangent_frames, corner_areas

    v, f, _, _ = torus(2.0, 0.7, 24, 16, jitter=0.6, seed=4)
    n = vertex_normals(v, f)
    ca = corner_areas(v, f)
    area = np.bincount(f.ravel(), weights=ca.ravel(), minlength=len(v))
    sm = _Smoother(f, ca, area, n)
    u, _ = _tangent_frames(n)
    rng = np.random.default_rng(9)
    t2, t3 = rng.normal(size=(len(v), 3)), rng.normal(size=(len(v), 4))
    p = sm._coords(u)                       # per pair: i's frame vector in j's frame
    q = np.stack([-p[:, 1], p[:, 0]], -1)

    def second(t):
        tj = t[sm.j]

        def quad(x, y):
            return tj[:, 0] * x[:, 0] * y[:, 0] + tj[:, 1] * (x[:, 0] * y[:, 1] + x[:, 1] * y[:, 0]) \
                + tj[:, 2] * x[:, 1] * y[:, 1]
        comps = np.stack([quad(p, p), quad(p, q), quad(q, q)], -1) * sm.w[:, None]
        return np.stack([np.bincount(sm.i, comps[:, k], len(v)) for k in range(3)], -1)

    def third(t):
        comps = _sym3_in_frame(t[sm.j], p) * sm.w[:, None]
        return np.stack([np.bincount(sm.i, comps[:, k], len(v)) for k in range(4)], -1)

    r2, r3 = t2, t3
    for steps in (1, 2, 3):
        r2, r3 = second(r2), third(r3)
        assert np.allclose(sm.second_order(t2, u, steps), r2, rtol=0, atol=1e-12 * np.abs(r2).max())
        assert np.allclose(sm.third_order(t3, u, steps), r3, rtol=0, atol=1e-12 * np.abs(r3).max())
