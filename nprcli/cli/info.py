"""`npr styles`, `npr presets`, `npr doctor`: what is there and whether it works."""

from __future__ import annotations

import platform
import sys
import textwrap

import click

from .options import emit_json


class StylesGroup(click.Group):
    pass


@click.group("styles", invoke_without_command=True, cls=StylesGroup)
@click.option("--style-path", "style_path", multiple=True, type=click.Path(), help="Extra folder of styles.")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable list.")
@click.pass_context
def styles_cmd(ctx, style_path, as_json):
    """List the styles with their descriptions (`npr styles show NAME` for parameters)."""
    ctx.obj = dict(ctx.obj or {}, style_path=style_path)
    if ctx.invoked_subcommand is not None:
        return
    from ..registry import registry

    reg = registry(style_path)
    if as_json:
        emit_json({n: {"description": s.description, "path": str(s.path), "origin": s.origin,
                       "error": s.error} for n, s in reg.styles.items()})
        return
    width = max((len(n) for n in reg.names()), default=8)
    for name in reg.names():
        s = reg.styles[name]
        desc = f"BROKEN: {s.error}" if s.error else s.description
        origin = "" if s.origin == "built-in" else f" [{s.origin}: {s.path}]"
        click.echo(f"{name:<{width}}  {desc}{origin}")


@styles_cmd.command("show")
@click.argument("name")
@click.pass_context
def styles_show(ctx, name):
    """Print every parameter of style NAME: type, default, range and doc."""
    from ..config import format_value
    from ..registry import registry

    reg = registry((ctx.obj or {}).get("style_path", ()))
    s = reg.get(name)
    click.echo(f"{s.name}: {s.description}")
    if s.reference:
        click.echo(f"reference: {s.reference}")
    click.echo(f"path: {s.path}")
    if not s.params:
        click.echo("\n(no parameters)")
    else:
        click.echo("\nparameters (set with --set params.NAME=VALUE):")
        rows = [(n, f.type, format_value(f.default), f.describe_range(), f.doc) for n, f in s.params.items()]
        w = [max(len(r[i]) for r in rows + [("name", "type", "default", "range", "")]) for i in range(4)]
        click.echo(f"  {'name':<{w[0]}}  {'type':<{w[1]}}  {'default':<{w[2]}}  {'range':<{w[3]}}  doc")
        for r in rows:
            click.echo(f"  {r[0]:<{w[0]}}  {r[1]:<{w[1]}}  {r[2]:<{w[2]}}  {r[3]:<{w[3]}}  {r[4]}")
    if s.defaults:
        click.echo("\nsettings this style changes from the global defaults:")
        for sec, vals in s.defaults.items():
            for k, v in vals.items():
                click.echo(f"  {sec}.{k} = {format_value(v)}")


@styles_cmd.command("docs")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="docs", show_default=True,
              help="Folder for styles.md, presets.md (and images/).")
@click.option("--images", is_flag=True, help="Also render docs/images/<style>.png with the tool itself.")
def styles_docs(out_dir, images):
    """Regenerate docs/styles.md and docs/presets.md from the style and preset files."""
    from pathlib import Path

    from ..docgen import write_docs

    for p in write_docs(Path(out_dir), images):
        click.echo(f"wrote {p}", err=True)


@click.command("presets")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable list.")
def presets_cmd(as_json):
    """List the presets (use with --preset NAME)."""
    from ..registry import list_presets

    ps = list_presets()
    if as_json:
        emit_json({p.name: {"style": p.style, "description": p.description, "path": str(p.path)} for p in ps})
        return
    w = max((len(p.name) for p in ps), default=8)
    sw = max((len(p.style or "-") for p in ps), default=5)
    for p in ps:
        click.echo(f"{p.name:<{w}}  {p.style or '-':<{sw}}  {p.description}")


def package_versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    from .._version import DISTRIBUTION, __version__

    out = {}
    for pkg in (DISTRIBUTION, "moderngl", "glcontext", "trimesh", "numpy", "scipy", "pillow", "click", "tqdm"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = __version__ + " (not installed: a source tree)" if pkg == DISTRIBUTION else "not installed"
    return out


@click.command("doctor")
@click.option("--backend", default=None, help="Backend to test (auto, egl, default).")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable report.")
def doctor_cmd(backend, as_json):
    """Check the OpenGL context and print what npr runs on."""
    from .._version import DISTRIBUTION
    from ..gl.context import context_choice, get_context, gl_info, resolve_backend
    from ..gl.devices import egl_devices
    from ..resources.cache import cache_dir

    report = {"python": sys.version.split()[0], "platform": platform.platform(),
              "packages": package_versions(), "backend": resolve_backend(backend),
              "cache_dir": str(cache_dir() or "off")}
    try:
        report["egl_devices"] = [d.as_dict() for d in egl_devices()]
    except Exception as exc:  # enumeration is informative only
        report["egl_devices"] = f"unavailable ({exc})"
    ctx = get_context(backend)
    info = gl_info(ctx)
    report["gl"] = info.as_dict()
    report["context"] = context_choice()
    if as_json:
        emit_json(report)
        return
    click.echo(f"npr ({DISTRIBUTION} {report['packages'][DISTRIBUTION]}) on Python {report['python']} "
               f"({report['platform']})")
    choice = report["context"] or {}
    click.echo(f"backend:      {choice.get('backend', report['backend'])} -- {choice.get('why', '?')}")
    for failed in choice.get("failed", ()):
        click.echo(f"  tried first: {failed}")
    click.echo(f"GL vendor:    {info.vendor}")
    click.echo(f"GL renderer:  {info.renderer}" + ("  (software)" if info.software else "  (hardware)"))
    click.echo(f"GL version:   {info.version}  (GLSL {info.glsl})")
    click.echo(f"max samples:  {info.max_samples}   max texture: {info.max_texture_size}   "
               f"draw buffers: {info.max_draw_buffers}")
    devs = report["egl_devices"]
    if isinstance(devs, list):
        click.echo(f"EGL devices:  {len(devs)}" + "".join(f"\n  [{d['index']}] {d['name']}" for d in devs))
    else:
        click.echo(f"EGL devices:  {devs}")
    click.echo(f"cache:        {report['cache_dir']}")
    click.echo("packages:     " + ", ".join(f"{k} {v}" for k, v in report["packages"].items()))
    if info.software:
        click.echo(textwrap.fill("note: a software renderer (CPU). It works everywhere; a GPU with EGL "
                                 "drivers renders far faster.", 100))

