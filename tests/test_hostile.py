"""Hostile inputs: planted links and devices in output folders, input files that are not
files, forged or damaged cache entries, values at the edges of what numbers hold.

Each test makes its folders, meshes and images itself, checks the exit code and the one
error line (which file or key), and that nothing written earlier was changed.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from cliutil import one_error_line, run

TINY = ["--size", "16x16", "--ssaa", "1"]


def ball(path: Path) -> Path:
    import trimesh

    path.parent.mkdir(parents=True, exist_ok=True)
    trimesh.creation.icosphere(subdivisions=1).export(str(path))
    return path


def pack(folder: Path) -> Path:
    """A downloaded model pack: a mesh and a manifest whose folder is the output root."""
    ball(folder / "ball.obj")
    (folder / "jobs.toml").write_text('[[jobs]]\nmeshes = ["ball.obj"]\nstyles = ["toon"]\n'
                                      'render = { size = [16, 16], ssaa = 1 }\n')
    return folder / "jobs.toml"


# --------------------------------------------------------------------------- files of fixed names


@pytest.mark.parametrize("kind", ["symlink", "hardlink", "fifo"])
def test_a_planted_lock_file_is_refused_and_what_it_points_to_is_kept(tmp_path, kind, engine):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious data")
    manifest = pack(tmp_path / "pack")
    lock = tmp_path / "pack" / ".npr-lock"
    if kind == "symlink":
        lock.symlink_to(Path("..") / "victim.txt")
    elif kind == "hardlink":
        os.link(victim, lock)
    else:
        os.mkfifo(lock)
    words = {"symlink": "a symbolic link", "hardlink": "2 hard links", "fifo": "a named pipe"}[kind]
    for args in (["batch", str(manifest), "-j", "0", "-q"],
                 ["render", "--style", "toon", *TINY, "-o", str(tmp_path / "pack" / "x.png"), "-q"],
                 ["turntable", "--style", "toon", *TINY, "-n", "2", "-o", str(tmp_path / "pack"), "-q"]):
        res = run(args)
        assert res.exit_code == 2, res.output
        err = one_error_line(res)
        assert f"lock file {lock}" in err and words in err, err
    assert victim.read_text() == "precious data"
    assert sorted(p.name for p in (tmp_path / "pack").iterdir()) == [".npr-lock", "ball.obj", "jobs.toml"]
    assert lock.is_symlink() or kind != "symlink"
