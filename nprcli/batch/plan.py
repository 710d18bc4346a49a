"""The plan of a batch: its items (one image each), resolved configurations, shards, tasks.

``make_plan`` validates a manifest (``manifest.py``) and expands it into ordered items;
``select_shard`` takes shard K of N; ``make_tasks`` groups the items of a mesh into the
units a worker renders.  See docs/batch.md (The manifest; Sharding).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import NprError, PresetError
from ..fileio import check_name_length, name_max
from ..templates import check_real_folders, inside, safe_component
from .manifest import Job, Manifest, Overrides, parse_manifest
from .meshes import display_path, mesh_labels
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
    zoom: float = 1.0       # random views: the framed distance times this (distance_jitter)
    framing: str = "turn"   # "turn": framed for the turn at its elevation; "view": for itself (random views)

    def payload(self) -> dict:
        """The item as a worker gets it (plain data)."""
        return {"id": self.id, "job": self.job, "style": self.style_label, "spec": self.spec,
                "frame": self.frame, "azimuth": self.azimuth, "elevation": self.elevation,
                "output": self.output, "zoom": self.zoom, "framing": self.framing}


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
    ssaa: int = 1
    layers: bool = False    # output.layers: its frames' maps and masks are written

    def renderer_args(self) -> dict:
        return {"style": self.style, "preset": list(self.presets), "set": self.sets,
                "options": dict(self.options)}


@dataclass
class Plan:
    """A checked batch: its ordered items and the specs they use (``make_plan``)."""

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
    ov = overrides or Overrides()
    base = Path(base).resolve()
    root = Path(root).resolve() if root is not None else base
    manifest = parse_manifest(data, source, base, ov)
    specs, views = _resolve_specs(manifest, ov)
    items = _expand_items(manifest.jobs, views, specs, base, root)
    return Plan(source=source, base=base, root=root, items=items, specs=specs,
                jobs=[job.name for job in manifest.jobs], style_path=tuple(ov.style_path), backend=ov.backend)


def _resolve_specs(manifest: Manifest, ov: Overrides) -> tuple[list[Spec], list[list[tuple]]]:
    """Each (job, style) resolved into a spec (equal ones shared), and its views:
    per job, a list of (label, spec index, [(elevation, azimuth), ...])."""
    from ..camera import turntable_azimuths
    from ..registry import resolve_config

    specs: list[Spec] = []
    spec_index: dict[str, int] = {}
    job_poses = []
    for job in manifest.jobs:
        resolved = []
        views = job.views
        for variant in job.variants:
            label, st, presets, v_layer = variant.label, variant.style, variant.presets, variant.layer
            layers = [layer.for_style(st) for layer in (manifest.defaults, job.layer, v_layer, manifest.cli)]
            sets = _deep_merge(layers)
            try:
                st2, cfg, _ = resolve_config(st.name, presets, sets, ov.options, ov.style_path)
            except NprError as exc:
                raise PresetError(exc.what, exc.where or v_layer.where, exc.hint) from None
            h = config_hash(cfg)
            key = json.dumps([label, h, presets, sets, ov.options], sort_keys=True, default=str)
            if key not in spec_index:
                spec_index[key] = len(specs)
                specs.append(Spec(label=label, style=st2.name, presets=list(presets), sets=sets,
                                  options=dict(ov.options), config_hash=h, size=tuple(cfg.render["size"]),
                                  sidecar=bool(cfg.output["sidecar"]), ssaa=int(cfg.render["ssaa"]),
                                  layers=bool(cfg.output["layers"])))
            az = views.get("azimuths")
            if az is None:
                if views.get("frames"):
                    start = views["start"] if views.get("start") is not None else cfg.camera["azimuth"]
                    az = turntable_azimuths(views["frames"], start)
                else:
                    az = [cfg.camera["azimuth"]]
            el = views.get("elevations") or [cfg.camera["elevation"]]
            poses = [(e, a) for e in el for a in az] if not views.get("random") else RandomViews.of(views)
            resolved.append((label, spec_index[key], poses))
        job_poses.append(resolved)
    return specs, job_poses


@dataclass
class RandomViews:
    """``views = { random = N, seed, elevation_range, distance_jitter }``: N views per mesh,
    uniform on the band of the view sphere between the elevations, each at the framed
    distance times a factor uniform in ``1 ± distance_jitter``; drawn from a generator
    seeded by the seed and the mesh's ``{mesh}`` label, so a mesh gets the same views in
    every run, whatever else the batch holds."""

    count: int
    seed: int
    elevation_range: tuple[float, float]
    distance_jitter: float

    @classmethod
    def of(cls, views: dict) -> "RandomViews":
        lo, hi = views.get("elevation_range") or (-90.0, 90.0)
        return cls(int(views["random"]), int(views.get("seed") or 0), (float(lo), float(hi)),
                   float(views.get("distance_jitter") or 0.0))

    def poses(self, mesh_label: str) -> tuple[list[tuple[float, float]], list[float], str]:
        """([(elevation, azimuth)], [zoom], "view") of the mesh labelled ``mesh_label``."""
        import hashlib

        import numpy as np

        digest = hashlib.sha256(f"npr-random-views\0{self.seed}\0{mesh_label}".encode()).digest()
        rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
        lo, hi = (math.sin(math.radians(e)) for e in self.elevation_range)
        z = rng.uniform(lo, hi, self.count)             # uniform in area: sin(elevation) uniform
        az = rng.uniform(0.0, 360.0, self.count)
        zoom = 1.0 + self.distance_jitter * rng.uniform(-1.0, 1.0, self.count)
        el = np.degrees(np.arcsin(np.clip(z, -1.0, 1.0)))
        return ([(round(float(e), 6), round(float(a), 6)) for e, a in zip(el, az)],
                [round(float(x), 6) for x in zoom], "view")


def _expand_items(jobs: list[Job], job_poses: list[list[tuple]], specs: list[Spec], base: Path,
                  root: Path) -> list[Item]:
    """The ordered items: meshes (in the order the jobs name them), then jobs, styles, views;
    an error if two items would write one file, or one outside ``root``, or a name longer
    than the filesystem allows."""
    all_meshes: dict[str, Path] = {}
    for job in jobs:
        for m in job.meshes:
            all_meshes.setdefault(str(m), m)
    labels = mesh_labels(list(all_meshes.values()), base)
    limit = name_max(root)

    items: list[Item] = []
    outputs: dict[str, Item] = {}
    for mesh in all_meshes:
        mpath = all_meshes[mesh]
        for j, (job, resolved) in enumerate(zip(jobs, job_poses)):
            jname, jwhere, meshes, template = job.name, job.where, job.meshes, job.template
            if mpath not in meshes:
                continue
            key = f"{jwhere} (jobs[{j}].output)"
            for label, sid, poses in resolved:
                companion = "{name}.json" if specs[sid].sidecar else ".{name}.npr.json"
                zooms, framing = None, "turn"
                if isinstance(poses, RandomViews):
                    poses, zooms, framing = poses.poses(labels[mesh])
                for frame, (el, az) in enumerate(poses):
                    name = template.format(mesh=labels[mesh], style=safe_component(label), frame=frame,
                                           azimuth=az, elevation=el, job=safe_component(jname))
                    out = inside(root, name, where=key, template=template)
                    check_name_length(out.relative_to(root), [companion], where=key, limit=limit)
                    it = Item(id=len(items), job=jname, mesh=mesh, mesh_label=labels[mesh],
                              mesh_display=display_path(mpath, base), style_label=label, spec=sid, frame=frame,
                              azimuth=float(az), elevation=float(el), output=str(out),
                              zoom=1.0 if zooms is None else float(zooms[frame]), framing=framing)
                    other = outputs.get(it.output)
                    if other is not None:
                        raise PresetError(
                            f"two items write the same file {display_path(out, root)}", jwhere,
                            f"(job {other.job!r}, {other.mesh_display}, {other.style_label}, frame "
                            f"{other.frame}) and (job {jname!r}, {it.mesh_display}, {label}, frame "
                            f"{frame}): put {{mesh}}, {{style}}, {{frame}} (and {{job}}) in the template")
                    outputs[it.output] = it
                    items.append(it)
    check_real_folders(root, outputs, where="the output root")
    return items


def parse_shard(spec: str | None) -> tuple[int, int] | None:
    """``"2/3"`` -> (2, 3); None (not given) -> None.  K is 1-based.  An empty string is an
    error, not "no shard": it is what an unset variable in a job-array script gives, and
    every task would then render the whole batch."""
    if spec is None:
        return None
    text = str(spec).strip()
    if not text:
        raise PresetError("--shard is empty", "--shard",
                          "give K/N, e.g. --shard \"$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT\" (is the "
                          "variable set?); leave --shard out to render everything")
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
