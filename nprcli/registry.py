"""Style and preset discovery, and ``style.toml`` parsing.

A style is a folder holding ``style.toml`` and its GLSL, found on a search path:
built-in ``styles/`` + ``--style-path`` + ``$NPR_STYLE_PATH`` + the ``npr.styles`` entry
points.  Styles are discovered by folder name (two of one name are an error naming both)
and parsed when first used; one that cannot be parsed stays listed with its error.
docs/architecture.md describes the file format.  ``resolve_config`` layers a style's
defaults, presets, ``--set`` and options into the validated ``Config`` of a render
(docs/architecture.md, Configuration); ``OPTION_KEYS`` names the shortcut options.
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

from .config import (
    SCHEMA,
    Config,
    Field,
    Layer,
    merge_layers,
    param,
    parse_set,
    read_toml,
    resolve_paths,
    validate_layer,
)
from .core.passkind import COMMON_SPEC_KEYS, PassSpec
from .core.targets import OUT, TARGET_FORMATS, uniform_name
from .errors import NprError, PresetError, StyleError, did_you_mean
from .fileio import file_states
from .paths import include_dir, presets_dir, styles_dir

ENTRY_POINT_GROUP = "npr.styles"
STYLE_FILE = "style.toml"
_STYLE_KEYS = ("description", "reference", "notes", "params", "textures", "passes", "defaults")
_PARAM_KEYS = ("type", "default", "range", "choices", "doc")
_RESERVED = {"resolution", "pixel_scale"}


@dataclass
class Style:
    """A parsed style: its parameters (its own and those its passes' kinds declare, with
    the defaults the style gives them), textures, passes and the settings it changes."""

    name: str
    path: Path
    description: str = ""
    reference: str = ""
    notes: str = ""
    params: dict[str, Field] = field(default_factory=dict)
    textures: dict[str, dict] = field(default_factory=dict)
    passes: list[PassSpec] = field(default_factory=list)
    defaults: dict = field(default_factory=dict)
    origin: str = "built-in"
    error: str | None = None
    param_owner: dict[str, str] = field(default_factory=dict)   # parameter -> "style" or the pass kind

    def check(self) -> "Style":
        if self.error:
            raise StyleError(f"style {self.name!r} is broken: {self.error}", str(self.path / STYLE_FILE),
                             "fix its style.toml")
        return self


# --------------------------------------------------------------------------- parsing

def _parse_param(name: str, spec: Any) -> Field:
    if not isinstance(spec, dict):
        raise ValueError(f"params.{name} must be a table with type and default")
    unknown = set(spec) - set(_PARAM_KEYS)
    if unknown:
        raise ValueError(f"params.{name}: unknown keys {sorted(unknown)} (valid: {', '.join(_PARAM_KEYS)})")
    if "default" not in spec:
        raise ValueError(f"params.{name} has no default")
    try:
        return param(spec.get("type"), spec["default"], str(spec.get("doc", "")), spec.get("range"),
                     spec.get("choices"))
    except ValueError as exc:
        raise ValueError(f"params.{name}: {exc}") from None


def _parse_pass(i: int, table: Any, folder: Path) -> PassSpec:
    from .passes import PassKindError, kind_names, pass_kind

    if not isinstance(table, dict):
        raise ValueError(f"passes[{i}] must be a table")
    kind = table.get("kind", "fullscreen")
    try:
        cls = pass_kind(kind)
    except PassKindError:
        raise ValueError(f"passes[{i}]: unknown pass kind {kind!r} (use one of {', '.join(kind_names())})") from None
    valid = (*COMMON_SPEC_KEYS, *cls.spec_keys)
    bad = set(table) - set(valid)
    if bad:
        raise ValueError(f"passes[{i}]: unknown keys {sorted(bad)} (valid for kind {kind!r}: {', '.join(valid)})")
    shader = table.get("shader")
    if shader is not None and not (folder / shader).is_file():
        raise ValueError(f"passes[{i}].shader {shader!r} not found in {folder}")
    if shader is not None and folder.resolve() not in (folder / shader).resolve().parents:
        raise ValueError(f"passes[{i}].shader {shader!r} is outside the style folder {folder} (a style reads "
                         "only its own files; see docs/security.md)")
    if kind == "fullscreen" and shader is None:
        raise ValueError(f"passes[{i}] needs a shader")
    fmt = table.get("format", "rgba8")
    if fmt not in TARGET_FORMATS:
        raise ValueError(f"passes[{i}].format must be one of {', '.join(TARGET_FORMATS)}")
    inputs = table.get("inputs", [])
    if isinstance(inputs, list) and all(isinstance(t, str) for t in inputs):
        inputs = {uniform_name(t): t for t in inputs}
    elif not (isinstance(inputs, dict) and all(isinstance(v, str) for v in inputs.values())):
        raise ValueError(f"passes[{i}].inputs must be a list of targets or a table of sampler = target")
    defines = table.get("defines", {})
    if not isinstance(defines, dict):
        raise ValueError(f"passes[{i}].defines must be a table")
    spec = PassSpec(name=str(table.get("name", shader or "pass")), kind=kind, shader=shader, inputs=dict(inputs),
                    output=str(table.get("output", OUT)), format=fmt, defines=dict(defines),
                    options={k: table[k] for k in cls.spec_keys if k in table})
    cls.check_spec(spec)
    return spec


def _merge_params(own: dict[str, Field], passes: list[PassSpec]) -> tuple[dict[str, Field], dict[str, str]]:
    """The style's own parameters plus those its passes' kinds declare."""
    from .passes import pass_kind

    params = dict(own)
    owner = {k: "style" for k in own}
    for spec in passes:
        for k, f in pass_kind(spec.kind).param_schema(spec).items():
            if k in params:
                if owner[k] == "style":
                    raise ValueError(f"params.{k} is declared by pass kind {spec.kind!r}: give it this style's "
                                     f"default in [defaults.params] instead of declaring it")
                if (params[k].type, params[k].min, params[k].max, params[k].choices) != \
                        (f.type, f.min, f.max, f.choices):
                    raise ValueError(f"parameter {k!r} means different things to pass kinds {owner[k]!r} and "
                                     f"{spec.kind!r}")
                continue
            params[k] = f
            owner[k] = spec.kind
    return params, owner


def _shader_text(path: Path) -> str:
    from .glsl import SourceTable, expand

    return "\n".join(t for t, _, _ in expand(path, SourceTable(), [path.parent, include_dir()]))


def _unused_params(style: Style, data_textures: dict) -> list[str]:
    """The style's own parameters that no shader that gets parameter uniforms, and no
    texture argument, reads."""
    from .passes import pass_kind

    texts = [_shader_text(style.path / s.shader) for s in style.passes
             if s.shader is not None and pass_kind(s.kind).receives_param_uniforms]
    glsl = "\n".join(texts)
    args = repr([t.get("args", {}) for t in data_textures.values()])
    unused = []
    for name, f in style.params.items():
        if style.param_owner.get(name) != "style":
            continue
        if re.search(rf"\bu_{re.escape(name)}(_count|_kind)?\b", glsl) or f'"${name}"' in args \
                or f"'${name}'" in args:
            continue
        if f.type == "choice" and re.search(rf"\b{re.escape(name.upper())}_\w+\b", glsl):
            continue
        unused.append(name)
    return unused


def load_style(folder: Path, origin: str = "built-in") -> Style:
    """Parse ``folder/style.toml``; a problem becomes ``Style.error`` (the style stays
    listed).  Errors in npr's own code propagate."""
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
        own = {k: _parse_param(k, v) for k, v in data.get("params", {}).items()}
        clash = set(own) & _RESERVED
        if clash:
            raise ValueError(f"parameter names {sorted(clash)} are reserved")
        style.textures = dict(data.get("textures", {}))
        for tname, tspec in style.textures.items():
            if not isinstance(tspec, dict) or "generator" not in tspec:
                raise ValueError(f"textures.{tname} needs a generator")
            if tname.startswith("u_") and tname[2:] in own:
                raise ValueError(f"textures.{tname} clashes with the uniform of parameter {tname[2:]!r}; rename it")
        passes = data.get("passes", [])
        if not isinstance(passes, list) or not passes:
            raise ValueError("a style needs at least one [[passes]] entry")
        style.passes = [_parse_pass(i, p, folder) for i, p in enumerate(passes)]
        if style.passes[-1].output != OUT:
            raise ValueError("the last pass must write the target 'out'")
        style.params, style.param_owner = _merge_params(own, style.passes)
        defaults = validate_layer(data.get("defaults", {}), where, style.params, style.name)
        for k, v in defaults.pop("params", {}).items():
            if style.param_owner[k] == "style":
                raise ValueError(f"defaults.params.{k}: set the default in [params.{k}] itself")
            style.params[k] = dataclasses.replace(style.params[k], default=v)
        style.defaults = defaults
        unused = _unused_params(style, style.textures)
        if unused:
            raise ValueError(f"parameters {', '.join(unused)} reach no shader uniform (u_NAME) and no texture "
                             "argument: remove them or use them")
    except NprError as exc:
        style.error = exc.what
    except ValueError as exc:
        style.error = str(exc)
    return style


# --------------------------------------------------------------------------- discovery

@dataclass
class _Found:
    folder: Path | None
    origin: str
    error: str | None = None


def _entry_point_folders() -> list[tuple[str, Path | None, str | None]]:
    """(entry point name, folder, error) of each ``npr.styles`` entry point."""
    from importlib.metadata import entry_points

    out = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
            if callable(obj):
                obj = obj()
            path = getattr(obj, "__file__", None)
            out.append((ep.name, Path(path).parent if path else Path(str(obj)), None))
        except Exception as exc:     # a broken plugin: listed with its error, not dropped
            out.append((ep.name, None, f"entry point {ep.value!r} failed to load ({type(exc).__name__}: {exc})"))
    return out


def style_search_path(extra: list[str | os.PathLike] | tuple = ()) -> list[tuple[Path, str]]:
    entries = [(styles_dir(), "built-in")]
    for p in extra:
        entries.append((Path(p), "--style-path"))
    for p in os.environ.get("NPR_STYLE_PATH", "").split(os.pathsep):
        if p.strip():
            entries.append((Path(p.strip()), "NPR_STYLE_PATH"))
    return entries


def _signature(folder: Path | None) -> tuple:
    """(name, size, mtime) of a style folder's TOML and GLSL files: a parsed style is
    reused only while they are unchanged."""
    if folder is None:
        return ()
    return file_states(sorted([folder / STYLE_FILE, *folder.rglob("*.glsl")]))


class _LazyStyles(Mapping):
    """name -> Style, parsing each style the first time it is asked for."""

    def __init__(self, reg: "StyleRegistry") -> None:
        self._reg = reg

    def __getitem__(self, name: str) -> Style:
        return self._reg._load(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self._reg.names())

    def __len__(self) -> int:
        return len(self._reg._found)


class StyleRegistry:
    """The styles on a search path (see the module docs)."""

    def __init__(self, extra_paths: list | tuple = ()) -> None:
        self._found: dict[str, _Found] = {}
        self._loaded: dict[str, Style] = {}
        self._sigs: dict[str, tuple] = {}
        entries = style_search_path(extra_paths)
        for name, folder, error in _entry_point_folders():
            if error is None and not folder.is_dir():
                error = f"entry point's style folder {folder} not found"
            if error is not None:
                self._add(name, _Found(None, "entry point", error))
            else:
                entries.append((folder, "entry point"))
        for folder, origin in entries:
            if not folder.is_dir():
                if origin != "built-in":
                    raise StyleError(f"style folder not found: {folder}", origin, "check the path")
                continue
            candidates = [folder] if (folder / STYLE_FILE).is_file() else sorted(
                d for d in folder.iterdir()
                if d.is_dir() and not d.name.startswith(("_", ".")) and (d / STYLE_FILE).is_file())
            for d in candidates:
                self._add(d.name, _Found(d, origin))
        self.styles: Mapping[str, Style] = _LazyStyles(self)

    def _add(self, name: str, found: _Found) -> None:
        other = self._found.get(name)
        if other is not None:
            raise StyleError(f"style {name!r} is defined twice: {other.folder or other.origin} and "
                             f"{found.folder or found.origin}", found.origin, "rename one of the folders")
        self._found[name] = found

    def _load(self, name: str) -> Style:
        found = self._found[name]
        sig = _signature(found.folder)
        cached = self._loaded.get(name)
        if cached is not None and self._sigs.get(name) == sig:
            return cached
        if found.folder is None:
            style = Style(name=name, path=Path("."), origin=found.origin, error=found.error)
        else:
            style = load_style(found.folder, found.origin)     # first use, or its files changed
        self._loaded[name] = style
        self._sigs[name] = sig
        return style

    def names(self) -> list[str]:
        return sorted(self._found)

    def get(self, name: str) -> Style:
        """The style ``name``, checked: an unknown or broken style is a StyleError."""
        if name not in self._found:
            raise StyleError(f"unknown style {name!r}", "--style",
                             did_you_mean(name, self.names(), cutoff=0.5, listing="available: "))
        return self._load(name).check()


_REGISTRIES: dict[tuple, StyleRegistry] = {}


def registry(extra_paths: list | tuple = ()) -> StyleRegistry:
    """The registry of this search path (cached per path and ``$NPR_STYLE_PATH``)."""
    key = (tuple(str(p) for p in extra_paths), os.environ.get("NPR_STYLE_PATH", ""),
           os.environ.get("NPR_INCLUDE_PATH", ""))     # which includes a style may read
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
        if not os.path.lexists(p):
            raise PresetError(f"preset file not found: {ref}", "--preset", "check the path")
        return _load_preset_file(p)      # (a folder, a pipe or a device is named as what it is)
    for folder in preset_folders():
        f = folder / f"{ref}.toml"
        if f.is_file():
            return _load_preset_file(f)
    names = [x.name for x in list_presets()]
    raise PresetError(f"unknown preset {ref!r}", "--preset", did_you_mean(ref, names, cutoff=0.5,
                                                                          listing="available: "))


__all__ = ["Style", "StyleRegistry", "registry", "load_style", "Preset", "find_preset", "list_presets", "SCHEMA"]


# --------------------------------------------------------------------------- configuration

# shortcut keyword -> (section, key) for render(**options) and the CLI
OPTION_KEYS = {
    "size": ("render", "size"), "ssaa": ("render", "ssaa"), "background": ("render", "background"),
    "seed": ("render", "seed"), "crease_angle": ("render", "crease_angle"), "texture": ("render", "texture"),
    "crease_length": ("render", "crease_length"),
    "azimuth": ("camera", "azimuth"), "elevation": ("camera", "elevation"), "fov": ("camera", "fov"),
    "up": ("camera", "up"), "front": ("camera", "front"), "projection": ("camera", "projection"),
    "margin": ("camera", "margin"),
    "compress_level": ("output", "compress_level"), "layers": ("output", "layers"),
    "line_layers": ("output", "line_layers"),
}


def resolve_config(style: str | None = None, presets: Iterable[str] | str | None = None,
                   sets: Iterable[str] | dict | None = None, options: dict | None = None,
                   style_path: Iterable = ()) -> tuple[Any, Config, list[Layer]]:
    """Build the layered, validated configuration.  Returns (style, config, layers)."""
    reg = registry(tuple(style_path))
    if isinstance(presets, str):
        presets = [presets]
    loaded = [find_preset(p) for p in (presets or [])]
    set_layer = parse_set(list(sets)) if isinstance(sets, (list, tuple)) else dict(sets or {})
    opt_layer: dict = {}
    for k, v in (options or {}).items():
        if v is None:
            continue
        if k in ("params",) and isinstance(v, dict):
            opt_layer.setdefault("params", {}).update(v)
        elif k in OPTION_KEYS:
            sec, key = OPTION_KEYS[k]
            opt_layer.setdefault(sec, {})[key] = v
        elif k in SCHEMA and isinstance(v, dict):
            opt_layer.setdefault(k, {}).update(v)
        else:
            raise PresetError(f"unknown option {k!r}", "render options",
                              f"valid: {', '.join(sorted([*OPTION_KEYS, 'params', *SCHEMA]))}")
    # the style: explicit > --set style= > last preset naming one > default
    name, source = (style, "--style") if style else (set_layer.get("style"), "--set style")
    if name is None:
        for p in reversed(loaded):
            if p.style:
                name, source = p.style, str(p.path)
                break
    name = name or "toon"
    try:
        st = reg.get(name)
    except StyleError as exc:        # named where the name came from (a preset file, --set, --style)
        raise StyleError(exc.what, source if exc.where == "--style" else exc.where, exc.hint) from None
    layers = [Layer(f"style {st.name!r} defaults", st.defaults)]
    for p in loaded:
        # a preset made for another style lends its camera/light/render values,
        # and those of its params that this style also has
        strict = p.style in (None, st.name)
        data = validate_layer({k: v for k, v in p.data.items()}, str(p.path), st.params, st.name,
                              strict_params=strict)
        layers.append(Layer(str(p.path), resolve_paths(data, Path(p.path).resolve().parent, st.params)))
    layers.append(Layer("--set", validate_layer({k: v for k, v in set_layer.items() if k != "style"},
                                                "--set", st.params, st.name)))
    layers.append(Layer("command line", validate_layer(opt_layer, "command-line options", st.params, st.name)))
    return st, merge_layers(st.name, st.params, layers), layers
