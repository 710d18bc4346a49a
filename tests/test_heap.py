"""nprcli/heap.py: a frame loop's arrays reuse freed pages instead of faulting in new ones."""

import os
import subprocess
import sys

import pytest

LOOP = """
import resource, sys
import numpy as np
if sys.argv[1] == "1":
    from nprcli.heap import keep_freed_memory
    assert keep_freed_memory()
np.ones(1 << 20, np.float32)                      # warm up
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(40):
    # a frame's read-backs and maps, 1 to 3 MB each, all freed once the frame is written
    frame = [np.ones((512, 512, c), np.float32) for c in (1, 2, 3, 3, 4, 4)]
    del frame
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(keep: bool, **env) -> int:
    # glibc's own variables out (Dask, imported by other tests, sets MALLOC_TRIM_THRESHOLD_)
    clean = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    out = subprocess.run([sys.executable, "-c", LOOP, "1" if keep else "0"], capture_output=True, text=True,
                         check=True, timeout=60, env={**clean, **env})
    return int(out.stdout.split()[-1])


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's thresholds")
def test_freed_frame_buffers_are_reused_without_page_faults():
    plain, kept = _faults(False), _faults(True)
    # 40 frames of 17 MB (4,352 pages) come back as fresh pages without the setting
    assert plain > 40_000, plain
    assert kept < plain / 10, (kept, plain)
    # a threshold the user (or Dask) set is theirs: left as it is
    assert _faults(True, MALLOC_TRIM_THRESHOLD_="65536") > plain / 2
