"""Shared fixtures: one GL context for the whole session, a GL-error check per test,
procedural meshes (the suite never reads files outside the repository)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture(scope="session", autouse=True)
def _isolated_cache(tmp_path_factory):
    os.environ["NPR_CACHE_DIR"] = str(tmp_path_factory.mktemp("npr-cache"))
    yield


@pytest.fixture(scope="session")
def engine():
    """The process-wide engine (one GL context, reused by every test)."""
    from nprcli.core.engine import Engine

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


def analytic_sphere_radius_px(camera) -> float:
    """Projected radius in pixels of the unit sphere seen by a perspective camera."""
    import math

    d = float(np.linalg.norm(camera.eye()))
    half = math.radians(camera.fov) / 2.0
    return math.tan(math.asin(1.0 / d)) / math.tan(half) * camera.height / 2.0
