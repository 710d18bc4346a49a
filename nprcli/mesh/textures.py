"""A mesh's textures as a render uses them: ``render.texture`` applied to every material
(``with_texture``) and textures larger than the GL allows downscaled (``fit_textures``);
each a copy of the mesh that shares its geometry and derived data.
"""

from __future__ import annotations

import numpy as np

from .data import MeshData


def with_texture(mesh: MeshData, texture: str) -> MeshData:
    """``mesh`` with ``texture`` as the base colour of every material (base colour white).

    A copy: the cached mesh (and its GPU buffers) stay as they were.
    """
    if not texture:
        return mesh
    if getattr(mesh, "_texture_path", None) == texture:
        return mesh
    import copy
    import io
    import warnings

    from PIL import Image, UnidentifiedImageError

    from ..errors import PresetError
    from ..fileio import read_input
    from .data import Material, constant_row, constant_rows
    from .files import NAMED_LIMIT, pillow_refusal

    where = "render.texture / --texture"
    # bounded, a regular file (a named pipe or a device is named, never waited on or read whole)
    data = read_input(texture, "texture file", limit=NAMED_LIMIT, error=PresetError, where=where)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)   # large, not too large: used
            with Image.open(io.BytesIO(data)) as im:
                img = im.convert("RGBA")
    except Image.DecompressionBombError as exc:
        raise PresetError(f"texture {texture} {pillow_refusal(exc)}", "render.texture / --texture",
                          "downscale it: Pillow opens no image this large") from None
    except (UnidentifiedImageError, OSError) as exc:
        raise PresetError(f"cannot read texture {texture} ({exc})", "render.texture / --texture",
                          "give a PNG or JPEG image") from None
    if not mesh.has_uv:
        raise PresetError(f"mesh {mesh.name!r} has no UVs, so a texture cannot be applied", "--texture",
                          "use a mesh with texture coordinates")
    out = copy.copy(mesh)
    out.materials = [Material(m.name, (1.0, 1.0, 1.0, 1.0), img) for m in mesh.materials]
    # the per-vertex colours hold vertex colour x material colour: take the material out
    base = np.array([m.base_color for m in mesh.materials], np.float32)
    colors, ids = constant_row(mesh.r_colors), constant_row(mesh.r_ids)
    if colors is not None and ids is not None:      # one row stays one row
        out.r_colors = constant_rows(colors[0] / np.maximum(base[int(ids[0, 1]) - 1], 1e-6),
                                     len(mesh.r_colors))
    else:
        out.r_colors = mesh.r_colors / np.maximum(base[mesh.r_ids[:, 1].astype(int) - 1], 1e-6)
    out._cache = mesh._cache      # the same geometry: derived data is shared
    out._texture_path = texture
    return out


def fit_textures(mesh: MeshData, limit: int, texture: str = "") -> tuple[MeshData, list[str]]:
    """``mesh`` with every material texture larger than ``limit`` pixels a side downscaled
    to fit (a copy; the geometry is shared), and one warning line per texture."""
    from PIL import Image

    from .data import Material

    big = [i for i, m in enumerate(mesh.materials) if limit and m.texture is not None and max(m.texture.size) > limit]
    if not big:
        return mesh, []
    import copy

    out = copy.copy(mesh)
    out.materials = list(mesh.materials)
    out._cache = mesh._cache
    lines = []
    for i in big:
        m = mesh.materials[i]
        w, h = m.texture.size
        f = limit / max(w, h)
        size = (max(1, round(w * f)), max(1, round(h * f)))
        out.materials[i] = Material(m.name, m.base_color, m.texture.resize(size, Image.Resampling.LANCZOS))
        src = texture or f"material {m.name!r} of {mesh.source or mesh.name}"
        lines.append(f"texture {src} is {w}x{h}, larger than this OpenGL allows ({limit}); "
                     f"downscaled to {size[0]}x{size[1]}")
    return out, lines
