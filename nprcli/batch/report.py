"""The result of a batch: per-item status, ``batch-report.json``, the summary line.
See docs/batch.md (What a batch writes).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .plan import Item, Plan

REPORT_NAME = "batch-report.json"


@dataclass
class BatchResult:
    """What ``run_batch`` did: every item's status, the errors, the timings."""

    plan: Plan
    items: list[Item]                       # this shard's items
    status: dict[int, str]                  # id -> rendered | skipped | failed | pending
    errors: dict[int, str]
    seconds: float
    report_path: Path | None
    interrupted: bool = False
    crashes: int = 0
    analysed_ahead: int = 0                 # meshes whose analyses ran in the look-ahead pool
    timings: dict[int, dict] = field(default_factory=dict)   # id -> {"render": s, "encode": s}
    warnings: dict[int, list] = field(default_factory=dict)  # id -> lines (rendered items)
    report_error: str | None = None                          # why the report could not be written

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


def result_entries(result: BatchResult) -> list[dict]:
    """The report's ``results``: one entry per item of the shard, in order."""
    entries = []
    for it in result.items:
        st = result.status.get(it.id, "pending")
        e = {"job": it.job, "mesh": it.mesh_display, "style": it.style_label, "frame": it.frame,
             "azimuth": it.azimuth, "elevation": it.elevation, "output": _rel(it.output, result.plan.root),
             "status": st}
        if st == "failed":
            e["error"] = result.errors.get(it.id, "")
        elif st == "rendered" and it.id in result.timings:
            e["seconds"] = result.timings[it.id]
        if st == "rendered" and result.warnings.get(it.id):
            e["warnings"] = list(result.warnings[it.id])
        entries.append(e)
    return entries


def write_report(result: BatchResult, path: Path, extra: dict | None = None) -> None:
    """Write ``batch-report.json`` (atomically): counts, ``extra`` (shard, workers, ...),
    the failures, and one entry per item of the shard."""
    from .._version import __version__
    from ..output import write_json

    plan = result.plan
    entries = result_entries(result)
    failures = [e for e in entries if e["status"] == "failed"]
    rendered = result.count("rendered")
    data = {
        "npr_version": __version__, "manifest": plan.source, "root": str(plan.root),
        "items": len(result.items), "rendered": rendered, "skipped": result.count("skipped"),
        "failed": len(failures), "pending": result.count("pending"), "interrupted": result.interrupted,
        "with_warnings": sum(1 for e in entries if e.get("warnings")),
        "worker_crashes": result.crashes,
        "meshes_analysed_ahead": result.analysed_ahead, "seconds": round(result.seconds, 3),
        "frames_per_second": round(rendered / result.seconds, 3) if result.seconds > 0 else None,
        **(extra or {}), "failures": failures, "results": entries,
    }
    write_json(path, data)


def scheduler_name(scheduler) -> str | None:
    """How the report names a Dask scheduler (an address, a file, or a client's address)."""
    if scheduler is None:
        return None
    if isinstance(scheduler, (str, os.PathLike)):
        return str(scheduler)
    return str(getattr(getattr(scheduler, "scheduler", None), "address", "") or "dask client")


def summary_line(result: BatchResult) -> str:
    """The one line ``npr batch`` prints at the end."""
    parts = [f"{result.count('rendered')} rendered"]
    if result.count("skipped"):
        parts.append(f"{result.count('skipped')} already done")
    parts.append(f"{result.failed} failed")
    if result.count("pending"):
        parts.append(f"{result.count('pending')} not run")
    fps = result.count("rendered") / result.seconds if result.seconds > 0 else 0.0
    line = (f"npr batch: {len(result.items)} frames: " + ", ".join(parts)
            + f" in {result.seconds:.1f} s ({fps:.1f} frames/s)")
    warned = sum(1 for it in result.items if result.warnings.get(it.id))
    if warned:
        line += f"; {warned} with warnings"
    if result.report_error is not None:
        line += f"; no report ({result.report_error})"
    elif result.report_path is not None:
        line += f"; report: {result.report_path}"
    return line
