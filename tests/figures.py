"""Procedural objects that stand a known way up (+Y) and face a known way (+Z).

The up-axis and view tests (and ``bench/bench_upright.py``) turn them to every axis and
write them in every format: a figure on two feet, a four-legged animal, a bust, a vase, a
chair, a table, a lamp, an L-bracket, a tower on a base, a cone, a mug and a car.  Each is
built from trimesh primitives, a few thousand faces, made the same way every time.
"""

from __future__ import annotations

import numpy as np
import trimesh

from nprcli.camera import axis_vector


def _box(extents, centre):
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(centre)
    return m


def _cyl(radius, y0, y1, x=0.0, z=0.0, sections=24):
    m = trimesh.creation.cylinder(radius=radius, height=y1 - y0, sections=sections)
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))   # along +y
    m.apply_translation((x, (y0 + y1) / 2, z))
    return m


def _sphere(radius, centre, count=2):
    m = trimesh.creation.icosphere(subdivisions=count, radius=radius)
    m.apply_translation(centre)
    return m


def _capsule(radius, y0, y1, x=0.0, z=0.0):
    m = trimesh.creation.capsule(height=y1 - y0 - 2 * radius, radius=radius, count=[16, 16])
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))
    m.apply_translation((x, (y0 + y1) / 2, z))
    return m


def _revolve(profile, sections=32):
    """A surface of revolution about +y from (radius, y) points, open where the profile
    does not reach the axis."""
    m = trimesh.creation.revolve(np.asarray(profile, np.float64), sections=sections)   # about +z
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))   # about +y
    return m


def _ellipsoid(radii, centre, count=3):
    m = trimesh.creation.icosphere(subdivisions=count)
    m.apply_scale(radii)
    m.apply_translation(centre)
    return m


def figure():
    """A person standing on two feet that point forward (+z)."""
    parts = [_capsule(0.17, 0.85, 1.45), _sphere(0.12, (0, 1.6, 0.01))]
    for x in (-0.1, 0.1):
        parts += [_cyl(0.06, 0.06, 0.9, x=x), _box((0.1, 0.06, 0.26), (x, 0.03, 0.07))]
    for x in (-0.24, 0.24):
        parts.append(_cyl(0.045, 0.8, 1.38, x=x, z=0.02))
    return trimesh.util.concatenate(parts)


def animal():
    """A four-legged animal: its head up at the front (+z)."""
    parts = [_ellipsoid((0.28, 0.25, 0.65), (0, 0.9, 0)), _ellipsoid((0.15, 0.15, 0.22), (0, 1.3, 0.75)),
             _capsule(0.08, 0.95, 1.3, z=0.6), _ellipsoid((0.03, 0.03, 0.2), (0, 0.95, -0.75), 1)]
    for x in (-0.15, 0.15):
        for z in (-0.4, 0.4):
            parts.append(_capsule(0.07, 0.0, 0.85, x=x, z=z))
    return trimesh.util.concatenate(parts)


def bust():
    """A head on a neck on shoulders, cut flat at the bottom."""
    head = _sphere(0.32, (0, 1.05, 0))
    nose = _box((0.08, 0.1, 0.12), (0, 1.02, 0.33))
    neck = _cyl(0.14, 0.5, 0.8)
    shoulders = _revolve([(0.0, 0.0), (0.55, 0.0), (0.55, 0.25), (0.3, 0.5), (0.0, 0.55)])
    return trimesh.util.concatenate([head, nose, neck, shoulders])


def vase():
    """A vase: flat foot, round belly, narrow open neck."""
    return _revolve([(0.0, 0.0), (0.3, 0.0), (0.5, 0.4), (0.45, 0.8), (0.2, 1.1), (0.25, 1.3)])


def chair():
    """Four legs, a seat, a back rest at the back (-z)."""
    parts = [_box((0.5, 0.06, 0.5), (0, 0.47, 0)), _box((0.5, 0.5, 0.05), (0, 0.75, -0.225))]
    for x in (-0.22, 0.22):
        for z in (-0.22, 0.22):
            parts.append(_box((0.05, 0.44, 0.05), (x, 0.22, z)))
    return trimesh.util.concatenate(parts)


def table():
    parts = [_box((1.4, 0.06, 0.8), (0, 0.73, 0))]
    for x in (-0.62, 0.62):
        for z in (-0.32, 0.32):
            parts.append(_box((0.06, 0.7, 0.06), (x, 0.35, z)))
    return trimesh.util.concatenate(parts)


def lamp():
    """A disk foot, a pole, an open shade."""
    shade = _revolve([(0.12, 1.0), (0.3, 0.7)])
    return trimesh.util.concatenate([_cyl(0.25, 0.0, 0.05, sections=32), _cyl(0.025, 0.05, 0.95), shade])


def bracket():
    """A machined L-bracket: a base plate and an upright wall with a gusset."""
    base = _box((1.2, 0.12, 0.8), (0, 0.06, 0))
    wall = _box((1.2, 0.7, 0.12), (0, 0.47, -0.34))
    gusset = _box((0.1, 0.35, 0.4), (0, 0.3, -0.1))
    return trimesh.util.concatenate([base, wall, gusset])


def tower():
    return trimesh.util.concatenate([_box((0.8, 0.15, 0.8), (0, 0.075, 0)), _box((0.35, 1.8, 0.35), (0, 1.05, 0))])


def cone():
    m = trimesh.creation.cone(radius=0.5, height=1.2, sections=32)
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))
    return m


def mug():
    body = _revolve([(0.0, 0.0), (0.3, 0.0), (0.3, 0.8), (0.27, 0.8), (0.27, 0.05), (0.0, 0.05)])
    handle = trimesh.creation.torus(major_radius=0.2, minor_radius=0.04)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    handle.apply_translation((0.0, 0.42, 0.0))
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 0, 1), (0, 0.42, 0)))
    handle.apply_translation((0.38, 0, 0))
    return trimesh.util.concatenate([body, handle])


def car():
    """A body, a cabin, four wheels touching the ground; the bonnet at the front (+z)."""
    parts = [_ellipsoid((0.42, 0.2, 1.0), (0, 0.42, 0)), _ellipsoid((0.34, 0.2, 0.5), (0, 0.6, -0.15))]
    for x in (-0.42, 0.42):
        for z in (-0.65, 0.65):
            w = trimesh.creation.cylinder(radius=0.2, height=0.12, sections=24)
            w.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
            w.apply_translation((x, 0.2, z))
            parts.append(w)
    return trimesh.util.concatenate(parts)


FIGURES = {"figure": figure, "animal": animal, "bust": bust, "vase": vase, "chair": chair, "table": table,
           "lamp": lamp, "bracket": bracket, "tower": tower, "cone": cone, "mug": mug, "car": car}

#: (name, the +Y-up, +Z-front object's up axis after the turn, the turn as a 3x3 matrix)
TURNS = {
    "y": np.eye(3),
    "z": np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float),     # +Y -> +Z, +Z -> -Y (Blender's)
    "x": np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]], float),     # +Y -> +X
    "-y": np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1]], float),   # upside down
    "-z": np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float),    # +Y -> -Z
    "-x": np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], float),    # +Y -> -X
}


def turned(mesh: trimesh.Trimesh, up: str) -> trimesh.Trimesh:
    """``mesh`` (+Y up) turned so that its up is the axis ``up``."""
    rot = TURNS[up]
    assert np.allclose(rot @ [0, 1, 0], axis_vector(up))
    m = mesh.copy()
    t = np.eye(4)
    t[:3, :3] = rot
    m.apply_transform(t)
    return m
