"""The C heap of a rendering process: freed frame buffers kept for the next frame.

A frame's read-backs, its layers' maps and their conversions are arrays of 0.25 to 16 MB,
made anew each frame.  glibc serves an allocation of that size by ``mmap`` and returns it
to the system on ``free``, so the next frame's arrays start as fresh pages the kernel must
fault in and zero, a page at a time: on a 512x512 frame with its layers that was most of
the layers' conversion (docs/performance.md, "The heap").  :func:`keep_freed_memory`
raises glibc's mmap threshold and trim threshold so such blocks come from the heap and
stay there when freed: a steady frame loop then reuses the same pages.  The peak is not
raised (a block kept is reused, not added to); up to ``TRIM_BYTES`` of free heap may stay
resident between frames.

Called by the CLI and by batch workers, not on import: a program using the Python API
keeps its own allocator settings.  Only on glibc; a ``MALLOC_MMAP_THRESHOLD_`` or
``MALLOC_TRIM_THRESHOLD_`` set in the environment is left as the user set it.
"""

from __future__ import annotations

import ctypes
import os
import sys

#: blocks up to this size come from the heap (glibc's own dynamic limit tops out here too)
MMAP_BYTES = 32 << 20
#: free heap above this much is given back to the system
TRIM_BYTES = 128 << 20

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3

_done = False


def keep_freed_memory() -> bool:
    """Set the thresholds once in this process; True when they were set."""
    global _done
    if _done or not sys.platform.startswith("linux"):
        return False
    _done = True
    try:
        libc = ctypes.CDLL(None)        # the process's own symbols: libc's, without a library search
        mallopt = libc.mallopt
        if not hasattr(libc, "gnu_get_libc_version"):    # glibc only: musl has no such thresholds
            return False
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    ok = False
    if "MALLOC_MMAP_THRESHOLD_" not in os.environ:
        ok = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_BYTES)) or ok
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ:
        ok = bool(mallopt(_M_TRIM_THRESHOLD, TRIM_BYTES)) or ok
    return ok
