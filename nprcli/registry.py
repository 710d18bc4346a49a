"""Style and preset discovery.

A style is a folder holding ``style.toml`` (description, typed parameters,
textures, passes, default settings) and its GLSL.  Built-in styles are found the
same way as user ones: a search path of style folders --

    built-in styles/  +  --style-path DIR...  +  $NPR_STYLE_PATH  +  entry points "npr.styles"

A search-path entry is either a folder of style folders or one style folder.
Two styles with the same name are an error naming both places.  A style whose
``style.toml`` cannot be parsed stays listed, with its error, so ``npr styles``
shows what is wrong instead of hiding it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .config import FIELD_TYPES, Field, Invalid, SCHEMA, read_toml, validate_layer
from .errors import NprError, PresetError, StyleError, did_you_mean
from .paths import presets_dir, styles_dir

ENTRY_POINT_GROUP = "npr.styles"
STYLE_FILE = "style.toml"
_STYLE_KEYS = ("description", "reference", "notes", "params", "textures", "passes", "defaults", "output")
_PASS_KEYS = ("name", "kind", "shader", "inputs", "output", "format", "defines", "blend", "scale")
_TARGET_FORMATS = ("rgba8", "rgba16f", "rgba32f", "r8", "r16f", "r32f", "rg16f", "rg32f")


@dataclass
class Style:
    name: str
    path: Path
    description: str = ""
    reference: str = ""
    notes: str = ""
    params: dict[str, Field] = field(default_factory=dict)
    textures: dict[str, dict] = field(default_factory=dict)
    passes: list[dict] = field(default_factory=list)
    defaults: dict = field(default_factory=dict)
    output: dict = field(default_factory=dict)
    origin: str = "built-in"
    error: str | None = None

    def check(self) -> "Style":
        if self.error:
            raise StyleError(f"style {self.name!r} is broken: {self.error}", str(self.path / STYLE_FILE),
                             "fix its style.toml")
        return self


def _parse_param(name: str, spec: Any, where: str) -> Field:
    if not isinstance(spec, dict):
        raise ValueError(f"params.{name} must be a table with type and default")
    unknown = set(spec) - {"type", "default", "range", "choices", "doc"}
    if unknown:
        raise ValueError(f"params.{name}: unknown keys {sorted(unknown)} (valid: type, default, range, choices, doc)")
    ptype = spec.get("type")
    if ptype not in FIELD_TYPES:
        raise ValueError(f"params.{name}.type {ptype!r} is not one of {', '.join(FIELD_TYPES)}")
    lo = hi = None
    if "range" in spec:
        rng = spec["range"]
        if not (isinstance(rng, list) and len(rng) == 2):
            raise ValueError(f"params.{name}.range must be [min, max]")
        lo, hi = rng
    choices = tuple(spec["choices"]) if "choices" in spec else None
    if ptype in ("choice", "choices") and not choices:
        raise ValueError(f"params.{name} of type {ptype} needs choices")
    if "default" not in spec:
        raise ValueError(f"params.{name} has no default")
    f = Field(ptype, None, str(spec.get("doc", "")), lo, hi, choices)
    try:
        f.default = f.convert(spec["default"])
    except Invalid as inv:
        raise ValueError(f"params.{name}.default {spec['default']!r} is invalid: expected {inv}") from None
    if not f.doc:
        raise ValueError(f"params.{name} has no doc (one line saying what it does)")
    return f


def load_style(folder: Path, origin: str = "built-in") -> Style:
    folder = Path(folder)
    style = Style(name=folder.name, path=folder, origin=origin)
    where = str(folder / STYLE_FILE)
    try:
        data = read_toml(folder / STYLE_FILE, "style")
        unknown = set(data) - set(_STYLE_KEYS)
        if unknown:
            raise ValueError(f"unknown keys {sorted(unknown)} (valid: {', '.join(_STYLE_KEYS)})")
        style.description = str(data.get("description", "")).strip()
        style.reference = str(data.get("reference", "")).strip()
        style.notes = str(data.get("notes", "")).strip()
        style.params = {k: _parse_param(k, v, where) for k, v in data.get("params", {}).items()}
        clash = set(style.params) & {"resolution", "pixel_scale"}
        if clash:
            raise ValueError(f"parameter names {sorted(clash)} are reserved")
        style.textures = dict(data.get("textures", {}))
        for tname, tspec in style.textures.items():
            if not isinstance(tspec, dict) or "generator" not in tspec:
                raise ValueError(f"textures.{tname} needs a generator")
            if tname.startswith("u_") and tname[2:] in style.params:
                raise ValueError(f"textures.{tname} clashes with the uniform of parameter {tname[2:]!r}; rename it")
        passes = data.get("passes", [])
        if not isinstance(passes, list) or not passes:
            raise ValueError("a style needs at least one [[passes]] entry")
        for i, p in enumerate(passes):
            bad = set(p) - set(_PASS_KEYS)
            if bad:
                raise ValueError(f"passes[{i}]: unknown keys {sorted(bad)} (valid: {', '.join(_PASS_KEYS)})")
            kind = p.get("kind", "fullscreen")
            if kind == "fullscreen" and "shader" not in p:
                raise ValueError(f"passes[{i}] needs a shader")
            if "shader" in p and not (folder / p["shader"]).is_file():
                raise ValueError(f"passes[{i}].shader {p['shader']!r} not found in {folder}")
            if p.get("format", "rgba8") not in _TARGET_FORMATS:
                raise ValueError(f"passes[{i}].format must be one of {', '.join(_TARGET_FORMATS)}")
        style.passes = passes
        if passes[-1].get("output", "out") != "out":
            raise ValueError("the last pass must write the target 'out'")
        style.defaults = validate_layer(data.get("defaults", {}), where, style.params, style.name)
        style.output = dict(data.get("output", {}))
    except NprError as exc:
        style.error = exc.what
    except ValueError as exc:
        style.error = str(exc)
    return style


def _entry_point_folders() -> list[Path]:
    from importlib.metadata import entry_points

    out = []
    try:
        eps = entry_points(group=ENTRY_POINT_GROUP)
    except TypeError:  # pragma: no cover (Python < 3.10 API)
        eps = entry_points().get(ENTRY_POINT_GROUP, [])
    for ep in eps:
        try:
            obj = ep.load()
        except Exception:
            continue
        if callable(obj):
            obj = obj()
        path = getattr(obj, "__file__", None)
        p = Path(path).parent if path else Path(str(obj))
        out.append(p)
    return out


def style_search_path(extra: list[str | os.PathLike] | tuple = ()) -> list[tuple[Path, str]]:
    entries = [(styles_dir(), "built-in")]
    for p in extra:
        entries.append((Path(p), "--style-path"))
    for p in os.environ.get("NPR_STYLE_PATH", "").split(os.pathsep):
        if p.strip():
            entries.append((Path(p.strip()), "NPR_STYLE_PATH"))
    for p in _entry_point_folders():
        entries.append((p, "entry point"))
    return entries


class StyleRegistry:
    def __init__(self, extra_paths: list | tuple = ()) -> None:
        self.styles: dict[str, Style] = {}
        for folder, origin in style_search_path(extra_paths):
            if not folder.is_dir():
                if origin != "built-in":
                    raise StyleError(f"style folder not found: {folder}", origin, "check the path")
                continue
            candidates = [folder] if (folder / STYLE_FILE).is_file() else sorted(
                d for d in folder.iterdir()
                if d.is_dir() and not d.name.startswith(("_", ".")) and (d / STYLE_FILE).is_file())
            for d in candidates:
                style = load_style(d, origin)
                if style.name in self.styles:
                    other = self.styles[style.name]
                    raise StyleError(f"style {style.name!r} is defined twice: {other.path} and {d}",
                                     origin, "rename one of the folders")
                self.styles[style.name] = style

    def names(self) -> list[str]:
        return sorted(self.styles)

    def get(self, name: str) -> Style:
        style = self.styles.get(name)
        if style is None:
            hint = did_you_mean(name, self.names(), cutoff=0.5, listing="available: ")
            raise StyleError(f"unknown style {name!r}", "--style", hint)
        return style.check()


_REGISTRIES: dict[tuple, StyleRegistry] = {}


def registry(extra_paths: list | tuple = ()) -> StyleRegistry:
    key = (tuple(str(p) for p in extra_paths), os.environ.get("NPR_STYLE_PATH", ""))
    reg = _REGISTRIES.get(key)
    if reg is None:
        reg = _REGISTRIES[key] = StyleRegistry(extra_paths)
    return reg


# --------------------------------------------------------------------------- presets

@dataclass
class Preset:
    name: str
    path: Path
    data: dict
    description: str = ""

    @property
    def style(self) -> str | None:
        return self.data.get("style")


def preset_folders() -> list[Path]:
    out = [presets_dir()]
    for p in os.environ.get("NPR_PRESET_PATH", "").split(os.pathsep):
        if p.strip():
            out.append(Path(p.strip()))
    return out


def list_presets() -> list[Preset]:
    seen: dict[str, Preset] = {}
    for folder in preset_folders():
        if folder.is_dir():
            for f in sorted(folder.glob("*.toml")):
                if f.stem not in seen:
                    seen[f.stem] = _load_preset_file(f)
    return [seen[k] for k in sorted(seen)]


def _load_preset_file(path: Path) -> Preset:
    data = read_toml(path, "preset")
    for key in ("style", "description"):
        if key in data and not isinstance(data[key], str):
            raise PresetError(f"{key!r} must be a string", str(path), f"write e.g. {key} = \"toon\"")
    return Preset(name=path.stem, path=path, data=data, description=str(data.get("description", "")))


def find_preset(ref: str) -> Preset:
    """A preset by name (shipped or on $NPR_PRESET_PATH) or by path."""
    p = Path(ref)
    if p.suffix == ".toml" or os.sep in ref or "/" in ref:
        if not p.is_file():
            raise PresetError(f"preset file not found: {ref}", "--preset", "check the path")
        return _load_preset_file(p)
    for folder in preset_folders():
        f = folder / f"{ref}.toml"
        if f.is_file():
            return _load_preset_file(f)
    names = [x.name for x in list_presets()]
    hint = did_you_mean(ref, names, cutoff=0.5, listing="available: ")
    raise PresetError(f"unknown preset {ref!r}", "--preset", hint)


__all__ = ["Style", "StyleRegistry", "registry", "Preset", "find_preset", "list_presets", "SCHEMA"]
