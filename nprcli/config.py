"""Configuration: one schema table, typed fields, layered sources, ``--set``.

A configuration is a few sections -- ``params`` (the style's own parameters),
``camera``, ``light``, ``render``, ``output``, ``outline`` -- plus the ``style``
name.  Layers are merged lowest first:

    built-in defaults < style.toml [defaults] < presets (in order) < --set < CLI options

Every layer is validated on its own, so an error names the file (or option) it
came from, the key path, and what is allowed.  Presets are data: TOML, no code.

Long module: the schema table, the value types it names and the layer merge are read
together whenever a setting is added; split apart they would be three files to edit.
"""

from __future__ import annotations

import copy
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from .errors import PresetError, did_you_mean

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


# --------------------------------------------------------------------------- field types

class Invalid(Exception):
    """Raised by a field's converter; carries what is allowed."""


@dataclass
class Field:
    type: str
    default: Any
    doc: str = ""
    min: float | None = None
    max: float | None = None
    choices: tuple | None = None

    # -- conversion -------------------------------------------------------------
    def convert(self, value: Any) -> Any:
        conv = _CONVERTERS.get(self.type)
        if conv is None:
            raise Invalid(f"unknown field type {self.type!r}")
        return conv(self, value)

    def allowed(self) -> str:
        t = self.type
        if t in ("float", "int"):
            lo = "-inf" if self.min is None else _fmt(self.min)
            hi = "inf" if self.max is None else _fmt(self.max)
            return f"{'a number' if t == 'float' else 'an integer'} in [{lo}, {hi}]"
        if t == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices or ())
        if t == "choices":
            return "a list of " + ", ".join(repr(c) for c in self.choices or ())
        return {
            "bool": "true or false",
            "color": "a colour: '#rrggbb', '#rrggbbaa', a CSS name, or [r, g, b(, a)] in 0..1",
            "background": "a colour or 'transparent'",
            "size": "[width, height] or 'WIDTHxHEIGHT' (1..16384 pixels)",
            "vec3": "three numbers [x, y, z]",
            "direction": "a direction: three numbers [x, y, z], not all zero",
            "floats": "a list of numbers",
            "str": "a string",
            "path": "a file path (string)",
            "screen": "a screen name or an image path",
            "azimuth": "a number of degrees or 'auto'",
        }.get(t, t)

    def describe_range(self) -> str:
        if self.type in ("float", "int") and (self.min is not None or self.max is not None):
            lo = "" if self.min is None else _fmt(self.min)
            hi = "" if self.max is None else _fmt(self.max)
            return f"{lo}..{hi}"
        if self.type in ("choice", "choices"):
            return "|".join(str(c) for c in self.choices or ())
        return ""


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def _c_float(f: Field, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise Invalid(f.allowed())
    v = float(v)
    if not math.isfinite(v) or (f.min is not None and v < f.min) or (f.max is not None and v > f.max):
        raise Invalid(f.allowed())
    return v


def _c_int(f: Field, v):
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int):
        raise Invalid(f.allowed())
    if (f.min is not None and v < f.min) or (f.max is not None and v > f.max):
        raise Invalid(f.allowed())
    return v


def _c_bool(f: Field, v):
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in ("true", "false", "on", "off", "yes", "no"):
        return v.lower() in ("true", "on", "yes")
    raise Invalid(f.allowed())


def parse_color(v) -> tuple[float, float, float, float]:
    if isinstance(v, str):
        from PIL import ImageColor

        try:
            rgba = ImageColor.getcolor(v.strip(), "RGBA")
        except (ValueError, AttributeError):
            raise Invalid("a colour: '#rrggbb', '#rrggbbaa', a CSS name, or [r, g, b(, a)] in 0..1") from None
        return tuple(c / 255.0 for c in rgba)  # type: ignore[return-value]
    if isinstance(v, (list, tuple)) and len(v) in (3, 4) and all(
            isinstance(c, (int, float)) and not isinstance(c, bool) for c in v):
        c = [float(x) for x in v]
        if max(c) > 1.0:  # 0..255 lists
            if max(c) > 255.0:
                raise Invalid("colour components in 0..1 (or 0..255)")
            c = [x / 255.0 for x in c]
        if min(c) < 0:
            raise Invalid("colour components in 0..1")
        if len(c) == 3:
            c.append(1.0)
        return tuple(c)  # type: ignore[return-value]
    raise Invalid("a colour: '#rrggbb', '#rrggbbaa', a CSS name, or [r, g, b(, a)] in 0..1")


def _c_color(f: Field, v):
    return parse_color(v)


def _c_background(f: Field, v):
    if isinstance(v, str) and v.strip().lower() in ("transparent", "none"):
        return "transparent"
    try:
        return parse_color(v)
    except Invalid:
        raise Invalid(f.allowed()) from None


def _c_size(f: Field, v):
    if isinstance(v, str):
        parts = v.lower().replace("×", "x").split("x")
        if len(parts) == 1:
            parts = parts * 2
        try:
            v = [int(p) for p in parts]
        except ValueError:
            raise Invalid(f.allowed()) from None
    if isinstance(v, int) and not isinstance(v, bool):
        v = [v, v]
    if not (isinstance(v, (list, tuple)) and len(v) == 2
            and all(isinstance(x, int) and not isinstance(x, bool) for x in v)):
        raise Invalid(f.allowed())
    if not all(1 <= x <= 16384 for x in v):
        raise Invalid(f.allowed())
    return (int(v[0]), int(v[1]))


#: the largest magnitude a value sent to the GPU as a 32-bit float keeps
FLOAT32_MAX = 3.4028234663852886e38


def _three(f: Field, v) -> tuple[float, float, float]:
    if not (isinstance(v, (list, tuple)) and len(v) == 3 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
        raise Invalid(f.allowed())
    return tuple(float(x) for x in v)  # type: ignore[return-value]


def _c_vec3(f: Field, v):
    out = _three(f, v)
    if max(abs(x) for x in out) > FLOAT32_MAX:      # inf on the GPU
        raise Invalid(f"{f.allowed()}, each within ±3.4e38")
    return out


def unit(v) -> tuple[float, float, float]:
    """The unit vector along ``v`` (three finite numbers, not all zero), computed without
    overflow or underflow: ``[1e200, 1e200, 1e200]`` is the direction it says."""
    m = max(abs(float(x)) for x in v)
    u = [float(x) / m for x in v]
    n = math.sqrt(sum(x * x for x in u))
    return tuple(x / n for x in u)  # type: ignore[return-value]


def _c_direction(f: Field, v):
    out = _three(f, v)
    m = max(abs(x) for x in out)
    if m == 0 or m * math.sqrt(sum((x / m) ** 2 for x in out)) < 1e-6:     # (no overflow)
        raise Invalid(f.allowed())
    return out


def _c_floats(f: Field, v):
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        v = [v]
    if not (isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
        raise Invalid(f.allowed())
    out = [float(x) for x in v]
    if any(not math.isfinite(x) or (f.min is not None and x < f.min) or (f.max is not None and x > f.max) for x in out):
        raise Invalid(f"a list of numbers in [{_fmt(f.min) if f.min is not None else '-inf'}, "
                      f"{_fmt(f.max) if f.max is not None else 'inf'}]")
    return tuple(out)


def _c_azimuth(f: Field, v):
    if isinstance(v, str):
        t = v.strip().lower()
        if t == "auto":
            return "auto"
        try:
            v = float(t)
        except ValueError:
            raise Invalid(f.allowed()) from None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise Invalid(f.allowed())
    return float(v)


def _c_choice(f: Field, v):
    if v not in (f.choices or ()):
        hint = did_you_mean(str(v), f.choices or ())
        raise Invalid(f.allowed() + (f" ({hint})" if hint else ""))
    return v


def _c_choices(f: Field, v):
    if isinstance(v, str):
        v = [x.strip() for x in v.split(",") if x.strip()]
    if not isinstance(v, (list, tuple)) or any(x not in (f.choices or ()) for x in v):
        raise Invalid(f.allowed())
    return tuple(v)


def _c_str(f: Field, v):
    if not isinstance(v, str):
        raise Invalid(f.allowed())
    if f.choices is not None and v not in f.choices:
        raise Invalid("one of " + ", ".join(map(repr, f.choices)))
    return v


def _c_screen(f: Field, v):
    if not isinstance(v, str) or not v:
        raise Invalid(f.allowed())
    return v


_CONVERTERS: dict[str, Callable[[Field, Any], Any]] = {
    "float": _c_float, "int": _c_int, "bool": _c_bool, "color": _c_color,
    "background": _c_background, "size": _c_size, "vec3": _c_vec3, "direction": _c_direction,
    "floats": _c_floats, "azimuth": _c_azimuth, "choice": _c_choice, "choices": _c_choices, "str": _c_str,
    "path": _c_str, "screen": _c_screen,
}
FIELD_TYPES = tuple(t for t in _CONVERTERS if t != "azimuth")   # the types a style parameter may have


def param(type: str, default: Any, doc: str, range: tuple | list | None = None,
          choices: tuple | list | None = None) -> Field:
    """A parameter declaration (as in a style.toml ``[params.NAME]`` table): the default is
    converted and checked like any value.  Raises ``ValueError`` for a bad declaration."""
    if type not in FIELD_TYPES:
        raise ValueError(f"type {type!r} is not one of {', '.join(FIELD_TYPES)}")
    if range is not None and not (isinstance(range, (list, tuple)) and len(range) == 2):
        raise ValueError("range must be [min, max]")
    if type in ("choice", "choices") and not choices:
        raise ValueError(f"a {type} parameter needs choices")
    if not doc:
        raise ValueError("no doc (one line saying what it does)")
    lo, hi = range if range is not None else (None, None)
    f = Field(type, None, str(doc), lo, hi, tuple(choices) if choices else None)
    try:
        f.default = f.convert(default)
    except Invalid as inv:
        raise ValueError(f"default {default!r} is invalid: expected {inv}") from None
    return f


def format_value(v: Any) -> str:
    """A value as a user writes it: colours as #rrggbb(aa), tuples as [..], bools lower-case."""
    if isinstance(v, tuple) and len(v) in (3, 4) and all(isinstance(x, float) for x in v) \
            and all(0 <= x <= 1 for x in v):
        alpha = "" if len(v) == 3 or v[3] == 1.0 else f"{round(v[3] * 255):02x}"
        return "#" + "".join(f"{round(x * 255):02x}" for x in v[:3]) + alpha
    if isinstance(v, tuple):
        return "[" + ", ".join(format_value(x) if not isinstance(x, float) else f"{x:g}" for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


# --------------------------------------------------------------------------- the schema

AXIS_CHOICES = ("auto", "x", "y", "z", "-x", "-y", "-z")
EDGE_ATTRIBUTES = ("depth", "normal", "object", "material", "color")

#: image height at which a size in pixels is taken literally (render.pixel_sizes = "relative")
REFERENCE_HEIGHT = 1024


def size_scale(render: dict, height: int) -> float:
    """Output pixels per pixel of a size setting: height / 1024, or 1 with absolute sizes."""
    return 1.0 if render.get("pixel_sizes") == "absolute" else float(height) / REFERENCE_HEIGHT

SCHEMA: dict[str, dict[str, Field]] = {
    "camera": {
        "azimuth": Field("azimuth", 0.0, "orbit angle around the up axis in degrees (0 = the front), or 'auto': "
                                          "a near-largest silhouette showing much surface, three-quarter from the "
                                          "object's front (its feet or head where its shape shows them). Unset: "
                                          "'auto' for single views (render, gallery), 0 for turntables and batches"),
        "elevation": Field("float", 20.0, "angle above the equator, degrees", -90.0, 90.0),
        "fov": Field("float", 35.0, "vertical field of view, degrees (perspective)", 1.0, 150.0),
        "projection": Field("choice", "perspective", "projection", choices=("perspective", "orthographic")),
        "up": Field("choice", "auto", "the model's up axis; 'auto': the side the object stands on (the rest "
                                      "of its convex hull, the centre of mass over it, a flat base, legs), with "
                                      "the file format's convention as the prior: +Z for STL, +Y for glTF (never "
                                      "turned upside down), +Y for PLY, OBJ, OFF",
                    choices=AXIS_CHOICES),
        "front": Field("choice", "auto", "the model axis that faces azimuth 0 (must cross the up axis); 'auto': "
                                         "+Z for up y, -Y for up z (the usual front of each)", choices=AXIS_CHOICES),
        "margin": Field("float", 0.1, "fraction of the frame left free around the object's silhouette, along "
                                      "its tighter axis (half on each side)", 0.0, 0.9),
        "fit": Field("choice", "view", "framing: fit this view's silhouette, or the union over a whole turn "
                                       "(one distance at every azimuth, as turntables do)", choices=("view", "turn")),
    },
    "light": {
        "direction": Field("direction", (-0.45, 0.55, 0.70), "direction towards the key light"),
        "space": Field("choice", "camera", "frame of `direction`: camera (turntables keep the lighting) or world",
                       choices=("camera", "world")),
        "intensity": Field("float", 1.0, "key light intensity", 0.0, 10.0),
        "ambient": Field("float", 0.15, "ambient light added to the diffuse term", 0.0, 1.0),
    },
    "render": {
        "size": Field("size", (1024, 1024), "output size in pixels [width, height]"),
        "ssaa": Field("int", 2, "supersampling factor per axis (1 = no antialiasing, exact masks)", 1, 4),
        "background": Field("background", (1.0, 1.0, 1.0, 1.0), "background colour or 'transparent'"),
        "crease_angle": Field("float", 40.0, "normals are split at creases: edges sharper than this (degrees) in "
                              "chains at least crease_length long or sharper than 70", 0.0, 180.0),
        "crease_length": Field("float", 0.08, "shortest crease chain that splits normals, as a fraction of the "
                               "model's radius (0 = split at every edge sharper than crease_angle)", 0.0, 2.0),
        "seed": Field("int", 0, "seed for every random choice", 0, 2**31 - 1),
        "pixel_sizes": Field("choice", "relative", "sizes in pixels (line and outline widths, dots, dashes, screen "
                             "cells) are pixels at a 1024-px image height, scaled with the output (relative), or "
                             "output pixels (absolute)", choices=("relative", "absolute")),
        "texture": Field("path", "", "base-colour image for a mesh with UVs whose file names none (e.g. an OBJ "
                                     "without mtllib); empty = the mesh's own"),
    },
    "output": {
        "compress_level": Field("int", 1, "PNG compression level (0 fastest .. 9 smallest; 1 encodes much "
                                          "faster than 6 for somewhat larger files: docs/performance.md)", 0, 9),
        "sidecar": Field("bool", True, "write a JSON metadata sidecar beside each image"),
        "layers": Field("bool", False, "also write the frame's layers beside it: a mask per line type and the "
                                       "depth, normal, ids and N.V maps (docs/datasets.md)"),
        "line_layers": Field("str", "", "with layers: the line types to write masks of, comma-separated "
                                        "(empty: every type the style draws)"),
        "pattern": Field("str", "frame_{frame:04d}.png", "turntable frame file name pattern, inside the output "
                                                            "folder: {frame} (required with several frames), "
                                                            "{azimuth}"),
        "grayscale": Field("choice", "auto", "write 8-bit grey PNGs when the image has no colour",
                           choices=("auto", "always", "never")),
        "svg": Field("bool", False, "npr batch: also write each frame's visible lines as NAME.svg beside "
                                    "its image (styles with vector lines; the others write none)"),
    },
    "outline": {
        "enabled": Field("bool", False, "draw image-space outlines over the style"),
        "width": Field("float", 2.0, "outline width in pixels (at a 1024-px image height, see render.pixel_sizes)",
                       0.5, 64.0),
        "color": Field("color", (0.0, 0.0, 0.0, 1.0), "outline colour"),
        "resolution": Field("choice", "output", "where the outline is found and widened: at the output size (fast; "
                            "antialiased over two pixels) or supersampled (smoother diagonals, slower on a CPU)",
                            choices=("output", "supersampled")),
        "attributes": Field("choices", ("depth", "normal", "object"), "G-buffer attributes to detect edges on",
                            choices=EDGE_ATTRIBUTES),
        "operator": Field("choice", "sobel", "edge operator", choices=("sobel", "roberts")),
        "depth_threshold": Field("float", 0.08, "relative depth jump that makes an edge", 0.0, 10.0),
        "normal_threshold": Field("float", 0.5, "normal difference that makes an edge", 0.0, 4.0),
        "color_threshold": Field("float", 0.25, "intensity difference that makes an edge", 0.0, 4.0),
        "silhouette": Field("bool", True, "always outline the object against the background"),
        "min_stroke": Field("float", 0.0, "outline lines shorter than this many pixels are not drawn (the specks "
                            "a scan's bumps leave; 0 = all)", 0.0, 200.0),
        "depth_weight": Field("float", 1.0, "share of a depth edge in the outline (1 = an edge on its own)", 0.0, 2.0),
        "normal_weight": Field("float", 1.0, "share of a normal edge in the outline", 0.0, 2.0),
        "object_weight": Field("float", 1.0, "share of an object-id border in the outline", 0.0, 2.0),
        "material_weight": Field("float", 1.0, "share of a material-id border in the outline", 0.0, 2.0),
        "color_weight": Field("float", 1.0, "share of a colour-intensity edge in the outline", 0.0, 2.0),
    },
}
SECTIONS = ("params", *SCHEMA)
TOP_KEYS = ("style", "description", *SECTIONS)


def defaults() -> dict:
    return {sec: {k: f.default for k, f in fields.items()} for sec, fields in SCHEMA.items()}


# --------------------------------------------------------------------------- loading TOML

#: tables and arrays nested deeper than this in a TOML file or a --set value are an error
#: (no setting nests past 3; Python's parser and the layering recurse)
MAX_DEPTH = 32


def read_toml(path: Path, what: str = "preset") -> dict:
    """A TOML file (a preset, a manifest, a style): a regular file of bounded size
    (``fileio.read_input``), UTF-8, valid TOML, nested at most ``MAX_DEPTH`` levels; a
    PresetError naming the file otherwise."""
    from .fileio import read_input

    data = read_input(path, f"{what} file", error=PresetError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise PresetError(f"cannot read {what} file {path}: not UTF-8 text (byte {exc.start})", None,
                          "save it as UTF-8") from None
    try:
        out = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(f"invalid TOML ({exc})", str(path), f"fix the {what}'s syntax") from None
    except RecursionError:
        raise _too_deep(str(path)) from None
    check_depth(out, str(path))
    return out


def _too_deep(where: str, key: str | None = None) -> PresetError:
    what = f"{key!r} nests" if key else "values nest"
    return PresetError(f"{what} tables or arrays more than {MAX_DEPTH} levels deep", where,
                       "no setting nests more than a few levels: check the brackets")


def check_depth(data: Any, where: str, limit: int = MAX_DEPTH) -> None:
    """A PresetError naming ``where`` and the key when ``data`` nests tables or arrays
    more than ``limit`` levels deep (checked without recursion)."""
    stack = [(data, 0, None)]
    while stack:
        value, depth, key = stack.pop()
        if isinstance(value, dict):
            items = [(v, k if key is None else f"{key}.{k}") for k, v in value.items()]
        elif isinstance(value, list):
            items = [(v, key) for v in value]
        else:
            continue
        if depth >= limit:
            raise _too_deep(where, key)
        stack.extend((v, depth + 1, k) for v, k in items)


def parse_value(text: str) -> Any:
    """Parse a ``--set`` value as a TOML value, falling back to a bare string (a value
    nested past ``MAX_DEPTH`` is a PresetError)."""
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except RecursionError:
        raise _too_deep("--set") from None
    check_depth(value, "--set", MAX_DEPTH - 1)
    return value


def parse_set(items: list[str] | tuple[str, ...]) -> dict:
    """``["params.bands=4", "style=toon"]`` -> nested dict."""
    out: dict = {}
    for item in items:
        if "=" not in item:
            raise PresetError(f"--set {item!r} is not KEY=VALUE", "--set",
                              "write e.g. --set params.line_width=3 or --set camera.fov=25")
        key, _, value = item.partition("=")
        key = key.strip()
        parts = key.split(".")
        if key == "style":
            out["style"] = value.strip()
            continue
        if len(parts) != 2 or not all(parts):
            raise PresetError(f"--set key {key!r} must be SECTION.KEY", "--set",
                              f"sections: {', '.join(SECTIONS)}")
        try:
            parsed = parse_value(value.strip())
        except PresetError as exc:
            raise _too_deep("--set", key) from exc
        out.setdefault(parts[0], {})[parts[1]] = parsed
    return out


# --------------------------------------------------------------------------- validation

def _unknown(key_path: str, valid, source: str) -> PresetError:
    hint = did_you_mean(key_path.split(".")[-1], valid, listing="valid keys: ")
    return PresetError(f"unknown key {key_path!r}", source, hint)


def validate_layer(layer: dict, source: str, params_schema: dict[str, Field] | None,
                   style_name: str | None = None, strict_params: bool = True) -> dict:
    """Check and convert one layer; returns a new, converted dict."""
    if not isinstance(layer, dict):
        raise PresetError("expected a table", source)
    out: dict = {}
    for key, value in layer.items():
        if key in ("style", "description"):
            if not isinstance(value, str):
                raise PresetError(f"{key!r} must be a string", source)
            out[key] = value
            continue
        if key not in SECTIONS:
            raise _unknown(key, TOP_KEYS, source)
        if not isinstance(value, dict):
            raise PresetError(f"{key!r} must be a table ([{key}])", source)
        schema = params_schema if key == "params" else SCHEMA[key]
        sec: dict = {}
        for k, v in value.items():
            path = f"{key}.{k}"
            if schema is None or k not in schema:
                if key == "params" and not strict_params:
                    continue
                if key == "params":
                    valid = list(schema or {})
                    raise _unknown(path, valid or ["(this style has no parameters)"],
                                   source + (f" (style {style_name!r})" if style_name else ""))
                raise _unknown(path, schema, source)
            try:
                sec[k] = schema[k].convert(v)
            except Invalid as inv:
                raise PresetError(f"bad value {v!r} for {path!r}", source, f"expected {inv}") from None
        out[key] = sec
    return out


def resolve_paths(layer: dict, base: Path, params_schema: dict[str, Field] | None) -> dict:
    """A converted layer with its file paths (``render.texture``, image screens) made
    relative to ``base`` -- the folder of the file the layer was read from -- instead of
    the current folder.  Returns a new dict; absolute paths and built-in screen names stay."""
    from .resources.screens import _builtin_name

    def fix(value: str) -> str:
        p = Path(value).expanduser()
        return value if not value or p.is_absolute() else str(Path(base) / p)

    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in layer.items()}
    render = out.get("render")
    if isinstance(render, dict) and isinstance(render.get("texture"), str):
        render["texture"] = fix(render["texture"])
    params = out.get("params")
    if isinstance(params, dict):
        for k, v in params.items():
            f = (params_schema or {}).get(k)
            if f is not None and f.type == "screen" and isinstance(v, str) and _builtin_name(v) is None:
                params[k] = fix(v)
    return out


@dataclass
class Layer:
    source: str
    data: dict


@dataclass
class Config:
    style: str
    params: dict
    camera: dict
    light: dict
    render: dict
    output: dict
    outline: dict
    origins: dict = field(default_factory=dict)   # "section.key" -> source that set it

    def section(self, name: str) -> dict:
        return getattr(self, name)

    def as_dict(self) -> dict:
        def enc(v):
            if isinstance(v, tuple):
                return [enc(x) for x in v]
            return v
        return {"style": self.style, **{s: {k: enc(v) for k, v in self.section(s).items()} for s in SECTIONS}}

    def copy(self) -> "Config":
        return copy.deepcopy(self)


def merge_layers(style_name: str, params_schema: dict[str, Field], layers: list[Layer]) -> Config:
    base = defaults()
    base["params"] = {k: f.default for k, f in params_schema.items()}
    origins = {f"{s}.{k}": "default" for s in base for k in base[s]}
    for layer in layers:
        for sec, values in layer.data.items():
            if sec in ("style", "description"):
                continue
            for k, v in values.items():
                base[sec][k] = v
                origins[f"{sec}.{k}"] = layer.source
    return Config(style=style_name, origins=origins, **base)
