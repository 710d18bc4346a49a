"""The process's cache of loaded meshes: one ``MeshData`` per (file, its state, crease
settings), in front of the disk cache (``nprcli.meshcache``), so a long-lived process
(the Python API, a batch worker) loads a mesh once.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..fileio import file_states
from .data import MeshData
from .load import load_mesh
from .scene import from_trimesh

_MESH_CACHE: dict[tuple, MeshData] = {}


def get_mesh(mesh, crease_angle: float = 40.0, crease_length: float = 0.08) -> MeshData:
    """A MeshData from a path, a trimesh object, MeshData, or None (the sample); normals
    split at creases (``crease_angle``, ``crease_length``: see render settings)."""
    creases = dict(crease_angle=crease_angle, crease_length=crease_length)
    if isinstance(mesh, MeshData):
        return mesh
    if mesh is None:
        key = ("<sample>", crease_angle, crease_length)
        if key not in _MESH_CACHE:
            _MESH_CACHE[key] = _sample(crease_angle, crease_length)
        return _MESH_CACHE[key]
    if isinstance(mesh, (str, os.PathLike)):
        p = Path(mesh)
        try:
            st = p.stat()
            key = (str(p.resolve()), st.st_mtime_ns, st.st_size, crease_angle, crease_length, _dependency_state(p))
        except OSError:
            key = None
        if key is not None and key in _MESH_CACHE:
            return _MESH_CACHE[key]
        md = load_mesh(p, **creases)
        if key is not None:
            if len(_MESH_CACHE) > 8:
                _MESH_CACHE.clear()
            _MESH_CACHE[key] = md
        return md
    return from_trimesh(mesh, **creases)


def _sample(crease_angle: float, crease_length: float) -> MeshData:
    """The built-in sample, from the disk cache where it is there (its build -- weld,
    creases, the up evidence -- is most of a first render's own work), else built and
    stored as a mesh file's would be."""
    from .. import meshcache
    from ..sample import SAMPLE_NAME, sample_mesh
    from .load import _from_cache, _to_cache

    blob = meshcache.sample_key(crease_angle, crease_length) if meshcache.folder() else None
    md = _from_cache(meshcache.load(blob), blob) if blob else None
    if md is None:
        md = sample_mesh(crease_angle=crease_angle, crease_length=crease_length)
        if blob:
            _to_cache(blob, md)
    md.name, md.source, md.sha256 = SAMPLE_NAME, None, None
    return md


def _dependency_state(path: Path) -> tuple:
    """(path, size, mtime) of the files a mesh file names (MTL, images, buffers): a cached
    mesh is reused only while they are unchanged."""
    from .files import mesh_files

    return file_states(f for f, _ in mesh_files(path))


def forget() -> None:
    """Drop every cached mesh (the next ``get_mesh`` loads afresh)."""
    _MESH_CACHE.clear()
