"""The configuration's refusals say what, where and what to do (docs/config.md): each
message names its source (--set, the file, the preset) and carries its hint; and the
edges of the value readers (colours as 0..255 lists, a tiny light direction, alpha)."""

import pytest

from nprcli.config import (
    MAX_DEPTH,
    SCHEMA,
    SECTIONS,
    Invalid,
    PresetError,
    check_depth,
    format_value,
    parse_color,
    parse_set,
    parse_value,
    read_toml,
    validate_layer,
)


def _deep(n: int) -> str:
    return "[" * n + "1" + "]" * n


def test_set_refusals_name_set_and_say_what_to_write():
    with pytest.raises(PresetError) as e:
        parse_set(["params.line_width"])
    assert e.value.where == "--set"
    assert e.value.hint == "write e.g. --set params.line_width=3 or --set camera.fov=25"
    with pytest.raises(PresetError) as e:
        parse_set(["render.size.x=3"])
    assert e.value.where == "--set" and e.value.hint == f"sections: {', '.join(SECTIONS)}"
    with pytest.raises(PresetError) as e:
        parse_set([f"params.x={_deep(MAX_DEPTH + 2)}"])
    assert e.value.where == "--set" and "'params.x' nests" in e.value.what
    assert e.value.hint == "no setting nests more than a few levels: check the brackets"


def test_a_value_nested_too_deep_names_set():
    for n in (MAX_DEPTH + 1, 5000):              # past the limit; past the parser's recursion
        with pytest.raises(PresetError) as e:
            parse_value(_deep(n))
        assert e.value.where == "--set" and "nest" in e.value.what, n
    assert parse_value(_deep(MAX_DEPTH - 2)) is not None


def test_depth_is_checked_past_a_scalar_met_first():
    deep = 1
    for _ in range(MAX_DEPTH + 3):
        deep = [deep]
    with pytest.raises(PresetError) as e:
        check_depth({"deep": deep, "z": 1}, "here")     # the scalar is looked at first
    assert e.value.where == "here" and "'deep' nests" in e.value.what


def test_a_toml_file_refusal_names_the_file_and_its_kind(tmp_path):
    missing = tmp_path / "gone.toml"
    with pytest.raises(PresetError) as e:
        read_toml(missing)
    assert "preset file" in e.value.what and str(missing) in e.value.what
    with pytest.raises(PresetError) as e:
        read_toml(missing, "manifest")
    assert "manifest file" in e.value.what
    deep = tmp_path / "deep.toml"
    deep.write_text(f"v = {_deep(MAX_DEPTH + 2)}\n")
    with pytest.raises(PresetError) as e:
        read_toml(deep)
    assert e.value.where == str(deep)
    very = tmp_path / "very.toml"
    very.write_text(f"v = {_deep(5000)}\n")
    with pytest.raises(PresetError) as e:
        read_toml(very)
    assert e.value.where == str(very)


@pytest.mark.parametrize("layer, what", [({"style": 3}, "'style' must be a string"),
                                         ({"render": 3}, "'render' must be a table ([render])"),
                                         ({"render": {"nope": 1}}, "unknown key 'render.nope'")])
def test_a_layer_refusal_names_its_source(layer, what):
    with pytest.raises(PresetError) as e:
        validate_layer(layer, "my-preset.toml", {})
    assert e.value.what == what and e.value.where == "my-preset.toml"


def test_colour_lists_past_one_are_0_to_255():
    assert parse_color([2, 1, 0]) == pytest.approx((2 / 255, 1 / 255, 0.0, 1.0))
    assert parse_color([1.0, 0.5, 0.0]) == pytest.approx((1.0, 0.5, 0.0, 1.0))
    with pytest.raises(Invalid) as e:
        parse_color("not-a-colour-name")
    assert "a CSS name" in str(e.value)
    for odd in (3.5, [1, 2], {"r": 1}):                 # neither a name nor a list of 3 or 4
        with pytest.raises(Invalid, match="a CSS name"):
            parse_color(odd)
    assert "a CSS name" in SCHEMA["outline"]["color"].allowed()


def test_alpha_is_written_in_255ths():
    assert format_value((1.0, 0.0, 0.0, 0.7)) == "#ff0000b2"        # round(0.7 * 255) = 178
    assert format_value((1.0, 0.0, 0.0, 1.0)) == "#ff0000"


def test_a_small_but_real_light_direction_is_kept():
    field = SCHEMA["light"]["direction"]
    assert field.convert([1e-6, 1e-6, 1e-6])        # 1.7e-6 long: a direction
    with pytest.raises(Invalid):
        field.convert([0.0, 0.0, 0.0])
