"""`npr batch` (many meshes x styles x views, in parallel, resumable) and `npr gallery`."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import click

from ..errors import PresetError
from .options import (
    AZIMUTH_OPTION,
    BACKEND_OPTION,
    BACKGROUND_OPTION,
    ELEVATION_OPTION,
    FRONT_OPTION,
    JSON_OPTION,
    QUIET_OPTION,
    SEED_OPTION,
    SETS_OPTION,
    SSAA_OPTION,
    STYLE_PATH_OPTION,
    UP_OPTION,
    FiniteRange,
    emit_json,
    mesh_label,
    progress_enabled,
    render_options,
    renderer_kwargs,
    shortcut_options,
    size_option,
)


def _split_list(value: str | None) -> list[str]:
    return [v.strip() for v in (value or "").split(",") if v.strip()]


class _Terminated(KeyboardInterrupt):
    """SIGTERM (a job scheduler's pre-emption) stops a batch like Ctrl-C."""


def _on_sigterm(signum, frame):  # pragma: no cover - signal handler
    raise _Terminated()


@click.command("batch")
@click.argument("inputs", nargs=-1, metavar="MANIFEST.toml | MESHES...")
@render_options
@click.option("--frames", "-n", type=click.IntRange(1, 100000), default=None,
              help="MESHES form: turntable frames per mesh and style (default: one view).")
@click.option("--output", "-o", type=click.Path(file_okay=False), default=None,
              help="Folder that relative output templates are written under "
                   "(default: the manifest's folder; npr-out/ for the MESHES form).")
@click.option("--workers", "-j", type=click.IntRange(0, 4096), default=None,
              help="Worker processes, each with one GL context (default: up to 4 per GPU found, or "
                   "per device with --devices, one per 64 frames; on a software rasteriser one per 8 "
                   "cores; 0 renders in this process).")
@click.option("--devices", default=None, metavar="all|I,J,...",
              help="EGL devices (GPUs) to spread the workers over, round-robin; see `npr doctor`.")
@click.option("--resume", is_flag=True,
              help="Skip frames whose image and record exist and match the configuration, mesh and view.")
@click.option("--shard", default=None, metavar="K/N",
              help="Render only shard K of N (1-based): a deterministic partition for job arrays.")
@click.option("--dry-run", is_flag=True, help="List the items (and with --resume what is done); render nothing.")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT|FILE.json",
              help="Run the items on a Dask distributed cluster (pip install 'npr-render[dask]').")
@click.option("--scheduler-timeout", type=FiniteRange(0.1, 86400.0), default=60.0, show_default=True,
              metavar="SECONDS", help="How long to wait for the Dask scheduler (and its scheduler file).")
@click.option("--report", type=click.Path(dir_okay=False), default=None,
              help="Where to write the report (default: OUTPUT/batch-report.json).")
@click.option("--html", is_flag=True,
              help="Also write OUTPUT/index.html: one page to review every item, failures included "
                   "(docs/review.md).")
@click.pass_context
def batch_cmd(ctx, inputs, frames, output, workers, devices, resume, shard, dry_run, scheduler, scheduler_timeout,
              report, html, **kw):
    """Render many meshes x styles x views: a TOML manifest, or MESHES with --style.

    Each worker process holds one GL context and renders every style and view of
    a mesh before the next mesh; PNG encoding overlaps rendering.  A failing
    item is recorded in batch-report.json and the rest completes (exit code 1 if
    anything failed).  Writes are atomic; --resume redoes only what is missing.

    \b
    Examples:
      npr batch jobs.toml --workers 8
      npr batch jobs.toml --resume --shard 3/16      # one task of a job array
      npr batch models/*.obj --style toon,hatching --frames 8 -o out/
      npr batch jobs.toml --scheduler tcp://10.0.0.5:8786
      npr batch models/*.obj --style toon,lines --frames 8 --html -o review/
    """
    from ..batch.pool import CONTEXTS_PER_GPU, default_workers, hardware_devices, prewarm, release_warm

    # local worker processes start now, while the batch is planned (they wait for their slot)
    if inputs and not dry_run and not scheduler and workers != 0:
        if workers is None:
            workers_now = default_workers(hardware_devices(kw.get("backend")) or [None]) if devices is None else 1
        else:
            workers_now = workers
        prewarm(min(workers_now, CONTEXTS_PER_GPU))
    try:
        _batch(ctx, inputs, frames, output, workers, devices, resume, shard, dry_run, scheduler, scheduler_timeout,
               report, html, **kw)
    finally:
        release_warm()


def _batch(ctx, inputs, frames, output, workers, devices, resume, shard, dry_run, scheduler, scheduler_timeout,
           report, html, **kw):
    from ..batch import (
        Overrides,
        completed_items,
        load_manifest,
        make_plan,
        parse_shard,
        run_batch,
        select_shard,
        shortcut_manifest,
        summary_line,
    )
    from ..config import parse_set

    inputs = list(inputs)
    if not inputs:
        raise PresetError("give a manifest (.toml) or mesh files", "npr batch",
                          "e.g. npr batch jobs.toml, or npr batch models/*.obj --style toon -o out/")
    tomls = [i for i in inputs if i.lower().endswith(".toml")]
    args = renderer_kwargs(kw)
    if str(args["options"].get("azimuth", "")).strip().lower() == "auto":
        raise PresetError("--azimuth auto is for single renders", "npr batch",
                          "give degrees, or views = { azimuths = [...] } in a manifest")
    if args["options"].get("texture"):     # workers (on other hosts too) read it from anywhere
        args["options"]["texture"] = os.path.abspath(os.path.expanduser(args["options"]["texture"]))
    styles = _split_list(kw.get("style"))
    ov = Overrides(presets=tuple(args["preset"]), sets=parse_set(list(kw.get("sets") or [])),
                   options=args["options"], style_path=tuple(args["style_path"]), backend=args["backend"])
    if tomls:
        if len(inputs) != 1:
            raise PresetError("give one manifest, or mesh files, not both", "npr batch",
                              "list the meshes in the manifest's [[jobs]] meshes = [...]")
        if styles:
            raise PresetError("--style applies to the MESHES form", "npr batch",
                              "give styles per job in the manifest (styles = [...])")
        if frames:
            raise PresetError("--frames applies to the MESHES form", "npr batch",
                              "give views = { frames = N } in the manifest")
        data, source, base = load_manifest(inputs[0])
        root = Path(output) if output else base
    else:
        data = shortcut_manifest(inputs, styles, frames)
        source, base = "the command line", Path.cwd()
        root = Path(output) if output else Path("npr-out")
    plan = make_plan(data, source, base, root, ov)
    shard_kn = parse_shard(shard)
    dev_list = [None]
    if devices is not None:
        if scheduler:
            raise PresetError("--devices does not apply with --scheduler", "--devices",
                              "start one Dask worker per GPU with NPR_EGL_DEVICE=I set")
        from ..gl.devices import parse_devices

        dev_list = parse_devices(devices)
    if dry_run:
        _dry_run(plan, shard_kn, resume, kw["as_json"], completed_items, select_shard)
        return
    if html:
        _check_page_room(plan, shard_kn)
    old = None
    try:
        old = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread
        old = None
    try:
        result = run_batch(plan, workers=workers, devices=dev_list, resume=resume, shard=shard_kn,
                           scheduler=scheduler, report=report, progress=progress_enabled(kw["quiet"]),
                           scheduler_timeout=scheduler_timeout)
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
    page = _write_page(result, plan.root, kw["quiet"]) if html else None
    if kw["as_json"]:
        emit_json({"command": "batch", "items": len(result.items), "page": str(page.path) if page else None,
                   "rendered": result.count("rendered"),
                   "skipped": result.count("skipped"), "failed": result.failed,
                   "seconds": round(result.seconds, 4),
                   "report": str(result.report_path) if result.report_error is None else None,
                   "report_error": result.report_error,
                   "frames_per_second": round(result.count("rendered") / max(result.seconds, 1e-9), 3),
                   "shard": f"{shard_kn[0]}/{shard_kn[1]}" if shard_kn else None})
    if not kw["quiet"] or result.failed or result.report_error:
        click.echo(summary_line(result), err=True)
    if result.report_error:
        click.echo(f"Error: the report was not written: {result.report_error}", err=True)
    if result.failed or result.report_error:
        ctx.exit(1)


def _check_page_room(plan, shard_kn) -> None:
    """Before rendering: --html writes one page for a whole batch, and no output may lie
    in the folder that holds the page's images."""
    from ..review import GALLERY_DIR

    if shard_kn:
        raise PresetError("--html writes one page for the whole batch, not one per shard", "--html with --shard",
                          "once every shard is done: npr gallery --html -o OUT OUT/batch-report.shard-*.json")
    folder = (Path(plan.root) / GALLERY_DIR).resolve()
    for it in plan.items:
        if Path(it.output).resolve().is_relative_to(folder):
            raise PresetError(f"output {it.output} is inside {GALLERY_DIR}/, the folder of the page's images",
                              plan.source, "choose another output template, or --html off")


def _write_page(source, out_dir, quiet: bool, title: str | None = None):
    """The gallery page of a batch (a ``BatchResult``) or of batch reports (a ``Collection``)."""
    from ..review import Collection, collect_result, write_gallery_page

    col = source if isinstance(source, Collection) else collect_result(source)
    page = write_gallery_page(col, out_dir, title)
    if not quiet:
        click.echo(f"wrote {page.path} ({page.cells} items, {page.frames} frames, {page.bytes / 1024:.0f} KiB)",
                   err=True)
    return page


def _dry_run(plan, shard_kn, resume, as_json, completed_items, select_shard) -> None:
    items = select_shard(plan.items, *shard_kn) if shard_kn else plan.items
    done = completed_items(plan, items) if resume else set()
    rows = [{"status": "skip" if it.id in done else "render", "job": it.job, "mesh": it.mesh_display,
             "style": it.style_label, "frame": it.frame, "azimuth": it.azimuth, "elevation": it.elevation,
             "output": it.output} for it in items]
    if as_json:
        emit_json({"command": "batch", "dry_run": True, "items": rows,
                   "shard": f"{shard_kn[0]}/{shard_kn[1]}" if shard_kn else None})
    else:
        for r in rows:
            click.echo("\t".join(str(r[k]) for k in ("status", "job", "mesh", "style", "frame", "azimuth",
                                                     "elevation", "output")))
    meshes = len({it.mesh for it in items})
    click.echo(f"npr batch (dry run): {len(items)} frames of {meshes} meshes"
               + (f" (shard {shard_kn[0]}/{shard_kn[1]} of {len(plan.items)})" if shard_kn else "")
               + f": {len(items) - len(done)} to render, {len(done)} done", err=True)


@click.command("gallery")
@click.argument("inputs", nargs=-1, metavar="[MESH]... | REPORT.json...")
@click.option("--styles", "styles", default=None, metavar="A,B,...",
              help="Styles to show (default: every style, unless --presets is given).")
@click.option("--presets", "presets", default=None, metavar="A,B,...", help="Presets to show, one tile each.")
@size_option("Tile (frame) size (default 256x256).")
@click.option("--columns", type=click.IntRange(1, 100), default=None, help="Tiles per row (default: about square).")
@SETS_OPTION
@SSAA_OPTION
@BACKGROUND_OPTION
@AZIMUTH_OPTION
@ELEVATION_OPTION
@UP_OPTION
@FRONT_OPTION
@SEED_OPTION
@click.option("--title/--no-title", default=True, show_default=True, help="A title line with the mesh name.")
@click.option("--html", is_flag=True,
              help="Write a review page instead of a sheet: -o DIR gets index.html and a turntable of every "
                   "mesh in every style (docs/review.md).")
@click.option("--frames", "-n", type=click.IntRange(1, 720), default=None,
              help="--html: turntable frames per mesh and style (default 8).")
@click.option("--svg/--no-svg", default=True, show_default=True,
              help="--html: also write each frame's lines as SVG, for styles with vector lines.")
@click.option("--workers", "-j", type=click.IntRange(0, 4096), default=None,
              help="--html: worker processes, as npr batch (default: as npr batch).")
@click.option("--resume", is_flag=True, help="--html: keep the frames already rendered with these settings.")
@STYLE_PATH_OPTION
@BACKEND_OPTION
@click.option("--output", "-o", type=click.Path(), default=None,
              help="Output image (default npr-out/<mesh>-gallery.png); with --html a folder (default "
                   "npr-out/gallery/, or the batch's folder for reports).")
@JSON_OPTION
@QUIET_OPTION
@click.pass_context
def gallery_cmd(ctx, inputs, styles, presets, size, columns, sets, title, html, frames, svg, workers, resume,
                style_path, backend, output, as_json, quiet, **shortcuts):
    """A contact sheet of MESH (default: the sample) in every style or preset, labelled;
    with --html, a review page of many meshes.

    \b
    Examples:
      npr gallery bunny.obj -o sheet.png
      npr gallery part.stl --styles toon,hatching,stipple --size 320x320
      npr gallery bunny.obj --presets cartoon,clay,ink-silhouette
      npr gallery models/*.obj --styles toon,lines --frames 12 --html -o review/
      npr gallery --html out/batch-report.shard-*.json -o out/    # the page of a finished batch

    Every tile of a sheet shows the same side: --azimuth, else the one that shows the most.
    --set applies to every tile (a parameter to the styles that have it).
    """
    from ..config import parse_set

    inputs = list(inputs)
    options = shortcut_options({**shortcuts, "size": size or (256, 256)})
    if html:
        _html_gallery(ctx, inputs, styles, presets, size, columns, sets, options, frames, svg, workers, resume,
                      tuple(style_path), backend, output, as_json, quiet)
        return
    for flag, given in (("--frames", frames is not None), ("--workers", workers is not None), ("--resume", resume)):
        if given:
            raise PresetError(f"{flag} applies to --html", "npr gallery",
                              "add --html for a page of turntables, or leave it out for a contact sheet")
    if len(inputs) > 1 or any(i.lower().endswith(".json") for i in inputs):
        raise PresetError("a contact sheet shows one mesh", "npr gallery",
                          "add --html for a page of several meshes or of batch reports (-o DIR)")
    mesh = inputs[0] if inputs else None
    from ..gallery import gallery_entries, make_gallery
    from ..output import sidecar_path

    entries = gallery_entries(_split_list(styles), _split_list(presets), tuple(style_path))
    out = Path(output) if output else Path("npr-out") / f"{mesh_label(mesh)}-gallery.png"
    if out.is_dir():
        raise PresetError("the output is a folder", str(out), "give an image path, or --html for a page in a folder")
    from .render import _check_suffix, check_output, write_image_and_sidecar

    _check_suffix(out)
    if out.suffix.lower() == ".svg":
        raise PresetError("a gallery is a raster image", str(out), "use .png, .webp or .jpg")
    check_output(out, options["size"], True)       # before any tile renders
    sheet = make_gallery(mesh, entries, sets=parse_set(list(sets)), options=options, columns=columns,
                         title=(mesh_label(mesh) if title else None), style_path=tuple(style_path), backend=backend,
                         progress=not quiet and sys.stderr.isatty())
    write_image_and_sidecar(sheet.image, out, sheet.metadata(out.name), compress_level=6, grayscale="never",
                            transparent=sheet.transparent)
    failed = [t for t in sheet.tiles if t.error]
    if as_json:
        emit_json({"command": "gallery", "files": [str(out), str(sidecar_path(out))],
                   "tiles": [t.as_dict() for t in sheet.tiles], "size": list(sheet.image.shape[1::-1])})
    elif not quiet:
        click.echo(f"wrote {out} ({len(sheet.tiles)} tiles)", err=True)
    for t in failed:
        click.echo(f"Error: tile {t.label!r} failed: {t.error}", err=True)
    if failed:
        ctx.exit(1)


def _html_gallery(ctx, inputs, styles, presets, size, columns, sets, options, frames, svg, workers, resume,
                  style_path, backend, output, as_json, quiet) -> None:
    """``npr gallery --html``: render MESHES x styles as a batch into DIR and write its
    page, or write the page of finished batch reports."""
    from ..batch import DEFAULT_TEMPLATE, Overrides, make_plan, run_batch, summary_line
    from ..config import parse_set
    from ..review import collect_reports

    if not inputs:
        raise PresetError("--html needs mesh files or batch reports", "npr gallery",
                          "e.g. npr gallery models/*.obj --html -o review/")
    reports = [i for i in inputs if i.lower().endswith(".json")]
    if reports:
        if len(reports) != len(inputs):
            raise PresetError("give mesh files or batch reports, not both", "npr gallery --html",
                              "render the meshes with npr batch --html, or list only reports")
        given = [name for name, v in (("--styles", styles), ("--presets", presets), ("--size", size),
                                      ("--set", sets), ("--frames", frames), ("--workers", workers),
                                      ("--resume", resume), ("--columns", columns)) if v]
        if given:
            raise PresetError(f"{given[0]} applies when rendering meshes", "npr gallery --html REPORT.json",
                              "a page of reports shows what the batch rendered")
        col = collect_reports(reports)
        out = Path(output) if output else col.root
        page = _write_page(col, out, quiet)
        if as_json:
            emit_json({"command": "gallery", "page": str(page.path), "items": page.cells, "frames": page.frames,
                       "failed_frames": page.failed_frames})
        if page.failed_frames:
            ctx.exit(1)
        return
    if columns is not None:
        raise PresetError("--columns applies to a contact sheet", "npr gallery --html",
                          "the page lays out meshes in rows and styles in columns")
    if str(options.get("azimuth", "")).strip().lower() == "auto":
        raise PresetError("--azimuth auto is for a contact sheet", "npr gallery --html",
                          "a turntable starts at 0, or at --azimuth DEG")
    out = Path(output) if output else Path("npr-out") / "gallery"
    if out.exists() and not out.is_dir():
        raise PresetError("the output exists and is not a folder", str(out), "with --html, -o names a folder")
    from ..gallery import gallery_entries

    entries = gallery_entries(_split_list(styles), _split_list(presets), style_path)
    job_styles = [e.style if e.preset is None else {"name": e.label, "preset": e.preset} for e in entries]
    job = {"name": "gallery", "meshes": inputs, "styles": job_styles, "views": {"frames": frames or 8},
           "output": DEFAULT_TEMPLATE}
    sets = parse_set(list(sets))
    if svg:
        sets.setdefault("output", {})["svg"] = True
    ov = Overrides(presets=(), sets=sets, options=options, style_path=style_path, backend=backend)
    plan = make_plan({"jobs": [job]}, "the command line", Path.cwd(), out, ov)
    _check_page_room(plan, None)
    result = run_batch(plan, workers=workers, resume=resume, progress=progress_enabled(quiet))
    page = _write_page(result, plan.root, quiet)
    if as_json:
        emit_json({"command": "gallery", "page": str(page.path), "items": page.cells, "frames": page.frames,
                   "failed_frames": page.failed_frames, "report": str(result.report_path),
                   "seconds": round(result.seconds, 4)})
    if not quiet or result.failed or result.report_error:
        click.echo(summary_line(result).replace("npr batch:", "npr gallery:", 1), err=True)
    if result.failed or result.report_error:
        ctx.exit(1)
