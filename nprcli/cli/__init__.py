"""The ``npr`` command line: a thin layer over :mod:`nprcli.renderer`.

Commands are listed in :data:`COMMANDS` and imported when used, so ``npr render``
loads only what rendering needs.
"""

from __future__ import annotations

import importlib
import traceback

import click

from .._version import __version__
from ..errors import NprError, NprWarning

#: command -> "module:attribute" (modules relative to this package)
COMMANDS: dict[str, str] = {
    "render": ".render:render_cmd",
    "turntable": ".turntable:turntable_cmd",
    "batch": ".batch:batch_cmd",
    "gallery": ".batch:gallery_cmd",
    "diff": ".diff:diff_cmd",
    "styles": ".info:styles_cmd",
    "presets": ".info:presets_cmd",
    "doctor": ".info:doctor_cmd",
}


class NprGroup(click.Group):
    """Commands from :data:`COMMANDS`, imported on use (an import error is reported as
    the internal failure it is); library errors become one ``Error: ...`` line and an
    exit code, ``NprWarning``s one ``Warning: ...`` line each."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*COMMANDS, *self.commands})

    def get_command(self, ctx: click.Context, name: str):
        if name in self.commands:
            return self.commands[name]
        ref = COMMANDS.get(name)
        if ref is None:
            return None
        module, _, attr = ref.partition(":")
        return getattr(importlib.import_module(module, __name__), attr)

    def invoke(self, ctx: click.Context):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("always", NprWarning)
            shown = warnings.showwarning

            def show(message, category, filename, lineno, file=None, line=None):
                if issubclass(category, NprWarning):
                    click.echo(f"Warning: {message}", err=True)
                else:
                    shown(message, category, filename, lineno, file, line)

            warnings.showwarning = show
            return self._invoke(ctx)

    def _invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except NprError as exc:
            if ctx.obj and ctx.obj.get("debug"):
                traceback.print_exc()
            click.echo(f"Error: {exc.line()}", err=True)
            ctx.exit(exc.exit_code)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except BrokenPipeError:
            # output piped into `head` and closed: not an error of ours
            import os
            import sys

            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            ctx.exit(0)
        except KeyboardInterrupt:
            click.echo("Error: interrupted; finished files are complete, nothing is half-written", err=True)
            ctx.exit(130)
        except Exception as exc:  # an internal failure: say so, point at --debug
            if ctx.obj and ctx.obj.get("debug"):
                traceback.print_exc()
            msg = " ".join(str(exc).split())[:300] or type(exc).__name__
            click.echo(f"Error: internal failure ({type(exc).__name__}: {msg}); "
                       "rerun with --debug for the traceback and report it", err=True)
            ctx.exit(1)


@click.group(cls=NprGroup, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, "--version", prog_name="npr")
@click.option("--debug", is_flag=True, help="Show tracebacks for errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """npr: batch non-photorealistic rendering of 3D meshes.

    \b
    Examples:
      npr render --style toon                      # the built-in sample -> npr-out/
      npr render bunny.obj --style hatching -o bunny.png
      npr turntable part.stl --up z --frames 36 --preset technical -o spin/
      npr styles show hatching
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug
    from ..environment import check

    check()          # a bad NPR_* value stops every command here, with one line


def main(argv=None) -> None:
    from ..heap import keep_freed_memory

    keep_freed_memory()     # frame buffers reused from frame to frame (nprcli/heap.py)
    try:
        cli.main(args=argv, prog_name="npr", standalone_mode=True)
    except SystemExit:
        raise


if __name__ == "__main__":  # pragma: no cover
    main()
