"""Reading and validating batch manifests, and the manifest the MESHES form stands for.

Keys, views, output templates, presets and preset sections are checked here, before
anything renders; every error names the file, the table and the key.  The format is
described in docs/batch.md.
"""

from __future__ import annotations

import math
import os
import string
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from ..errors import PresetError, did_you_mean


MANIFEST_KEYS = ("description", "defaults", "jobs")


SECTION_KEYS = ("params", "camera", "light", "render", "outline", "output")


DEFAULTS_KEYS = ("preset", "style", "styles", "views", *SECTION_KEYS)


JOB_KEYS = ("name", "description", "meshes", "style", "styles", "preset", "views", *SECTION_KEYS)


VARIANT_KEYS = ("name", "style", "preset", *SECTION_KEYS)


VIEW_KEYS = ("frames", "start", "azimuths", "elevation")


TEMPLATE_FIELDS = ("mesh", "style", "frame", "azimuth", "elevation", "job")


DEFAULT_TEMPLATE = "{mesh}/{style}/frame_{frame:04d}.png"


@dataclass
class Overrides:
    """Settings from the command line, layered over the manifest."""

    presets: tuple = ()
    sets: dict = field(default_factory=dict)        # parsed --set (nested dict)
    options: dict = field(default_factory=dict)     # --size, --ssaa, --azimuth ...
    style_path: tuple = ()
    backend: str | None = None


def _err(what: str, where: str, hint: str | None = None) -> PresetError:
    return PresetError(what, where, hint)


def _check_keys(table: Any, valid: Iterable[str], path: str, where: str) -> dict:
    if not isinstance(table, dict):
        raise _err(f"{path or 'the manifest'} must be a table", where)
    valid = list(valid)
    for key in table:
        if key not in valid:
            kp = f"{path}.{key}" if path else key
            raise _err(f"unknown key {kp!r}", where, did_you_mean(key, valid, listing="valid keys: "))
    return table


def _str_list(value: Any, path: str, where: str, allow_tables: bool = False) -> list:
    if isinstance(value, str):
        return [value]
    if isinstance(value, list) and value and all(
            isinstance(v, str) or (allow_tables and isinstance(v, dict)) for v in value):
        return list(value)
    kind = "a string or a non-empty list of strings" + (" or tables" if allow_tables else "")
    raise _err(f"{path} must be {kind}", where)


def load_manifest(path: str | os.PathLike) -> tuple[dict, str, Path]:
    """Read a manifest file: (data, its name for messages, its folder)."""
    from ..config import read_toml

    p = Path(path)
    data = read_toml(p, "manifest")
    return data, str(p), p.resolve().parent


def shortcut_manifest(meshes: list[str], styles: list[str] | None, frames: int | None) -> dict:
    """The manifest that ``npr batch MESHES... --style S --frames N`` stands for."""
    job: dict = {"name": "batch", "meshes": list(meshes), "output": DEFAULT_TEMPLATE}
    if styles:
        job["styles"] = list(styles)
    if frames:
        job["views"] = {"frames": int(frames)}
    return {"jobs": [job]}


def _parse_views(views: Any, where: str, path: str) -> dict:
    _check_keys(views, VIEW_KEYS, path, where)
    out: dict = {"frames": None, "start": None, "azimuths": None, "elevations": None}

    def number(v, key, lo=None, hi=None):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise _err(f"{path}.{key} must be a number", where)
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise _err(f"{path}.{key} = {v} is outside [{lo}, {hi}]", where)
        return float(v)

    if "frames" in views:
        f = views["frames"]
        if isinstance(f, bool) or not isinstance(f, int) or not 1 <= f <= 100000:
            raise _err(f"{path}.frames must be an integer in 1..100000", where)
        out["frames"] = f
    if "start" in views:
        out["start"] = number(views["start"], "start")
    if "azimuths" in views:
        a = views["azimuths"]
        if isinstance(a, (int, float)) and not isinstance(a, bool):
            a = [a]
        if not isinstance(a, list) or not a:
            raise _err(f"{path}.azimuths must be a non-empty list of numbers", where)
        out["azimuths"] = [number(x, "azimuths") for x in a]
    if "elevation" in views:
        e = views["elevation"]
        e = e if isinstance(e, list) else [e]
        if not e:
            raise _err(f"{path}.elevation must be a number or a non-empty list", where)
        out["elevations"] = [number(x, "elevation", -90.0, 90.0) for x in e]
    if out["frames"] is not None and out["azimuths"] is not None:
        raise _err(f"{path} gives both frames and azimuths", where,
                   "use frames = N (a turntable) or azimuths = [...], not both")
    if out["start"] is not None and out["azimuths"] is not None:
        raise _err(f"{path}.start only applies to frames", where, "drop start or use frames = N")
    return out


def _merge_views(base: dict | None, top: dict | None) -> dict:
    if not base:
        return dict(top or {"frames": None, "start": None, "azimuths": None, "elevations": None})
    if not top:
        return dict(base)
    out = dict(base)
    for k, v in top.items():
        if v is not None:
            out[k] = v
    if top.get("azimuths") is not None:
        out["frames"] = out["start"] = None
    if top.get("frames") is not None:
        out["azimuths"] = None
    return out


def _check_template(template: Any, where: str, path: str) -> str:
    from ..output import IMAGE_FORMATS

    if not isinstance(template, str) or not template.strip():
        raise _err(f"{path} must be a file name template string", where,
                   f"e.g. output = {DEFAULT_TEMPLATE!r}")
    fields = ", ".join("{" + f + "}" for f in TEMPLATE_FIELDS)
    try:
        parsed = list(string.Formatter().parse(template))
    except ValueError as exc:
        raise _err(f"bad output template {template!r} ({exc})", where,
                   f"write fields as {{name}} and literal braces as {{{{ }}}}; fields: {fields}") from None
    for _, name, _spec, _conv in parsed:
        if name is None:
            continue
        if name not in TEMPLATE_FIELDS:
            # did_you_mean quotes the name ('mesh'); a template writes a field as {mesh}
            close = did_you_mean(name, TEMPLATE_FIELDS)
            for f in TEMPLATE_FIELDS:
                close = close.replace(repr(f), "{" + f + "}")
            hint = (close + " " if close else "") + f"fields: {fields}"
            raise _err(f"unknown field {{{name}}} in output template {template!r}", f"{where} ({path})", hint)
    try:
        sample = template.format(mesh="m", style="s", frame=0, azimuth=0.0, elevation=0.0, job="j")
    except (ValueError, TypeError, KeyError, IndexError) as exc:
        raise _err(f"bad output template {template!r} ({exc})", f"{where} ({path})",
                   "frame is an integer ({frame:04d}); azimuth and elevation are numbers ({azimuth:.0f})") from None
    suffix = Path(sample).suffix.lower()
    if suffix not in IMAGE_FORMATS:
        raise _err(f"output template {template!r} does not end in an image format", f"{where} ({path})",
                   f"end it in one of {', '.join(sorted(IMAGE_FORMATS))}")
    return template


def _resolve_preset_refs(refs: list[str], base: Path) -> list[str]:
    out = []
    for ref in refs:
        if ref.endswith(".toml") or "/" in ref or os.sep in ref:
            p = Path(ref).expanduser()
            out.append(str(p if p.is_absolute() else (base / p)))
        else:
            out.append(ref)
    return out


def _split_sections(table: dict, where: str, path: str, template_ok: bool) -> tuple[dict, str | None]:
    """The preset sections of a manifest table, and its output template if any."""
    sections: dict = {}
    template = None
    for sec in SECTION_KEYS:
        if sec not in table:
            continue
        value = table[sec]
        if sec == "output" and isinstance(value, str) and template_ok:
            template = value
            continue
        if not isinstance(value, dict):
            hint = "output is a template string or a table of output settings" if sec == "output" else None
            raise _err(f"{path + '.' if path else ''}{sec} must be a table", where, hint)
        value = dict(value)
        if sec == "output" and "path" in value:
            if not template_ok:
                raise _err(f"{path}.output.path is not allowed here", where, "set the template in the job")
            template = value.pop("path")
        sections[sec] = value
    return sections, template


class _Layer:
    """One manifest table's preset sections, checked against the styles it applies to."""

    def __init__(self, sections: dict, where: str, strict: bool = False):
        self.sections = sections
        self.where = where
        self.strict = strict


def _validate_layer_for(layer: _Layer, style) -> dict:
    from ..config import validate_layer

    validate_layer(layer.sections, layer.where, style.params, style.name, strict_params=layer.strict)
    params = layer.sections.get("params")
    out = {k: dict(v) for k, v in layer.sections.items() if k != "params"}
    if params:
        kept = {k: v for k, v in params.items() if k in style.params}
        if kept:
            out["params"] = kept
    return out


def _check_params_used(layer: _Layer, styles: list) -> None:
    params = layer.sections.get("params") or {}
    known: dict[str, None] = {}
    for st in styles:
        for k in st.params:
            known.setdefault(k, None)
    for k in params:
        if k not in known:
            close = did_you_mean(k, known)
            hint = ((close + " " if close else "") + "parameters of "
                    + ", ".join(sorted({s.name for s in styles})) + ": " + (", ".join(known) or "none"))
            raise _err(f"unknown key 'params.{k}' (no style of this batch has it)", layer.where, hint)
