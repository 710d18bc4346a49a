"""Render-target tables: the formats a target may have and the G-buffer's targets.

Pure data (no GL), so the registry can validate style files against it.
"""

from __future__ import annotations

#: target format -> (components, moderngl dtype)
TARGET_FORMATS: dict[str, tuple[int, str]] = {
    "rgba8": (4, "f1"), "rgba16f": (4, "f2"), "rgba32f": (4, "f4"),
    "r8": (1, "f1"), "r16f": (1, "f2"), "r32f": (1, "f4"), "rg16f": (2, "f2"), "rg32f": (2, "f4"),
}

#: G-buffer target -> (format, what it holds); the geometry pass writes those a frame reads
GBUFFER: dict[str, tuple[str, str]] = {
    "gbuffer.color": ("rgba8", "shaded colour: albedo x lit intensity; alpha = coverage"),
    "gbuffer.albedo": ("rgba8", "base colour: material x texture x vertex colour"),
    "gbuffer.normal": ("rgba16f", "view-space unit normal, facing the viewer; w = linear depth (0 = background)"),
    "gbuffer.depth": ("r32f", "linear view depth, in bounding-sphere radii (0 = background)"),
    "gbuffer.light": ("rgba16f", "x = N.L, y = lit intensity (ambient + diffuse, 0..1), z = N.V, w = N.H"),
    "gbuffer.ndotv": ("r16f", "N.V of the shaded normal (the z of gbuffer.light, alone)"),
    "gbuffer.ids": ("rg32f", "object id, material id (1-based; 0 = background)"),
    "gbuffer.uv": ("rgba32f", "mesh UV; z = 1 where the mesh has UVs"),
    "gbuffer.position": ("rgba32f", "object-space position (unit-sphere model space); w = coverage"),
    "gbuffer.objnormal": ("rgba16f", "object-space normal, facing the viewer"),
}

#: the geometry pass's depth attachment, readable as a texture (line visibility)
ZBUFFER = "gbuffer.zbuffer"

#: the target the last pass writes and the final resolve reads
OUT = "out"


def uniform_name(target: str) -> str:
    """The sampler uniform a target binds to by default: ``gbuffer.normal`` -> ``gbuffer_normal``."""
    return target.replace(".", "_")


def is_gbuffer(target: str) -> bool:
    return target.startswith("gbuffer.")
