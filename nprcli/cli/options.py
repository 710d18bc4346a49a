"""Options shared by the rendering commands, defined once."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from ..errors import PresetError


def _size(ctx, param, value):
    if value is None:
        return None
    from ..config import SCHEMA, Invalid

    try:
        return SCHEMA["render"]["size"].convert(value)
    except Invalid as inv:
        raise PresetError(f"bad --size {value!r}", "--size", f"expected {inv}") from None


class FiniteRange(click.FloatRange):
    """``click.FloatRange`` without NaN (which compares false with both bounds, so a plain
    range lets it through: ``--scheduler-timeout nan`` would wait forever)."""

    def convert(self, value, param, ctx):
        import math

        out = super().convert(value, param, ctx)
        if not math.isfinite(out):
            self.fail(f"{value!r} is not a number in the range {self._describe_range()}.", param, ctx)
        return out


AXES_METAVAR = "auto|x|y|z|-x|-y|-z"


def size_option(help: str = "Output size, e.g. 512x512."):
    """``--size WxH`` (checked by the configuration schema); ``help`` where a command's
    default differs (a gallery's tiles)."""
    return click.option("--size", callback=_size, default=None, metavar="WxH", help=help)


# The options the rendering commands share, each declared once (as rasterio's ``rio``
# declares its option objects); a command applies those it has.  The values are checked
# by the configuration schema.  Those whose parameter name is a key of
# ``registry.OPTION_KEYS`` are the render shortcuts (``shortcut_options``).
STYLE_OPTION = click.option("--style", "-s", default=None, help="Style name (see `npr styles`).")
PRESETS_OPTION = click.option("--preset", "-p", "presets", multiple=True,
                              help="Preset name or path; repeat to layer (later wins).")
SETS_OPTION = click.option("--set", "sets", multiple=True, metavar="SECTION.KEY=VALUE",
                           help="Override one setting, e.g. --set params.bands=4 (TOML value).")
SIZE_OPTION = size_option()
SSAA_OPTION = click.option("--ssaa", type=int, default=None, help="Supersampling factor 1-4 (1 = exact masks).")
BACKGROUND_OPTION = click.option("--background", "-b", default=None, metavar="COLOR|transparent",
                                 help="Background colour (#rrggbb, name) or 'transparent'.")
AZIMUTH_OPTION = click.option("--azimuth", default=None, metavar="DEG|auto",
                              help="Camera azimuth in degrees, or 'auto': a large silhouette, three-quarter "
                                   "from the front (the default of single views; turntables start at 0).")
ELEVATION_OPTION = click.option("--elevation", type=float, default=None, help="Camera elevation in degrees.")
UP_OPTION = click.option("--up", default=None, metavar=AXES_METAVAR,
                         help="The mesh's up axis (default auto: the side it stands on, the file "
                              "format's convention as the prior).")
FRONT_OPTION = click.option("--front", default=None, metavar=AXES_METAVAR,
                            help="The mesh axis that faces azimuth 0 (default: +Z for up y, -Y for up z).")
FOV_OPTION = click.option("--fov", type=float, default=None, help="Vertical field of view in degrees.")
ORTHO_OPTION = click.option("--ortho", "projection", flag_value="orthographic", default=None,
                            help="Orthographic projection.")
SEED_OPTION = click.option("--seed", type=int, default=None, help="Seed for every random choice.")
LAYERS_OPTION = click.option("--layers", "layers", flag_value=True, default=None,
                             help="Also write each frame's layers beside it: a mask per line type, depth, normal, "
                                  "ids and N.V maps, listed in its sidecar (docs/datasets.md).")
TEXTURE_OPTION = click.option("--texture", default=None, metavar="IMAGE",
                              help="Base-colour image for a mesh with UVs that names none (e.g. an OBJ without "
                                   "mtllib).")
STYLE_PATH_OPTION = click.option("--style-path", "style_path", multiple=True, type=click.Path(),
                                 help="Extra folder of styles (repeatable; also $NPR_STYLE_PATH).")
BACKEND_OPTION = click.option("--backend", default=None,
                              help="OpenGL backend: auto (default: EGL on Linux, else the platform's context), "
                                   "egl, or default (GLX/CGL/WGL); also $NPR_BACKEND.")
JSON_OPTION = click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary on stdout.")
QUIET_OPTION = click.option("--quiet", "-q", is_flag=True, help="No progress output.")


def apply(options, fn):
    """``fn`` with ``options`` applied, the first listed first in ``--help``."""
    for o in reversed(options):
        fn = o(fn)
    return fn


def note_up(r, mesh: str | None, quiet: bool) -> None:
    """One line on stderr when the up axis was chosen (camera.up = 'auto') and is not +Y,
    or not the file format's convention."""
    from ..camera import axis_label

    up, _, why = r.view_axes
    if quiet or not why.startswith("auto: "):
        return
    convention = r.mesh.up_convention()
    usual = convention[0] if convention else "y"
    if up == "y" and usual == "y":
        return
    other = "y" if up != "y" else usual
    name = Path(mesh).name if mesh else "sample"
    click.echo(f"{name}: {axis_label(up)} taken as up ({why[6:]}); --up {other} keeps {axis_label(other)} up",
               err=True)


def camera_summary(camera) -> dict:
    """The view a render used, for --json: up, front, azimuth, elevation, distance, what was chosen."""
    d = camera.as_dict()
    out = {k: d[k] for k in ("up", "front", "azimuth", "elevation", "distance", "projection", "fit")}
    if "half_height" in d:
        out["half_height"] = d["half_height"]
    out["chosen"] = camera.notes
    return out


def render_options(fn):
    """Decorator: the options of `render`, `turntable` and `batch`."""
    return apply([STYLE_OPTION, PRESETS_OPTION, SETS_OPTION, SIZE_OPTION, SSAA_OPTION, BACKGROUND_OPTION,
                  AZIMUTH_OPTION, ELEVATION_OPTION, UP_OPTION, FRONT_OPTION, FOV_OPTION, ORTHO_OPTION, SEED_OPTION,
                  LAYERS_OPTION, TEXTURE_OPTION, STYLE_PATH_OPTION, BACKEND_OPTION, JSON_OPTION, QUIET_OPTION], fn)


def shortcut_options(kw: dict) -> dict:
    """The parsed options that are render shortcuts (``registry.OPTION_KEYS``), those given."""
    from ..registry import OPTION_KEYS

    return {k: v for k, v in kw.items() if k in OPTION_KEYS and v is not None}


def renderer_kwargs(kw: dict) -> dict:
    """Split the parsed options into Renderer arguments."""
    return dict(style=kw.get("style"), preset=list(kw.get("presets") or []), set=list(kw.get("sets") or []),
                options=shortcut_options(kw), style_path=tuple(kw.get("style_path") or ()),
                backend=kw.get("backend"))


def mesh_label(mesh: str | None) -> str:
    return Path(mesh).stem if mesh else "sample"


def emit_json(data: dict) -> None:
    from ..output import _json_default

    sys.stdout.write(json.dumps(data, indent=2, sort_keys=True, default=_json_default) + "\n")
    sys.stdout.flush()


def progress_enabled(quiet: bool) -> bool:
    return not quiet and sys.stderr.isatty()
