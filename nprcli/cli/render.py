"""`npr render`: one image."""

from __future__ import annotations

import time
from pathlib import Path

import click

from .options import camera_summary, emit_json, mesh_label, note_up, render_options, renderer_kwargs

DEFAULT_DIR = Path("npr-out")


@click.command("render")
@click.argument("mesh", required=False, type=click.Path(dir_okay=False))
@render_options
@click.option("--output", "-o", type=click.Path(), default=None,
              help="Output image (.png, .webp, .jpg, .tif; .svg for line styles). "
                   "Default: npr-out/<mesh>-<style>.png. An existing file is replaced.")
def render_cmd(mesh, output, **kw):
    """Render MESH (default: the built-in sample) to one image.

    \b
    Examples:
      npr render --style toon
      npr render bunny.obj --style hatching --size 800x800 -o bunny.png
      npr render part.stl --preset technical --background transparent
      npr render scan.ply --up z --azimuth 90

    The side shown is chosen (--azimuth auto) unless --azimuth or a preset sets it;
    STL files are taken as +Z up, glTF and the other formats as +Y up (--up).
    """
    from ..output import sidecar_path, write_image, write_json
    from ..renderer import Renderer

    t0 = time.perf_counter()
    args = renderer_kwargs(kw)
    r = Renderer(mesh, **args)
    out = Path(output) if output else DEFAULT_DIR / f"{mesh_label(mesh)}-{r.style.name}.png"
    _check_suffix(out)
    note_up(r, mesh, kw["quiet"])
    frame = r.render_frame()
    t = time.perf_counter()
    extra = _write_vector(r, frame, out)
    if extra is None:
        write_image(frame.image, out, compress_level=r.config.output["compress_level"],
                    grayscale=r.config.output["grayscale"], transparent=r.transparent)
    write_seconds = time.perf_counter() - t
    files = [str(out)]
    if r.config.output["sidecar"]:
        meta = r.metadata(frame.camera)
        meta["file"] = out.name
        write_json(sidecar_path(out), meta)
        files.append(str(sidecar_path(out)))
    total = time.perf_counter() - t0
    if kw["as_json"]:
        emit_json({"command": "render", "files": files, "style": r.style.name,
                   "size": list(r.config.render["size"]), "mesh": r.mesh.source or r.mesh.name,
                   "camera": camera_summary(frame.camera),
                   "seconds": {**{k: round(v, 4) for k, v in r.timings.items()},
                               "write": round(write_seconds, 4), "total": round(total, 4)}})
    elif not kw["quiet"]:
        auto = " (azimuth %g, chosen)" % frame.camera.azimuth if "azimuth" in frame.camera.notes else ""
        click.echo(f"wrote {out}{auto}", err=True)


def _check_suffix(out: Path) -> None:
    from ..errors import OutputError
    from ..output import IMAGE_FORMATS

    if out.suffix.lower() not in IMAGE_FORMATS and out.suffix.lower() != ".svg":
        raise OutputError(f"unsupported output format {out.suffix or '(none)'!r}", str(out),
                          f"use one of {', '.join(sorted([*IMAGE_FORMATS, '.svg']))}")


def _write_vector(r, frame, out: Path):
    """SVG output for styles that produce vector lines; None for raster outputs."""
    if out.suffix.lower() != ".svg":
        return None
    from ..errors import OutputError

    writer = getattr(r.pipeline, "write_svg", None)
    if writer is None:
        raise OutputError(f"style {r.style.name!r} has no vector output", str(out),
                          "use a line style (lines, suggestive) for .svg, or a raster format")
    from ..fileio import ensure_parent

    ensure_parent(out)   # as for images: the folder is made
    writer(r.mesh, frame.camera, out)
    return out

