"""Pass kinds, by name: the table a style's ``kind = "..."`` is looked up in.

A built-in kind is one module here plus one row of :data:`PASS_KINDS`; a packaged
kind registers with :func:`register_pass_kind` (or the ``npr.pass_kinds`` entry-point
group).  Modules are imported when a style first uses their kind, and an import error
is reported as what it is.  The contract is :class:`nprcli.core.passkind.PassKind`.
"""

from __future__ import annotations

import importlib

from ..core.passkind import PassKind

#: kind -> "module:Class" (modules relative to this package)
PASS_KINDS: dict[str, str] = {
    "fullscreen": ".fullscreen:FullscreenPass",
    "dilate": ".dilate:DilatePass",
    "link": ".link:LinkPass",
    "lines": ".lines:LinesPass",
    "suggestive": ".lines:SuggestivePass",
    "painterly": ".painterly:PainterlyPass",
    "points": ".points:PointsPass",
    "hatch": ".hatch:HatchPass",
    "phases": ".hatch:PhasesPass",
}

ENTRY_POINT_GROUP = "npr.pass_kinds"

_REGISTERED: dict[str, type[PassKind]] = {}
_LOADED: dict[str, type[PassKind]] = {}


class PassKindError(LookupError):
    """An unknown pass kind."""


def register_pass_kind(name: str, cls: type[PassKind]) -> None:
    """Make ``cls`` (a :class:`PassKind` subclass) available as ``kind = name``."""
    if not (isinstance(cls, type) and issubclass(cls, PassKind)):
        raise TypeError(f"pass kind {name!r} must be a PassKind subclass, got {cls!r}")
    _REGISTERED[name] = cls


def _entry_point(name: str):
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            return ep.load()       # errors propagate: a broken plugin says so
    return None


def kind_names() -> list[str]:
    return sorted({*PASS_KINDS, *_REGISTERED})


def pass_kind(name: str) -> type[PassKind]:
    """The class of pass kind ``name``; :class:`PassKindError` if there is none.  An
    error while importing the kind's module propagates unchanged."""
    cls = _LOADED.get(name) or _REGISTERED.get(name)
    if cls is not None:
        return cls
    ref = PASS_KINDS.get(name)
    if ref is not None:
        module, _, attr = ref.partition(":")
        cls = getattr(importlib.import_module(module, __name__), attr)
    else:
        cls = _entry_point(name)
        if cls is None:
            raise PassKindError(name)
        register_pass_kind(name, cls)
    _LOADED[name] = cls
    return cls
