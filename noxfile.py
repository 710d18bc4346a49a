"""The test matrix: ``nox`` runs the suite on every supported Python found here, then once
more on the oldest one with the lowest release of each direct dependency that
pyproject.toml allows (``floor``).

    nox                 # every session; a Python that is not installed is skipped, said so
    nox -s tests-3.12   # one Python
    nox -s floor        # the floors: Python 3.10, numpy 1.23.0, scipy 1.9.0, click 8.1.0, ...
    nox -s floor -- -x tests/test_cli.py   # arguments after -- go to pytest

Interpreters are found on PATH and in pyenv, asdf, mise and uv's own; none is downloaded.
Environments are made by uv (``pip install nox uv``) under .nox/.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import nox

PYTHONS = ["3.10", "3.11", "3.12", "3.13"]       # requires-python and the classifiers say the same
FLOOR_PYTHON = PYTHONS[0]

nox.options.default_venv_backend = "uv"
nox.options.download_python = "never"            # a missing Python skips its session
nox.options.error_on_missing_interpreters = False  # ... also under CI=true; .ci/run asks for the floor's
nox.options.sessions = ["tests", "floor"]

os.environ.setdefault("UV_PYTHON_DOWNLOADS", "never")


def _pyenv_pythons() -> None:
    """pyenv's shims answer only for its active versions: make every installed one we test active
    (after those already active), so ``python3.12`` finds pyenv's 3.12 without ``pyenv local``."""
    versions = Path(os.environ.get("PYENV_ROOT") or Path.home() / ".pyenv") / "versions"
    pyenv = shutil.which("pyenv")
    if pyenv is None or not versions.is_dir():
        return
    active = os.environ.get("PYENV_VERSION") or subprocess.run(
        [pyenv, "version-name"], capture_output=True, text=True).stdout.strip()
    names = [p.name for p in versions.iterdir() if p.name.count(".") == 2 and p.name.replace(".", "").isdigit()]
    newest = {}
    for name in sorted(names, key=lambda n: tuple(map(int, n.split(".")))):
        newest[name.rsplit(".", 1)[0]] = name
    extra = [newest[v] for v in PYTHONS if v in newest]
    os.environ["PYENV_VERSION"] = ":".join(dict.fromkeys([*filter(None, active.split(":")), *extra]))


_pyenv_pythons()

PYTEST = ("pytest", "-q", "-p", "no:cacheprovider")


@nox.session(python=PYTHONS)
def tests(session: nox.Session) -> None:
    """The suite with the newest releases the dependencies allow."""
    session.install(".[test]")
    session.run(*PYTEST, *session.posargs)


@nox.session(python=FLOOR_PYTHON)
def floor(session: nox.Session) -> None:
    """The suite with the lowest release of each direct dependency (the floors in pyproject.toml)."""
    session.install("--resolution", "lowest-direct", ".[test]")
    session.run("uv", "pip", "list")              # the versions this run is about
    session.run(*PYTEST, *session.posargs)
