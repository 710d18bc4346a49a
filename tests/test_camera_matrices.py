"""The sidecar's camera matrices: ``world_to_camera`` + ``K`` (OpenCV) and
``gl_world_to_camera`` + ``projection`` (OpenGL) map the mesh file's own coordinates,
before npr's normalisation and up-axis rotation, onto the rendered pixels."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import write_mesh

from nprcli.camera import Camera, camera_matrices, project_points


def blobs(tmp_path, up: str = "y"):
    """Twelve small spheres far from the origin, at a scale of tens of units: (path, centres)."""
    import trimesh

    rng = np.random.default_rng(1)
    centres = rng.uniform(-1, 1, (12, 3)) * [30, 10, 20] + [100, -50, 3]
    if up == "z":
        centres = centres[:, [0, 2, 1]] * [1, -1, 1]
    parts = []
    for c in centres:
        s = trimesh.creation.icosphere(subdivisions=1, radius=0.6)
        s.apply_translation(c)
        parts.append(s)
    path = tmp_path / "blobs.obj"
    write_mesh(trimesh.util.concatenate(parts), path)
    return path, centres


def isolated(uv: np.ndarray, apart: float) -> np.ndarray:
    d = np.linalg.norm(uv[:, None] - uv[None], axis=2) + np.eye(len(uv)) * 1e9
    return d.min(axis=1) > apart


@pytest.mark.gl
@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
@pytest.mark.parametrize("up", ["y", "z"])
def test_projected_vertices_land_on_their_pixels(tmp_path, projection, up):
    from scipy import ndimage

    from nprcli import Renderer

    path, centres = blobs(tmp_path, up)
    r = Renderer(path, style="shaded", size=(200, 150), background="transparent", ssaa=4,
                 projection=projection, up=up, azimuth=30, elevation=25)
    fr = r.render_frame()
    assert max(abs(s) for s in fr.camera.shift) > 0.02          # the framing moved the lens
    cam = json.loads(json.dumps(r.metadata(fr.camera)["camera"]))   # as the sidecar holds it
    alpha = fr.image[..., 3].astype(np.float64) / 255.0
    labels, n = ndimage.label(alpha > 0)
    found = np.array(ndimage.center_of_mass(alpha, labels, range(1, n + 1)))[:, ::-1] + 0.5   # (u, v)
    uvz = project_points(cam, centres)
    keep = isolated(uvz[:, :2], 12.0)
    assert keep.sum() >= 8
    err = np.linalg.norm(found[:, None] - uvz[None, keep, :2], axis=2).min(axis=0)
    assert err.max() < 0.5, err
    # depth: camera z is the distance along the optical axis in the file's units
    w2c = np.asarray(cam["world_to_camera"])
    assert np.allclose(w2c[:3, :3] @ w2c[:3, :3].T, np.eye(3), atol=1e-9)      # rigid
    eye = np.asarray(cam["position"])
    towards = centres - eye
    fwd = w2c[2, :3]
    assert np.allclose(uvz[:, 2], towards @ fwd, rtol=1e-9)


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_gl_and_opencv_matrices_agree(projection):
    cam = Camera(azimuth=40, elevation=-30, fov=50, projection=projection, up="z", width=320, height=200,
                 distance=3.0, half_height=1.3, shift=(0.1, -0.2))
    m = camera_matrices(cam, center=(5.0, -2.0, 7.0), scale=12.5)
    pts = np.random.default_rng(0).normal(size=(50, 3)) * 4 + [5.0, -2.0, 7.0]
    uvz = project_points(m, pts)
    clip = np.c_[pts, np.ones(len(pts))] @ (np.asarray(m["projection"]) @ np.asarray(m["gl_world_to_camera"])).T
    ndc = clip[:, :3] / clip[:, 3:]
    u = (ndc[:, 0] + 1) / 2 * 320
    v = (1 - ndc[:, 1]) / 2 * 200
    assert np.allclose(uvz[:, 0], u) and np.allclose(uvz[:, 1], v)
    gl = np.c_[pts, np.ones(len(pts))] @ np.asarray(m["gl_world_to_camera"]).T
    assert np.allclose(-gl[:, 2], uvz[:, 2])
    if projection == "perspective":
        assert np.allclose(clip[:, 3], uvz[:, 2])          # w is the depth in the file's units
    # the same camera on the normalised frame (what the renderer draws with)
    n = (pts - [5.0, -2.0, 7.0]) / 12.5
    ref = np.c_[n, np.ones(len(n))] @ (cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix()).T
    assert np.allclose(ref[:, :2] / ref[:, 3:], ndc[:, :2])
