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
    from ..output import sidecar_path
    from ..renderer import Renderer

    t0 = time.perf_counter()
    args = renderer_kwargs(kw)
    r = Renderer(mesh, **args)
    out = Path(output) if output else DEFAULT_DIR / f"{mesh_label(mesh)}-{r.style.name}.png"
    _check_suffix(out)
    note_up(r, mesh, kw["quiet"])
    sidecar = bool(r.config.output["sidecar"])
    vector = out.suffix.lower() == ".svg"
    if vector and not r.pipeline.has_vector_output:
        from ..errors import OutputError

        raise OutputError(f"style {r.style.name!r} has no vector output", str(out),
                          "use a line style (lines, suggestive) for .svg, or a raster format")
    check_output(out, r.config.render["size"], sidecar)
    frame = r.render_frame()
    t = time.perf_counter()
    meta = None
    if sidecar:
        meta = r.metadata(frame.camera)
        meta["file"] = out.name
    if frame.layers is not None:
        _note_layers(r, kw["quiet"])
    if vector:
        _write_vector(r.vector_lines(frame.camera).svg_text(), frame, out, meta)
    else:
        write_image_and_sidecar(frame.image, out, meta, compress_level=r.config.output["compress_level"],
                                grayscale=r.config.output["grayscale"], transparent=r.transparent,
                                layers=frame.layers)
    write_seconds = time.perf_counter() - t
    files = [str(out)]
    if sidecar:
        files.append(str(sidecar_path(out)))
    if frame.layers is not None:
        from ..output import layer_path

        files += [str(layer_path(out, n, a)) for n, a in frame.layers.items()]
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
        if out.is_dir():
            raise OutputError(f"output path is a folder: {out}", str(out),
                              f"give a file name, e.g. -o {out / 'render.png'}; npr turntable writes its frames "
                              "into a folder")
        raise OutputError(f"unsupported output format {out.suffix or '(none)'!r}", str(out),
                          f"use one of {', '.join(sorted([*IMAGE_FORMATS, '.svg']))}")


def check_output(out: Path, size, sidecar: bool) -> None:
    """Before rendering: a name the filesystem allows (with its sidecar's) and a writable
    folder with room for the image."""
    from ..fileio import check_name_length, check_writable

    check_name_length(out, ["{name}.json"] if sidecar else [])
    check_writable(out.parent, need_bytes=int(size[0]) * int(size[1]) * 4)


def _note_layers(r, quiet: bool) -> None:
    """Say on stderr which line layers cannot be made (a style without lines, a type it
    does not draw)."""
    if not quiet:
        for note in r.layer_plan()[1]:
            click.echo(f"note: {note}", err=True)


def write_image_and_sidecar(image, out: Path, meta: dict | None, layers: dict | None = None, **kw) -> None:
    """The image, its ``layers`` (``--layers``: masks and maps, listed in the sidecar) and
    (``meta`` not None) its sidecar, which records the image's sha256: all written before
    any replaces its file, under the folder's lock so that two runs writing one file never
    pair one's image with the other's sidecar."""
    import hashlib

    from ..fileio import write_together
    from ..locks import FolderLock
    from ..output import image_bytes, json_bytes, layer_files, sidecar_path

    data = image_bytes(image, out, **kw)
    files, stale = [(out, data)], [sidecar_path(out)]
    if layers is not None:
        extra, names = layer_files(out, layers)
        files += extra
        if meta is not None:
            meta["layers"] = names
    if meta is not None:
        meta["image_sha256"] = hashlib.sha256(data).hexdigest()
        files.append((sidecar_path(out), json_bytes(meta)))
        stale = []
    with FolderLock(out.parent, purpose="npr render", wait=10.0):
        write_together(files, stale)      # without a sidecar, an earlier one would describe this image


def _write_vector(svg: str, frame, out: Path, meta: dict | None) -> None:
    """The frame's vector lines as SVG (``svg``: the document), its layers and its
    sidecar, under the folder's lock."""
    from ..fileio import staged_alongside, write_together
    from ..locks import FolderLock
    from ..output import json_bytes, layer_files, sidecar_path
    from ..svg import write_svg_text

    extra, names = layer_files(out, frame.layers)
    if meta is not None and frame.layers is not None:
        meta["layers"] = names
    with FolderLock(out.parent, purpose="npr render", wait=10.0):
        with staged_alongside(sidecar_path(out), json_bytes(meta) if meta is not None else None):
            write_svg_text(out, svg)
        write_together(extra)
