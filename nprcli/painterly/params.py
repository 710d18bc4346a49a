"""Painterly parameters (Hertzmann 1998's style table, plus resolution scaling):
:class:`PainterlyParams` and their validation.  See docs/painterly.md."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..errors import PresetError


@dataclass
class PainterlyParams:
    """Parameters of the painterly style (names as in the paper's style table).

    ``radii``, ``min_length``/``max_length`` (in steps of one radius) and the factors
    ``f_sigma``, ``f_grid``, ``f_curvature`` are the paper's; ``threshold`` is ``T`` on
    the 0..255 colour-distance scale; ``opacity`` is ``a``; ``jitter_*`` are the colour
    jitter factors.  Added here: ``background`` (the canvas's start colour, the
    "paper"), ``reference_height`` (resolution scaling, see the module docs),
    ``gradient_epsilon`` (luminance change per pixel below which the gradient counts as
    vanished; the paper tests for exactly 0), ``flat_gradient`` (0: as the paper; k > 0:
    in flat areas steer by the gradient at sigma k*R, see the module docs),
    ``max_turn`` (the most a stroke turns per step, degrees; 180 = as the paper),
    ``clip_to_mask`` (with a mask, strokes end where they would leave the object).
    """

    radii: tuple = (16, 8, 4)
    threshold: float = 100.0
    f_sigma: float = 0.5
    f_grid: float = 1.0
    f_curvature: float = 1.0
    min_length: int = 4
    max_length: int = 16
    opacity: float = 1.0
    jitter_hue: float = 0.0
    jitter_saturation: float = 0.0
    jitter_value: float = 0.0
    jitter_r: float = 0.0
    jitter_g: float = 0.0
    jitter_b: float = 0.0
    seed: int = 0
    background: tuple = (1.0, 1.0, 1.0)
    reference_height: float | None = 1024.0
    gradient_epsilon: float = 1.0e-4
    flat_gradient: float = 0.0
    max_turn: float = 180.0
    clip_to_mask: bool = True

    @classmethod
    def from_mapping(cls, values: Mapping, where: str | None = None) -> "PainterlyParams":
        """Build from a preset table; unknown keys are an error."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise PresetError(
                f"unknown painterly parameter(s) {', '.join(unknown)}", where,
                hint="known: " + ", ".join(sorted(names)),
            )
        kw = dict(values)
        for key in ("radii", "background"):
            if key in kw and not isinstance(kw[key], tuple):
                kw[key] = tuple(kw[key]) if np.ndim(kw[key]) else (kw[key],)
        return cls(**kw).validated(where)

    def validated(self, where: str | None = None) -> "PainterlyParams":
        """Return self after checking every value; raises :class:`PresetError`."""

        def bad(what, hint):
            raise PresetError(what, where, hint)

        for f in dataclasses.fields(self):
            if f.name in ("radii", "background", "reference_height", "clip_to_mask"):
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                bad(f"painterly {f.name} = {v!r} is not a number", "e.g. " + repr(f.default))
        if self.reference_height is not None and not isinstance(
                self.reference_height, (int, float, np.integer, np.floating)):
            bad(f"painterly reference_height = {self.reference_height!r} is not a number",
                "e.g. 512, or none for radii in output pixels")
        try:
            radii = tuple(float(r) for r in np.ravel(self.radii))
        except (TypeError, ValueError):
            bad(f"painterly radii {self.radii!r} are not numbers", "e.g. radii = [8, 4, 2]")
        if not radii or not all(math.isfinite(r) and r > 0 for r in radii):
            bad(f"painterly radii {self.radii!r} must be positive", "e.g. radii = [8, 4, 2]")
        for name in ("threshold", "f_sigma", "f_grid"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0) or (name == "f_grid" and v <= 0):
                bad(f"painterly {name} = {v} is out of range", "use a positive number")
        if not 0.0 <= float(self.f_curvature) <= 1.0:
            bad(f"painterly f_curvature = {self.f_curvature} is out of range", "use 0..1")
        if not 0.0 < float(self.opacity) <= 1.0:
            bad(f"painterly opacity = {self.opacity} is out of range", "use (0, 1]")
        for name in ("min_length", "max_length"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                bad(f"painterly {name} = {v} must be a whole number >= 0", "e.g. 4 or 16")
        for name in ("jitter_hue", "jitter_saturation", "jitter_value",
                     "jitter_r", "jitter_g", "jitter_b"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                bad(f"painterly {name} = {v} must be >= 0", "0 means no jitter")
        try:
            bg = tuple(float(c) for c in np.ravel(self.background))
        except (TypeError, ValueError):
            bg = ()
        if len(bg) != 3 or not all(0.0 <= c <= 1.0 for c in bg):
            bad(f"painterly background {self.background!r} is not an RGB colour",
                "three numbers in 0..1")
        if self.reference_height is not None and not float(self.reference_height) > 0:
            bad(f"painterly reference_height = {self.reference_height} must be > 0",
                "or none for radii in output pixels")
        if not (math.isfinite(float(self.flat_gradient)) and float(self.flat_gradient) >= 0):
            bad(f"painterly flat_gradient = {self.flat_gradient} must be >= 0", "0 turns it off")
        if not 0.0 <= float(self.max_turn) <= 180.0:
            bad(f"painterly max_turn = {self.max_turn} is out of range", "use 0..180 degrees")
        if not float(self.gradient_epsilon) >= 0:
            bad(f"painterly gradient_epsilon = {self.gradient_epsilon} must be >= 0", "e.g. 1e-4")
        return self

    def scale(self, height: int) -> float:
        """Factor from the style's radii to pixels of an image ``height`` pixels high."""
        if self.reference_height is None:
            return 1.0
        return float(height) / float(self.reference_height)

    def scaled_radii(self, height: int) -> tuple:
        """The brush radii in output pixels, largest first (at least 0.5 px)."""
        s = self.scale(height)
        return tuple(sorted((max(0.5, float(r) * s) for r in np.ravel(self.radii)), reverse=True))
