"""``MeshData`` (a mesh's topology and render arrays, with its per-mesh cache of derived
data), ``Material`` and the file formats' up conventions.  Knows nothing of OpenGL.

Two views of the same surface are kept:

* the *topology* mesh -- vertices welded by position (UV seams and split normals
  merged away), used for every topological computation (feature edges,
  curvature, contours);
* the *render* mesh -- one vertex per distinct (smoothing group, UV, colour), with
  smooth normals split at creases (sharper than ``crease_angle``, see
  :mod:`nprcli.geometry.creases`) and never shared across objects.

Arrays that do not vary over the mesh are one row (``constant_rows``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..beside import Building, Failed
from ..geometry.creases import MIN_LENGTH
from ..geometry.normals import unit_face_normals

MESH_FORMATS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
# formats whose up axis is a convention: (axis, why) -- the prior of camera.up = "auto",
# which the geometry overrules on clear evidence (MeshData.up_auto).  PLY, OBJ and OFF
# files come both ways in the wild: +Y (the render frame) is their prior.
UP_CONVENTIONS = {
    "stl": ("z", "STL files are +Z up by the 3D-printing and CAD convention"),
    "glb": ("y", "glTF is +Y up by its specification"),
    "gltf": ("y", "glTF is +Y up by its specification"),
}
#: formats whose convention is a specification: the geometry overrules it only where the
#: object cannot rest that way and another axis is a clear, flat base
STRICT_UP = ("glb", "gltf")
DEFAULT_COLOR = (0.80, 0.80, 0.80, 1.0)
#: meshes with more vertices are framed by their convex hull's vertices
HULL_FROM = 20000
#: a single view of a mesh with at most this many vertices is framed by all of them while
#: its hull is still being built (the same fit: a projection's extremes are hull vertices;
#: a few ms where the hull's scipy import costs most of a second)
VIEW_ALL = 400_000


@dataclass
class Material:
    name: str
    base_color: tuple[float, float, float, float] = DEFAULT_COLOR
    texture: object | None = None  # PIL.Image (RGBA), origin top-left as stored in the file


@dataclass
class MeshData:
    name: str
    source: str | None
    sha256: str | None
    # topology (welded)
    vertices: np.ndarray          # (V,3) float64, normalised
    r_vertex: np.ndarray          # (N,) int32: the topology vertex of each render vertex
    # faces (F,3) int64, face_object and face_material (F,) int32 1-based, face_normals (F,3)
    # and vertex_normals (V,3): properties, derived from these arrays when first asked for
    # render arrays (same face order as `faces`)
    r_positions: np.ndarray       # (N,3) float32
    r_normals: np.ndarray         # (N,3) float32
    r_uvs: np.ndarray             # (N,2) float32 (zeros where the mesh has none)
    r_colors: np.ndarray          # (N,4) float32 vertex colour x material colour
    r_ids: np.ndarray             # (N,3) float32 (object id, material id, 1 where the UV is the mesh's own)
    r_indices: np.ndarray         # (F,3) uint32
    materials: list[Material] = field(default_factory=list)
    objects: list[str] = field(default_factory=list)
    has_uv: bool = False
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale: float = 1.0
    crease_angle: float = 40.0
    crease_length: float = MIN_LENGTH
    uv_density: float = 1.0       # model units per UV unit (sqrt of surface area / UV area)
    format: str | None = None     # the file's format ('stl', 'obj', 'glb', ...); None in memory
    warnings: list = field(default_factory=list)   # problems that did not stop loading (textures)
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def n_faces(self) -> int:
        return int(len(self.r_indices))

    @property
    def faces(self) -> np.ndarray:
        """(F,3) int64 faces of the topology mesh: each render face's corners mapped to
        their topology vertices.  Derived when first asked for and kept (line work,
        curvature and the per-mesh analyses use it; a raster frame and the view search do
        not: 27 MB at 1.1 M faces not held for them)."""
        # (indexing, not np.take: no int64 copy of the uint32 indices)
        return self.derived(("faces",), lambda: self.r_vertex[self.r_indices].astype(np.int64))

    @property
    def face_object(self) -> np.ndarray:
        """(F,) int32 1-based object of each face (from its render vertices' ids: a render
        vertex belongs to one object and one material)."""
        return self.derived(("face_object",), lambda: self._face_id(0))

    @property
    def face_material(self) -> np.ndarray:
        """(F,) int32 1-based material of each face; see :attr:`face_object`."""
        return self.derived(("face_material",), lambda: self._face_id(1))

    def _face_id(self, column: int) -> np.ndarray:
        return self.r_ids[:, column][self.r_indices[:, 0]].astype(np.int32)

    def derived(self, key: tuple, build):
        """Data derived from this mesh (feature edges, curvature, ...): ``build()`` once
        per ``key``, kept as long as the mesh.  The one per-mesh cache of npr.  A build
        that raises is not run again for this mesh: every later call raises the same
        error (a batch's frames of a mesh fail at once instead of each repeating the
        analysis)."""
        hit = self._cache.get(key)
        if isinstance(hit, Building):
            try:
                hit = self._cache[key] = hit.value()
            except Exception as exc:
                self._cache[key] = Failed(exc)
                raise
        if hit is None:
            try:
                hit = self._cache[key] = build()
            except Exception as exc:
                self._cache[key] = Failed(exc)
                raise
        if isinstance(hit, Failed):
            raise hit.error
        return hit

    @property
    def face_normals(self) -> np.ndarray:
        """(F,3) float64 unit face normals of the topology mesh.  Computed when first
        asked for: line work, curvature and the view search use them, a raster frame does
        not (40 MB with the vertex normals at 1.1 M faces, not kept or cached unused)."""
        return self._normals()[0]

    @property
    def vertex_normals(self) -> np.ndarray:
        """(V,3) float64 area-weighted smooth normals of the topology mesh (no crease
        split); see :attr:`face_normals`."""
        return self._normals()[1]

    def _normals(self) -> tuple[np.ndarray, np.ndarray]:
        return self.derived(("normals",), lambda: topology_normals(self.vertices, self.faces))

    def one_id(self) -> bool:
        """Whether every face has the same object and the same material id (then no
        G-buffer id edge can exist inside the mesh)."""
        def build():      # every render vertex is some face's: its ids are the faces'
            ids = self.r_ids[:, :2]
            return bool(len(ids) == 0 or (ids == ids[0]).all())
        return self.derived(("one-id",), build)

    def material_groups(self) -> list[tuple[int, int, int]]:
        """(first face, face count, material index) runs, faces sorted by material."""
        return self._cache["groups"]

    def up_convention(self) -> tuple[str, str] | None:
        """(axis, why) when the file format fixes the up axis (:data:`UP_CONVENTIONS`), else None."""
        return UP_CONVENTIONS.get(self.format or "")

    def up_evidence(self) -> dict:
        """{axis: measures} of how the mesh rests with each signed axis up
        (:func:`nprcli.geometry.upright.evidence`; stored with the mesh in the disk cache)."""
        from ..geometry import upright

        return self.derived(("upright",), lambda: upright.evidence(self.vertices, self.r_indices, self.r_vertex))

    def up_auto(self) -> tuple[str, str]:
        """(axis, why) of camera.up = 'auto': the axis the geometry rests on, with the file
        format's convention (else +Y) as the prior it leaves only on clear evidence."""
        from ..geometry import upright

        convention = self.up_convention()
        prior = convention[0] if convention else "y"
        axis, why = upright.choose(self.up_evidence(), prior, strict=self.format in STRICT_UP)
        if axis == prior and convention:
            return axis, f"{convention[1]}; {why}"
        return axis, why

    def hull_points(self) -> np.ndarray:
        """Points whose projection frames the mesh (H, 3), normalised frame: the convex
        hull's vertices, or all vertices for a small or flat mesh (as cheap to project)."""
        return self.derived(("hull",), lambda: hull_points_of(self.vertices))

    def view_points(self) -> np.ndarray:
        """Points that frame one view as :meth:`hull_points` does: the hull once it is
        built, all vertices of a mesh up to :data:`VIEW_ALL` of them while it is still
        being built or not started (a cold single render does not wait for it, nor build
        it)."""
        hull = self._cache.get(("hull",))
        if (hull is None or isinstance(hull, Building)) and len(self.vertices) <= VIEW_ALL:
            return self.vertices
        return self.hull_points()

    def summary(self) -> dict:
        return {
            "name": self.name, "faces": self.n_faces, "vertices": int(len(self.vertices)),
            "render_vertices": int(len(self.r_positions)), "objects": len(self.objects),
            "materials": len(self.materials), "has_uv": self.has_uv, "format": self.format,
        }


def _same_id(value: int, n: int) -> np.ndarray:
    """(n,) int32 of one id, as a read-only view of one value (a part's per-face ids:
    the build takes rows of them, and keeps them views while they stay one value)."""
    return np.broadcast_to(np.int32(value), (n,))


def _is_same_id(ids: np.ndarray) -> bool:
    """Whether ``ids`` is a :func:`_same_id` view."""
    return ids.ndim == 1 and ids.strides == (0,)


def constant_rows(row, n: int) -> np.ndarray:
    """(n, k) float32 rows all equal to ``row``, as a read-only view of one row: a render
    array that does not vary over the mesh (no UVs, one material and no vertex colours,
    one object).  The cache stores the row, and the GPU reads it as one constant."""
    return np.broadcast_to(np.asarray(row, np.float32).reshape(1, -1), (n, np.size(row)))


def constant_row(a: np.ndarray) -> np.ndarray | None:
    """The (1, k) row of a :func:`constant_rows` view, else None."""
    return a[:1] if a.ndim == 2 and len(a) and a.strides[0] == 0 else None


def _rows(ids: np.ndarray, sel: np.ndarray) -> np.ndarray:
    """``ids[sel]``, a view of one value again where ``ids`` is one (:func:`_same_id`)."""
    if _is_same_id(ids):
        return _same_id(int(ids[0]) if len(ids) else 0, len(sel))
    return ids[sel]


def hull_points_of(vertices: np.ndarray) -> np.ndarray:
    """:meth:`MeshData.hull_points` of these vertices."""
    pts = vertices
    if len(pts) > HULL_FROM:
        from scipy.spatial import ConvexHull, QhullError

        try:
            pts = vertices[ConvexHull(vertices).vertices]
        except (QhullError, ValueError):
            pass
    return np.ascontiguousarray(pts, dtype=np.float64)


def topology_normals(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit face normals (F,3), area-weighted unit vertex normals (V,3)) of the faces ``f``
    over ``v``, float64; every face has a nonzero area (the build drops the others)."""
    fn, area2 = unit_face_normals(v, f)
    vnorm = np.stack([np.bincount(f.reshape(-1), weights=np.repeat(fn[:, j] * area2, 3), minlength=len(v))
                      for j in range(3)], axis=1)
    vnorm /= np.maximum(np.linalg.norm(vnorm, axis=1, keepdims=True), 1e-30)
    return fn, vnorm

