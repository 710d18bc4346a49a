"""The messages between a batch and its workers.  See docs/batch.md (workers).
"""

from __future__ import annotations

from ..errors import NprError


def error_line(exc: BaseException) -> str:
    """One line describing a failure, as the report records it."""
    if isinstance(exc, NprError):
        return exc.line()
    msg = " ".join(str(exc).split())[:300]
    return f"internal failure ({type(exc).__name__}{': ' + msg if msg else ''})"
