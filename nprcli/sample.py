"""The built-in sample: a procedural scene that shows off every style.

A (2,3) torus knot -- smooth, tubular, self-occluding, with concave folds and its
own UVs (u along the tube, v around it) -- standing on a stepped plinth of boxes -- flat
faces, sharp ridge and valley creases, no UVs -- in three materials.  The knot stands
tilted back, its three loops facing the front, one loop resting on the step.  Made by the
project from formulas, so every install has it and it costs nothing to ship.
"""

from __future__ import annotations

import numpy as np

from .geometry.creases import MIN_LENGTH
from .mesh import Material, MeshData, build_mesh_data

SAMPLE_NAME = "sample"
STEP_TOP = -0.05          # the height of the step the knot rests on
KNOT_SPIN, KNOT_TILT = 60.0, 70.0   # degrees about its axis, then back from upright: a loop rests on the step


def knot_pose() -> np.ndarray:
    """The knot's rotation (3, 3): its three-fold axis (+y as made) turned by ``KNOT_SPIN``
    about itself and tilted ``KNOT_TILT`` back about +x, so its loops face the front, a
    little upwards, one of them down on the step."""
    a, b = np.radians(KNOT_SPIN), np.radians(KNOT_TILT)
    spin = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(b), np.sin(b)], [0.0, -np.sin(b), np.cos(b)]])
    return tilt @ spin


def torus_knot(p: int = 2, q: int = 3, samples: int = 480, sides: int = 28,
               knot_radius: float = 1.0, tube: float = 0.28):
    """A tube around the (p, q) torus knot; returns vertices, faces, uvs (seam duplicated)."""
    t = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)

    def curve(t):
        r = 2.0 + np.cos(q * t)
        return knot_radius / 3.0 * np.stack([r * np.cos(p * t), -np.sin(q * t), r * np.sin(p * t)], axis=-1)

    centre = curve(t)
    tang = curve(t + 1e-4) - curve(t - 1e-4)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    # rotation-minimising frame by the double-reflection method, then closed up
    n = np.zeros_like(centre)
    ref = np.array([0.0, 1.0, 0.0])
    n[0] = np.cross(tang[0], ref)
    n[0] /= np.linalg.norm(n[0])
    for i in range(samples - 1):
        v1 = centre[i + 1] - centre[i]
        c1 = v1 @ v1
        rl = n[i] - (2 / c1) * (v1 @ n[i]) * v1
        tl = tang[i] - (2 / c1) * (v1 @ tang[i]) * v1
        v2 = tang[i + 1] - tl
        c2 = v2 @ v2
        n[i + 1] = rl - (2 / c2) * (v2 @ rl) * v2 if c2 > 1e-20 else rl
    # distribute the closing twist evenly so the seam matches
    b0 = np.cross(tang[0], n[0])
    last = n[-1]
    ang = np.arctan2(last @ b0, last @ n[0])
    twist = -ang * np.arange(samples) / samples
    b = np.cross(tang, n)
    cos_t, sin_t = np.cos(twist)[:, None], np.sin(twist)[:, None]
    n, b = n * cos_t + b * sin_t, b * cos_t - n * sin_t
    phi = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    ring = np.cos(phi)[None, :, None] * n[:, None, :] + np.sin(phi)[None, :, None] * b[:, None, :]
    verts = centre[:, None, :] + tube * ring
    # duplicate the seams for UVs (the loader welds them back for topology)
    verts = np.concatenate([verts, verts[:1]], axis=0)
    verts = np.concatenate([verts, verts[:, :1]], axis=1)
    S, R = samples + 1, sides + 1
    # u runs along the tube in units of its circumference, v around it: square texels
    seg = np.linalg.norm(np.roll(centre, -1, axis=0) - centre, axis=1)
    along = np.concatenate([[0.0], np.cumsum(seg)]) / (2 * np.pi * tube)
    uu, vv = np.meshgrid(along,
                         np.linspace(0, 1.0, R), indexing="ij")
    uvs = np.stack([uu, vv], axis=-1).reshape(-1, 2)
    idx = np.arange(S * R).reshape(S, R)
    a, b_, c_, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, d, c_], -1).reshape(-1, 3), np.stack([a, c_, b_], -1).reshape(-1, 3)])
    return verts.reshape(-1, 3), faces, uvs


_BOX_FACES = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                       [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])


def box(lo, hi):
    """An axis-aligned box from corner ``lo`` to ``hi``: (8, 3) vertices, (12, 3) faces
    wound counter-clockwise seen from outside."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], np.float64)
    return v, _BOX_FACES.copy()


def sample_mesh(crease_angle: float = 40.0, crease_length: float = MIN_LENGTH) -> MeshData:
    kv, kf, kuv = torus_knot()
    kv = kv @ knot_pose().T
    kv = kv + np.array([0.0, STEP_TOP - kv[:, 1].min(), 0.0])       # resting on the step
    parts = [
        (kv, kf, kuv, (0.93, 0.55, 0.26, 1.0), "knot"),
        (*box((-1.25, -0.55, -0.9), (1.25, -0.25, 0.9)), None, (0.47, 0.58, 0.74, 1.0), "plinth"),
        (*box((-0.75, -0.25, -0.55), (0.75, STEP_TOP, 0.55)), None, (0.86, 0.84, 0.78, 1.0), "step"),
    ]
    verts, faces, uvs, mask, fobj, fmat, mats, objs = [], [], [], [], [], [], [], []
    off = 0
    for i, (v, f, uv, color, name) in enumerate(parts, start=1):
        verts.append(v)
        faces.append(f + off)
        uvs.append(uv if uv is not None else np.zeros((len(v), 2)))
        mask.append(np.full(len(v), uv is not None))
        fobj.append(np.full(len(f), i))
        fmat.append(np.full(len(f), i))
        mats.append(Material(name=name, base_color=color))
        objs.append(name)
        off += len(v)
    V = np.concatenate(verts)
    return build_mesh_data(
        V, np.concatenate(faces), np.concatenate(uvs), np.ones((len(V), 4)),
        np.concatenate(fobj).astype(np.int32), np.concatenate(fmat).astype(np.int32), mats, objs,
        name=SAMPLE_NAME, source=None, sha256=None, crease_angle=crease_angle, crease_length=crease_length,
        where="built-in sample",
        uv_mask=np.concatenate(mask),
    )
