"""What a review page shows: the cells (job, mesh, style) of batch reports, their frames
in order, and the settings each was rendered with (from the frames' sidecars).

A cell is a turntable (or any set of views) of one mesh in one style of one job; a row
is a (job, mesh), a column a style label, as the batch's ``{style}`` names it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import NprError

GALLERY_DIR = "npr-gallery"     # thumbnails and the page's own files, beside index.html
PAGE_NAME = "index.html"


@dataclass
class Frame:
    frame: int
    output: str                 # as the report names it (relative to the batch root)
    path: Path                  # absolute
    status: str                 # rendered | skipped | failed | pending
    error: str | None = None
    azimuth: float | None = None
    elevation: float | None = None
    seconds: dict | None = None
    warnings: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.status in ("rendered", "skipped") and self.path.is_file()

    @property
    def svg(self) -> Path | None:
        p = self.path.with_suffix(".svg")
        return p if self.ok and p.is_file() else None

    @property
    def sidecar(self) -> Path | None:
        p = self.path.with_name(self.path.name + ".json")
        return p if self.ok and p.is_file() else None


@dataclass
class Cell:
    job: str
    mesh: str                   # the mesh as the report names it
    style: str                  # the {style} label
    frames: list[Frame] = field(default_factory=list)

    @property
    def failed(self) -> list[Frame]:
        return [f for f in self.frames if not f.ok]

    def first_ok(self) -> Frame | None:
        return next((f for f in self.frames if f.ok), None)


@dataclass
class Collection:
    cells: list[Cell]
    root: Path                  # the batch root the outputs are relative to
    reports: list[Path]
    summary: dict               # counts and timings over the reports

    @property
    def frames(self) -> int:
        return sum(len(c.frames) for c in self.cells)


def read_report(path: str | os.PathLike) -> dict:
    """A batch report's JSON (``NprError`` naming the file when it is not one)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise NprError("batch report not found", str(path), "give a batch-report.json or an output folder") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise NprError(f"cannot read the batch report ({exc.__class__.__name__}: {exc})", str(path)) from None
    except ValueError as exc:
        raise NprError(f"not JSON ({exc})", str(path), "give a batch-report.json written by npr batch") from None
    if not isinstance(data, dict) or not isinstance(data.get("results"), list):
        raise NprError("not a batch report (no 'results' list)", str(path),
                       "give a batch-report.json written by npr batch")
    return data


def report_root(data: dict, path: Path) -> Path:
    """The folder a report's outputs are relative to: the report's own folder when they
    are there (a report that was moved with its outputs, e.g. a downloaded CI artifact),
    else the root it records."""
    here = path.resolve().parent
    first = next((r.get("output") for r in data["results"] if isinstance(r, dict) and r.get("output")), None)
    recorded = Path(str(data.get("root") or here))
    if first is None or (here / first).exists() or not (recorded / first).exists():
        return here
    return recorded


def _number(v) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def _summary() -> dict:
    return {"items": 0, "rendered": 0, "skipped": 0, "failed": 0, "pending": 0, "seconds": 0.0,
            "interrupted": False, "npr_version": None, "manifest": None}


def _add_entries(frames: dict, entries: list, root: Path, where: str) -> None:
    for e in entries:
        if not isinstance(e, dict) or not isinstance(e.get("output"), str):
            raise NprError("a result without an output", where, "give a batch-report.json written by npr batch")
        path = (root / e["output"]).resolve()
        key = (str(e.get("job", "")), str(e.get("mesh", "")), str(e.get("style", "")))
        frames[path] = (key, Frame(frame=int(e.get("frame") or 0), output=e["output"], path=path,
                                   status=str(e.get("status", "pending")), error=e.get("error"),
                                   azimuth=_number(e.get("azimuth")), elevation=_number(e.get("elevation")),
                                   seconds=e.get("seconds") if isinstance(e.get("seconds"), dict) else None,
                                   warnings=list(e.get("warnings") or [])))


def _cells(frames: dict) -> list[Cell]:
    cells: dict[tuple, Cell] = {}
    for key, fr in frames.values():
        cell = cells.get(key)
        if cell is None:
            cell = cells[key] = Cell(*key)
        cell.frames.append(fr)
    for cell in cells.values():
        cell.frames.sort(key=lambda f: (f.frame, f.elevation or 0.0, f.azimuth or 0.0))
    return list(cells.values())


def collect_reports(paths: list[str | os.PathLike]) -> Collection:
    """The cells of one or more batch reports (the shards of one batch, say): an output
    named by several is taken from the last."""
    if not paths:
        raise NprError("no batch report given", "npr gallery", "give OUT/batch-report.json")
    frames: dict[Path, tuple[tuple, Frame]] = {}
    root = None
    summary = _summary()
    reports = []
    for p in paths:
        p = Path(p)
        data = read_report(p)
        reports.append(p)
        r = report_root(data, p)
        root = root or r
        for k in ("items", "rendered", "skipped", "failed", "pending"):
            summary[k] += int(data.get(k) or 0)
        summary["seconds"] += float(data.get("seconds") or 0.0)
        summary["interrupted"] |= bool(data.get("interrupted"))
        summary["npr_version"] = data.get("npr_version") or summary["npr_version"]
        summary["manifest"] = data.get("manifest") or summary["manifest"]
        _add_entries(frames, data["results"], r, str(p))
    return Collection(cells=_cells(frames), root=root, reports=reports, summary=summary)


def collect_result(result) -> Collection:
    """The cells of a batch just run (a ``BatchResult``; its report, where it was written,
    is linked from the page)."""
    from .._version import __version__
    from ..batch.report import result_entries

    frames: dict = {}
    root = Path(result.plan.root)
    _add_entries(frames, result_entries(result), root, "the batch")
    summary = _summary()
    for k in ("rendered", "skipped", "failed", "pending"):
        summary[k] = result.count(k)
    summary.update(items=len(result.items), seconds=result.seconds, interrupted=result.interrupted,
                   npr_version=__version__, manifest=result.plan.source)
    written = result.report_path if result.report_path is not None and result.report_error is None else None
    return Collection(cells=_cells(frames), root=root, reports=[Path(written)] if written else [], summary=summary)


def read_sidecar(path: Path | None) -> dict | None:
    if path is None:
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    return data if isinstance(data, dict) else None
