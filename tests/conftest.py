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


def write_mesh(trimesh_obj, path: Path) -> Path:
    trimesh_obj.export(str(path))
    return path


@pytest.fixture
def sphere_path(tmp_path):
    import trimesh

    return write_mesh(trimesh.creation.icosphere(subdivisions=4), tmp_path / "sphere.obj")


@pytest.fixture(scope="session")
def sphere_mesh():
    import trimesh

    from nprcli.mesh import from_trimesh

    return from_trimesh(trimesh.creation.icosphere(subdivisions=5), name="sphere")


def rgba(img) -> np.ndarray:
    return np.asarray(img.convert("RGBA"))


def alpha_mask(img) -> np.ndarray:
    """The drawn pixels of a render on a transparent background (alpha above 0)."""
    return rgba(img)[..., 3] > 0


def darkness(img) -> np.ndarray:
    """Per pixel, 0 for white paper to 1 for black ink (mean of RGB; uint8 arrays)."""
    return 1.0 - np.asarray(img)[..., :3].mean(axis=-1) / 255.0


def analytic_sphere_radius_px(camera) -> float:
    """Projected radius in pixels of the unit sphere seen by a perspective camera."""
    import math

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
