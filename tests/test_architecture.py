"""The package's structure: imports point one way, modules stay small, the docs show
the current import graph (tests/importgraph.py)."""

from __future__ import annotations

import ast

import importgraph as IG
import pytest

MAX_LINES = 500
LONG_MARK = "Long module:"    # a module over MAX_LINES says why, in its docstring, after this


@pytest.fixture(scope="module")
def graph():
    """The package's import graph, parsed once for the tests that read it (every module's
    source: most of a second each time)."""
    return IG.graph()


def test_import_graph_has_no_cycle(graph):
    assert IG.cycles(graph) == []


def test_imports_point_down_the_layers(graph):
    assert IG.upward(graph) == []


def test_every_module_has_a_layer(graph):
    for m in graph:
        IG.layer_of(m)


def test_sibling_layers_may_not_import_each_other():
    """The model knows nothing of GL, GL nothing of meshes; a layer below may be used."""
    g = {"nprcli.mesh": {"nprcli.gl.program", "nprcli.errors"}, "nprcli.gl.program": {"nprcli.camera"},
         "nprcli.errors": set(), "nprcli.camera": set()}
    assert IG.upward(g) == [("nprcli.gl.program", "nprcli.camera"), ("nprcli.mesh", "nprcli.gl.program")]


def test_cycle_detector_finds_a_cycle():
    assert IG.cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_architecture_doc_shows_the_current_graph(graph):
    text = IG.DOC.read_text(encoding="utf-8")
    assert IG.doc_section(graph) in text, "run `python tests/importgraph.py --write`"


def test_long_modules_say_why():
    for name, path in IG.modules().items():
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > MAX_LINES:
            doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
            assert LONG_MARK in doc, f"{name} has {n} lines: split it, or say why after '{LONG_MARK}'"


# ----------------------------------------------------------- the worked examples of the docs

import re  # noqa: E402

import numpy as np  # noqa: E402


def _example_files(heading: str) -> dict[str, str]:
    """The fenced blocks under ``heading`` whose first line names a file."""
    text = IG.DOC.read_text(encoding="utf-8")
    section = text.split(heading, 1)[1].split("\n### ", 1)[0].split("\n## ", 1)[0]
    files = {}
    for body in re.findall(r"```[a-z]*\n(.*?)```", section, re.S):
        m = re.match(r"(?:#|//) file: (\S+)\n", body)
        if m:
            files[m.group(1)] = body
    return files


def _sphere():
    import trimesh

    from nprcli.mesh import from_trimesh

    return from_trimesh(trimesh.creation.icosphere(subdivisions=3), name="ball")


def test_worked_example_style_renders(tmp_path, engine):
    from nprcli.renderer import Renderer

    files = _example_files("### Worked example: a style is one folder")
    assert set(files) == {"style.toml", "fill.glsl"}
    d = tmp_path / "styles" / "twotone"
    d.mkdir(parents=True)
    for name, body in files.items():
        (d / name).write_text(body)
    r = Renderer(_sphere(), "twotone", style_path=[tmp_path / "styles"], size=(128, 128), ssaa=1)
    assert {"warm", "cool", "crease_angle", "smooth_contours", "line_width"} <= set(r.style.params)
    assert "silhouette" not in r.style.params       # only the sources it lists
    img = np.asarray(r.render().convert("RGB")).astype(int)
    warm = (np.abs(img - [0xf2, 0xc4, 0x8d]).sum(axis=2) < 30).sum()
    cool = (np.abs(img - [0x5d, 0x7f, 0xa3]).sum(axis=2) < 30).sum()
    ink = (img.sum(axis=2) < 150).sum()
    assert warm > 1000 and cool > 300 and ink > 150      # both tones and a contour


def test_worked_example_pass_kind_renders(tmp_path, engine, monkeypatch):
    import importlib.util

    from nprcli import passes
    from nprcli.renderer import Renderer

    files = _example_files("### Worked example: a pass kind")
    assert set(files) == {"blur.py", "style.toml", "colour.glsl", "box.glsl"}
    (tmp_path / "blur.py").write_text(files.pop("blur.py"))
    spec = importlib.util.spec_from_file_location("blur_example", tmp_path / "blur.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(passes, "_REGISTERED", dict(passes._REGISTERED))
    passes.register_pass_kind("blur", module.BlurPass)
    d = tmp_path / "styles" / "softtoon"
    d.mkdir(parents=True)
    for name, body in files.items():
        (d / name).write_text(body)

    def sharpest_step(blur):
        r = Renderer(_sphere(), "softtoon", style_path=[tmp_path / "styles"], size=(96, 96), ssaa=1,
                     background="#000000", set=[f"params.blur_passes={blur}"])
        img = np.asarray(r.render().convert("L")).astype(int)
        return max(np.abs(np.diff(img, axis=0)).max(), np.abs(np.diff(img, axis=1)).max())

    assert Renderer(_sphere(), "softtoon", style_path=[tmp_path / "styles"]).style.params[
        "blur_passes"].default == 3
    sharp, soft = sharpest_step(0), sharpest_step(3)
    assert sharp > 100 and soft < 0.45 * sharp     # the rim, then blurred
