"""Procedural resources (textures) that styles ask for by generator name.

A style's ``[textures.NAME]`` table names a generator and its arguments; an
argument written ``"$name"`` takes the style parameter ``name``, and
``"$section.key"`` any other configuration value (``"$render.seed"``).  A
generator returns a :class:`TextureSpec`; the pipeline uploads it once per
distinct argument set and reuses it for every frame.

Built-in generators are listed in :data:`GENERATORS`; packaged styles add their own
with :func:`register_generator`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np


@dataclass
class TextureSpec:
    """CPU-side texture: explicit mip levels (finest first), float32 in 0..1 or uint8."""

    levels: list[np.ndarray]
    filter: str = "linear"       # nearest | linear | mipmap (trilinear over the given levels)
    wrap: str = "repeat"         # repeat | clamp | repeat-x (repeat along u, clamp along v)
    dtype: str = "u8"            # u8 | f32 on the GPU
    meta: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int, int]:
        a = self.levels[0]
        return a.shape[0], a.shape[1], (a.shape[2] if a.ndim == 3 else 1)


#: generator name -> "module:function" (modules relative to this package)
GENERATORS: dict[str, str] = {
    "toon_ramp": ".generators:toon_ramp",
    "screen": ".generators:dither_screen",
    "cet": ".generators:cet",
    "paper_grain": ".generators:grain",
    "charcoal_streaks": ".generators:streaks",
    "tam": ".generators:tam_texture",
}

_REGISTERED: dict[str, Callable[..., TextureSpec]] = {}


def register_generator(name: str, fn: Callable[..., TextureSpec]) -> None:
    """Make ``fn(**args) -> TextureSpec`` available to style files as ``generator = name``."""
    _REGISTERED[name] = fn


def get_generator(name: str) -> Callable[..., TextureSpec]:
    """The generator ``name``; ``KeyError`` if there is none (import errors propagate)."""
    fn = _REGISTERED.get(name)
    if fn is not None:
        return fn
    module, _, attr = GENERATORS[name].partition(":")
    import importlib

    return getattr(importlib.import_module(module, __name__), attr)
