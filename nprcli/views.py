"""Choosing the side a single view shows (``camera.azimuth = "auto"``).

Candidate azimuths around the up axis are scored on the CPU, with a small
orthographic z-buffer of face ids (numpy; the mesh clustered to the raster's cell
size first, so the cost does not grow with a scan's triangle count).  Among the sides
whose silhouette is near the largest, the one a person would choose wins: silhouette
area x surface seen x a preference for a three-quarter view of the model's front
(its shape's, or the convention's).  Surface seen (area, not hidden) tells a part's
detailed face from its flat back, whose silhouettes are alike.  See
docs/architecture.md.
"""

from __future__ import annotations

import numpy as np

from .camera import NATURAL_FRONT, axis_label, axis_vector, model_rotation, view_basis

CANDIDATES = tuple(float(a) for a in range(0, 360, 10))
RESOLUTION = 64           # raster cells across the unit sphere's diameter (areas to ~1 %)
NEAR = 0.25               # sides whose silhouette is within 25 % of the largest are candidates
#: (degrees from the front, preference): a three-quarter view first
PREFERENCE = ((0.0, 35.0, 60.0, 90.0, 135.0, 180.0), (0.93, 1.0, 0.97, 0.88, 0.8, 0.75))


def _expand(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(owner, k): for each of ``counts.sum()`` items, its group and its index within it."""
    owner = np.repeat(np.arange(len(counts)), counts)
    k = np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, k


def face_buffer(xy: np.ndarray, depth: np.ndarray, faces: np.ndarray, res: int) -> np.ndarray:
    """Nearest face per pixel of a ``res`` x ``res`` raster: (res*res,) int64, -1 = empty.

    ``xy`` (V, 2) vertex positions in pixel units (pixel i covers [i, i+1)), ``depth``
    (V,) smaller = nearer, ``faces`` (F, 3).  A pixel belongs to a triangle that
    contains its centre; depth is interpolated linearly in the image (orthographic).
    Scanline order: each triangle's rows, then each row's span, so a sliver costs its
    rows, not its bounding box.
    """
    tx, ty, tz = xy[faces, 0], xy[faces, 1], depth[faces]          # (F, 3) each
    t0, t1, t2 = ty.T
    y0 = np.clip(np.ceil(np.minimum(np.minimum(t0, t1), t2) - 0.5), 0, res).astype(np.int64)
    y1 = np.clip(np.floor(np.maximum(np.maximum(t0, t1), t2) - 0.5), -1, res - 1).astype(np.int64)
    ex, ey = tx - tx[:, [2]], ty - ty[:, [2]]                     # corners relative to corner 2
    den = ex[:, 0] * ey[:, 1] - ex[:, 1] * ey[:, 0]
    live = np.flatnonzero((y1 >= y0) & (np.abs(den) > 1e-12))
    ex, ey, tz, den, x2, y2 = ex[live], ey[live], tz[live], den[live], tx[live, 2], ty[live, 2]
    # barycentrics l0, l1 (and l2 = 1 - l0 - l1) and depth are planes a x + b y + c
    a0, b0 = ey[:, 1] / den, -ex[:, 1] / den
    a1, b1 = -ey[:, 0] / den, ex[:, 0] / den
    c0, c1 = -(a0 * x2 + b0 * y2), -(a1 * x2 + b1 * y2)
    dz0, dz1 = tz[:, 0] - tz[:, 2], tz[:, 1] - tz[:, 2]
    az, bz, cz = a0 * dz0 + a1 * dz1, b0 * dz0 + b1 * dz1, c0 * dz0 + c1 * dz1 + tz[:, 2]
    # rows: the x-span where all three barycentrics are >= 0 at the row's centre height
    tri, k = _expand((y1 - y0 + 1)[live])
    cy = (y0[live][tri] + k) + 0.5
    lo = np.full(len(tri), -np.inf)
    hi = np.full(len(tri), np.inf)
    for a, c in ((a0[tri], b0[tri] * cy + c0[tri]), (a1[tri], b1[tri] * cy + c1[tri]),
                 (-(a0 + a1)[tri], 1.0 - (b0 + b1)[tri] * cy - (c0 + c1)[tri])):
        with np.errstate(divide="ignore", invalid="ignore"):
            root = -c / a
        lo = np.where(a > 0, np.maximum(lo, root), lo)
        hi = np.where(a < 0, np.minimum(hi, root), hi)
        empty = (a == 0) & (c < 0)
        hi[empty] = -np.inf
    px0 = np.clip(np.ceil(lo - 0.5 - 1e-9), 0, res).astype(np.int64)
    px1 = np.clip(np.floor(hi - 0.5 + 1e-9), -1, res - 1).astype(np.int64)
    n = np.maximum(px1 - px0 + 1, 0)
    row, dx = _expand(n)
    px = px0[row] + dx
    t = tri[row]
    z = az[t] * (px + 0.5) + bz[t] * cy[row] + cz[t]
    pix = (cy[row] - 0.5).astype(np.int64) * res + px
    zbuf = np.full(res * res, np.inf)
    np.minimum.at(zbuf, pix, z)
    win = z <= zbuf[pix]
    ids = np.full(res * res, -1, np.int64)
    ids[pix[win]] = live[t[win]]
    return ids


def side_scores(vertices: np.ndarray, faces: np.ndarray, face_normals: np.ndarray | None, up: str,
                front: str | None, elevation: float, azimuths=CANDIDATES,
                res: int = RESOLUTION, vertex_of: np.ndarray | None = None) -> np.ndarray:
    """(A, 2): silhouette area and visible surface area (normalised units squared) per azimuth.

    ``vertices`` (V, 3) in the normalised model frame (inside the unit sphere), ``faces``
    (F, 3), ``face_normals`` (F, 3), or None to compute them for the faces the clustering
    keeps (a few percent of a scan's); the views are orthographic at ``elevation``.
    ``vertex_of``: the faces index these entries, each a vertex (a MeshData's render faces
    and ``r_vertex``: its topology faces are never gathered whole).
    """
    from .geometry.normals import unit_face_normals
    from .geometry.weld import weld

    rot = model_rotation(up, front)[:3, :3]
    # cluster to the cell size: the silhouette is unchanged at this resolution
    v, inv = weld(np.asarray(vertices, np.float64) @ rot.T, 2.0 / res)
    inv = inv.astype(np.int32 if len(v) < 2**31 else np.int64)
    if vertex_of is not None:
        inv = inv[vertex_of]
    f = inv[np.asarray(faces)]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    if face_normals is None:
        kept = np.asarray(faces)[keep]
        if vertex_of is not None:
            kept = vertex_of[kept]
        normals = unit_face_normals(np.asarray(vertices, np.float64), kept)[0]
    else:
        normals = np.asarray(face_normals, np.float64)[keep]
    faces, normals = f[keep], normals @ rot.T
    cell = (2.0 / res) ** 2
    out = []
    for az in azimuths:
        s, u, w = view_basis(az, elevation)
        xy = np.column_stack([(v @ s + 1.0) * res / 2.0, (v @ u + 1.0) * res / 2.0])
        ids = face_buffer(xy, -(v @ w), faces, res)
        seen = ids[ids >= 0]
        cos = np.abs(normals[seen] @ w)
        out.append((len(seen) * cell, float(np.sum(1.0 / np.maximum(cos, 0.2))) * cell))
    return np.array(out)


def auto_azimuth(mesh, up: str, front: str | None, elevation: float) -> tuple[float, dict]:
    """:func:`best_azimuth` of a MeshData, cached on it (a gallery restyles, the side stays)
    and in the resource cache folder (the next process that renders this geometry from
    this elevation does not choose again).  The front it prefers is ``front`` where one is
    given, else the one the shape shows (:func:`nprcli.geometry.upright.evidence`), else
    the axis's natural front."""
    cache = mesh._cache.setdefault("views", {})
    key = ("azimuth", up, front, float(elevation))
    if key not in cache:
        cache[key] = _stored_side(mesh, up, front, float(elevation))
    return cache[key]


def _stored_side(mesh, up: str, front: str | None, elevation: float) -> tuple[float, dict]:
    import json

    from .resources.cache import cached_arrays, layout

    def build() -> dict:
        toward, why = front_azimuth(mesh, up, front)
        # the normals of the faces the clustering keeps only, not the topology's, and
        # the render faces through r_vertex: no (F,3) topology faces made for this
        az, info = best_azimuth(mesh.vertices, mesh.r_indices, None, up, front, elevation,
                                vertex_of=mesh.r_vertex, front_azimuth=toward)
        text = json.dumps({"azimuth": az, "info": {**info, "front": why}})
        return {"choice": np.frombuffer(text.encode("utf-8"), np.uint8)}

    params = {"geometry": _geometry_digest(mesh), "up": up, "front": front, "elevation": elevation,
              "code": _code_digest()}
    stored = cached_arrays("view-side", params, build, memory=False, check=layout({"choice": ("u", (None,))}))
    try:
        choice = json.loads(bytes(stored["choice"]).decode("utf-8"))
        return float(choice["azimuth"]), dict(choice["info"])
    except (ValueError, KeyError, TypeError):       # not what build() writes: choose again
        data = build()
        choice = json.loads(bytes(data["choice"]).decode("utf-8"))
        return float(choice["azimuth"]), dict(choice["info"])


def _geometry_digest(mesh) -> str:
    """sha256 of what the side choice reads: the normalised vertices, the render faces and
    their vertex map, and the up evidence's front cues (a few ms on a scan)."""
    import hashlib

    h = hashlib.sha256()
    for a in (mesh.vertices, mesh.r_indices, mesh.r_vertex):
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(memoryview(a).cast("B"))
    h.update(repr(sorted(mesh.up_evidence()["front"].items())).encode())
    return h.hexdigest()


def _code_digest() -> str:
    """sha256 of the code that chooses (this module, the camera's conventions, the up
    evidence): a changed rule is a new entry, never a stale choice."""
    from .digests import source_digest

    return source_digest(("views.py", "camera.py", "geometry/upright.py"))


def front_azimuth(mesh, up: str, front: str | None) -> tuple[float, str]:
    """(azimuth, why): where the model faces, in the orbit's azimuths (0 = ``front``)."""
    if front is not None:
        return 0.0, f"{axis_label(front)}, as set"
    cue = mesh.up_evidence()["front"].get(up)
    natural = NATURAL_FRONT[up]
    if not cue or cue[0] == natural:
        by = f"by its {cue[1]}" if cue else "the usual front with this up axis"
        return 0.0, f"{axis_label(natural)}, {by}"
    d = model_rotation(up, None)[:3, :3] @ axis_vector(cue[0])
    return float(np.degrees(np.arctan2(d[0], d[2])) % 360.0), f"{axis_label(cue[0])}, by its {cue[1]}"


def preference(delta: np.ndarray) -> np.ndarray:
    """How much a person prefers a view ``delta`` degrees around from the model's front:
    most a three-quarter view (Blanz et al. 1999), less straight on, the side, the back."""
    d = np.abs((np.asarray(delta, np.float64) + 180.0) % 360.0 - 180.0)
    return np.interp(d, PREFERENCE[0], PREFERENCE[1])


def best_azimuth(vertices, faces, face_normals, up: str, front: str | None, elevation: float,
                 azimuths=CANDIDATES, vertex_of: np.ndarray | None = None,
                 front_azimuth: float = 0.0) -> tuple[float, dict]:
    """The azimuth a person would choose, and the scores behind the choice (``vertex_of``:
    see :func:`side_scores`).

    Among the sides whose silhouette is within :data:`NEAR` of the largest, the one with
    the most of silhouette x visible surface x :func:`preference` around
    ``front_azimuth`` (after Secord et al. 2011: projected area, surface seen and a
    canonical three-quarter view from slightly above): a figure is shown from its front,
    a part from its detailed face rather than its flat back."""
    scores = side_scores(vertices, faces, face_normals, up, front, elevation, azimuths, vertex_of=vertex_of)
    area, surface = scores[:, 0], scores[:, 1]
    az = np.asarray(azimuths, np.float64)
    near = area >= (1.0 - NEAR) * area.max()
    value = (area / max(area.max(), 1e-12)) * (surface / max(surface.max(), 1e-12)) * preference(az - front_azimuth)
    k = int(np.argmax(np.where(near, value, -np.inf)))
    return float(azimuths[k]), {"candidates": len(azimuths), "silhouette_area": round(float(area[k]), 5),
                                "largest_silhouette_area": round(float(area.max()), 5),
                                "visible_surface": round(float(surface[k]), 5), "score": round(float(value[k]), 4)}
