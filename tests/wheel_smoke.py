"""Install a built wheel alone in a fresh virtual environment, away from the source
tree, and render with it: the sample in every style and every preset, plus the CLI's
`npr render`, `npr styles`, `npr presets`, `npr doctor` and `npr --version`.

    python tests/wheel_smoke.py dist/npr_render-*.whl [--keep DIR]

Run from CI after `python -m build`, and by tests/test_packaging.py.  The styles and
presets must come from the wheel (``nprcli/_data``), never from a checkout.  Exits
non-zero, saying what failed, on any problem; prints one line per image.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

#: run inside the fresh environment: one image per style and per preset, each checked
#: to hold a drawing (more than a few grey levels), from the wheel's own data
RENDER_ALL = r"""
import json, sys
from pathlib import Path
import nprcli
from nprcli import paths
from nprcli.registry import list_presets, registry

out = Path(sys.argv[1])
site = Path(nprcli.__file__).resolve().parent
assert paths.styles_dir().resolve() == site / "_data" / "styles", paths.styles_dir()
assert paths.presets_dir().resolve() == site / "_data" / "presets", paths.presets_dir()
jobs = [("style", s, dict(style=s)) for s in registry().names()]
jobs += [("preset", p.name, dict(preset=p.name)) for p in list_presets()]
done = []
for kind, name, kw in jobs:
    with nprcli.Renderer(None, options={"size": (160, 120)}, **kw) as r:
        img = r.render()
    path = out / f"{kind}-{name}.png"
    img.save(path)
    levels = len(img.convert("L").getcolors(256) or ())
    assert levels > 2, f"{kind} {name}: a blank image ({levels} grey levels)"
    done.append({"kind": kind, "name": name, "levels": levels, "path": str(path)})
print(json.dumps({"package": str(site), "images": done}))
"""


def run(cmd, cwd, env, timeout=600):
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if res.returncode != 0:
        cmdline = " ".join(map(str, cmd))
        raise SystemExit(f"failed ({res.returncode}): {cmdline}\n{res.stdout[-2000:]}{res.stderr[-4000:]}")
    return res.stdout


def _pip_with_python_option() -> bool:
    """Whether this interpreter has a pip that installs into another one (``--python``)."""
    try:
        from pip import __version__
    except ImportError:
        return False
    major, minor = (int(x) for x in __version__.split(".")[:2])
    return (major, minor) >= (22, 3)


def smoke(wheel: Path, work: Path) -> dict:
    wheel = wheel.resolve()
    env_dir, here = work / "venv", work / "elsewhere"
    here.mkdir(parents=True, exist_ok=True)
    # The environment gets no pip of its own: this interpreter's pip installs into it
    # (``--python``, pip 22.3 on), which spares a copy of pip being installed and compiled
    # there; and no bytecode is compiled at install (``--no-compile``: a few thousand files
    # of numpy and scipy, of which the commands below import a part).  Where this pip is
    # older or missing, the environment's own pip does it.
    outer = _pip_with_python_option()
    venv.EnvBuilder(with_pip=not outer, clear=True).create(env_dir)
    bindir = env_dir / ("Scripts" if os.name == "nt" else "bin")
    python = bindir / ("python.exe" if os.name == "nt" else "python")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env["PATH"] = str(bindir) + os.pathsep + env.get("PATH", "")
    env["NPR_CACHE_DIR"] = str(work / "cache")
    pip = [sys.executable, "-m", "pip", "--python", str(python)] if outer else [python, "-m", "pip"]
    run([*pip, "install", "--quiet", "--disable-pip-version-check", "--no-compile", str(wheel)], here, env, 1200)
    npr = [str(bindir / ("npr.exe" if os.name == "nt" else "npr"))]
    version = run(npr + ["--version"], here, env).strip()
    styles = run(npr + ["styles"], here, env)
    presets = run(npr + ["presets"], here, env)
    doctor = json.loads(run(npr + ["doctor", "--json"], here, env))
    run(npr + ["render", "--style", "toon", "-o", "x.png"], here, env)
    assert (here / "x.png").stat().st_size > 1000, "npr render wrote no image"
    script = work / "render_all.py"
    script.write_text(RENDER_ALL)
    images = json.loads(run([python, str(script), str(here)], here, env, 1200).strip().splitlines()[-1])
    return {"version": version, "styles": styles, "presets": presets, "doctor": doctor,
            "cli_image": str(here / "x.png"), **images}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("wheel", type=Path)
    ap.add_argument("--keep", type=Path, help="work in this folder and keep it (else a temporary one)")
    args = ap.parse_args(argv)
    if args.keep:
        result = smoke(args.wheel, args.keep.resolve())
    else:
        with tempfile.TemporaryDirectory(prefix="npr-wheel-") as tmp:
            result = smoke(args.wheel, Path(tmp))
    print(result["version"], "from", result["package"])
    print("backend:", (result["doctor"].get("context") or {}).get("why"))
    for im in result["images"]:
        print(f"{im['kind']:>6} {im['name']:<16} {im['levels']:>3} grey levels")
    print(f"{len(result['images'])} images rendered from the wheel")
    return 0


if __name__ == "__main__":
    sys.exit(main())
