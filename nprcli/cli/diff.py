"""`npr diff OLD NEW -o REPORT_DIR`: two outputs compared frame by frame."""

from __future__ import annotations

from pathlib import Path

import click

from .options import emit_json


def _fraction(ctx, param, value):
    """A fraction 0..1, or a percentage ("0.5%")."""
    if value is None:
        return None
    from ..errors import PresetError

    text = str(value).strip()
    try:
        v = float(text[:-1]) / 100.0 if text.endswith("%") else float(text)
    except ValueError:
        v = float("nan")
    if not 0.0 <= v <= 1.0:
        raise PresetError(f"bad --{param.name.replace('_', '-')} {value!r}", f"--{param.name.replace('_', '-')}",
                          "give a fraction from 0 to 1, or a percentage such as 0.5%")
    return v


@click.command("diff")
@click.argument("old", metavar="OLD")
@click.argument("new", metavar="NEW")
@click.option("--output", "-o", type=click.Path(), default=None,
              help="Report folder: index.html, diff.json, the frames shown and their heat maps "
                   "(default: npr-out/diff/).")
@click.option("--threshold", "-t", callback=_fraction, default="0.001", show_default=True, metavar="FRACTION|P%",
              help="A frame fails when more than this fraction of its pixels differ.")
@click.option("--pixel-threshold", callback=_fraction, default="0.1", show_default=True, metavar="FRACTION|P%",
              help="A pixel differs when a channel (or alpha) changes by more than this fraction of its range.")
@click.option("--min-ssim", type=click.FloatRange(-1.0, 1.0), default=None, metavar="S",
              help="Also fail a frame whose SSIM is below S (e.g. 0.98).")
@click.option("--fail-on-new", is_flag=True, help="Fail on frames found only in NEW (they are listed either way).")
@click.option("--max-shown", type=click.IntRange(0, 100000), default=200, show_default=True,
              help="Differing frames the page shows with images (diff.json lists every one).")
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary on stdout.")
@click.option("--quiet", "-q", is_flag=True, help="Only the failing frames and the summary line.")
@click.pass_context
def diff_cmd(ctx, old, new, output, threshold, pixel_threshold, min_ssim, fail_on_new, max_shown, as_json, quiet):
    """Compare OLD and NEW frame by frame: two output folders or two batch reports.

    Frames pair up by their path inside the folder (or the batch's output names). Exit
    code 0 when every frame is within the threshold, 1 when any is not, is missing from
    NEW, is of another size or failed, 2 on bad input.

    \b
    Examples:
      npr diff baseline/ out/ -o diff-report/
      npr diff base/batch-report.json head/batch-report.json --threshold 0.5% -o report/
      npr diff a/ b/ --pixel-threshold 0 --threshold 0     # any changed pixel fails
    """
    from ..review.diff import compare, frame_line, read_side, summary_line, write_report

    out = Path(output) if output else Path("npr-out") / "diff"
    if out.exists() and not out.is_dir():
        from ..errors import PresetError

        raise PresetError("the report folder exists and is not a folder", str(out), "give -o a folder")
    a = read_side(old, exclude=(out,))
    b = read_side(new, exclude=(out,))
    result = compare(a, b, threshold=threshold, pixel_threshold=pixel_threshold, min_ssim=min_ssim,
                     fail_on_new=fail_on_new)
    page = write_report(result, out, max_shown=max_shown)
    if as_json:
        from ..review.diff import summary_counts

        emit_json({"command": "diff", "ok": result.ok, "report": str(page), "json": str(out / "diff.json"),
                   "frames": len(result.frames), "counts": summary_counts(result),
                   "failing": [f.as_dict() for f in result.failing],
                   "new": [f.name for f in result.frames if f.status == "new"]})
    for f in result.failing:
        click.echo(f"FAIL {frame_line(f)}", err=True)
    if not quiet:
        for f in result.frames:
            if f.status == "new" and not fail_on_new:
                click.echo(f"new  {frame_line(f)}", err=True)
    click.echo(summary_line(result, page), err=True)
    if not result.ok:
        ctx.exit(1)
