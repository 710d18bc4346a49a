"""The plan of a batch: its items (one image each), resolved configurations, shards, tasks.

``make_plan`` validates a manifest (``manifest.py``) and expands it into ordered items;
``select_shard`` takes shard K of N; ``make_tasks`` groups the items of a mesh into the
units a worker renders.  See docs/batch.md.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import NprError, PresetError
from .manifest import (DEFAULT_TEMPLATE, DEFAULTS_KEYS, JOB_KEYS, MANIFEST_KEYS, VARIANT_KEYS, Overrides, _check_keys,
                       _check_params_used, _check_template, _err, _Layer, _merge_views, _parse_views,
                       _resolve_preset_refs, _split_sections, _str_list, _validate_layer_for)
from .meshes import _display, _expand_meshes, _mesh_labels
from .report import REPORT_NAME
from .resume import config_hash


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


def _deep_merge(layers: list[dict]) -> dict:
    out: dict = {}
    for layer in layers:
        for sec, values in layer.items():
            out.setdefault(sec, {}).update(values)
    return out


def make_plan(data: dict, source: str, base: Path, root: Path | None = None,
              overrides: Overrides | None = None) -> Plan:
    """Validate a manifest and expand it into items.  Raises PresetError before any rendering."""
    from ..camera import turntable_azimuths
    from ..renderer import resolve_config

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


@dataclass
class Task:
    id: int
    mesh: str
    items: list[Item]
    attempt: int = 0

    def payload(self, plan: Plan, render: str | None = None) -> dict:
        """What a worker gets (plain data): the mesh, its items and their specs; ``render``
        names the render function ("module:function", None: the default)."""
        sids = sorted({it.spec for it in self.items})
        return {"id": self.id, "mesh": self.mesh, "attempt": self.attempt,
                "specs": {s: {**plan.specs[s].renderer_args(), "sidecar": plan.specs[s].sidecar} for s in sids},
                "items": [it.payload() for it in self.items],
                "style_path": list(plan.style_path), "backend": plan.backend, "render": render}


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
