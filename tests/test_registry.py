"""Style discovery, user styles without Python, duplicates, broken styles, shader errors."""

from __future__ import annotations

import numpy as np
import pytest
from cliutil import run

from nprcli.errors import StyleError
from nprcli.registry import StyleRegistry
from nprcli.renderer import Renderer

STYLE_TOML = '''description = "Flat red, a test style."
[params.tint]
type = "color"
default = "#ff0000"
doc = "the colour"
[[passes]]
shader = "flat.glsl"
inputs = ["gbuffer.normal"]
output = "out"
'''

FLAT_GLSL = '''#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;
uniform vec4 u_tint;
out vec4 o_color;
void main() {
    float c = fetch(gbuffer_normal, pixel()).w;
    o_color = c > 0.0 ? vec4(u_tint.rgb, 1.0) : vec4(0.0);
}
#endif
'''


def make_style(root, name="flat", glsl=FLAT_GLSL, toml=STYLE_TOML):
    d = root / name
    d.mkdir(parents=True)
    (d / "style.toml").write_text(toml)
    (d / "flat.glsl").write_text(glsl)
    return d


def test_user_style_from_style_path_needs_no_python(tmp_path, engine):
    make_style(tmp_path / "mystyles")
    r = Renderer(None, "flat", style_path=[tmp_path / "mystyles"], size=(64, 64), ssaa=1,
                 background="transparent", set=["params.tint=#00ff00"])
    img = r.render_array()
    inside = img[..., 3] == 255
    assert inside.sum() > 200
    assert np.all(img[inside][:, :3] == [0, 255, 0])


def test_style_path_env(tmp_path, monkeypatch, engine):
    make_style(tmp_path / "s")
    monkeypatch.setenv("NPR_STYLE_PATH", str(tmp_path / "s"))
    assert "flat" in StyleRegistry().names()


def test_duplicate_names_are_an_error(tmp_path):
    make_style(tmp_path / "a", "toon")
    with pytest.raises(StyleError) as e:
        StyleRegistry([tmp_path / "a"])
    assert "defined twice" in e.value.line()


def test_broken_style_stays_listed_with_error(tmp_path):
    make_style(tmp_path / "b", "broken", toml='description = "x"\n[[passes]]\nshader = "missing.glsl"\n')
    reg = StyleRegistry([tmp_path / "b"])
    assert "broken" in reg.names()
    assert "missing.glsl" in reg.styles["broken"].error
    with pytest.raises(StyleError):
        reg.get("broken")


def test_glsl_error_names_file_and_line(tmp_path, engine):
    bad = FLAT_GLSL.replace("o_color = c > 0.0", "o_color = undefined_thing + c > 0.0")
    make_style(tmp_path / "g", "badglsl", glsl=bad)
    with pytest.raises(StyleError) as e:
        Renderer(None, "badglsl", style_path=[tmp_path / "g"], size=(32, 32)).render()
    line = e.value.line()
    expected_line = bad.splitlines().index([ln for ln in bad.splitlines() if "undefined_thing" in ln][0]) + 1
    assert f"badglsl/flat.glsl:{expected_line}" in line, line


def test_every_builtin_style_has_documented_params():
    reg = StyleRegistry()
    for name in reg.names():
        s = reg.get(name)
        assert s.description
        for p, f in s.params.items():
            assert f.doc, (name, p)


def test_unknown_style_suggests(tmp_path):
    with pytest.raises(StyleError) as e:
        StyleRegistry().get("tooon")
    assert "did you mean 'toon'" in e.value.line()


def test_generated_docs_are_current():
    """docs/styles.md and docs/presets.md are generated; regenerate with `npr styles docs`."""
    from pathlib import Path

    from nprcli.docgen import presets_markdown, styles_markdown

    docs = Path(__file__).resolve().parent.parent / "docs"
    assert (docs / "styles.md").read_text() == styles_markdown(), "run `npr styles docs`"
    assert (docs / "presets.md").read_text() == presets_markdown(), "run `npr styles docs`"
    for name in StyleRegistry().names():
        assert (docs / "images" / f"{name}.png").is_file(), name


def test_glsl_error_in_an_include_names_that_file(tmp_path, engine):
    d = make_style(tmp_path / "inc", "incstyle", glsl=FLAT_GLSL.replace(
        '#include "common.glsl"', '#include "common.glsl"\n#include "broken.glsl"'))
    (d / "broken.glsl").write_text("// a helper\nfloat broken() {\n    return nope;\n}\n")
    with pytest.raises(StyleError) as e:
        Renderer(None, "incstyle", style_path=[tmp_path / "inc"], size=(32, 32)).render()
    assert "incstyle/broken.glsl:3" in e.value.line(), e.value.line()
    # portable across drivers: no #line directive but the one after the preamble
    from nprcli.gl.program import ProgramSource

    src = ProgramSource(d / "flat.glsl")
    for stage in src.stages.values():
        assert [ln for ln in stage.splitlines() if ln.startswith("#line")] == ["#line 1"]


# --------------------------------------------------------------------- wiring bugs


def test_painterly_reference_found_through_style_path(tmp_path, engine):
    """The reference style is looked up on the renderer's --style-path (it used the
    global registry and said "unknown style ... in --style")."""
    make_style(tmp_path / "mine")
    out = tmp_path / "p.png"
    res = run(["render", "--style", "painterly", "--style-path", str(tmp_path / "mine"),
                                   "--set", 'params.reference="flat"', "--size", "96x96", "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    img = np.asarray(__import__("PIL.Image", fromlist=["Image"]).open(out).convert("RGB")).astype(int)
    red = (img[..., 0] > 150) & (img[..., 1] < 110) & (img[..., 2] < 110)
    assert red.sum() > 500            # the flat red reference, painted
    res = run(["render", "--style", "painterly", "--set", 'params.reference="nosuch"',
                                   "--size", "64x64", "-o", str(tmp_path / "q.png"), "-q"])
    assert res.exit_code == 2
    assert "unknown style 'nosuch'" in res.output and "params.reference" in res.output
    assert "--style" not in res.output.split("(")[0]


def test_import_error_in_a_pass_kind_is_not_an_unknown_kind(monkeypatch, engine):
    """A broken pass-kind module is reported as the import error it is, not blamed on
    the style file as an unknown pass kind."""
    import sys

    from nprcli import passes
    from nprcli import registry as R

    monkeypatch.setitem(sys.modules, "nprcli.passes.lines", None)   # importing it raises ImportError
    monkeypatch.setattr(passes, "_LOADED", {})
    monkeypatch.setattr(R, "_REGISTRIES", {})
    with pytest.raises(ImportError):
        StyleRegistry().styles["lines"]
    res = run(["render", "--style", "lines", "--size", "32x32", "-o", "/dev/null"])
    assert res.exit_code == 1
    assert "internal failure (ModuleNotFoundError" in res.output and "nprcli.passes.lines" in res.output
    assert "unknown pass kind" not in res.output


def test_import_error_in_a_command_is_reported(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "nprcli.cli.batch", None)
    res = run(["batch", "--help"])
    assert res.exit_code == 1 and "internal failure (ModuleNotFoundError" in res.output
    assert "No such command" not in res.output


def test_broken_entry_point_style_is_listed_with_its_error(monkeypatch):
    import importlib.metadata as md

    from nprcli import registry as R

    class BrokenEP:
        name, value = "fancy", "fancy_styles:folder"

        def load(self):
            raise ModuleNotFoundError("No module named 'fancy_styles'")

    real = md.entry_points
    monkeypatch.setattr(md, "entry_points", lambda **kw: [BrokenEP()] if kw.get("group") == R.ENTRY_POINT_GROUP
                        else real(**kw))
    monkeypatch.setattr(R, "_REGISTRIES", {})
    res = run(["styles"])
    assert res.exit_code == 0
    line = next(ln for ln in res.output.splitlines() if ln.startswith("fancy"))
    assert "BROKEN" in line and "fancy_styles" in line
    with pytest.raises(StyleError):
        StyleRegistry().get("fancy")


def test_a_parameter_nothing_reads_is_a_style_error(tmp_path):
    toml = STYLE_TOML + '[params.unused_knob]\ntype = "float"\ndefault = 1.0\ndoc = "reaches nothing"\n'
    make_style(tmp_path / "u", "knob", toml=toml.replace('[[passes]]', '[params.tint2]\ntype = "float"\n'
                                                        'default = 0.0\ndoc = "x"\n[[passes]]', 1))
    reg = StyleRegistry([tmp_path / "u"])
    err = reg.styles["knob"].error
    assert "unused_knob" in err and "tint2" in err and "tint," not in err


def test_pass_kind_parameters_are_declared_once(tmp_path):
    """A style may not re-declare a parameter of its pass kind; [defaults.params]
    changes the default, which `styles show` then shows."""
    lines = (Path_of_styles() / "lines" / "style.toml").read_text()
    redeclare = lines.replace("[params.fill]", '[params.line_width]\ntype = "float"\ndefault = 3.0\n'
                              'doc = "again"\n\n[params.fill]', 1)
    d = tmp_path / "s" / "mylines"
    d.mkdir(parents=True)
    (d / "style.toml").write_text(redeclare)
    (d / "fill.glsl").write_text((Path_of_styles() / "lines" / "fill.glsl").read_text())
    reg = StyleRegistry([tmp_path / "s"])
    assert "declared by pass kind 'lines'" in reg.styles["mylines"].error
    (d / "style.toml").write_text(lines + "\n[defaults.params]\nline_width = 3.0\n")
    reg = StyleRegistry([tmp_path / "s"])
    s = reg.get("mylines")
    assert s.params["line_width"].default == 3.0 and s.param_owner["line_width"] == "lines"


def Path_of_styles():
    from nprcli.paths import styles_dir

    return styles_dir()
