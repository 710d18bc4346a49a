"""One exception family for everything npr reports to a user.

Every error carries three parts -- what went wrong, where, and what to do -- so the
CLI can print a single actionable line.  ``NprError`` subclasses are *user* errors
(bad input: exit code 2); anything else escaping the library is an internal failure
(exit code 1).  Each also subclasses the builtin it means (a bad preset is a ValueError,
an unwritable output an OSError, no OpenGL a RuntimeError), so Python callers can catch
them as they would any library's.
"""

from __future__ import annotations

from typing import Iterable


class NprError(Exception):
    """Base class of every error caused by bad input or a missing system piece."""

    exit_code = 2

    def __init__(self, what: str, where: str | None = None, hint: str | None = None):
        self.what = what
        self.where = where
        self.hint = hint
        super().__init__(self.line())

    def line(self) -> str:
        parts = [self.what]
        if self.where:
            parts.append(f"in {self.where}")
        msg = ", ".join(parts)
        if self.hint:
            msg += f" ({self.hint})"
        return msg


class MeshError(NprError, ValueError):
    """A mesh file is missing, unreadable or holds no usable surface (a ValueError)."""


class PresetError(NprError, ValueError):
    """A preset, manifest or --set value is invalid (a ValueError)."""


class StyleError(NprError, ValueError):
    """A style is unknown, broken, or its shaders fail to compile (a ValueError)."""


class BackendError(NprError, RuntimeError):
    """No OpenGL context could be created (a RuntimeError)."""


class OutputError(NprError, OSError):
    """An output path cannot be written (an OSError)."""


class NprWarning(UserWarning):
    """A problem that did not stop a render (a texture drawn without, a downscaled image,
    an unauthenticated connection): the CLI prints it as ``Warning: ...``; a batch lists
    it in its report."""


def warn(message: str) -> None:
    """Issue ``message`` as an :class:`NprWarning` (Python's ``warnings``)."""
    import warnings

    warnings.warn(message, NprWarning, stacklevel=3)


def did_you_mean(name: str, candidates: Iterable[str], cutoff: float = 0.6, listing: str | None = None) -> str:
    """A hint naming the closest of ``candidates`` to ``name`` ("did you mean 'toon'? "),
    followed by ``listing`` + the candidates when ``listing`` is given (e.g. "valid keys: ")."""
    import difflib

    names = [str(c) for c in candidates]
    close = difflib.get_close_matches(str(name), names, n=1, cutoff=cutoff)
    hint = f"did you mean {close[0]!r}? " if close else ""
    if listing is not None:
        hint += listing + ", ".join(names)
    return hint.strip()


def error_line(exc: BaseException) -> str:
    """One line describing a failure: an :class:`NprError`'s line, or "internal
    failure (Type: message)" for anything else (reports, logs)."""
    if isinstance(exc, NprError):
        return exc.line()
    msg = " ".join(str(exc).split())[:300]
    return f"internal failure ({type(exc).__name__}{': ' + msg if msg else ''})"
