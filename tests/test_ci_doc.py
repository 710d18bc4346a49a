"""docs/ci.md: its CI YAML parses and does what the text says, and the review script it
embeds (docs/ci/npr-review.sh) renders a repository's changed meshes, before and after,
and fails on a changed rendering."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"
SCRIPT = DOCS / "ci" / "npr-review.sh"


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", (DOCS / "ci.md").read_text(), re.S)


def test_the_doc_shows_the_script_as_it_is():
    assert _blocks("bash") == [SCRIPT.read_text()]


def test_the_yaml_installs_mesa_and_npr_runs_the_script_and_keeps_the_pages():
    yaml = pytest.importorskip("yaml")
    github, gitlab = (yaml.safe_load(b) for b in _blocks("yaml"))
    job = github["jobs"]["review"]
    steps = job["steps"]
    assert steps[0]["uses"].startswith("actions/checkout@") and steps[0]["with"]["fetch-depth"] == 0
    run = "\n".join(s.get("run", "") for s in steps)
    for pkg in ("libegl1", "libegl-mesa0", "libgl1-mesa-dri"):
        assert pkg in run
    assert 'pip install --quiet "$NPR_PIP"' in run and "npr doctor" in run
    assert 'bash ci/npr-review.sh "${{ github.event.pull_request.base.sha }}"' in run
    upload = steps[-1]
    assert upload["uses"].startswith("actions/upload-artifact@") and upload["if"] == "always()"
    assert upload["with"]["path"] == "review/"
    assert "labeled" in github[True]["pull_request"]["types"]        # YAML 1.1 reads `on` as true

    job = gitlab["npr-review"]
    assert job["variables"]["GIT_DEPTH"] == "0"
    before = " ".join(job["before_script"])
    for pkg in ("git", "libegl1", "libegl-mesa0", "libgl1-mesa-dri"):
        assert f" {pkg} " in before + " "
    assert job["script"] == ['bash ci/npr-review.sh "$CI_MERGE_REQUEST_DIFF_BASE_SHA"']
    assert job["artifacts"]["when"] == "always" and job["artifacts"]["paths"] == ["review/"]
    assert job["rules"][0]["variables"] == {"NPR_ALLOW_CHANGES": "1"}
    assert job["rules"][0]["changes"] == job["rules"][1]["changes"]


def _obj(path: Path, vertices, faces, digits: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        for v in vertices:
            f.write("v " + " ".join(f"{c:.{digits}f}" for c in v) + "\n")
        for a in faces:
            f.write("f %d %d %d\n" % tuple(int(i) + 1 for i in a))


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True).stdout


@pytest.mark.slow
@pytest.mark.gl
def test_the_script_renders_the_changed_meshes_and_fails_on_a_changed_look(tmp_path):
    if shutil.which("git") is None or shutil.which("bash") is None:
        pytest.skip("git and bash run the review script")
    if shutil.which("npr") is None:
        pytest.skip("the review script calls the installed `npr` command (pip install .)")
    import trimesh

    repo = tmp_path / "assets"
    repo.mkdir()
    _git(repo, "init", "-q")
    _git(repo, "config", "user.email", "ci@example.invalid")
    _git(repo, "config", "user.name", "ci")
    ball, box, torus = trimesh.creation.icosphere(2), trimesh.creation.box((1, 1, 1)), trimesh.creation.torus(1, .3)
    _obj(repo / "ball.obj", ball.vertices, ball.faces, 8)
    _obj(repo / "props" / "Box.OBJ", box.vertices, box.faces, 6)
    _obj(repo / "torus.obj", torus.vertices, torus.faces, 6)
    (repo / "README").write_text("assets\n")
    _git(repo, "add", "-A")
    _git(repo, "commit", "-qm", "base")
    base = _git(repo, "rev-parse", "HEAD").strip()

    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "NPR_STYLES": "toon,lines", "NPR_FRAMES": "2", "NPR_SIZE": "96x96"}
    env.pop("NPR_ALLOW_CHANGES", None)

    def review(**extra):
        return subprocess.run(["bash", str(SCRIPT), base], cwd=repo, env={**env, **extra},
                              capture_output=True, text=True, timeout=600)

    res = review()                                      # nothing changed yet
    assert res.returncode == 0, res.stdout + res.stderr
    assert "no mesh changed" in res.stdout

    _obj(repo / "ball.obj", ball.vertices, ball.faces, 5)              # re-exported: the same shape
    tall = trimesh.creation.box((1, 2, 1))
    _obj(repo / "props" / "Box.OBJ", tall.vertices, tall.faces, 6)     # taller: it looks different
    cone = trimesh.creation.cone(0.5, 1.0)
    _obj(repo / "cone.obj", cone.vertices, cone.faces, 6)              # new
    (repo / "torus.obj").unlink()                                      # deleted: nothing to render
    (repo / "README").write_text("assets, changed\n")
    _git(repo, "add", "-A")
    _git(repo, "commit", "-qm", "head")

    res = review()
    assert res.returncode == 1, res.stdout + res.stderr
    assert "3 mesh(es) changed" in res.stdout
    report = json.loads((repo / "review" / "diff" / "diff.json").read_text())
    status = {f["name"]: f["status"] for f in report["frames"]}
    assert {n for n, s in status.items() if s in ("over", "within", "same")} == {
        f"{m}/{s}/frame_{k:04d}.png" for m in ("ball", "Box") for s in ("toon", "lines") for k in range(2)}
    assert sorted(report["failing"]) == sorted(n for n in status if n.startswith("Box/"))
    assert all(status[f"ball/{s}/frame_{k:04d}.png"] in ("same", "within") for s in ("toon", "lines") for k in (0, 1))
    assert sorted(n for n, s in status.items() if s == "new") == [
        f"cone/{s}/frame_{k:04d}.png" for s in ("lines", "toon") for k in range(2)]
    assert "FAIL Box/toon/frame_0000.png" in res.stderr
    for side in ("old", "new", "diff"):
        assert (repo / "review" / side / "index.html").is_file()
    assert not (repo / "review" / "old" / "cone").exists() and not (repo / "review" / "new" / "torus").exists()
    assert _git(repo, "worktree", "list").count("\n") == 1            # the worktree of BASE is gone
    assert _git(repo, "status", "--porcelain", "--untracked-files=no") == ""

    res = review(NPR_ALLOW_CHANGES="1")                 # the change is meant: listed, not failed
    assert res.returncode == 0, res.stdout + res.stderr
    assert "renderings changed (allowed" in res.stdout and "FAIL Box/toon/frame_0000.png" in res.stderr
