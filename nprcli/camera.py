"""Orbit camera, model axes, projections, and framing fitted to the silhouette.

Conventions (docs/architecture.md, "Camera and framing"): the render frame is
right-handed with +y up; the model matrix turns the model's ``up`` axis to +y and
its ``front`` axis to +z, so azimuth 0 looks at the model's front; positive azimuth
orbits counter-clockwise seen from above; elevation is positive above the equator.

Framing projects the model's convex-hull vertices (enough: extremes of a projection
lie on the hull) and chooses the distance (perspective) or half-height
(orthographic) at which their bounding box spans ``1 - margin`` of the frame along
its tighter axis, centred by a lens shift that leaves the eye where it is.  A turn
(``fit_camera(..., azimuths=TURN)``) fits the union over every azimuth at once, so
all its frames share one distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from .errors import PresetError

AXES = ("x", "y", "z", "-x", "-y", "-z")
# the natural front of each up axis: the one the shortest rotation taking +y to `up` takes +z to
NATURAL_FRONT = {"y": "z", "-y": "-z", "z": "-y", "-z": "y", "x": "z", "-x": "z"}
TURN = tuple(float(a) for a in range(0, 360, 5))    # the azimuths a whole turn is fitted over
ORTHO_DISTANCE = 4.0                                 # eye distance of orthographic views (outside the unit sphere)


def axis_vector(name: str) -> np.ndarray:
    """The unit vector (3,) of an axis name: 'x', '-z', ..."""
    v = np.zeros(3)
    v["xyz".index(name[-1])] = -1.0 if name.startswith("-") else 1.0
    return v


def axis_label(name: str) -> str:
    """'z' -> '+Z', '-x' -> '-X'."""
    return ("-" if name.startswith("-") else "+") + name[-1].upper()


def model_rotation(up: str, front: str | None = None) -> np.ndarray:
    """The 4x4 rotation taking the model's ``up`` axis to +y and ``front`` to +z.

    ``front`` None or 'auto' is :data:`NATURAL_FRONT` of ``up``.  Raises PresetError
    when they are parallel.
    """
    front = NATURAL_FRONT[up] if front in (None, "auto") else front
    u, f = axis_vector(up), axis_vector(front)
    if abs(float(u @ f)) > 0.5:
        ok = [a for a in AXES if a[-1] != up[-1]]
        raise PresetError(f"camera.front {front!r} is parallel to the up axis {axis_label(up)}",
                          "camera.front / --front", f"give a front axis across the up axis: {', '.join(ok)}")
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = _cross(u, f), u, f
    return m


def perspective(fovy_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / math.tan(math.radians(fovy_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(half_h: float, aspect: float, near: float, far: float) -> np.ndarray:
    m = np.eye(4)
    m[0, 0] = 1.0 / (half_h * aspect)
    m[1, 1] = 1.0 / half_h
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors, the same numbers at a thirtieth of the cost (numpy's
    general version moves axes and checks shapes: ~25 us a call, three per view matrix)."""
    a0, a1, a2 = np.asarray(a, np.float64).tolist()
    b0, b1, b2 = np.asarray(b, np.float64).tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray, side: np.ndarray | None = None) -> np.ndarray:
    """The view matrix of an eye looking at ``target`` with ``up`` drawn upwards; looking
    straight along ``up``, ``side`` (else another axis) is drawn to the right."""
    f = target - eye
    f = f / np.linalg.norm(f)
    s = _cross(f, up)
    if np.linalg.norm(s) < 1e-9:  # looking straight along up
        s = np.asarray(side, np.float64) if side is not None else \
            _cross(f, np.array([0.0, 0.0, -1.0] if abs(f[1]) > 0.5 else [0.0, 1.0, 0.0]))
    s = s / np.linalg.norm(s)
    u = _cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def orbit_direction(azimuth: float, elevation: float) -> np.ndarray:
    """Unit vector (3,) from the origin towards the eye, in the render frame."""
    az, el = math.radians(azimuth), math.radians(elevation)
    return np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])


def orbit_side(azimuth: float) -> np.ndarray:
    """The camera's right axis at ``azimuth``, the same at every elevation below the poles
    (``look_at``'s with +y up): at elevation ±90 the view keeps it, the limit of the views
    just below, so a view from straight above still turns with its azimuth."""
    az = math.radians(azimuth)
    return np.array([math.cos(az), 0.0, -math.sin(az)])


def view_basis(azimuth: float, elevation: float) -> np.ndarray:
    """Rows (3, 3): the camera's right, up and towards-the-eye axes in the render frame."""
    w = orbit_direction(azimuth, elevation)
    r = look_at(w, np.zeros(3), np.array([0.0, 1.0, 0.0]), orbit_side(azimuth))
    return r[:3, :3]


@dataclass
class Camera:
    """An orbit camera.  ``distance``/``half_height``/``shift`` come from :func:`fit_camera`;
    left None, the unit sphere is fitted (the framing of a camera built by hand)."""

    azimuth: float = 0.0
    elevation: float = 20.0
    fov: float = 35.0
    projection: str = "perspective"
    up: str = "y"                 # the model axis drawn upwards (resolved: never 'auto')
    margin: float = 0.1           # fraction of the frame left free around the silhouette
    width: int = 1024
    height: int = 1024
    front: str | None = None      # the model axis facing azimuth 0; None = NATURAL_FRONT[up]
    distance: float | None = None     # eye distance from the model centre (normalised units)
    half_height: float | None = None  # orthographic: half the frame height in normalised units
    shift: tuple[float, float] = (0.0, 0.0)   # lens shift, in NDC units (centres the silhouette)
    fit: str = "view"             # what was fitted: 'view' or 'turn' (or 'sphere' when not fitted)
    notes: dict = field(default_factory=dict, compare=False)   # why: {"up": ..., "azimuth": ...} when chosen

    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def orthographic(self) -> bool:
        return self.projection == "orthographic"

    def model_matrix(self) -> np.ndarray:
        return model_rotation(self.up, self.front)

    def _fit(self) -> tuple[float, float]:
        """(distance, orthographic half-height)."""
        if self.distance is not None:
            return self.distance, (self.half_height or 0.0)
        r = 1.0 / max(1.0 - self.margin, 1e-3)   # the unit sphere, inside the free margin
        if self.orthographic:
            return ORTHO_DISTANCE, r / min(1.0, self.aspect)
        half_v = math.radians(self.fov) / 2.0
        half_h = math.atan(math.tan(half_v) * self.aspect)
        return r / math.sin(min(half_v, half_h)), 0.0

    def eye(self) -> np.ndarray:
        """Camera position in the render (y-up) frame."""
        return self._fit()[0] * orbit_direction(self.azimuth, self.elevation)

    def view_matrix(self) -> np.ndarray:
        return look_at(self.eye(), np.zeros(3), np.array([0.0, 1.0, 0.0]), orbit_side(self.azimuth))

    def clip_range(self) -> tuple[float, float]:
        d, _ = self._fit()
        near = max(d - 1.0 - 0.05 * d, 1e-3 * d)
        return near, d + 1.0 + 0.05 * d

    def projection_matrix(self) -> np.ndarray:
        near, far = self.clip_range()
        sx, sy = self.shift
        if self.orthographic:
            m = orthographic(self._fit()[1], self.aspect, near, far)
            m[0, 3], m[1, 3] = sx, sy
            return m
        m = perspective(self.fov, self.aspect, near, far)
        m[0, 2], m[1, 2] = -sx, -sy     # NDC = f * x / depth + shift
        return m

    def eye_in_model(self) -> np.ndarray:
        """Camera position in the normalised model's own frame (for per-view geometry)."""
        inv = np.linalg.inv(self.model_matrix())
        return (inv @ np.append(self.eye(), 1.0))[:3]

    def view_dir_in_model(self) -> np.ndarray:
        """Unit direction the camera looks along, in the model's frame."""
        inv = np.linalg.inv(self.model_matrix())
        return inv[:3, :3] @ -orbit_direction(self.azimuth, self.elevation)

    def as_dict(self) -> dict:
        d, hh = self._fit()
        out = {"azimuth": self.azimuth, "elevation": self.elevation, "fov": self.fov,
               "projection": self.projection, "up": self.up, "front": self.front or NATURAL_FRONT[self.up],
               "margin": self.margin, "size": [self.width, self.height], "distance": round(d, 6),
               "shift": [round(s, 6) for s in self.shift], "fit": self.fit if self.distance is not None else "sphere"}
        if self.orthographic:
            out["half_height"] = round(hh, 6)
        return out


def normalisation(center, scale: float) -> np.ndarray:
    """The 4x4 matrix taking a mesh file's coordinates to npr's normalised model frame:
    ``(p - center) / scale`` (:class:`nprcli.mesh.MeshData` ``center`` and ``scale``)."""
    m = np.eye(4)
    m[:3, :3] /= float(scale)
    m[:3, 3] = -np.asarray(center, np.float64).reshape(3) / float(scale)
    return m


#: OpenGL camera (x right, y up, z backward) -> OpenCV camera (x right, y down, z forward)
GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def camera_matrices(cam: Camera, center=(0.0, 0.0, 0.0), scale: float = 1.0) -> dict:
    """The camera as matrices over the mesh file's own coordinates (before npr's
    normalisation and up-axis rotation), in the file's units, for datasets:

    - ``world_to_camera`` (4x4, OpenCV: x right, y down, z forward; rigid, so camera
      z is depth in the file's units) and ``K`` (3x3 intrinsics in output pixels,
      origin at the top-left corner of the top-left pixel, whose centre is (0.5, 0.5)):
      a point ``p`` lands at ``(u, v) = (K @ (x/z, y/z, 1))[:2]`` for a perspective
      camera, ``(K @ (x, y, 1))[:2]`` for an orthographic one, with
      ``(x, y, z) = (world_to_camera @ (p, 1))[:3]``; row ``floor(v)``, column
      ``floor(u)`` of the image;
    - ``gl_world_to_camera`` (4x4, OpenGL: y up, z backward) and ``projection`` (4x4
      clip matrix: NDC x, y in -1..1 with +y the image's top; near and far in the
      file's units) for renderers that take those.
    """
    s = float(scale)
    norm = normalisation(center, s)
    gl = cam.view_matrix() @ cam.model_matrix() @ norm
    gl[:3, :] *= s                                    # camera space in the file's units: rigid
    proj = cam.projection_matrix() @ np.diag([1.0 / s, 1.0 / s, 1.0 / s, 1.0])
    if not cam.orthographic:
        proj = proj * s                               # the same clip point; w = -z again
    w, h = cam.width, cam.height
    sx, sy = cam.shift
    if cam.orthographic:
        f = h / (2.0 * s * cam._fit()[1])
    else:
        f = h / 2.0 / math.tan(math.radians(cam.fov) / 2.0)
    k = np.array([[f, 0.0, (1.0 + sx) * w / 2.0], [0.0, f, (1.0 - sy) * h / 2.0], [0.0, 0.0, 1.0]])
    cv = GL_TO_CV @ gl
    eye = -cv[:3, :3].T @ cv[:3, 3]
    return {"model": "orthographic" if cam.orthographic else "pinhole", "image_size": [int(w), int(h)],
            "world_to_camera": cv.tolist(), "K": k.tolist(), "gl_world_to_camera": gl.tolist(),
            "projection": proj.tolist(), "position": eye.tolist(), "units": "file"}


def project_points(matrices: dict, points: np.ndarray) -> np.ndarray:
    """(N, 3) pixel coordinates (u, v) and camera-space depth z of ``points`` (N, 3, in the
    file's coordinates) under :func:`camera_matrices`' ``world_to_camera`` and ``K``."""
    p = np.asarray(points, np.float64).reshape(-1, 3)
    w2c, k = np.asarray(matrices["world_to_camera"]), np.asarray(matrices["K"])
    c = p @ w2c[:3, :3].T + w2c[:3, 3]
    z = c[:, 2]
    xy = c[:, :2] if matrices["model"] == "orthographic" else c[:, :2] / z[:, None]
    uv = xy @ k[:2, :2].T + k[:2, 2]
    return np.column_stack([uv, z])


def _projected(cam: Camera, pts: np.ndarray, azimuths) -> np.ndarray:
    """(3, V, N): right, up and towards-the-eye coordinates of ``pts`` (N, 3; render frame)
    in each of the V views at ``azimuths``."""
    bases = np.stack([view_basis(az, cam.elevation) for az in azimuths])     # (V, 3, 3)
    return np.einsum("vij,nj->ivn", bases, pts)


def _extents(cam: Camera, suw: np.ndarray, d: float) -> tuple[float, float, float, float]:
    """NDC box (xmin, xmax, ymin, ymax) of the projected points at eye distance ``d``
    (perspective), or at half-height 1 (orthographic)."""
    s, u, w = suw
    if cam.orthographic:
        x, y = s / cam.aspect, u
    else:
        f = 1.0 / math.tan(math.radians(cam.fov) / 2.0)
        inv = 1.0 / np.maximum(d - w, 1e-9)
        x, y = f / cam.aspect * s * inv, f * u * inv
    return float(x.min()), float(x.max()), float(y.min()), float(y.max())


def _outermost_candidates(suw: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """The (view, point) columns of ``suw`` (3, ...) that can be outermost in x or y at
    some eye distance in [lo, hi] (perspective, d > w): each projection s / (d - w) moves
    monotonically with d, so one whose range over the interval lies inside another's
    value at both ends can never be the extreme.  Exact; a turn fit over 72 views of a
    mesh's vertices keeps a few hundred of hundreds of thousands."""
    flat = suw.reshape(3, -1)
    w = flat[2]
    keep = np.zeros(flat.shape[1], bool)
    for c in flat[:2]:
        a = c / np.maximum(lo - w, 1e-9)
        b = c / np.maximum(hi - w, 1e-9)
        top, bot = np.maximum(a, b), np.minimum(a, b)
        keep |= top >= bot.max()
        keep |= bot <= top.min()
    return flat[:, keep]


def _smallest_fitting(g, lo: float, g_lo: float, hi: float, g_hi: float, narrowed=None) -> float:
    """The smallest d in [lo, hi] with g(d) <= 0, for g decreasing, g(lo) > 0 >= g(hi), to
    ~1e-12 of d: regula falsi with the Illinois step (the projection's width is smooth
    between the points that change which vertex is outermost: fewer evaluations than
    bisection's 40).  ``narrowed(lo, hi)`` is called each time the bracket has shrunk
    100-fold (the caller may drop what cannot matter inside it).  Returns a d where
    g(d) <= 0."""
    if g_lo <= 0.0:
        return lo
    side = 0
    width = hi - lo
    for _ in range(100):
        if hi - lo <= 1e-12 * hi:
            break
        if narrowed is not None and hi - lo < 0.01 * width:
            width = hi - lo
            narrowed(lo, hi)
        t = g_lo / (g_lo - g_hi)
        mid = lo + (hi - lo) * min(max(t, 1e-3), 1.0 - 1e-3)
        g_mid = g(mid)
        if g_mid > 0.0:
            lo, g_lo = mid, g_mid
            if side == -1:
                g_hi *= 0.5
            side = -1
        else:
            hi, g_hi = mid, g_mid
            if side == 1:
                g_lo *= 0.5
            side = 1
            if g_mid == 0.0:
                break
    return hi


def fit_camera(cam: Camera, points: np.ndarray, azimuths=None) -> Camera:
    """``cam`` with distance, half-height and lens shift fitted to ``points`` (N, 3).

    ``points`` are in the normalised model frame (inside the unit sphere), typically the
    convex hull's vertices.  ``azimuths`` None fits the camera's own view; a sequence
    (e.g. :data:`TURN`) fits the union of the views at those azimuths, the same framing
    for each (``fit = 'turn'``).  The silhouette's box spans ``1 - margin`` of the frame
    along its tighter axis.
    """
    pts = np.asarray(points, dtype=np.float64) @ cam.model_matrix()[:3, :3].T
    suw = _projected(cam, pts, [cam.azimuth] if azimuths is None else list(azimuths))
    fill = max(1.0 - cam.margin, 1e-3)
    if cam.orthographic:
        x0, x1, y0, y1 = _extents(cam, suw, 1.0)
        hh = max((x1 - x0) / 2.0, (y1 - y0) / 2.0, 1e-6) / fill
        shift = (-(x0 + x1) / 2.0 / hh, -(y0 + y1) / 2.0 / hh)
        d = ORTHO_DISTANCE
    else:
        nearest = float(suw[2].max())

        def excess(d: float) -> float:
            """> 0 where the projection is wider than the free frame at distance d, <= 0
            where it fits; decreasing in d, and nearly linear (the width goes as about
            1 / (d - depth), so one minus its inverse is close to a line)."""
            x0, x1, y0, y1 = _extents(cam, suw, d)
            return 1.0 - 2.0 * fill / max(x1 - x0, y1 - y0, 1e-300)

        def narrowed(lo: float, hi: float) -> None:
            nonlocal suw
            suw = _outermost_candidates(suw, lo, hi)        # exact within [lo, hi]

        # the unit sphere (which holds the points) spans `fill` of the frame at the
        # distance Camera._fit gives it: every point fits there
        sphere = replace(cam, distance=None)._fit()[0]
        lo, hi = nearest + 1e-3, max(sphere, nearest + 2e-3)
        g_hi = excess(hi)
        while g_hi > 0.0:
            lo, hi = hi, hi * 2.0
            g_hi = excess(hi)
        d, hh = _smallest_fitting(excess, lo, excess(lo), hi, g_hi, narrowed), None
        x0, x1, y0, y1 = _extents(cam, suw, d)
        shift = (-(x0 + x1) / 2.0, -(y0 + y1) / 2.0)
    return replace(cam, distance=float(d), half_height=None if hh is None else float(hh),
                   shift=(float(shift[0]), float(shift[1])), fit="view" if azimuths is None else "turn")


class ViewAxes(NamedTuple):
    """The model's up and front axes a view uses, and why up is what it is ('set', or
    'auto: ...' with the evidence)."""

    up: str
    front: str | None
    why: str


def resolve_axes(up: str, front: str, auto=None) -> ViewAxes:
    """(up, front, why) for camera.up / camera.front values; 'auto' up is ``auto()``'s
    (axis, why) (a mesh's :meth:`~nprcli.mesh.MeshData.up_auto`; None: +Y).  Raises
    PresetError when they are parallel."""
    why = "set"
    if up == "auto":
        up, why = auto() if auto is not None else ("y", "+Y up by default")
        why = "auto: " + why
    front = None if front == "auto" else front
    model_rotation(up, front)
    return ViewAxes(up, front, why)


def framed(cam: Camera, mesh, over=None) -> Camera:
    """``cam`` fitted to ``mesh`` (a MeshData): :func:`fit_camera` over its convex hull,
    cached on the mesh.  ``over``: None (this view), 'turn' (:data:`TURN`) or azimuths."""
    views = None if over is None else TURN if over == "turn" else tuple(float(a) for a in over)
    cache = mesh._cache.setdefault("views", {})
    key = ("fit", cam.azimuth if views is None else None, cam.elevation, cam.fov, cam.projection, cam.up,
           cam.front, cam.margin, cam.aspect, views)
    if key not in cache:
        cache[key] = fit_camera(cam, mesh.hull_points() if views else mesh.view_points(), views)
    f = cache[key]
    return replace(cam, distance=f.distance, half_height=f.half_height, shift=f.shift, fit=f.fit)


def turntable_azimuths(frames: int, start: float = 0.0) -> list[float]:
    """Frame k is at ``start + k * 360 / frames``."""
    return [start + k * 360.0 / frames for k in range(frames)]
