"""The configuration's field types, their messages and the layer machinery
(nprcli.config): what each type accepts and converts to, what it refuses and how a
refusal reads, how values are written back (``npr info``, docs/config.md), and how
layers are checked, resolved and merged."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from nprcli.config import (
    FIELD_TYPES,
    FLOAT32_MAX,
    MAX_DEPTH,
    SCHEMA,
    Config,
    Field,
    Invalid,
    Layer,
    check_depth,
    defaults,
    format_value,
    merge_layers,
    param,
    parse_color,
    parse_set,
    parse_value,
    read_toml,
    resolve_paths,
    size_scale,
    unit,
    validate_layer,
)
from nprcli.errors import PresetError


def ok(f: Field, v):
    return f.convert(v)


def refused(f: Field, v) -> str:
    with pytest.raises(Invalid) as e:
        f.convert(v)
    return str(e.value)


# ------------------------------------------------------------------------- numbers

def test_float_fields_take_numbers_in_their_closed_range():
    f = Field("float", 0.0, "d", 0.0, 1.5)
    assert ok(f, 0) == 0.0 and isinstance(ok(f, 1), float) and ok(f, 1.5) == 1.5
    for bad in (-0.01, 1.51, math.nan, math.inf, True, "0.5", None, [1.0]):
        assert refused(f, bad) == "a number in [0, 1.5]", bad
    assert refused(Field("float", 0.0, "d"), math.inf) == "a number in [-inf, inf]"
    assert ok(Field("float", 0.0, "d"), -1e300) == -1e300


def test_int_fields_take_whole_numbers_in_their_closed_range():
    f = Field("int", 1, "d", 1, 4)
    assert ok(f, 1) == 1 and ok(f, 4) == 4
    assert ok(f, 3.0) == 3 and type(ok(f, 3.0)) is int
    for bad in (0, 5, 2.5, True, "2", None):
        assert refused(f, bad) == "an integer in [1, 4]", bad
    assert ok(Field("int", 0, "d", None, 4), -10**9) == -10**9
    assert refused(Field("int", 0, "d", 0, None), -1) == "an integer in [0, inf]"


def test_bool_fields_take_booleans_and_their_words():
    f = Field("bool", False, "d")
    assert ok(f, True) is True and ok(f, False) is False
    for word, value in (("true", True), ("On", True), ("YES", True), ("false", False), ("off", False), ("No", False)):
        assert ok(f, word) is value, word
    for bad in (1, 0, "maybe", None):
        assert refused(f, bad) == "true or false"


# ------------------------------------------------------------------------- colours

def test_colours_from_names_hex_and_lists():
    assert parse_color("#ff000080") == (1.0, 0.0, 0.0, 128 / 255)
    assert parse_color(" red ") == (1.0, 0.0, 0.0, 1.0)
    assert parse_color([0.5, 0.25, 0]) == (0.5, 0.25, 0.0, 1.0)
    assert parse_color((1, 1, 1, 0.5)) == (1.0, 1.0, 1.0, 0.5)
    assert parse_color([255, 51, 0]) == (1.0, 0.2, 0.0, 1.0)                # 0..255 lists
    assert parse_color([255, 0, 0, 255]) == (1.0, 0.0, 0.0, 1.0)
    for bad, msg in ((["1", 0, 0], "a colour"), ([True, 0, 0], "a colour"), ([0.5, 0.5], "a colour"),
                     ([1, 2, 3, 4, 5], "a colour"), ("#12", "a colour"), ("nocolour", "a colour"), (3, "a colour"),
                     ([256, 0, 0], "colour components in 0..1 (or 0..255)"),
                     ([-0.1, 0.5, 0], "colour components in 0..1"),
                     ([2, -1, 0], "colour components in 0..1")):
        with pytest.raises(Invalid) as e:
            parse_color(bad)
        assert str(e.value).startswith(msg), bad
    assert Field("color", None, "d").convert("#00ff00") == (0.0, 1.0, 0.0, 1.0)


def test_background_is_a_colour_or_transparent():
    f = Field("background", None, "d")
    assert ok(f, "transparent") == "transparent" and ok(f, " None ") == "transparent" and ok(f, "TRANSPARENT")
    assert ok(f, "#000000") == (0.0, 0.0, 0.0, 1.0)
    assert refused(f, "clear") == "a colour or 'transparent'"
    assert refused(f, [300, 0, 0]) == "a colour or 'transparent'"


# ------------------------------------------------------------------------- sizes and vectors

def test_sizes_from_text_numbers_and_pairs():
    f = Field("size", None, "d")
    assert ok(f, "320x200") == (320, 200) and ok(f, "320X200") == (320, 200) and ok(f, "320×200") == (320, 200)
    assert ok(f, "64") == (64, 64) and ok(f, 64) == (64, 64) and ok(f, [1, 16384]) == (1, 16384)
    assert ok(f, (7, 9)) == (7, 9)
    for bad in ("0x10", "16385x1", "axb", "1x2x3", [1.5, 2], [1, 2, 3], True, [True, 2], 0, "", None):
        assert refused(f, bad) == "[width, height] or 'WIDTHxHEIGHT' (1..16384 pixels)", bad


def test_vec3_takes_three_finite_numbers_the_gpu_can_hold():
    f = Field("vec3", None, "d")
    assert ok(f, [1, 2, 3]) == (1.0, 2.0, 3.0) and all(type(x) is float for x in ok(f, [1, 2, 3]))
    assert ok(f, (FLOAT32_MAX, -FLOAT32_MAX, 0)) == (FLOAT32_MAX, -FLOAT32_MAX, 0.0)
    for bad in ([1, 2], [1, 2, 3, 4], [1, math.nan, 0], [math.inf, 0, 0], [True, 0, 0], ["1", 0, 0], "1,2,3"):
        assert refused(f, bad) == "three numbers [x, y, z]", bad
    assert refused(f, [1e39, 0, 0]) == "three numbers [x, y, z], each within ±3.4e38"
    assert refused(f, [0, 0, -1e39]) == "three numbers [x, y, z], each within ±3.4e38"


def test_directions_are_three_numbers_not_all_zero():
    f = Field("direction", None, "d")
    assert ok(f, [0, 0, 2]) == (0.0, 0.0, 2.0)
    assert ok(f, [1e-5, 0, 0]) == (1e-5, 0.0, 0.0)
    assert ok(f, [1e300, 1e300, 1e300]) == (1e300, 1e300, 1e300)     # no overflow in the check
    assert ok(f, [-1e-6, 0, 0]) == (-1e-6, 0.0, 0.0)
    for bad in ([0, 0, 0], [1e-7, 0, 0], [5e-7, 5e-7, 0], [1, 2], [math.nan, 1, 1]):
        assert refused(f, bad) == "a direction: three numbers [x, y, z], not all zero", bad


def test_unit_vectors_without_overflow():
    assert unit([0, 3, 4]) == pytest.approx((0.0, 0.6, 0.8))
    assert unit([-2, 0, 0]) == (-1.0, 0.0, 0.0)
    assert unit([1e200, 1e200, 1e200]) == pytest.approx((3 ** -0.5,) * 3)
    assert unit([1e-300, 0, -1e-300]) == pytest.approx((2 ** -0.5, 0.0, -(2 ** -0.5)))


def test_float_lists():
    f = Field("floats", None, "d", 0.0, 1.0)
    assert ok(f, 0.5) == (0.5,) and ok(f, [0, 1]) == (0.0, 1.0) and ok(f, []) == ()
    for bad in ([1.5], [-0.5], [math.nan]):
        assert refused(f, bad) == "a list of numbers in [0, 1]", bad
    for bad in (["a"], [True], True, "0.5", {"a": 1}):
        assert refused(f, bad) == "a list of numbers", bad
    assert refused(Field("floats", None, "d"), [math.inf]) == "a list of numbers in [-inf, inf]"
    assert refused(Field("floats", None, "d", None, 2.0), [3]) == "a list of numbers in [-inf, 2]"
    assert refused(Field("floats", None, "d", -1.0, None), [-3]) == "a list of numbers in [-1, inf]"


def test_azimuth_is_degrees_or_auto():
    f = SCHEMA["camera"]["azimuth"]
    assert ok(f, "auto") == "auto" and ok(f, " AUTO ") == "auto"
    assert ok(f, "45") == 45.0 and ok(f, " -30.5 ") == -30.5 and ok(f, 400) == 400.0 and type(ok(f, 3)) is float
    for bad in ("left", True, math.inf, "inf", None, [1]):
        assert refused(f, bad) == "a number of degrees or 'auto'", bad


# ------------------------------------------------------------------------- names

def test_choice_fields_suggest_the_nearest():
    f = SCHEMA["camera"]["projection"]
    assert ok(f, "orthographic") == "orthographic"
    assert refused(f, "perspectiv") == "one of 'perspective', 'orthographic' (did you mean 'perspective'?)"
    assert refused(f, "zzz") == "one of 'perspective', 'orthographic'"
    assert refused(Field("choice", None, "d"), "x") == "one of "


def test_choices_fields_take_lists_or_comma_text():
    f = SCHEMA["outline"]["attributes"]
    assert ok(f, "depth, normal") == ("depth", "normal") and ok(f, "depth,,") == ("depth",)
    assert ok(f, ["color"]) == ("color",) and ok(f, "") == ()
    for bad in ("depth,nrml", ["depth", "x"], 3):
        assert refused(f, bad) == "a list of 'depth', 'normal', 'object', 'material', 'color'", bad


def test_strings_paths_and_screens():
    s = Field("str", "", "d")
    assert ok(s, "x") == "x" and ok(s, "") == ""
    assert refused(s, 3) == "a string"
    assert refused(Field("path", "", "d"), 3) == "a file path (string)"
    c = Field("str", "", "d", choices=("a", "b"))
    assert ok(c, "a") == "a" and refused(c, "c") == "one of 'a', 'b'"
    sc = Field("screen", "", "d")
    assert ok(sc, "bayer-8") == "bayer-8"
    assert refused(sc, "") == refused(sc, 3) == "a screen name or an image path"


def test_an_unknown_field_type_is_refused():
    assert refused(Field("bogus", None, "d"), 1) == "unknown field type 'bogus'"
    assert Field("bogus", None, "d").allowed() == "bogus"


# ------------------------------------------------------------------------- written back

def test_describe_range():
    assert Field("float", 0, "d", 0.0, 10.0).describe_range() == "0..10"
    assert Field("float", 0, "d", 0.5, None).describe_range() == "0.5.."
    assert Field("int", 0, "d", None, 4).describe_range() == "..4"
    assert Field("float", 0, "d").describe_range() == ""
    assert Field("choice", "a", "d", choices=("a", "b")).describe_range() == "a|b"
    assert Field("choices", (), "d", choices=("x", "y", "z")).describe_range() == "x|y|z"
    assert Field("choice", "a", "d").describe_range() == ""
    assert Field("bool", True, "d", 0, 1).describe_range() == ""
    assert Field("float", 0, "d", 1e-7, 2.5e9).describe_range() == "1e-07..2500000000"


def test_allowed_texts_of_every_type():
    assert Field("color", None, "d").allowed().startswith("a colour: '#rrggbb'")
    assert Field("size", None, "d").allowed() == "[width, height] or 'WIDTHxHEIGHT' (1..16384 pixels)"
    assert Field("choices", None, "d").allowed() == "a list of "
    assert {t: Field(t, None, "d").allowed() for t in ("bool", "background", "vec3", "floats", "str",
                                                        "path", "screen", "azimuth")} == {
        "bool": "true or false", "background": "a colour or 'transparent'", "vec3": "three numbers [x, y, z]",
        "floats": "a list of numbers", "str": "a string", "path": "a file path (string)",
        "screen": "a screen name or an image path", "azimuth": "a number of degrees or 'auto'"}


def test_format_value_writes_values_as_a_user_would():
    assert format_value((1.0, 0.0, 0.0, 1.0)) == "#ff0000"
    assert format_value((1.0, 0.5, 0.0)) == "#ff8000"
    assert format_value((0.0, 0.0, 1.0, 0.5)) == "#0000ff80"
    assert format_value((0.0, 0.0, 0.0, 0.0)) == "#00000000"
    assert format_value((2.0, 0.5, 0.0)) == "[2, 0.5, 0]"                 # not a colour: outside 0..1
    assert format_value((-0.45, 0.55, 0.7)) == "[-0.45, 0.55, 0.7]"
    assert format_value((0.3, 0.6)) == "[0.3, 0.6]"
    assert format_value((1024, 768)) == "[1024, 768]"
    assert format_value((1, 0, 0)) == "[1, 0, 0]"                        # ints: not a colour
    assert format_value(("depth", "normal")) == "[depth, normal]"
    assert format_value((True, 0.5)) == "[true, 0.5]"
    assert format_value(()) == "[]"
    assert format_value(True) == "true" and format_value(False) == "false"
    assert format_value(0.25) == "0.25" and format_value(2.0) == "2" and format_value(1e-7) == "1e-07"
    assert format_value(3) == "3" and format_value("auto") == "auto"


def test_size_scale():
    assert size_scale({"pixel_sizes": "relative"}, 512) == 0.5
    assert size_scale({}, 2048) == 2.0
    assert size_scale({"pixel_sizes": "absolute"}, 512) == 1.0


# ------------------------------------------------------------------------- declarations

def test_param_declarations():
    f = param("float", 2, "a width", (0.5, 4))
    assert (f.type, f.default, f.min, f.max, f.doc) == ("float", 2.0, 0.5, 4, "a width")
    c = param("choice", "b", "one", choices=["a", "b"])
    assert c.choices == ("a", "b") and c.default == "b"
    assert param("str", "", "text").choices is None
    for args, kw, msg in ((("azimuth", 0, "d"), {}, "type 'azimuth' is not one of float, int, bool"),
                          (("nope", 0, "d"), {}, "type 'nope' is not one of"),
                          (("float", 0, "d", (0, 1, 2)), {}, "range must be [min, max]"),
                          (("float", 0, "d", 5), {}, "range must be [min, max]"),
                          (("choice", "a", "d"), {}, "a choice parameter needs choices"),
                          (("choices", (), "d"), {"choices": []}, "a choices parameter needs choices"),
                          (("float", 0, ""), {}, "no doc (one line saying what it does)"),
                          (("float", 5, "d", (0, 1)), {}, "default 5 is invalid: expected a number in [0, 1]")):
        with pytest.raises(ValueError) as e:
            param(*args, **kw)
        assert str(e.value).startswith(msg), (args, str(e.value))
    assert "azimuth" not in FIELD_TYPES and "float" in FIELD_TYPES and "screen" in FIELD_TYPES


def test_every_default_is_a_value_of_its_field():
    d = defaults()
    assert set(d) == set(SCHEMA)
    for sec, fields in SCHEMA.items():
        for k, f in fields.items():
            assert f.convert(f.default) == f.default == d[sec][k], (sec, k)


# ------------------------------------------------------------------------- TOML and --set

def test_read_toml_refusals_name_the_file(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text('style = "toon"\n[camera]\nfov = 20.0\n')
    assert read_toml(p) == {"style": "toon", "camera": {"fov": 20.0}}
    p.write_bytes(b'style = "t\xffoon"\n')
    with pytest.raises(PresetError) as e:
        read_toml(p, "style")
    assert e.value.what == f"cannot read style file {p}: not UTF-8 text (byte 10)"
    assert e.value.hint == "save it as UTF-8"
    p.write_text("style = \n")
    with pytest.raises(PresetError) as e:
        read_toml(p)
    assert e.value.what.startswith("invalid TOML (") and e.value.where == str(p)
    assert e.value.hint == "fix the preset's syntax"
    p.write_text("a = " + "[" * 40 + "]" * 40 + "\n")
    with pytest.raises(PresetError) as e:
        read_toml(p)
    assert e.value.what == "'a' nests tables or arrays more than 32 levels deep" and e.value.where == str(p)
    p.write_text("a = " + "[" * 2000 + "]" * 2000 + "\n")            # past the parser's own recursion
    with pytest.raises(PresetError) as e:
        read_toml(p)
    assert "more than 32 levels deep" in e.value.what


def test_check_depth_counts_levels_and_names_the_key():
    check_depth({"a": {"b": {"c": 1}}}, "here", 3)
    with pytest.raises(PresetError) as e:
        check_depth({"a": {"b": {"c": 1}}}, "here", 2)
    assert e.value.what == "'a.b' nests tables or arrays more than 32 levels deep" and e.value.where == "here"
    check_depth([[1]], "here", 2)
    with pytest.raises(PresetError):
        check_depth([[[1]]], "here", 2)
    check_depth([1, "x", 2.0], "here", 1)
    with pytest.raises(PresetError) as e:
        check_depth([[1]], "here", 1)
    assert e.value.what.startswith("values nest")
    nested = 1
    for _ in range(MAX_DEPTH):
        nested = [nested]
    check_depth(nested, "here")
    with pytest.raises(PresetError):
        check_depth([nested], "here")


def test_parse_value_is_toml_or_a_bare_string():
    assert parse_value("[1, 2]") == [1, 2] and parse_value("true") is True and parse_value("2.5") == 2.5
    assert parse_value("paper.png") == "paper.png" and parse_value("#ff0000") == "#ff0000"
    assert parse_value('"quoted"') == "quoted"
    deep = "[" * (MAX_DEPTH - 1) + "]" * (MAX_DEPTH - 1)
    parse_value(deep)
    with pytest.raises(PresetError):
        parse_value("[" + deep + "]")
    with pytest.raises(PresetError):
        parse_value("[" * 3000 + "]" * 3000)


def test_parse_set_keys_and_values():
    assert parse_set([" camera.fov = 25 ", "style= toon ", "params.x==1"]) == {
        "camera": {"fov": 25}, "style": "toon", "params": {"x": "=1"}}
    assert parse_set(["camera.fov=1", "camera.elevation=2"]) == {"camera": {"fov": 1, "elevation": 2}}
    for bad, msg in (("novalue", "--set 'novalue' is not KEY=VALUE"), ("params.=3", "--set key 'params.' must be"),
                     (".x=3", "--set key '.x' must be SECTION.KEY"), ("fov=3", "--set key 'fov' must be"),
                     ("a.b.c=1", "--set key 'a.b.c' must be")):
        with pytest.raises(PresetError) as e:
            parse_set([bad])
        assert e.value.what.startswith(msg) and e.value.where == "--set", bad
    with pytest.raises(PresetError) as e:
        parse_set(["params.x=" + "[" * 40 + "]" * 40])
    assert e.value.what == "'params.x' nests tables or arrays more than 32 levels deep"


# ------------------------------------------------------------------------- layers

def test_validate_layer_converts_and_names_what_is_wrong():
    params = {"width": param("float", 1.0, "w", (0, 10))}
    out = validate_layer({"style": "toon", "description": "d", "camera": {"fov": 20}, "params": {"width": 3}},
                         "p.toml", params)
    assert out == {"style": "toon", "description": "d", "camera": {"fov": 20.0}, "params": {"width": 3.0}}
    assert type(out["camera"]["fov"]) is float

    def error(layer, schema=params, **kw):
        with pytest.raises(PresetError) as e:
            validate_layer(layer, "p.toml", schema, **kw)
        return e.value

    assert error([1]).what == "expected a table" and error([1]).where == "p.toml"
    assert error({"style": 3}).what == "'style' must be a string"
    assert error({"description": None}).what == "'description' must be a string"
    e = error({"camra": {}})
    assert e.what == "unknown key 'camra'" and e.hint.startswith("did you mean 'camera'? valid keys: style, ")
    assert error({"camera": 3}).what == "'camera' must be a table ([camera])"
    e = error({"camera": {"fovv": 1}})
    assert e.what == "unknown key 'camera.fovv'" and e.hint.startswith("did you mean 'fov'?")
    e = error({"params": {"widht": 1}}, style_name="toon")
    assert e.what == "unknown key 'params.widht'" and e.where == "p.toml (style 'toon')"
    assert e.hint == "did you mean 'width'? valid keys: width"
    assert error({"params": {"x": 1}}).where == "p.toml"
    assert error({"params": {"x": 1}}, schema={}).hint == "valid keys: (this style has no parameters)"
    assert error({"params": {"x": 1}}, schema=None).hint == "valid keys: (this style has no parameters)"
    e = error({"camera": {"fov": 500}})
    assert e.what == "bad value 500 for 'camera.fov'" and e.hint == "expected a number in [1, 150]"
    assert validate_layer({"params": {"x": 1, "width": 2}}, "p", params, strict_params=False) == \
        {"params": {"width": 2.0}}
    with pytest.raises(PresetError):
        validate_layer({"camera": {"x": 1}}, "p", params, strict_params=False)   # only params are lenient


def test_resolve_paths_makes_file_paths_relative_to_their_file(tmp_path):
    params = {"screen": param("screen", "bayer-8", "s"), "name": param("str", "", "n")}
    layer = {"render": {"texture": "tex.png", "ssaa": 2}, "params": {"screen": "paper.png", "name": "x.png"},
             "style": "toon"}
    out = resolve_paths(layer, tmp_path, params)
    assert out["render"] == {"texture": str(tmp_path / "tex.png"), "ssaa": 2}
    assert out["params"] == {"screen": str(tmp_path / "paper.png"), "name": "x.png"}
    assert out["style"] == "toon"
    assert layer["render"]["texture"] == "tex.png" and layer["params"]["screen"] == "paper.png"   # a new dict
    absolute = str(Path("/abs/tex.png"))
    out = resolve_paths({"render": {"texture": absolute}, "params": {"screen": "Bayer_8"}}, tmp_path, params)
    assert out["render"]["texture"] == absolute and out["params"]["screen"] == "Bayer_8"
    assert resolve_paths({"render": {"texture": ""}}, tmp_path, params)["render"]["texture"] == ""
    assert resolve_paths({"render": {"texture": "~/t.png"}}, tmp_path, None)["render"]["texture"] == "~/t.png"
    assert resolve_paths({"params": {"screen": "p.png"}}, tmp_path, None)["params"]["screen"] == "p.png"


def test_merge_layers_later_wins_and_records_origins():
    params = {"width": param("float", 1.0, "w", (0, 10)), "n": param("int", 2, "n")}
    cfg = merge_layers("toon", params, [Layer("a.toml", {"style": "x", "camera": {"fov": 20.0}, "params": {"n": 3}}),
                                        Layer("--set", {"camera": {"fov": 25.0}, "description": "d"})])
    assert cfg.style == "toon"
    assert cfg.camera["fov"] == 25.0 and cfg.params == {"width": 1.0, "n": 3}
    assert cfg.origins["camera.fov"] == "--set" and cfg.origins["params.n"] == "a.toml"
    assert cfg.origins["params.width"] == "default" and cfg.origins["render.ssaa"] == "default"
    assert cfg.render == defaults()["render"]
    d = cfg.as_dict()
    assert d["style"] == "toon" and d["render"]["size"] == [1024, 1024] and d["params"]["n"] == 3
    assert d["light"]["direction"] == [-0.45, 0.55, 0.70] and set(d) == {"style", "params", *SCHEMA}
    other = cfg.copy()
    other.camera["fov"] = 1.0
    other.origins["camera.fov"] = "x"
    assert cfg.camera["fov"] == 25.0 and cfg.origins["camera.fov"] == "--set"
    assert cfg.section("light") is cfg.light
    assert isinstance(cfg, Config)
