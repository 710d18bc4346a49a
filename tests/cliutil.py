"""Helpers the CLI tests share: run ``npr`` in-process, read its one error line."""

from __future__ import annotations

import os

from click.testing import CliRunner

from nprcli.cli import cli


def run(args, cwd=None, env=None):
    """``npr ARGS`` through click's runner, from ``cwd`` when given."""
    old = os.getcwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        return CliRunner().invoke(cli, args, catch_exceptions=False, env=env)
    finally:
        os.chdir(old)


def one_error_line(res) -> str:
    """The one ``Error: ...`` line of a result (fails when there is not exactly one)."""
    lines = [ln for ln in res.output.strip().splitlines() if ln.startswith("Error: ")]
    assert len(lines) == 1, res.output
    return lines[0]
