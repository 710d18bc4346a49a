"""The numeric and on/off ``NPR_*`` environment settings, read one way.

A value that is set but not understood is an error that names the variable and what
it takes, not a silent default: ``NPR_LINE_WORKERS=four`` must not quietly mean none.
The CLI checks every one of them before a command runs (:func:`check`), so a bad value
stops it at once rather than in a worker or a background thread.
"""

from __future__ import annotations

import os

from .errors import NprError


class SettingError(NprError):
    """An ``NPR_*`` environment variable has a value npr cannot use."""


#: name -> (kind, what it takes): the settings :func:`check` reads
SETTINGS: dict[str, tuple[str, str]] = {
    "NPR_LINE_WORKERS": ("count", "a whole number of processes, 0 for none"),
    "NPR_COMPUTE_PASSES": ("switch", "1 (on) or 0 (off)"),
    "NPR_MESH_CACHE_MB": ("size", "a number of megabytes, 0 or more"),
}


def _raw(name: str) -> str | None:
    value = os.environ.get(name, "").strip()
    return value or None


def _bad(name: str, value: str) -> SettingError:
    return SettingError(f"{name}={value!r} is not understood", "the environment",
                        f"set it to {SETTINGS[name][1]}, or unset it")


def _number(name: str, convert, ok):
    """``convert(value)`` of the setting if ``ok`` of it, None when unset or blank."""
    value = _raw(name)
    if value is None:
        return None
    try:
        x = convert(value)
    except ValueError:
        raise _bad(name, value) from None
    if not ok(x):
        raise _bad(name, value)
    return x


def count(name: str) -> int | None:
    """A whole number >= 0, or None when unset or blank."""
    return _number(name, int, lambda n: n >= 0)


def switch(name: str) -> bool | None:
    """"1" True, "0" False, None when unset or blank."""
    value = _raw(name)
    if value is None:
        return None
    if value not in ("0", "1"):
        raise _bad(name, value)
    return value == "1"


def size(name: str) -> float | None:
    """A finite number >= 0, or None when unset or blank."""
    return _number(name, float, lambda x: 0.0 <= x < float("inf"))


def check() -> None:
    """Read every setting of :data:`SETTINGS`; raise :class:`SettingError` on the first bad one."""
    readers = {"count": count, "switch": switch, "size": size}
    for name, (kind, _) in SETTINGS.items():
        readers[kind](name)
