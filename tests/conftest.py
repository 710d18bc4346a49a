"""Shared fixtures: one GL context for the whole session, a GL-error check per test,
procedural meshes (the suite never reads files outside the repository)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture(scope="session", autouse=True)
def _isolated_cache(tmp_path_factory):
    """One disk cache for the run, fresh, shared by its worker processes (as a batch's
    workers share one): the sphere's hatch phases, a tonal art map or a point hierarchy
    that one worker built, the other loads instead of building it again. Writes are
    atomic and entries signed (nprcli/resources/cache.py); the tests that need a cold or
    a broken cache set their own."""
    base = tmp_path_factory.getbasetemp()
    run = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base   # xdist: <run>/popen-gwN
    folder = run / "npr-cache-shared"
    folder.mkdir(exist_ok=True)
    os.environ["NPR_CACHE_DIR"] = str(folder)
    yield


def _gl_problem() -> str | None:
    """None when an OpenGL context can be made here, else why not (once per session)."""
    global _GL_PROBLEM
    if _GL_PROBLEM is None:
        from nprcli.errors import NprError
        from nprcli.gl.context import get_context

        try:
            get_context()
            _GL_PROBLEM = ""
        except NprError as exc:
            _GL_PROBLEM = exc.line()
    return _GL_PROBLEM or None


_GL_PROBLEM: str | None = None


@pytest.fixture(autouse=True)
def _gl_or_skip(request):
    """Tests that render (marked ``gl``, or using the ``engine`` fixture) are skipped
    with the `npr doctor` hint on a machine where no OpenGL context can be made.  Asked
    when such a test starts, not while collecting: a process that only collected (a
    forking test runner's server) holds no GL context, which would not survive a fork."""
    node = request.node
    if node.get_closest_marker("gl") or "engine" in getattr(node, "fixturenames", ()):
        problem = _gl_problem()
        if problem:
            pytest.skip(f"no OpenGL context ({problem}); run `npr doctor` for what to install")


@pytest.fixture(scope="session")
def engine():
    """The process-wide engine (one GL context, reused by every test)."""
    from nprcli.core.engine import Engine

    problem = _gl_problem()
    if problem:
        pytest.skip(f"no OpenGL context ({problem}); run `npr doctor` for what to install")

    return Engine.get()


@pytest.fixture(autouse=True)
def _no_gl_errors(request):
    """Fail a test that leaves a GL error behind."""
    yield
    from nprcli.gl import context

    ctx = context._CONTEXT
    if ctx is not None:
        err = ctx.error
        assert err == "GL_NO_ERROR", f"{request.node.nodeid} left a GL error: {err}"


# --------------------------------------------------------------------------- render sizes
# The sizes the tests share, as CLI arguments (a test that measures its image picks its
# own size and says so).


def size_args(width: int, height: int | None = None, ssaa: int | None = 1) -> list[str]:
    """``--size WxH`` (square unless ``height``) and ``--ssaa`` (left out when None)."""
    out = ["--size", f"{width}x{height or width}"]
    return out if ssaa is None else [*out, "--ssaa", str(ssaa)]


#: frames that only have to exist and be valid images (output plumbing, hostile input)
TINY_PX = 16
TINY = size_args(TINY_PX)
#: frames with a figure to compare or count (batches, turntables, devices)
SMALL_PX = 32
SMALL_ARGS = size_args(SMALL_PX)


# --------------------------------------------------------------------------- meshes
# One writer for the mesh files the CLI tests read, and the shapes the suite shares.


def write_mesh(mesh, path, **kw) -> Path:
    """Write ``mesh`` (a trimesh mesh or scene) to ``path`` in the format its suffix
    names, making its folders; ``kw`` go to trimesh's exporter."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(str(path), **kw)
    return path


def ball(subdivisions: int = 2):
    """The unit icosphere."""
    import trimesh

    return trimesh.creation.icosphere(subdivisions=subdivisions)


def brick():
    """A flat box, 1 x 0.6 x 0.4."""
    import trimesh

    return trimesh.creation.box(extents=(1.0, 0.6, 0.4))


def ring():
    """A coarse torus (24 x 12 sections) that lies flat."""
    import trimesh

    return trimesh.creation.torus(1.0, 0.35, major_sections=24, minor_sections=12)


def box_and_cylinder():
    """A box with a cylinder standing on it: flat faces, ridges, a valley ring at the
    cylinder's foot, a smooth side with silhouettes."""
    import trimesh

    box = trimesh.creation.box(extents=(1.6, 0.5, 1.0))
    cyl = trimesh.creation.cylinder(radius=0.3, height=0.6, sections=48)
    cyl.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    cyl.apply_translation((0.3, 0.25 + 0.3, 0.0))
    return trimesh.util.concatenate([box, cyl])


def step_block():
    """An L-shaped profile (a tall block beside a low one) extruded along z: ridges and
    one valley where the low block's top meets the tall block's side."""
    import trimesh

    poly = np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], float)
    n = len(poly)
    v = np.vstack([np.c_[poly, np.full(n, -0.5)], np.c_[poly, np.full(n, 0.5)]])
    cap = np.array([(3, 4, 5), (3, 5, 0), (3, 0, 1), (3, 1, 2)])  # fan from the reflex corner
    faces = [cap + n, cap[:, ::-1]]
    for i in range(n):
        j = (i + 1) % n
        faces.append([(i, j, j + n), (i, j + n, i + n)])
    return trimesh.Trimesh(v, np.vstack(faces), process=False)


def two_colour_boxes():
    """Two unit cubes side by side, their front faces flush (no crease between them): a
    red object and a blue one (MeshData "pair")."""
    import trimesh

    from nprcli.mesh import from_trimesh

    scene = trimesh.Scene()
    for name, x, rgb in (("left", -0.5, (230, 40, 30)), ("right", 0.5, (30, 60, 230))):
        b = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
        b.apply_translation((x, 0.0, 0.0))
        b.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
            baseColorFactor=[*rgb, 255], name=name))
        scene.add_geometry(b, node_name=name, geom_name=name)
    return from_trimesh(scene, name="pair")


def quad_obj(folder: Path, name: str = "quad", texture: str | None = None) -> Path:
    """A square facing +z with UVs; with ``texture``, an MTL naming that image."""
    folder.mkdir(parents=True, exist_ok=True)
    head = ""
    if texture is not None:
        (folder / f"{name}.mtl").write_text(f"newmtl m\nKd 1 1 1\nmap_Kd {texture}\n")
        head = f"mtllib {name}.mtl\nusemtl m\n"
    p = folder / f"{name}.obj"
    p.write_text(head + "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                 "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    return p


@pytest.fixture
def sphere_path(tmp_path):
    return write_mesh(ball(4), tmp_path / "sphere.obj")


@pytest.fixture(scope="session")
def sphere_mesh():
    import trimesh

    from nprcli.mesh import from_trimesh

    return from_trimesh(trimesh.creation.icosphere(subdivisions=5), name="sphere")


def drawn_fraction(img) -> float:
    """The share of an image's pixels (PIL image, array, or PNG path) unlike its most
    common colour, the background: 0 for a blank image.  Tests that compare two renders
    for equality check it too, so two blank frames cannot pass."""
    if isinstance(img, (str, Path)):
        from PIL import Image

        img = Image.open(img)
    a = np.asarray(img)
    flat = a.reshape(-1, a.shape[-1]) if a.ndim == 3 else a.reshape(-1, 1)
    _, counts = np.unique(flat, axis=0, return_counts=True)
    return float(1.0 - counts.max() / len(flat))


def rgba(img) -> np.ndarray:
    return np.asarray(img.convert("RGBA"))


def alpha_mask(img) -> np.ndarray:
    """The drawn pixels of a render on a transparent background (alpha above 0)."""
    return rgba(img)[..., 3] > 0


def darkness(img) -> np.ndarray:
    """Per pixel, 0 for white paper to 1 for black ink (mean of RGB; uint8 arrays)."""
    return 1.0 - np.asarray(img)[..., :3].mean(axis=-1) / 255.0


def analytic_sphere_radius_px(camera) -> float:
    """Projected radius in pixels of the unit sphere seen by ``camera`` (perspective or
    orthographic)."""
    import math

    if camera.orthographic:
        return camera.height / 2.0 / camera._fit()[1]
    d = float(np.linalg.norm(camera.eye()))
    half = math.radians(camera.fov) / 2.0
    return math.tan(math.asin(1.0 / d)) / math.tan(half) * camera.height / 2.0


def pytest_collection_modifyitems(config, items):
    """The packaging tests that build and install the wheel run first: the longest test
    (the wheel installed alone in a fresh environment, rendering every style) then
    overlaps the rest of the suite on the other workers instead of ending it late (the
    workers take the collection in contiguous halves, in this order)."""
    def first(item) -> int:
        if item.path.name != "test_packaging.py" or "dist" not in getattr(item, "fixturenames", ()):
            return 2
        return 0 if item.name == "test_wheel_alone_installs_and_renders" else 1

    items[:] = sorted(items, key=first)     # stable: the rest keep their order


@pytest.fixture
def no_flock(monkeypatch):
    """A filesystem without flock (some network filesystems): every flock fails with ENOLCK,
    so the locks fall back to pid files (tests/test_locks_rules.py, test_locks_races.py)."""
    import errno

    from nprcli import locks

    def flock(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")
    monkeypatch.setattr(locks.fcntl, "flock", flock)
