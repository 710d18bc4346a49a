"""Reading and validating batch manifests, and the manifest the MESHES form stands for.

Keys, views, output templates, presets and preset sections are checked here, before
anything renders; every error names the file, the table and the key.  The format is
described in docs/batch.md (The manifest).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from ..errors import NprError, PresetError, did_you_mean
from .meshes import expand_meshes

MANIFEST_KEYS = ("description", "defaults", "jobs")


SECTION_KEYS = ("params", "camera", "light", "render", "outline", "output")


DEFAULTS_KEYS = ("preset", "style", "styles", "views", "layers", *SECTION_KEYS)


JOB_KEYS = ("name", "description", "meshes", "style", "styles", "preset", "views", "layers", *SECTION_KEYS)


VARIANT_KEYS = ("name", "style", "preset", *SECTION_KEYS)


VIEW_KEYS = ("frames", "start", "azimuths", "elevation", "random", "seed", "elevation_range", "distance_jitter")
RANDOM_KEYS = ("seed", "elevation_range", "distance_jitter")
EMPTY_VIEWS = {"frames": None, "start": None, "azimuths": None, "elevations": None, "random": None, "seed": None,
               "elevation_range": None, "distance_jitter": None}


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
    out: dict = dict(EMPTY_VIEWS)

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
    if "random" in views:
        r = views["random"]
        if isinstance(r, bool) or not isinstance(r, int) or not 1 <= r <= 100000:
            raise _err(f"{path}.random must be an integer in 1..100000 (views per mesh)", where)
        out["random"] = r
        clash = [k for k in ("frames", "start", "azimuths", "elevation") if k in views]
        if clash:
            raise _err(f"{path} gives both random and {', '.join(clash)}", where,
                       "random views take elevation_range = [lo, hi], seed and distance_jitter")
    if "seed" in views:
        sd = views["seed"]
        if isinstance(sd, bool) or not isinstance(sd, int) or not 0 <= sd < 2**63:
            raise _err(f"{path}.seed must be a non-negative integer", where)
        out["seed"] = sd
    if "elevation_range" in views:
        er = views["elevation_range"]
        if not (isinstance(er, list) and len(er) == 2):
            raise _err(f"{path}.elevation_range must be [lowest, highest] in degrees", where)
        lo, hi = (number(x, "elevation_range", -90.0, 90.0) for x in er)
        if lo > hi:
            raise _err(f"{path}.elevation_range = [{lo:g}, {hi:g}] is upside down", where, "give [lowest, highest]")
        out["elevation_range"] = (lo, hi)
    if "distance_jitter" in views:
        out["distance_jitter"] = number(views["distance_jitter"], "distance_jitter", 0.0, 0.5)
    if out["random"] is None:
        given = [k for k in RANDOM_KEYS if k in views]
        if given:
            raise _err(f"{path}.{given[0]} only applies to random views", where, "add random = N (views per mesh)")
    if out["frames"] is not None and out["azimuths"] is not None:
        raise _err(f"{path} gives both frames and azimuths", where,
                   "use frames = N (a turntable) or azimuths = [...], not both")
    if out["start"] is not None and out["azimuths"] is not None:
        raise _err(f"{path}.start only applies to frames", where, "drop start or use frames = N")
    return out


def _merge_views(base: dict | None, top: dict | None) -> dict:
    if not base:
        return dict(top or EMPTY_VIEWS)
    if not top:
        return dict(base)
    out = dict(base)
    if top.get("random") is not None:       # random views replace a turntable's, and back
        out.update({k: None for k in ("frames", "start", "azimuths", "elevations")})
    elif any(top.get(k) is not None for k in ("frames", "azimuths", "elevations")):
        out.update({k: None for k in ("random", *RANDOM_KEYS)})
    for k, v in top.items():
        if v is not None:
            out[k] = v
    if top.get("azimuths") is not None:
        out["frames"] = out["start"] = None
    if top.get("frames") is not None:
        out["azimuths"] = None
    return out


TEMPLATE_SAMPLES = {"mesh": "m", "style": "s", "frame": 0, "azimuth": 0.0, "elevation": 0.0, "job": "j"}


def _check_template(template: Any, where: str, path: str) -> str:
    from ..output import IMAGE_FORMATS
    from ..templates import check_template

    return check_template(template, TEMPLATE_SAMPLES, where=where, key=path, suffixes=IMAGE_FORMATS,
                          example=DEFAULT_TEMPLATE,
                          spec_hint="frame is an integer ({frame:04d}); azimuth and elevation are numbers "
                                    "({azimuth:.0f})")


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
    if "layers" in table:       # `layers = true`: output.layers, the frames' masks and maps
        if not isinstance(table["layers"], bool):
            raise _err(f"{path + '.' if path else ''}layers must be true or false", where)
        sections.setdefault("output", {})["layers"] = table["layers"]
    return sections, template


class Layer:
    """One manifest table's preset sections, checked against the styles it applies to."""

    def __init__(self, sections: dict, where: str, strict: bool = False, base: Path | None = None):
        self.sections = sections
        self.where = where
        self.strict = strict
        self.base = base          # file paths in it are relative to this folder (the manifest's)

    def for_style(self, style) -> dict:
        """The sections for ``style``: validated, with only the parameters it has, and file
        paths (textures, image screens) made absolute against ``base``."""
        from ..config import resolve_paths, validate_layer

        validate_layer(self.sections, self.where, style.params, style.name, strict_params=self.strict)
        params = self.sections.get("params")
        out = {k: dict(v) for k, v in self.sections.items() if k != "params"}
        if params:
            kept = {k: v for k, v in params.items() if k in style.params}
            if kept:
                out["params"] = kept
        return resolve_paths(out, self.base, style.params) if self.base is not None else out


def _check_params_used(layer: Layer, styles: list) -> None:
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


@dataclass
class Variant:
    """One style entry of a job, checked: its {style} label, style, preset chain and own sections."""

    label: str
    style: Any              # the registry's Style
    presets: list[str]
    layer: Layer


@dataclass
class Job:
    """One [[jobs]] table, checked: its mesh files, output template, views and styles."""

    name: str
    where: str
    meshes: list[Path]
    template: str
    views: dict             # frames, start, azimuths, elevations (None where not given)
    layer: Layer
    variants: list[Variant]


@dataclass
class Manifest:
    """A checked manifest: the layers over every job ([defaults], --set) and the jobs."""

    defaults: Layer
    cli: Layer
    jobs: list[Job]


def parse_manifest(data: dict, source: str, base: Path, ov: Overrides) -> Manifest:
    """Check a manifest (``base``: its resolved folder) and expand its mesh globs; raises
    PresetError naming the file, the table and the key.  Nothing is rendered."""
    from ..registry import resolve_config

    _check_keys(data, MANIFEST_KEYS, "", source)
    defaults = _check_keys(data.get("defaults", {}), DEFAULTS_KEYS, "defaults", source)
    jobs = data.get("jobs")
    if not isinstance(jobs, list) or not jobs or not all(isinstance(j, dict) for j in jobs):
        raise _err("the manifest has no [[jobs]]", source,
                   'add at least one [[jobs]] table with meshes = ["..."]')
    dwhere = f"{source} [defaults]"
    d_sections, d_template = _split_sections(defaults, dwhere, "defaults", True)
    if d_template is not None:
        _check_template(d_template, dwhere, "defaults.output")
    d_presets = _resolve_preset_refs(_str_list(defaults["preset"], "defaults.preset", dwhere), base) \
        if "preset" in defaults else []
    d_views = _parse_views(defaults["views"], dwhere, "defaults.views") if "views" in defaults else None
    d_styles = None
    if "styles" in defaults or "style" in defaults:
        if "styles" in defaults and "style" in defaults:
            raise _err("defaults gives both style and styles", dwhere, "use one")
        key = "styles" if "styles" in defaults else "style"
        d_styles = _str_list(defaults[key], f"defaults.{key}", dwhere, allow_tables=True)
    d_layer = Layer(d_sections, dwhere, base=base)
    cli_layer = Layer({k: v for k, v in ov.sets.items() if k != "style"}, "--set", base=Path.cwd())
    if "style" in ov.sets:
        raise _err("--set style= does not apply to a batch", "--set", "give styles in the manifest or with --style")

    parsed_jobs: list[Job] = []
    all_styles = []
    names: set[str] = set()
    for j, job in enumerate(jobs):
        jname = job.get("name", f"job{j + 1}")
        jwhere = f"{source} [[jobs]] #{j + 1}" + (f" ({jname!r})" if "name" in job else "")
        _check_keys(job, JOB_KEYS, f"jobs[{j}]", jwhere)
        if not isinstance(jname, str) or not jname.strip():
            raise _err(f"jobs[{j}].name must be a non-empty string", jwhere)
        if jname in names:
            raise _err(f"two jobs are named {jname!r}", jwhere, "give each job its own name")
        names.add(jname)
        if "meshes" not in job:
            raise _err(f"jobs[{j}] has no meshes", jwhere, 'add meshes = ["models/**/*.obj"]')
        patterns = _str_list(job["meshes"], f"jobs[{j}].meshes", jwhere)
        meshes = expand_meshes(patterns, base, jwhere)
        j_sections, j_template = _split_sections(job, jwhere, f"jobs[{j}]", True)
        template = j_template if j_template is not None else (d_template or DEFAULT_TEMPLATE)
        _check_template(template, jwhere, f"jobs[{j}].output")
        j_presets = _resolve_preset_refs(_str_list(job["preset"], f"jobs[{j}].preset", jwhere), base) \
            if "preset" in job else []
        views = _merge_views(d_views, _parse_views(job["views"], jwhere, f"jobs[{j}].views")
                             if "views" in job else None)
        if "styles" in job and "style" in job:
            raise _err(f"jobs[{j}] gives both style and styles", jwhere, "use one")
        if "styles" in job or "style" in job:
            key = "styles" if "styles" in job else "style"
            entries = _str_list(job[key], f"jobs[{j}].{key}", jwhere, allow_tables=True)
        else:
            entries = d_styles or [None]
        j_layer = Layer(j_sections, jwhere, base=base)
        variants: list[Variant] = []
        labels: set[str] = set()
        for v, entry in enumerate(entries):
            vwhere = f"{jwhere} styles[{v}]"
            if isinstance(entry, dict):
                _check_keys(entry, VARIANT_KEYS, f"jobs[{j}].styles[{v}]", vwhere)
                v_style = entry.get("style")
                if v_style is not None and not isinstance(v_style, str):
                    raise _err(f"jobs[{j}].styles[{v}].style must be a string", vwhere)
                v_presets = _resolve_preset_refs(
                    _str_list(entry["preset"], f"jobs[{j}].styles[{v}].preset", vwhere), base) \
                    if "preset" in entry else []
                v_sections, _ = _split_sections(entry, vwhere, f"jobs[{j}].styles[{v}]", False)
                v_label = entry.get("name")
            else:
                v_style, v_presets, v_sections, v_label = entry, [], {}, None
            presets = [*d_presets, *j_presets, *v_presets, *ov.presets]
            try:
                st, _, _ = resolve_config(v_style, presets, None, None, ov.style_path)
            except NprError as exc:
                here = vwhere if entry is not None else jwhere
                if exc.where in presets:     # the preset file that is wrong, and who names it
                    here = f"{exc.where} (a preset of {here})"
                raise _err(exc.what, here, exc.hint) from None
            label = v_label or (v_presets[-1] if v_presets and v_style is None else st.name)
            label = Path(label).stem if label.endswith(".toml") else label
            if not isinstance(label, str) or not label:
                raise _err(f"jobs[{j}].styles[{v}].name must be a non-empty string", vwhere)
            if label in labels:
                raise _err(f"two styles of the job are labelled {label!r}", vwhere,
                           "give the table a distinct name = \"...\"")
            labels.add(label)
            v_layer = Layer(v_sections, vwhere, strict=True, base=base)
            variants.append(Variant(label, st, presets, v_layer))
            all_styles.append(st)
        parsed_jobs.append(Job(jname, jwhere, meshes, template, views, j_layer, variants))

    _check_params_used(d_layer, all_styles)
    _check_params_used(cli_layer, all_styles)
    for pj in parsed_jobs:
        _check_params_used(pj.layer, [v.style for v in pj.variants])
    return Manifest(d_layer, cli_layer, parsed_jobs)
