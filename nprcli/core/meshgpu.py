"""A mesh's buffers and textures on the GPU (:class:`MeshGPU`), made and kept by
:meth:`nprcli.core.engine.Engine.mesh`."""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..mesh import constant_row

if TYPE_CHECKING:
    from .engine import Engine


def _interleaved_buffer(ctx, columns: list[np.ndarray], rows: int = 1 << 16):
    """A float32 vertex buffer of ``columns`` (each (N, k)) interleaved row by row,
    written ``rows`` vertices at a time: the interleaved copy of a large mesh (36 MB at a
    million faces) never exists whole on the host beside the driver's own."""
    n = len(columns[0])
    width = sum(c.shape[1] for c in columns)
    vbo = ctx.buffer(reserve=max(1, n * width * 4))
    for s in range(0, n, rows):
        vbo.write(np.hstack([c[s:s + rows] for c in columns]).astype("f4", copy=False), offset=s * width * 4)
    return vbo


class MeshGPU:
    """A mesh's vertex/index buffers and material textures on the GPU.

    Vertex attributes: position (3f), normal (3f), uv (2f), colour (4f), ids (3f: object,
    material, own-UV flag); faces sorted by material, drawn as ``groups`` ranges.  The
    attributes that vary go interleaved into one buffer; those the mesh holds as one row
    (:func:`nprcli.mesh.constant_rows`: no UVs, one colour, one object) into a one-row buffer read
    per instance, so every vertex of a draw reads that row.
    """

    FORMATS = ("3f", "3f", "2f", "4f", "3f")
    ATTRS = ("in_position", "in_normal", "in_uv", "in_color", "in_ids")

    def __init__(self, engine: "Engine", mesh) -> None:
        ctx = engine.ctx
        columns = [mesh.r_positions, mesh.r_normals, mesh.r_uvs, mesh.r_colors, mesh.r_ids]
        rows = [constant_row(c) for c in columns]
        vary = [i for i, r in enumerate(rows) if r is None]
        same = [i for i, r in enumerate(rows) if r is not None]
        self.vbo = _interleaved_buffer(ctx, [columns[i] for i in vary])
        self.content = [(self.vbo, " ".join(self.FORMATS[i] for i in vary), *(self.ATTRS[i] for i in vary))]
        self.cbo = None
        if same:
            row = np.hstack([rows[i] for i in same]).astype("f4")
            self.cbo = ctx.buffer(row.tobytes())
            self.content.append((self.cbo, " ".join(self.FORMATS[i] for i in same) + "/i",
                                 *(self.ATTRS[i] for i in same)))
        self.ibo = ctx.buffer(np.ascontiguousarray(mesh.r_indices, dtype="u4"))
        self.groups = mesh.material_groups()
        self.has_uv = mesh.has_uv
        self.textures = {}
        for i, mat in enumerate(mesh.materials):
            if mat.texture is not None:
                from PIL import Image

                img = mat.texture.transpose(Image.Transpose.FLIP_TOP_BOTTOM)  # GL's v runs upwards
                tex = ctx.texture(img.size, 4, img.tobytes())
                tex.build_mipmaps()  # photographic textures: standard mipmaps are right here
                tex.repeat_x = tex.repeat_y = True
                tex.anisotropy = 8.0
                self.textures[i] = tex
        self.vaos: dict[int, Any] = {}
        self.extras: dict[Any, Any] = {}
        self.mesh_ref = weakref.ref(mesh)
        self.n_faces = mesh.n_faces

    def extra(self, key, make: Callable[[], Any]) -> Any:
        """A GPU object derived from this mesh for a pass kind (a point buffer, an extra
        vertex stream): ``make()`` once per ``key``, released with the mesh buffers (its
        ``release()``)."""
        obj = self.extras.get(key)
        if obj is None:
            obj = self.extras[key] = make()
        return obj

    def vao(self, ctx, program):
        key = program.glo
        vao = self.vaos.get(key)
        if vao is None:
            vao = ctx.vertex_array(program, self.content, self.ibo, skip_errors=True)
            self.vaos[key] = vao
        return vao

    def release(self) -> None:
        for obj in self.extras.values():
            obj.release()
        for v in self.vaos.values():
            v.release()
        for t in self.textures.values():
            t.release()
        self.vbo.release()
        if self.cbo is not None:
            self.cbo.release()
        self.ibo.release()
