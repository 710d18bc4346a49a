"""The distribution as users get it: its name, metadata, what the wheel and sdist hold,
and the wheel installed alone in a fresh environment, rendering from its own data.

The sdist and the wheel are built once for the module (``python -m build``: the wheel
is built from the sdist, as an index's users and downstream packagers build it).
"""

from __future__ import annotations

import email.parser
import importlib.util
import re
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

import nprcli
from nprcli._version import DISTRIBUTION

ROOT = Path(__file__).resolve().parent.parent

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
PROJECT = PYPROJECT["project"]


def shipped(folder: str) -> list[str]:
    """The files of a data folder as git tracks them (what a clean checkout has)."""
    res = subprocess.run(["git", "ls-files", folder], cwd=ROOT, capture_output=True, text=True)
    if res.returncode != 0 or not res.stdout.strip():
        base = ROOT / folder
        return sorted(str(p.relative_to(ROOT)) for p in base.rglob("*")
                      if p.is_file() and "__pycache__" not in p.parts)
    return sorted(res.stdout.split())



@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    """(sdist, wheel) built once from this tree."""
    for mod in ("build", "hatchling"):
        if importlib.util.find_spec(mod) is None:
            pytest.skip(f"{mod} is not installed (pip install '.[test]')")
    out = tmp_path_factory.mktemp("dist")
    res = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out), str(ROOT)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    (sdist,) = out.glob("*.tar.gz")
    (wheel,) = out.glob("*.whl")
    return sdist, wheel


def wheel_metadata(wheel: Path):
    with zipfile.ZipFile(wheel) as z:
        name = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
        return email.parser.Parser().parsestr(z.read(name).decode("utf-8"))


def test_distribution_name_is_one_and_said():
    assert PROJECT["name"] == DISTRIBUTION == "npr-render"
    assert PROJECT["scripts"] == {"npr": "nprcli.cli:main"}
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert f"pip install {DISTRIBUTION}" in readme and f"pipx install {DISTRIBUTION}" in readme


def test_install_hints_name_this_distribution():
    """`pip install npr` or `'npr[video]'` would install the other project of that name."""
    bad = re.compile(r"pip install ['\"]?npr(\[|['\"]?(\s|$))")
    files = [ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *(ROOT / "nprcli").rglob("*.py")]
    hits = [f"{f.relative_to(ROOT)}:{n}" for f in files
            for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1) if bad.search(line)]
    assert not hits, hits


def test_version_in_one_place_and_shown(tmp_path):
    from cliutil import run

    assert PROJECT["dynamic"] == ["version"] and "version" not in PROJECT
    assert PYPROJECT["tool"]["hatch"]["version"]["path"] == "nprcli/_version.py"
    assert re.fullmatch(r"\d+\.\d+\.\d+", nprcli.__version__)
    res = run(["--version"])
    assert res.exit_code == 0 and nprcli.__version__ in res.output


def test_changelog_keeps_a_changelog():
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert "Keep a Changelog" in text
    heads = re.findall(r"^## \[([^\]]+)\]", text, re.M)
    assert heads and heads[0] in ("Unreleased", nprcli.__version__), heads
    if heads[0] == "Unreleased":
        assert f"v{nprcli.__version__}" in text.split("\n## ")[1]     # the version it will be
    for head in heads:                                               # each heading has its link
        assert re.search(rf"^\[{re.escape(head)}\]: https://", text, re.M), head
    for section in re.findall(r"^### (\w+)", text, re.M):
        assert section in ("Added", "Changed", "Deprecated", "Removed", "Fixed", "Security")


def test_license_is_mit():
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text
    assert PROJECT["license"] == "MIT" and PROJECT["license-files"] == ["LICENSE"]


@pytest.mark.slow
def test_metadata(dist):
    _, wheel = dist
    meta = wheel_metadata(wheel)
    assert meta["Name"] == DISTRIBUTION and meta["Version"] == nprcli.__version__
    assert meta["License-Expression"] == "MIT" and meta["Requires-Python"] == PROJECT["requires-python"]
    assert meta["Author"] and meta["Keywords"] and meta["Summary"]
    assert meta["Description-Content-Type"] == "text/markdown" and "npr-render" in meta.get_payload()
    urls = dict(u.split(", ", 1) for u in meta.get_all("Project-URL"))
    assert {"Homepage", "Source", "Issues", "Changelog", "Documentation"} <= set(urls)
    assert all(u.startswith("https://") for u in urls.values())
    classifiers = set(meta.get_all("Classifier"))
    for needed in ("Topic :: Multimedia :: Graphics :: 3D Rendering", "Operating System :: POSIX :: Linux",
                   "Operating System :: MacOS", "Operating System :: Microsoft :: Windows",
                   "Environment :: Console", "Programming Language :: Python :: 3 :: Only"):
        assert needed in classifiers, needed
    assert not any(c.startswith("License ::") for c in classifiers)   # the SPDX expression says it
    # the Python versions claimed: every minor from requires-python's floor, none below it
    floor = tuple(int(x) for x in re.fullmatch(r">=(\d+)\.(\d+)", PROJECT["requires-python"]).groups())
    minors = sorted(int(c.rsplit(".", 1)[1]) for c in classifiers
                    if re.fullmatch(r"Programming Language :: Python :: 3\.\d+", c))
    assert minors and minors[0] == floor[1] and minors == list(range(minors[0], minors[-1] + 1))
    wanted = {r.split(";")[0].split(">")[0].split("=")[0].strip() for r in PROJECT["dependencies"]}
    got = {r.split(";")[0].split(">")[0].split("=")[0].strip() for r in meta.get_all("Requires-Dist")
           if "extra ==" not in r}
    assert wanted == got


@pytest.mark.slow
def test_wheel_holds_the_package_and_its_data(dist):
    _, wheel = dist
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        entry_points = z.read(next(n for n in names if n.endswith(".dist-info/entry_points.txt"))).decode()
    for folder in ("styles", "presets"):
        files = shipped(folder)
        assert files, folder
        missing = [f for f in files if f"nprcli/_data/{f}" not in names]
        assert not missing, f"not in the wheel: {missing[:5]}"
    code = [str(p.relative_to(ROOT)).replace("\\", "/") for p in (ROOT / "nprcli").rglob("*.py")]
    assert not [c for c in code if c not in names]
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert "npr = nprcli.cli:main" in entry_points
    assert not [n for n in names if n.startswith(("tests/", "bench/", "docs/", "styles/", "presets/"))]
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]


@pytest.mark.slow
def test_sdist_builds_from_its_own_files(dist):
    sdist, _ = dist
    with tarfile.open(sdist) as t:
        names = {n.split("/", 1)[1] for n in t.getnames() if "/" in n}
    for needed in ("pyproject.toml", "README.md", "LICENSE", "CHANGELOG.md", "nprcli/_version.py",
                   "tests/conftest.py", "tests/wheel_smoke.py"):
        assert needed in names, needed
    assert set(shipped("styles")) <= names and set(shipped("presets")) <= names


def wheel_record(wheel: Path) -> set[str]:
    """Each file's path and hash (the RECORD less its own line)."""
    with zipfile.ZipFile(wheel) as z:
        name = next(n for n in z.namelist() if n.endswith(".dist-info/RECORD"))
        return {ln for ln in z.read(name).decode().splitlines() if ln and not ln.startswith(name)}


@pytest.mark.slow
def test_sdist_builds_the_same_wheel_as_the_tree(dist, tmp_path):
    """The fixture's wheel was built from the sdist; one built straight from the tree
    holds the same files, byte for byte."""
    _, from_sdist = dist
    res = subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(tmp_path),
                          str(ROOT)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    (from_tree,) = tmp_path.glob("*.whl")
    assert from_tree.name == from_sdist.name
    assert wheel_record(from_tree) == wheel_record(from_sdist)


@pytest.mark.slow
def test_twine_check(dist):
    if importlib.util.find_spec("twine") is None:
        pytest.skip("twine is not installed (pip install '.[test]')")
    res = subprocess.run([sys.executable, "-m", "twine", "check", "--strict", *map(str, dist)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.slow
@pytest.mark.gl
def test_wheel_alone_installs_and_renders(dist, tmp_path):
    """A fresh environment away from the source tree: `npr` and every style and preset,
    from the wheel's own styles/ and presets/."""
    import wheel_smoke

    _, wheel = dist
    result = wheel_smoke.smoke(wheel, tmp_path)
    assert nprcli.__version__ in result["version"]
    assert Path(result["package"]).is_relative_to(tmp_path / "venv")
    assert "toon" in result["styles"] and "technical" in result["presets"]
    from nprcli.registry import list_presets, registry

    names = {(im["kind"], im["name"]) for im in result["images"]}
    assert names == ({("style", s) for s in registry().names()} | {("preset", p.name) for p in list_presets()})
    shutil.rmtree(tmp_path / "venv", ignore_errors=True)
