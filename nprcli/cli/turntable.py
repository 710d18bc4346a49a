"""`npr turntable`: a frame sequence orbiting the mesh."""

from __future__ import annotations

import os
import time
from pathlib import Path

import click

from .options import (
    FiniteRange,
    camera_summary,
    emit_json,
    mesh_label,
    note_up,
    progress_enabled,
    render_options,
    renderer_kwargs,
)


@click.command("turntable")
@click.argument("mesh", required=False, type=click.Path(dir_okay=False))
@click.option("--frames", "-n", type=click.IntRange(1, 100000), default=36, show_default=True,
              help="Number of frames; frame k is at azimuth start + k*360/N.")
@render_options
@click.option("--output", "-o", type=click.Path(), default=None,
              help="Output folder (default npr-out/<mesh>-<style>/; frames there are replaced), "
                   "or an animation: spin.gif, spin.webp (Pillow) or spin.mp4 (imageio-ffmpeg).")
@click.option("--fps", type=FiniteRange(0.1, 1000.0), default=24.0, show_default=True,
              help="Frames per second of an animated output (GIF stores 1/100 s steps).")
def turntable_cmd(mesh, frames, output, fps, **kw):
    """Render MESH (default: the sample) from FRAMES azimuths around its up axis.

    Writes DIR/frame_0000.png ... and DIR/manifest.json, or with -o NAME.gif,
    .webp or .mp4 one looping animation (and NAME.gif.json); the start azimuth
    is --azimuth (or the preset's camera.azimuth; 0 unless set, 'auto' = the
    side `npr render` picks).  Every frame has the same camera distance, fitted
    to the whole turn: frame 0 is identical to `npr render --azimuth START --set
    camera.fit=turn`.

    \b
    Examples:
      npr turntable bunny.obj --frames 36 --style toon -o spin/
      npr turntable bunny.obj --frames 36 --style toon -o spin.gif --fps 12
      npr turntable bunny.obj --frames 72 --size 720x720 -o spin.mp4 --fps 30
    """
    from ..output import ANIMATION_FORMATS

    suffix = Path(output).suffix.lower() if output else ""
    if suffix in ANIMATION_FORMATS and kw.get("layers"):
        from ..errors import OutputError

        raise OutputError("--layers writes files beside each frame, not into an animation", str(output),
                          "give a folder for PNG frames with --layers")
    if suffix in ANIMATION_FORMATS:
        return _animation(mesh, frames, Path(output), fps, kw)
    if suffix in _NOT_A_FOLDER:
        from ..errors import OutputError

        raise OutputError(f"unsupported turntable output {suffix!r}", str(output),
                          f"give a folder for PNG frames, or an animation: {', '.join(ANIMATION_FORMATS)}")
    from tqdm import tqdm

    from ..camera import camera_matrices
    from ..fileio import remove_file
    from ..locks import FolderLock
    from ..output import AsyncWriter, layer_path, write_json
    from ..renderer import Renderer
    from .render import _note_layers

    t0 = time.perf_counter()
    r = Renderer(mesh, **renderer_kwargs(kw))
    note_up(r, mesh, kw["quiet"])
    if r.config.output["layers"]:
        _note_layers(r, kw["quiet"])
    out_dir = Path(output) if output else Path("npr-out") / f"{mesh_label(mesh)}-{r.style.name}"
    paths = _frame_paths(r, frames, out_dir)
    files = []
    bar = tqdm(total=frames, unit="frame", desc=f"{r.style.name}", disable=not progress_enabled(kw["quiet"]),
               dynamic_ncols=True)
    views, cams = [], []
    with FolderLock(out_dir, purpose="npr turntable", wait=2.0, tree=True):
        remove_file(out_dir / "manifest.json")   # it would describe frames that are about to change
        with AsyncWriter() as writer:
            for fr in r.turntable(frames, look_ahead=True):
                cams.append(fr.camera)
                path = paths[fr.index]
                writer.submit(fr.image, path, after=bar.update, compress_level=r.config.output["compress_level"],
                              grayscale=r.config.output["grayscale"], transparent=r.transparent)
                files.append(str(path))
                view = {"frame": fr.index, "file": path.relative_to(out_dir).as_posix(),
                        "azimuth": fr.camera.azimuth,
                        "camera": camera_matrices(fr.camera, r.mesh.center, r.mesh.scale)}
                if fr.layers is not None:
                    writer.submit_layers(fr.layers, path, r.config.output["compress_level"])
                    view["layers"] = {n: layer_path(path, n, a).relative_to(out_dir).as_posix()
                                      for n, a in fr.layers.items()}
                    files += [str(layer_path(path, n, a)) for n, a in fr.layers.items()]
                views.append(view)
        bar.close()
        meta = r.metadata(cams[0])
        meta["frames"] = views
        write_json(out_dir / "manifest.json", meta)
    total = time.perf_counter() - t0
    if kw["as_json"]:
        emit_json({"command": "turntable", "files": files + [str(out_dir / "manifest.json")],
                   "frames": frames, "style": r.style.name, "size": list(r.config.render["size"]),
                   "camera": camera_summary(cams[0]),
                   "seconds": {**{k: round(v, 4) for k, v in r.timings.items()},
                               "encode": round(writer.encode_seconds, 4), "total": round(total, 4)},
                   "frames_per_second": round(frames / max(total, 1e-9), 3)})
    elif not kw["quiet"]:
        click.echo(f"wrote {frames} frames to {out_dir}", err=True)


def _frame_paths(r, frames: int, out_dir: Path) -> list[Path]:
    """Each frame's file from ``output.pattern``, checked before anything renders: known
    fields only, ``{frame}`` when there are several frames, one file per frame, inside
    ``out_dir``, names the filesystem allows, a writable folder."""
    from ..fileio import check_name_length, check_writable, name_max
    from ..output import IMAGE_FORMATS
    from ..templates import check_distinct, check_real_folders, check_template, inside

    where = r.config.origins.get("output.pattern", "output.pattern")
    where = "the default output.pattern" if where == "default" else where
    pattern = check_template(r.config.output["pattern"], {"frame": 0, "azimuth": 0.0}, where=where,
                             key="output.pattern", required=("frame",) if frames > 1 else (),
                             suffixes=IMAGE_FORMATS, example="frame_{frame:04d}.png",
                             spec_hint="frame is an integer ({frame:04d}); azimuth a number ({azimuth:05.1f})")
    azimuths = r.turntable_azimuths(frames)
    names = check_distinct(pattern, [{"frame": k, "azimuth": a} for k, a in enumerate(azimuths)], where=where,
                           key="output.pattern")
    limit = name_max(out_dir)
    paths = []
    for n in names:
        inside(out_dir, n, where=f"{where} (output.pattern)", template=pattern)
        rel = Path(os.path.normpath(n))
        check_name_length(rel, where=f"{where} (output.pattern)", limit=limit)
        paths.append(Path(out_dir) / rel)
    check_real_folders(out_dir, paths, where=f"{where} (output.pattern)")
    w, h = r.config.render["size"]
    check_writable(out_dir, need_bytes=w * h * 4)
    return paths


_NOT_A_FOLDER = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".apng", ".avi", ".mov", ".mkv", ".webm",
                 ".svg")


def _animation(mesh, frames: int, out: Path, fps: float, kw: dict) -> None:
    """Render the turntable into memory and encode one animated file."""
    from tqdm import tqdm

    from ..output import sidecar_path, write_animation
    from ..renderer import Renderer

    t0 = time.perf_counter()
    if out.suffix.lower() == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401  (fail before rendering)
        except ImportError:
            from ..errors import OutputError

            raise OutputError("MP4 output needs imageio-ffmpeg", str(out),
                              "pip install 'npr-render[video]', or write .gif or .webp") from None
    from ..fileio import staged_alongside
    from ..locks import FolderLock
    from ..output import json_bytes
    from .render import check_output

    r = Renderer(mesh, **renderer_kwargs(kw))
    note_up(r, mesh, kw["quiet"])
    check_output(out, r.config.render["size"], bool(r.config.output["sidecar"]))
    bar = tqdm(total=frames, unit="frame", desc=f"{r.style.name}", disable=not progress_enabled(kw["quiet"]),
               dynamic_ncols=True)
    images, views, cams = [], [], []
    for fr in r.turntable(frames, look_ahead=True):
        cams.append(fr.camera)
        images.append(fr.image)
        views.append({"frame": fr.index, "azimuth": fr.camera.azimuth})
        bar.update(1)
    bar.close()
    t = time.perf_counter()
    files = [str(out)]
    with FolderLock(out.parent, purpose="npr turntable", wait=10.0):
        sidecar = None
        if r.config.output["sidecar"]:
            meta = r.metadata(cams[0])
            meta.update({"file": out.name, "fps": fps, "frames": views})
            sidecar = json_bytes(meta)
            files.append(str(sidecar_path(out)))
        with staged_alongside(sidecar_path(out), sidecar):
            write_animation(images, out, fps=fps, transparent=r.transparent)
    encode = time.perf_counter() - t
    total = time.perf_counter() - t0
    if kw["as_json"]:
        emit_json({"command": "turntable", "files": files, "frames": frames, "fps": fps, "style": r.style.name,
                   "size": list(r.config.render["size"]), "camera": camera_summary(cams[0]),
                   "seconds": {**{k: round(v, 4) for k, v in r.timings.items()}, "encode": round(encode, 4),
                               "total": round(total, 4)},
                   "frames_per_second": round(frames / max(total, 1e-9), 3)})
    elif not kw["quiet"]:
        click.echo(f"wrote {frames} frames to {out}", err=True)

