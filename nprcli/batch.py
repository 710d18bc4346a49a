"""Batch rendering: manifests, items, shards, resume, a crash-tolerant worker pool, Dask.

A batch is a list of *items*, one per (mesh, style, view), each writing one image:

    manifest (TOML) --> plan: validated items, output paths, one resolved
                        configuration ("spec") per (job, style)
                    --> shard K/N: a contiguous slice of the ordered items
                    --> resume: drop items whose image and record are valid
                    --> tasks: the items of one mesh (chunked), so a worker
                        loads each mesh once and renders all its styles/views
                    --> runner: local worker processes (spawned, one GL context
                        each) or a Dask cluster; results per item
                    --> batch-report.json (every item: rendered/skipped/failed)

Every image is written atomically (temp file + rename) and then its *record*
(the JSON sidecar ``frame.png.json``, or the hidden ``.frame.png.npr.json`` when
``output.sidecar`` is off) is written atomically too.  The record holds a hash of
the resolved configuration, the mesh's sha256 (and size/mtime, so an unchanged
mesh is not re-hashed) and the view, so ``--resume`` skips exactly the frames
that are finished and still match.

Test hooks (for the test suite only; they do nothing unless set):

* ``NPR_BATCH_TEST_CRASH=STEM`` -- a worker process calls ``os._exit(86)`` when
  it starts a task for the mesh whose file stem is STEM (a simulated driver
  crash).  With ``NPR_BATCH_TEST_CRASH_ONCE=FILE`` it crashes only while FILE
  does not exist (it creates FILE first), so the retry succeeds.
* ``NPR_BATCH_TEST_DELAY=SECONDS`` -- sleep that long before each frame.
"""

from __future__ import annotations

import difflib
import glob as _glob
import hashlib
import json
import math
import os
import string
import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from .errors import BackendError, NprError, PresetError

MANIFEST_KEYS = ("description", "defaults", "jobs")
SECTION_KEYS = ("params", "camera", "light", "render", "outline", "output")
DEFAULTS_KEYS = ("preset", "style", "styles", "views", *SECTION_KEYS)
JOB_KEYS = ("name", "description", "meshes", "style", "styles", "preset", "views", *SECTION_KEYS)
VARIANT_KEYS = ("name", "style", "preset", *SECTION_KEYS)
VIEW_KEYS = ("frames", "start", "azimuths", "elevation")
TEMPLATE_FIELDS = ("mesh", "style", "frame", "azimuth", "elevation", "job")
DEFAULT_TEMPLATE = "{mesh}/{style}/frame_{frame:04d}.png"
REPORT_NAME = "batch-report.json"
RECORD_KEY = "batch"

# --------------------------------------------------------------------------- data


@dataclass(slots=True)
class Item:
    """One image to render."""

    id: int                 # position in the full ordered item list (stable across shards)
    job: str
    mesh: str               # absolute path
    mesh_label: str         # {mesh}
    mesh_display: str       # the path as the manifest's folder sees it
    style_label: str        # {style}
    spec: int               # index into Plan.specs
    frame: int
    azimuth: float
    elevation: float
    output: str             # absolute path

    def payload(self) -> dict:
        return {"id": self.id, "job": self.job, "style": self.style_label, "spec": self.spec,
                "frame": self.frame, "azimuth": self.azimuth, "elevation": self.elevation,
                "output": self.output}


@dataclass
class Spec:
    """A resolved (job, style) configuration: what a worker passes to ``Renderer``."""

    label: str
    style: str
    presets: list[str]
    sets: dict
    options: dict
    config_hash: str
    size: tuple[int, int]
    sidecar: bool

    def renderer_args(self) -> dict:
        return {"style": self.style, "preset": list(self.presets), "set": self.sets,
                "options": dict(self.options)}


@dataclass
class Overrides:
    """Settings from the command line, layered over the manifest."""

    presets: tuple = ()
    sets: dict = field(default_factory=dict)        # parsed --set (nested dict)
    options: dict = field(default_factory=dict)     # --size, --ssaa, --azimuth ...
    style_path: tuple = ()
    backend: str | None = None


@dataclass
class Plan:
    source: str
    base: Path                  # globs and relative preset paths resolve here
    root: Path                  # relative output templates resolve here
    items: list[Item]
    specs: list[Spec]
    jobs: list[str]
    style_path: tuple = ()
    backend: str | None = None

    @property
    def default_report(self) -> Path:
        return self.root / REPORT_NAME

    def meshes(self) -> list[str]:
        seen: dict[str, None] = {}
        for it in self.items:
            seen.setdefault(it.mesh, None)
        return list(seen)


# --------------------------------------------------------------------------- helpers


def _err(what: str, where: str, hint: str | None = None) -> PresetError:
    return PresetError(what, where, hint)


def _check_keys(table: Any, valid: Iterable[str], path: str, where: str) -> dict:
    if not isinstance(table, dict):
        raise _err(f"{path or 'the manifest'} must be a table", where)
    valid = list(valid)
    for key in table:
        if key not in valid:
            kp = f"{path}.{key}" if path else key
            close = difflib.get_close_matches(key, valid, n=1)
            hint = (f"did you mean {close[0]!r}? " if close else "") + "valid keys: " + ", ".join(valid)
            raise _err(f"unknown key {kp!r}", where, hint)
    return table


def _str_list(value: Any, path: str, where: str, allow_tables: bool = False) -> list:
    if isinstance(value, str):
        return [value]
    if isinstance(value, list) and value and all(
            isinstance(v, str) or (allow_tables and isinstance(v, dict)) for v in value):
        return list(value)
    kind = "a string or a non-empty list of strings" + (" or tables" if allow_tables else "")
    raise _err(f"{path} must be {kind}", where)


def error_line(exc: BaseException) -> str:
    """One line describing a failure, as the report records it."""
    if isinstance(exc, NprError):
        return exc.line()
    msg = " ".join(str(exc).split())[:300]
    return f"internal failure ({type(exc).__name__}{': ' + msg if msg else ''})"


def config_hash(config) -> str:
    """sha256 of a resolved configuration (every section, as JSON with sorted keys)."""
    from .output import _json_default

    text = json.dumps(config.as_dict(), sort_keys=True, separators=(",", ":"), default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()


def record_path(output: str | Path, sidecar: bool) -> Path:
    """Where the resume record of ``output`` lives: its sidecar, or a hidden file."""
    p = Path(output)
    return p.with_name(p.name + ".json") if sidecar else p.with_name(f".{p.name}.npr.json")


def parse_shard(spec: str | None) -> tuple[int, int] | None:
    """``"2/3"`` -> (2, 3); None -> None.  K is 1-based."""
    if spec is None or str(spec).strip() == "":
        return None
    text = str(spec).strip()
    k, sep, n = text.partition("/")
    try:
        ki, ni = int(k), int(n)
    except ValueError:
        ki = ni = 0
    if not sep or ni < 1 or not 1 <= ki <= ni:
        raise PresetError(f"--shard {text!r} is not K/N with 1 <= K <= N", "--shard",
                          "write e.g. --shard 2/8 (the second of eight shards)")
    return ki, ni


def select_shard(items: list, k: int, n: int) -> list:
    """Shard K of N: a contiguous slice of the ordered items, sizes differing by at most one.

    The item order is deterministic (jobs, then meshes sorted, then styles and
    views), so shards 1..N of the same manifest cover every item exactly once,
    and a mesh's items stay together (at most two shards load one mesh).
    """
    total = len(items)
    return items[(k - 1) * total // n: k * total // n]


def worker_devices(n_workers: int, devices: list) -> list:
    """The device of each worker: round-robin over ``devices`` ([None] = the default one)."""
    devices = list(devices) or [None]
    return [devices[i % len(devices)] for i in range(n_workers)]


def default_workers(devices: list | None = None) -> int:
    """One worker per core; with an explicit device list, one per device."""
    if devices and any(d is not None for d in devices):
        return len(devices)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def cpu_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover
        return max(1, os.cpu_count() or 1)


# --------------------------------------------------------------------------- manifest


def load_manifest(path: str | os.PathLike) -> tuple[dict, str, Path]:
    """Read a manifest file: (data, its name for messages, its folder)."""
    from .config import read_toml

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
    from .output import IMAGE_FORMATS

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
            close = difflib.get_close_matches(name, TEMPLATE_FIELDS, n=1)
            hint = (f"did you mean {{{close[0]}}}? " if close else "") + f"fields: {fields}"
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


def _expand_meshes(patterns: list[str], base: Path, where: str) -> list[Path]:
    from .mesh import MESH_FORMATS

    found: dict[str, Path] = {}
    for pat in patterns:
        expanded = os.path.expanduser(pat)
        is_abs = os.path.isabs(expanded)
        if _glob.has_magic(expanded):
            if is_abs:
                hits = _glob.glob(expanded, recursive=True)
            else:
                hits = [str(base / h) for h in _glob.glob(expanded, root_dir=str(base), recursive=True)]
            files = sorted(h for h in hits if os.path.isfile(h) and Path(h).suffix.lower() in MESH_FORMATS)
            if not files:
                raise _err(f"meshes pattern {pat!r} matches no mesh files", where,
                           f"looked in {base}; mesh formats: {', '.join(MESH_FORMATS)}")
        else:
            p = Path(expanded) if is_abs else base / expanded
            if not p.exists():
                raise _err(f"mesh file not found: {pat}", where, f"paths are relative to {base}")
            if p.is_dir():
                raise _err(f"mesh path is a folder: {pat}", where, f"use a glob, e.g. '{pat.rstrip('/')}/**/*.obj'")
            if p.suffix.lower() not in MESH_FORMATS:
                raise _err(f"unsupported mesh format {p.suffix or '(none)'!r}: {pat}", where,
                           f"use one of {', '.join(MESH_FORMATS)}")
            files = [str(p)]
        for f in files:
            rp = Path(os.path.abspath(f))
            found.setdefault(str(rp), rp)
    return list(found.values())


def _display(path: Path, base: Path) -> str:
    try:
        return path.relative_to(base).as_posix()
    except ValueError:
        return str(path)


def _mesh_labels(paths: list[Path], base: Path) -> dict[str, str]:
    """{mesh}: the file stem, made unique where two files share one."""
    labels = {str(p): p.stem for p in paths}

    def clashes():
        seen: dict[str, list[str]] = {}
        for k, v in labels.items():
            seen.setdefault(v, []).append(k)
        return [ks for ks in seen.values() if len(ks) > 1]

    for keep_suffix in (False, True):
        groups = clashes()
        if not groups:
            break
        for keys in groups:
            for k in keys:
                rel = _display(Path(k), base).lstrip("/")
                suffix = Path(rel).suffix
                if keep_suffix:
                    rel = rel[: -len(suffix)] + "_" + suffix[1:] if suffix else rel
                elif suffix:
                    rel = rel[: -len(suffix)]
                labels[k] = rel.replace("/", "_")
    return labels


def _deep_merge(layers: list[dict]) -> dict:
    out: dict = {}
    for layer in layers:
        for sec, values in layer.items():
            out.setdefault(sec, {}).update(values)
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
    from .config import validate_layer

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
            close = difflib.get_close_matches(k, list(known), n=1)
            hint = ((f"did you mean {close[0]!r}? " if close else "") + "parameters of "
                    + ", ".join(sorted({s.name for s in styles})) + ": " + (", ".join(known) or "none"))
            raise _err(f"unknown key 'params.{k}' (no style of this batch has it)", layer.where, hint)


def make_plan(data: dict, source: str, base: Path, root: Path | None = None,
              overrides: Overrides | None = None) -> Plan:
    """Validate a manifest and expand it into items.  Raises PresetError before any rendering."""
    from .camera import turntable_azimuths
    from .renderer import resolve_config

    ov = overrides or Overrides()
    base = Path(base).resolve()
    root = Path(root).resolve() if root is not None else base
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
    d_layer = _Layer(d_sections, dwhere)
    cli_layer = _Layer({k: v for k, v in ov.sets.items() if k != "style"}, "--set")
    if "style" in ov.sets:
        raise _err("--set style= does not apply to a batch", "--set", "give styles in the manifest or with --style")

    specs: list[Spec] = []
    spec_index: dict[str, int] = {}
    parsed_jobs = []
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
        meshes = _expand_meshes(patterns, base, jwhere)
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
        j_layer = _Layer(j_sections, jwhere)
        variants = []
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
                raise _err(exc.what, vwhere if entry is not None else jwhere, exc.hint) from None
            label = v_label or (v_presets[-1] if v_presets and v_style is None else st.name)
            label = Path(label).stem if label.endswith(".toml") else label
            if not isinstance(label, str) or not label:
                raise _err(f"jobs[{j}].styles[{v}].name must be a non-empty string", vwhere)
            if label in labels:
                raise _err(f"two styles of the job are labelled {label!r}", vwhere,
                           "give the table a distinct name = \"...\"")
            labels.add(label)
            v_layer = _Layer(v_sections, vwhere, strict=True)
            variants.append((label, st, presets, v_layer))
            all_styles.append(st)
        parsed_jobs.append((jname, jwhere, meshes, template, views, j_layer, variants))

    _check_params_used(d_layer, all_styles)
    _check_params_used(cli_layer, all_styles)
    for jname, jwhere, meshes, template, views, j_layer, variants in parsed_jobs:
        _check_params_used(j_layer, [v[1] for v in variants])

    # resolve each (job, style) into a spec; expand views
    job_variants = []
    for jname, jwhere, meshes, template, views, j_layer, variants in parsed_jobs:
        resolved = []
        for label, st, presets, v_layer in variants:
            layers = [_validate_layer_for(layer, st) for layer in (d_layer, j_layer, v_layer, cli_layer)]
            sets = _deep_merge(layers)
            try:
                st2, cfg, _ = resolve_config(st.name, presets, sets, ov.options, ov.style_path)
            except NprError as exc:
                raise _err(exc.what, exc.where or v_layer.where, exc.hint) from None
            h = config_hash(cfg)
            key = json.dumps([label, h, presets, sets, ov.options], sort_keys=True, default=str)
            if key not in spec_index:
                spec_index[key] = len(specs)
                specs.append(Spec(label=label, style=st2.name, presets=list(presets), sets=sets,
                                  options=dict(ov.options), config_hash=h, size=tuple(cfg.render["size"]),
                                  sidecar=bool(cfg.output["sidecar"])))
            az = views.get("azimuths")
            if az is None:
                if views.get("frames"):
                    start = views["start"] if views.get("start") is not None else cfg.camera["azimuth"]
                    az = turntable_azimuths(views["frames"], start)
                else:
                    az = [cfg.camera["azimuth"]]
            el = views.get("elevations") or [cfg.camera["elevation"]]
            poses = [(e, a) for e in el for a in az]
            resolved.append((label, spec_index[key], poses))
        job_variants.append((jname, jwhere, meshes, template, resolved))

    all_meshes: dict[str, Path] = {}
    for _, _, meshes, _, _ in job_variants:
        for m in meshes:
            all_meshes.setdefault(str(m), m)
    labels = _mesh_labels(list(all_meshes.values()), base)

    items: list[Item] = []
    outputs: dict[str, Item] = {}
    for mesh in all_meshes:
        mpath = all_meshes[mesh]
        for jname, jwhere, meshes, template, resolved in job_variants:
            if mpath not in meshes:
                continue
            for label, sid, poses in resolved:
                for frame, (el, az) in enumerate(poses):
                    name = template.format(mesh=labels[mesh], style=label, frame=frame, azimuth=az,
                                           elevation=el, job=jname)
                    out = Path(name).expanduser()
                    out = Path(os.path.abspath(out if out.is_absolute() else root / out))
                    it = Item(id=len(items), job=jname, mesh=mesh, mesh_label=labels[mesh],
                              mesh_display=_display(mpath, base), style_label=label, spec=sid, frame=frame,
                              azimuth=float(az), elevation=float(el), output=str(out))
                    other = outputs.get(it.output)
                    if other is not None:
                        raise _err(f"two items write the same file {_display(out, root)}", jwhere,
                                   f"(job {other.job!r}, {other.mesh_display}, {other.style_label}, frame "
                                   f"{other.frame}) and (job {jname!r}, {it.mesh_display}, {label}, frame "
                                   f"{frame}): put {{mesh}}, {{style}}, {{frame}} (and {{job}}) in the template")
                    outputs[it.output] = it
                    items.append(it)
    return Plan(source=source, base=base, root=root, items=items, specs=specs,
                jobs=[j[0] for j in job_variants], style_path=tuple(ov.style_path), backend=ov.backend)


# --------------------------------------------------------------------------- resume


class _MeshHashes:
    def __init__(self):
        self._lock = threading.Lock()
        self._cache: dict[str, str | None] = {}

    def get(self, path: str) -> str | None:
        with self._lock:
            if path in self._cache:
                return self._cache[path]
        from .mesh import file_sha256

        try:
            h = file_sha256(path)
        except OSError:
            h = None
        with self._lock:
            self._cache[path] = h
        return h


def _image_ok(path: str, size: tuple[int, int]) -> bool:
    from PIL import Image

    try:
        with Image.open(path) as im:
            if tuple(im.size) != tuple(size):
                return False
            im.verify()
        return True
    except Exception:
        return False


def item_done(item: Item, spec: Spec, hashes: _MeshHashes | None = None) -> bool:
    """True when ``item``'s image exists, is a valid image of the right size, and its
    record matches the configuration, the mesh and the view."""
    try:
        rec = json.loads(record_path(item.output, spec.sidecar).read_text())[RECORD_KEY]
        if rec["config_sha256"] != spec.config_hash or int(rec["frame"]) != item.frame:
            return False
        if abs(float(rec["azimuth"]) - item.azimuth) > 1e-6 or abs(float(rec["elevation"]) - item.elevation) > 1e-6:
            return False
        if rec.get("file") not in (None, Path(item.output).name):
            return False
        st = os.stat(item.mesh)
        if not (rec.get("mesh_size") == st.st_size and rec.get("mesh_mtime_ns") == st.st_mtime_ns):
            if (hashes or _MeshHashes()).get(item.mesh) != rec.get("mesh_sha256"):
                return False
    except (OSError, ValueError, KeyError, TypeError):
        return False
    return _image_ok(item.output, spec.size)


def completed_items(plan: Plan, items: list[Item], threads: int = 8) -> set[int]:
    """Ids of the items that ``--resume`` skips."""
    hashes = _MeshHashes()

    def check(it):
        return it.id if item_done(it, plan.specs[it.spec], hashes) else None

    if not items:
        return set()
    with ThreadPoolExecutor(max_workers=max(1, min(threads, len(items)))) as ex:
        return {i for i in ex.map(check, items) if i is not None}


def clean_partials(plan: Plan, items: list[Item]) -> int:
    """Remove temporary ``.NAME.*.part`` files left by a killed run (only this run's items)."""
    by_dir: dict[str, set[str]] = {}
    for it in items:
        out = Path(it.output)
        names = by_dir.setdefault(str(out.parent), set())
        names.add(out.name)
        names.add(record_path(out, plan.specs[it.spec].sidecar).name)
    removed = 0
    for folder, names in by_dir.items():
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for e in entries:
            n = e.name
            if n.startswith(".") and n.endswith(".part") and n[1:-5].rsplit(".", 1)[0] in names:
                try:
                    os.unlink(e.path)
                    removed += 1
                except OSError:
                    pass
    return removed


# --------------------------------------------------------------------------- tasks


@dataclass
class Task:
    id: int
    mesh: str
    items: list[Item]
    attempt: int = 0

    def payload(self, plan: Plan) -> dict:
        sids = sorted({it.spec for it in self.items})
        return {"id": self.id, "mesh": self.mesh, "attempt": self.attempt,
                "specs": {s: {**plan.specs[s].renderer_args(), "sidecar": plan.specs[s].sidecar} for s in sids},
                "items": [it.payload() for it in self.items],
                "style_path": list(plan.style_path), "backend": plan.backend}


def make_tasks(items: list[Item], workers: int, min_chunk: int = 4, max_chunk: int = 256) -> list[Task]:
    """One task per mesh, chunked so that N workers stay busy on few, view-heavy meshes.

    Items of one mesh stay in (style, view) order, so a chunk mostly needs one
    style; a worker keeps its mesh and pipelines loaded from task to task.
    """
    groups: dict[str, list[Item]] = {}
    for it in items:
        groups.setdefault(it.mesh, []).append(it)
    chunk = max(min_chunk, min(max_chunk, math.ceil(len(items) / max(1, workers * 4))))
    tasks: list[Task] = []
    for mesh, group in groups.items():
        group.sort(key=lambda it: (it.spec, it.frame))
        for i in range(0, len(group), chunk):
            tasks.append(Task(id=len(tasks), mesh=mesh, items=group[i:i + chunk]))
    return tasks


# --------------------------------------------------------------------------- worker side


def _test_crash_hook(mesh: str) -> None:
    stem = os.environ.get("NPR_BATCH_TEST_CRASH")
    if not stem or Path(mesh).stem != stem:
        return
    once = os.environ.get("NPR_BATCH_TEST_CRASH_ONCE")
    if once:
        if os.path.exists(once):
            return
        Path(once).write_text("crashed\n")
    os._exit(86)


class _FrameWriter:
    """Encodes and writes frames (then their records) on threads; reports each item."""

    def __init__(self, threads: int, emit: Callable) -> None:
        self.threads = max(1, threads)
        self.pool = ThreadPoolExecutor(max_workers=self.threads, thread_name_prefix="npr-encode")
        self.slots = threading.BoundedSemaphore(2 * self.threads + 1)
        self.futures: list = []
        self.emit = emit

    def submit(self, task_id: int, item: dict, image, meta: dict, spec_cfg: dict, seconds: float) -> None:
        from .output import write_image, write_json

        self.slots.acquire()

        def job():
            try:
                t = time.perf_counter()
                out = Path(item["output"])
                write_image(image, out, **spec_cfg["write"])
                write_json(record_path(out, spec_cfg["sidecar"]), meta)
                self.emit(("done", task_id, item["id"], {"render": seconds, "encode": time.perf_counter() - t}))
            except Exception as exc:
                self.emit(("fail", task_id, item["id"], error_line(exc)))
            finally:
                self.slots.release()

        self.futures.append(self.pool.submit(job))

    def flush(self) -> None:
        for f in self.futures:
            f.exception()
        self.futures.clear()

    def close(self) -> None:
        self.flush()
        self.pool.shutdown(wait=True)


class RenderState:
    """What one worker holds: a renderer for its current mesh, reused across tasks."""

    def __init__(self, backend: str | None = None, device: int | None = None, encode_threads: int = 2) -> None:
        self.backend = backend
        self.device = device
        self.renderer = None
        self.mesh_key: tuple | None = None
        self.spec_key: str | None = None
        self.spec_cfg: dict = {}
        self.writer: _FrameWriter | None = None
        self.encode_threads = encode_threads
        self._emit: Callable = lambda msg: None

    def _emit_proxy(self, msg) -> None:
        self._emit(msg)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None

    @staticmethod
    def _spec_args(spec: dict) -> dict:
        return {k: spec[k] for k in ("style", "preset", "set", "options")}

    def _use_spec(self, spec: dict, fresh: bool = False) -> None:
        args = self._spec_args(spec)
        key = json.dumps(args, sort_keys=True, default=str)
        if key == self.spec_key:
            return
        self.spec_key = None
        if not fresh:
            self.renderer.restyle(**args)
        cfg = self.renderer.config
        self.spec_cfg = {
            "hash": config_hash(cfg), "sidecar": bool(cfg.output["sidecar"]),
            "write": {"compress_level": cfg.output["compress_level"], "grayscale": cfg.output["grayscale"],
                      "transparent": self.renderer.transparent},
        }
        self.spec_key = key

    def run(self, task: dict, emit: Callable) -> None:
        from .renderer import Renderer

        self._emit = emit
        if self.writer is None:
            self.writer = _FrameWriter(self.encode_threads, self._emit_proxy)
        tid = task["id"]
        items = task["items"]
        mesh = task["mesh"]
        specs = {int(k): v for k, v in task["specs"].items()}
        style_path = tuple(task.get("style_path") or ())
        _test_crash_hook(mesh)
        delay = float(os.environ.get("NPR_BATCH_TEST_DELAY", "0") or 0)
        try:
            st = os.stat(mesh)
            key = (mesh, st.st_size, st.st_mtime_ns, style_path)
            if self.renderer is None or self.mesh_key != key:
                self.renderer = None
                self.spec_key = None
                first = specs[int(items[0]["spec"])]
                self.renderer = Renderer(mesh, **self._spec_args(first), style_path=style_path,
                                         backend=task.get("backend") or self.backend, device=self.device)
                self.mesh_key = key
                self._use_spec(first, fresh=True)
            r = self.renderer
        except Exception as exc:
            line = error_line(exc)
            for it in items:
                emit(("fail", tid, it["id"], line))
            return
        bad_spec: dict[int, str] = {}
        for it in items:
            sid = int(it["spec"])
            if sid in bad_spec:
                emit(("fail", tid, it["id"], bad_spec[sid]))
                continue
            try:
                self._use_spec(specs[sid])
            except Exception as exc:
                bad_spec[sid] = error_line(exc)
                emit(("fail", tid, it["id"], bad_spec[sid]))
                continue
            try:
                if delay:
                    time.sleep(delay)
                fr = r.render_frame(it["azimuth"], it["elevation"], it["frame"], over="turn")   # all views alike
                meta = r.metadata(fr.camera)
                meta["file"] = Path(it["output"]).name
                meta[RECORD_KEY] = {
                    "config_sha256": self.spec_cfg["hash"], "mesh_sha256": r.mesh.sha256,
                    "mesh_size": st.st_size, "mesh_mtime_ns": st.st_mtime_ns, "file": meta["file"],
                    "job": it["job"], "style": it["style"], "frame": it["frame"],
                    "azimuth": it["azimuth"], "elevation": it["elevation"], "device": self.device,
                }
            except Exception as exc:
                emit(("fail", tid, it["id"], error_line(exc)))
                continue
            self.writer.submit(tid, it, fr.image, meta, self.spec_cfg, fr.seconds)
        self.writer.flush()


def _worker_main(conn, index: int, device, cfg: dict) -> None:  # pragma: no cover - runs in a child
    """Entry point of a local worker process (started with the "spawn" method)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent decides when to stop
    if device is not None:
        os.environ["NPR_EGL_DEVICE"] = str(device)
    if cfg.get("lp_threads") and "LP_NUM_THREADS" not in os.environ:
        os.environ["LP_NUM_THREADS"] = str(cfg["lp_threads"])   # Mesa llvmpipe: share the cores
    lock = threading.Lock()

    def send(msg):
        with lock:
            try:
                conn.send(msg)
            except (BrokenPipeError, EOFError, OSError):
                os._exit(0)   # the parent is gone

    try:
        from .gl.context import get_context

        get_context(cfg.get("backend"), device)
    except NprError as exc:
        send(("fatal", type(exc).__name__, exc.what, exc.where, exc.hint))
        return
    except Exception as exc:
        send(("fatal", "BackendError", f"cannot create an OpenGL context ({error_line(exc)})", None, None))
        return
    state = RenderState(cfg.get("backend"), device, cfg.get("encode_threads", 2))
    send(("ready", os.getpid()))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            break
        if msg[0] == "stop":
            break
        if msg[0] == "task":
            try:
                state.run(msg[1], send)
            except Exception as exc:  # never leave a task without an answer
                for it in msg[1]["items"]:
                    send(("fail", msg[1]["id"], it["id"], error_line(exc)))
            send(("end", msg[1]["id"]))
    state.close()
    os._exit(0)   # skip interpreter teardown (GL driver atexit handlers)


# --------------------------------------------------------------------------- local runner


def _exit_description(code: int | None) -> str:
    import signal

    if code is None:
        return "unknown exit status"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class _Slot:
    def __init__(self, index: int, device) -> None:
        self.index = index
        self.device = device
        self.proc = None
        self.conn = None
        self.ready = False
        self.task: Task | None = None
        self.finished: set[int] = set()


class LocalPool:
    """N spawned worker processes; a dead worker is replaced and its task retried once."""

    def __init__(self, plan: Plan, workers: int, devices: list, on_result: Callable,
                 encode_threads: int | None = None) -> None:
        import multiprocessing as mp

        self.ctx = mp.get_context("spawn")
        self.plan = plan
        self.workers = max(1, workers)
        self.devices = worker_devices(self.workers, devices)
        self.on_result = on_result
        cores = cpu_count()
        per = max(1, cores // self.workers)
        self.cfg = {"backend": plan.backend, "encode_threads": encode_threads or max(1, min(4, per)),
                    "lp_threads": per}
        self.crashes = 0
        self.retried = 0

    def _spawn(self, slot: _Slot) -> None:
        parent, child = self.ctx.Pipe(duplex=True)
        p = self.ctx.Process(target=_worker_main, args=(child, slot.index, slot.device, self.cfg),
                             name=f"npr-batch-worker-{slot.index}", daemon=True)
        p.start()
        child.close()
        slot.proc, slot.conn, slot.ready, slot.task = p, parent, False, None
        slot.finished = set()

    def run(self, tasks: list[Task]) -> None:
        from multiprocessing.connection import wait

        pending = deque(tasks)
        slots = [_Slot(i, self.devices[i]) for i in range(min(self.workers, len(tasks)))]
        startup_deaths = 0
        fatal: NprError | None = None
        try:
            for s in slots:
                self._spawn(s)
            while True:
                for s in slots:
                    if s.proc is not None and s.ready and s.task is None and pending:
                        s.task = pending.popleft()
                        s.finished = set()
                        try:
                            s.conn.send(("task", s.task.payload(self.plan)))
                        except (BrokenPipeError, OSError):
                            pass   # found dead below
                live = [s for s in slots if s.proc is not None]
                if not pending and all(s.task is None for s in live):
                    break
                if not live:
                    raise BackendError("every batch worker died", "npr batch", "rerun with --workers 0 --debug")
                waitables = {}
                for s in live:
                    waitables[s.conn] = s
                    waitables[s.proc.sentinel] = s
                for obj in wait(list(waitables), timeout=1.0):
                    s = waitables[obj]
                    if s.proc is None:
                        continue
                    alive = True
                    try:
                        while s.conn.poll():
                            msg = s.conn.recv()
                            if msg[0] == "fatal":
                                from . import errors

                                cls = getattr(errors, msg[1], BackendError)
                                fatal = cls(msg[2], msg[3], msg[4])
                            else:
                                self._handle(s, msg)
                    except (EOFError, OSError):
                        alive = False
                    if fatal is not None:
                        raise fatal
                    if not alive or obj is s.proc.sentinel or not s.proc.is_alive():
                        s.proc.join(timeout=5)
                        if s.proc.is_alive():
                            continue
                        was_ready = s.ready
                        self._dead(s, pending)
                        if not was_ready:
                            startup_deaths += 1
                            if startup_deaths > 2 * len(slots) + 2:
                                raise BackendError("batch workers die while starting", "npr batch",
                                                   "check `npr doctor`; rerun with --workers 0 --debug")
                        if pending:
                            self._spawn(s)
        except BaseException:
            self._shutdown(slots, graceful=False)
            raise
        self._shutdown(slots, graceful=True)

    def _handle(self, s: _Slot, msg: tuple) -> None:
        kind = msg[0]
        if kind == "ready":
            s.ready = True
        elif kind == "done":
            s.finished.add(msg[2])
            self.on_result(msg[2], "rendered", msg[3])
        elif kind == "fail":
            s.finished.add(msg[2])
            self.on_result(msg[2], "failed", msg[3])
        elif kind == "end":
            s.task = None

    def _dead(self, s: _Slot, pending: deque) -> None:
        code = s.proc.exitcode
        task = s.task
        try:
            s.conn.close()
        except OSError:
            pass
        s.proc = s.conn = None
        s.ready = False
        s.task = None
        if task is None:
            return
        self.crashes += 1
        remaining = [it for it in task.items if it.id not in s.finished]
        if not remaining:
            return
        if task.attempt < 1:
            self.retried += 1
            pending.appendleft(Task(id=task.id, mesh=task.mesh, items=remaining, attempt=task.attempt + 1))
        else:
            line = (f"worker process crashed ({_exit_description(code)}) while rendering this mesh, "
                    "also on the retry")
            for it in remaining:
                self.on_result(it.id, "failed", line)

    def _shutdown(self, slots: list[_Slot], graceful: bool) -> None:
        for s in slots:
            if s.proc is None:
                continue
            if graceful:
                try:
                    s.conn.send(("stop",))
                except (BrokenPipeError, OSError):
                    pass
        for s in slots:
            if s.proc is None:
                continue
            if graceful:
                s.proc.join(timeout=10)
            if s.proc.is_alive():
                s.proc.terminate()
                s.proc.join(timeout=5)
            if s.proc.is_alive():  # pragma: no cover
                s.proc.kill()
                s.proc.join(timeout=5)
            try:
                s.conn.close()
            except OSError:
                pass
            s.proc = s.conn = None


def run_inprocess(plan: Plan, tasks: list[Task], on_result: Callable, device=None) -> None:
    """Render in this process (``--workers 0``): no isolation, easiest to debug."""
    state = RenderState(plan.backend, device, encode_threads=max(1, min(4, cpu_count())))
    lock = threading.Lock()

    def emit(msg):
        with lock:
            if msg[0] == "done":
                on_result(msg[2], "rendered", msg[3])
            elif msg[0] == "fail":
                on_result(msg[2], "failed", msg[3])

    try:
        for t in tasks:
            state.run(t.payload(plan), emit)
    finally:
        state.close()


# --------------------------------------------------------------------------- Dask

_DASK_LOCK = threading.Lock()
_DASK_GL: ThreadPoolExecutor | None = None
_DASK_STATE: RenderState | None = None


def _dask_render(task: dict) -> list:
    """Runs on a Dask worker: renders one task on the process's single GL thread.

    An EGL context is current on one thread only, so every task of the worker
    process goes through one dedicated thread that owns the context and the
    renderer (the mesh stays loaded from task to task).
    """
    global _DASK_GL
    with _DASK_LOCK:
        if _DASK_GL is None:
            _DASK_GL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="npr-gl")
    return _DASK_GL.submit(_dask_render_on_gl_thread, task).result()


def _dask_render_on_gl_thread(task: dict) -> list:
    global _DASK_STATE
    if _DASK_STATE is None:
        _DASK_STATE = RenderState(task.get("backend"), None, encode_threads=2)
    out: list = []
    lock = threading.Lock()

    def emit(msg):
        with lock:
            out.append(msg)

    _DASK_STATE.run(task, emit)
    return out


def run_dask(plan: Plan, tasks: list[Task], scheduler, on_result: Callable) -> None:
    """Run the tasks on a Dask distributed cluster (``scheduler``: an address,
    a scheduler JSON file, or a ``distributed.Client``)."""
    try:
        import distributed
    except ImportError:
        raise BackendError("--scheduler needs Dask distributed", "--scheduler",
                           "pip install 'npr[dask]' (dask[distributed]) here and on the workers") from None
    own = False
    if isinstance(scheduler, distributed.Client):
        client = scheduler
    else:
        kw = {"scheduler_file": str(scheduler)} if str(scheduler).endswith(".json") else {"address": str(scheduler)}
        try:
            client = distributed.Client(timeout="30s", **kw)
        except (OSError, TimeoutError, ValueError) as exc:
            raise BackendError(f"cannot reach the Dask scheduler {scheduler} ({error_line(exc)})", "--scheduler",
                               "start one with `dask scheduler` and workers with `dask worker ADDRESS "
                               "--nthreads 1`") from None
        own = True
    try:
        token = hashlib.sha1(f"{time.time()}:{os.getpid()}".encode()).hexdigest()[:10]
        futures = {}
        for t in tasks:
            fut = client.submit(_dask_render, t.payload(plan), key=f"npr-batch-{token}-{t.id}", pure=False)
            futures[fut] = t
        for fut in distributed.as_completed(list(futures)):
            t = futures[fut]
            try:
                msgs = fut.result()
            except Exception as exc:
                line = error_line(exc)
                if type(exc).__name__ == "KilledWorker":
                    line = "Dask worker process died while rendering this mesh (KilledWorker)"
                for it in t.items:
                    on_result(it.id, "failed", line)
                continue
            reported = set()
            for msg in msgs:
                if msg[0] == "done":
                    on_result(msg[2], "rendered", msg[3])
                elif msg[0] == "fail":
                    on_result(msg[2], "failed", msg[3])
                reported.add(msg[2])
            for it in t.items:
                if it.id not in reported:
                    on_result(it.id, "failed", "no result from the Dask worker")
    finally:
        if own:
            client.close()


# --------------------------------------------------------------------------- orchestration


@dataclass
class BatchResult:
    plan: Plan
    items: list[Item]                       # this shard's items
    status: dict[int, str]                  # id -> rendered | skipped | failed | pending
    errors: dict[int, str]
    seconds: float
    report_path: Path | None
    interrupted: bool = False
    crashes: int = 0
    timings: dict[int, dict] = field(default_factory=dict)   # id -> {"render": s, "encode": s}

    def count(self, status: str) -> int:
        return sum(1 for it in self.items if self.status.get(it.id) == status)

    @property
    def failed(self) -> int:
        return self.count("failed")

    @property
    def ok(self) -> bool:
        return self.failed == 0 and not self.interrupted


def _rel(path: str, root: Path) -> str:
    try:
        return Path(path).relative_to(root).as_posix()
    except ValueError:
        return path


def write_report(result: BatchResult, path: Path, extra: dict | None = None) -> None:
    from . import __version__
    from .output import write_json

    plan = result.plan
    entries = []
    failures = []
    for it in result.items:
        st = result.status.get(it.id, "pending")
        e = {"job": it.job, "mesh": it.mesh_display, "style": it.style_label, "frame": it.frame,
             "azimuth": it.azimuth, "elevation": it.elevation, "output": _rel(it.output, plan.root),
             "status": st}
        if st == "failed":
            e["error"] = result.errors.get(it.id, "")
            failures.append(e)
        elif st == "rendered" and it.id in result.timings:
            e["seconds"] = result.timings[it.id]
        entries.append(e)
    rendered = result.count("rendered")
    data = {
        "npr_version": __version__, "manifest": plan.source, "root": str(plan.root),
        "items": len(result.items), "rendered": rendered, "skipped": result.count("skipped"),
        "failed": len(failures), "pending": result.count("pending"), "interrupted": result.interrupted,
        "worker_crashes": result.crashes, "seconds": round(result.seconds, 3),
        "frames_per_second": round(rendered / result.seconds, 3) if result.seconds > 0 else None,
        **(extra or {}), "failures": failures, "results": entries,
    }
    write_json(path, data)


def run_batch(plan: Plan, *, workers: int | None = None, devices: list | None = None, resume: bool = False,
              shard: tuple[int, int] | None = None, scheduler=None, report: Path | str | None = None,
              progress: bool = False, write: bool = True) -> BatchResult:
    """Render a plan.  Never raises for a failing item: see ``BatchResult.status``."""
    from tqdm import tqdm

    t0 = time.perf_counter()
    devices = list(devices) if devices else [None]
    items = select_shard(plan.items, *shard) if shard else list(plan.items)
    status: dict[int, str] = {it.id: "pending" for it in items}
    errors: dict[int, str] = {}
    clean_partials(plan, items)
    if resume:
        for i in completed_items(plan, items):
            status[i] = "skipped"
    todo = [it for it in items if status[it.id] == "pending"]
    n_workers = default_workers(devices) if workers is None else workers
    if report is None:
        report = plan.default_report if not shard else plan.root / f"batch-report.shard-{shard[0]}-of-{shard[1]}.json"
    report = Path(report)
    skipped = len(items) - len(todo)
    bar = tqdm(total=len(todo), unit="frame", desc="npr batch" + (f" ({skipped} done before)" if skipped else ""),
               disable=not progress, dynamic_ncols=True, smoothing=0.1)
    lock = threading.Lock()
    failed = [0]

    def on_result(item_id: int, st: str, info) -> None:
        with lock:
            if status.get(item_id) != "pending":
                return
            status[item_id] = st
            if st == "failed":
                errors[item_id] = str(info)
                failed[0] += 1
                bar.set_postfix_str(f"failed={failed[0]}", refresh=False)
            elif isinstance(info, dict):
                timings[item_id] = {k: round(float(v), 4) for k, v in info.items()}
            bar.update(1)

    timings: dict[int, dict] = {}
    result = BatchResult(plan, items, status, errors, 0.0, report if write else None, timings=timings)
    tasks = make_tasks(todo, max(1, n_workers))
    extra = {"shard": f"{shard[0]}/{shard[1]}" if shard else None,
             "workers": n_workers if scheduler is None else None,
             "devices": list(devices) if scheduler is None else None,
             "scheduler": _scheduler_name(scheduler), "resume": resume}
    try:
        if tasks:
            if scheduler is not None:
                run_dask(plan, tasks, scheduler, on_result)
            elif n_workers == 0:
                run_inprocess(plan, tasks, on_result, devices[0])
            else:
                pool = LocalPool(plan, n_workers, devices, on_result)
                try:
                    pool.run(tasks)
                finally:
                    result.crashes = pool.crashes
    except KeyboardInterrupt:
        result.interrupted = True
        raise
    finally:
        bar.close()
        result.seconds = time.perf_counter() - t0
        if write:
            try:
                write_report(result, report, extra)
            except NprError:
                if not result.interrupted:
                    raise
    return result


def _scheduler_name(scheduler) -> str | None:
    if scheduler is None:
        return None
    if isinstance(scheduler, (str, os.PathLike)):
        return str(scheduler)
    return str(getattr(getattr(scheduler, "scheduler", None), "address", "") or "dask client")


def summary_line(result: BatchResult) -> str:
    parts = [f"{result.count('rendered')} rendered"]
    if result.count("skipped"):
        parts.append(f"{result.count('skipped')} already done")
    parts.append(f"{result.failed} failed")
    if result.count("pending"):
        parts.append(f"{result.count('pending')} not run")
    fps = result.count("rendered") / result.seconds if result.seconds > 0 else 0.0
    line = f"npr batch: {len(result.items)} frames: " + ", ".join(parts) + f" in {result.seconds:.1f} s ({fps:.1f} frames/s)"
    if result.report_path is not None:
        line += f"; report: {result.report_path}"
    return line


__all__ = ["Item", "Spec", "Plan", "Overrides", "Task", "BatchResult", "load_manifest", "shortcut_manifest",
           "make_plan", "parse_shard", "select_shard", "worker_devices", "default_workers", "item_done",
           "completed_items", "clean_partials", "make_tasks", "RenderState", "LocalPool", "run_inprocess",
           "run_dask", "run_batch", "write_report", "record_path", "config_hash", "summary_line"]
