"""Helpers the CLI tests share: run ``npr`` in-process, read its one error line."""

from __future__ import annotations

import inspect
import os

from click.testing import CliRunner, Result

from nprcli.cli import cli


class _Both(Result):
    @property
    def output(self) -> str:
        return self.stdout + self.stderr


class _Apart(CliRunner):
    """click 8.1's runner told to keep stderr apart, whose ``output`` then still has both."""

    def __init__(self):
        super().__init__(mix_stderr=False)

    def invoke(self, *args, **kwargs):
        res = super().invoke(*args, **kwargs)
        res.__class__ = _Both
        return res


def runner() -> CliRunner:
    """A runner whose results have ``stdout`` and ``stderr`` apart and both in ``output``, as click
    8.2 gives them; click 8.1 mixes stderr into stdout unless told (``mix_stderr``, gone in 8.2)."""
    if "mix_stderr" in inspect.signature(CliRunner.__init__).parameters:
        return _Apart()
    return CliRunner()


def run(args, cwd=None, env=None):
    """``npr ARGS`` through click's runner, from ``cwd`` when given."""
    old = os.getcwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        return runner().invoke(cli, args, catch_exceptions=False, env=env)
    finally:
        os.chdir(old)


def one_error_line(res) -> str:
    """The one ``Error: ...`` line of a result (fails when there is not exactly one)."""
    lines = [ln for ln in res.output.strip().splitlines() if ln.startswith("Error: ")]
    assert len(lines) == 1, res.output
    return lines[0]
