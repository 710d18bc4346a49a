"""Style parameters as GLSL: uniform values, choice constants, texture arguments."""

from __future__ import annotations

import re
from typing import Any

from ..config import Config, unit


def param_uniforms(params_schema: dict, params: dict) -> dict[str, Any]:
    """``u_NAME`` for each parameter (choices as their index, float arrays with
    ``u_NAME_count``, screens as ``u_NAME_kind``: 0 Bayer, 1 built-in noise, 2 image)."""
    out = {}
    for name, f in params_schema.items():
        v = params[name]
        key = f"u_{name}"
        if f.type in ("float", "int"):
            out[key] = v
        elif f.type == "bool":
            out[key] = bool(v)
        elif f.type == "direction":
            out[key] = unit(v)                  # (its length says nothing; huge ones overflow a float)
        elif f.type in ("color", "vec3"):
            out[key] = tuple(v)
        elif f.type == "floats":
            out[key] = tuple(v)
            out[f"u_{name}_count"] = len(v)
        elif f.type == "choice":
            out[key] = list(f.choices).index(v)
        elif f.type == "screen":
            from ..resources.screens import _builtin_name

            builtin = _builtin_name(v)
            out[f"{key}_kind"] = 0 if (builtin or "").startswith("bayer") else (1 if builtin else 2)
    return out


def choice_defines(params_schema: dict) -> dict[str, int]:
    """Named constants for choice parameters: ``SCREEN_BAYER8`` = its index."""
    out = {}
    for name, f in params_schema.items():
        if f.type == "choice":
            for i, c in enumerate(f.choices):
                out[define_name(name, c)] = i
    return out


def value_defines(params_schema: dict, params: dict) -> dict[str, int]:
    """Parameter values as compile-time constants: ``PARAM_METHOD`` = the index of a choice
    ``params.method``, ``PARAM_USE_UV`` = 0 or 1 for a bool, and for a number
    ``PARAM_FILL_SHADING_ZERO`` = 1 where it is 0 (a strength that is off).  A shader that
    branches on one with ``#if`` compiles only the path taken, and the G-buffer targets
    only the other paths read are not rendered."""
    out = {}
    for name, f in params_schema.items():
        key = "PARAM_" + re.sub(r"\W", "_", name).upper()
        v = params[name]
        if f.type == "choice":
            out[key] = list(f.choices).index(v)
        elif f.type == "bool":
            out[key] = int(bool(v))
        elif f.type in ("float", "int"):
            out[f"{key}_ZERO"] = int(v == 0)
    return out


def define_name(param_name: str, choice: str) -> str:
    return re.sub(r"\W", "_", f"{param_name}_{choice}").upper()


def resolve_arg(value, config: Config):
    """A texture argument: ``"$name"`` -> parameter ``name``, ``"$section.key"`` -> that
    setting; lists element-wise; anything else as written."""
    if isinstance(value, str) and value.startswith("$"):
        ref = value[1:]
        if "." in ref:
            sec, key = ref.split(".", 1)
            return config.section(sec)[key]
        return config.params[ref]
    if isinstance(value, list):
        return [resolve_arg(v, config) for v in value]
    return value


def hashable(v):
    if isinstance(v, (list, tuple)):
        return tuple(hashable(x) for x in v)
    return v
