"""Meshes: files -> GPU-ready arrays.  Knows nothing of OpenGL.

The package by concern: ``data`` (``MeshData``, ``Material``, the up conventions),
``load`` (a file read through the plain readers or trimesh, and the disk cache), ``scene``
(a trimesh scene walked into the build's inputs), ``build`` (normalise, weld, split
normals, render vertices), ``files`` (the files a mesh file names), ``textures``
(``render.texture``, textures past the GL limit) and ``cache`` (the process's loaded
meshes).  The names of the first four are this package's.
"""

from .build import build_mesh_data
from .data import (
    DEFAULT_COLOR,
    HULL_FROM,
    MESH_FORMATS,
    STRICT_UP,
    UP_CONVENTIONS,
    Material,
    MeshData,
    constant_row,
    constant_rows,
    hull_points_of,
    topology_normals,
)
from .load import load_mesh, trimesh_scene
from .scene import from_scene, from_trimesh

__all__ = ["DEFAULT_COLOR", "HULL_FROM", "MESH_FORMATS", "STRICT_UP", "UP_CONVENTIONS", "Material", "MeshData",
           "build_mesh_data", "constant_row", "constant_rows", "from_scene", "from_trimesh", "hull_points_of",
           "load_mesh", "topology_normals", "trimesh_scene"]
