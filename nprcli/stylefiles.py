"""The files a style and a configuration render with, and their fingerprint: with the
mesh's (``mesh/files.py``), what ``--resume`` compares (docs/batch.md, Resume).

A style reads its ``style.toml``, its GLSL and everything they ``#include`` (expanded by
``glsl.py``, without GL), the pipeline's shared shaders and the styles its passes render
(each pass kind says which: ``PassKind.referenced_styles``); a configuration names image
files (``render.texture``, image screens).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from .digests import combine, fingerprint
from .mesh.files import mesh_fingerprint
from .paths import include_dir, styles_dir


def _glsl_closure(path: Path) -> list[Path]:
    """``path`` and every file it includes (as the program loader resolves them)."""
    from .errors import NprError
    from .glsl import SourceTable, expand

    table = SourceTable()
    try:
        expand(path, table, [path.parent, include_dir()])
    except NprError:
        pass              # a broken include fails the render; the files read so far count
    return list(table.paths) or [path.resolve()]


def _label(path: Path, roots: list[tuple[str, Path]]) -> str:
    """``path`` (resolved, as ``_glsl_closure`` gives it) named relative to the first of
    ``roots`` (resolved) that holds it."""
    for name, root in roots:
        try:
            return f"{name}/{path.relative_to(root).as_posix()}"
        except ValueError:
            continue
    return str(path)


def style_files(style, params: dict | None = None, lookup: Callable | None = None) -> dict[str, Path]:
    """The files ``style`` (a registry ``Style``) renders with, ``{label: path}``: its
    ``style.toml``, every GLSL file of its folder with what it includes, the shared include
    and pipeline shaders, and (through ``lookup(name) -> Style``) the styles its passes
    render, as their kinds name them from ``params`` (``referenced_styles``).  Labels do not depend on where
    npr is installed."""
    out: dict[str, Path] = {}
    seen: set[str] = set()
    shared = [("shared", styles_dir().resolve())]

    def add_style(st) -> None:
        if st.name in seen:
            return
        seen.add(st.name)
        folder = Path(st.path)
        roots = [(f"style:{st.name}", folder.resolve()), *shared]
        out[f"style:{st.name}/style.toml"] = folder / "style.toml"
        for glsl in sorted(folder.rglob("*.glsl")):
            for f in _glsl_closure(glsl):
                out[_label(f, roots)] = f
        if st is not style or lookup is None:
            return
        from .passes import pass_kind

        for spec in st.passes:
            for name in pass_kind(spec.kind).referenced_styles(spec, params or {}):
                try:
                    add_style(lookup(name))
                except Exception:     # an unknown reference fails the render itself
                    pass

    add_style(style)
    for folder in (include_dir(), styles_dir() / "_passes"):
        for glsl in sorted(folder.glob("*.glsl")):
            for f in _glsl_closure(glsl):
                out[_label(f, shared)] = f
    return out


def config_files(config, params_schema: dict) -> dict[str, Path]:
    """Image files a configuration names: ``render.texture`` and image screens."""
    from .resources.screens import _builtin_name

    out: dict[str, Path] = {}
    tex = config.render.get("texture")
    if tex:
        out[f"file:{tex}"] = Path(tex).expanduser()
    for name, f in params_schema.items():
        v = config.params.get(name)
        if f.type == "screen" and isinstance(v, str) and _builtin_name(v) is None:
            out[f"file:{v}"] = Path(v).expanduser()
    return out


def settings_fingerprint(style, config, lookup: Callable | None = None) -> str:
    """The fingerprint of the files a style and a configuration read (``style_files``,
    ``config_files``), whatever the mesh."""
    return fingerprint({**style_files(style, config.params, lookup), **config_files(config, style.params)})


def inputs_fingerprint(style, config, mesh: str | None, lookup: Callable | None = None) -> str:
    """The fingerprint of everything a frame of ``mesh`` in ``style`` with ``config`` reads
    besides the mesh file and the configuration values: ``combine(settings_fingerprint,
    mesh_fingerprint)``."""
    return combine(settings_fingerprint(style, config, lookup), mesh_fingerprint(mesh))
