"""Render functions the batch tests inject into workers with ``NPR_BATCH_RENDER=batch_faults:NAME``
(the worker's render function, docs/batch.md): a simulated driver crash and a slow render.

Workers import this module by name, so the tests put this folder on the workers' path
(spawned workers inherit the parent's ``sys.path``; a subprocess gets ``PYTHONPATH``).
"""

from __future__ import annotations

import os
import time
from pathlib import Path


def crash_render(renderer, azimuth, elevation, frame):
    """``os._exit(86)`` -- a simulated driver crash -- when rendering the mesh whose file stem
    is ``$NPR_TEST_CRASH``; with ``$NPR_TEST_CRASH_ONCE=FILE`` only while FILE does not exist
    (it creates FILE first), so the retry succeeds.  Otherwise renders normally."""
    stem = os.environ.get("NPR_TEST_CRASH")
    if stem and Path(renderer.mesh.source or "").stem == stem:
        once = os.environ.get("NPR_TEST_CRASH_ONCE")
        if not once or not os.path.exists(once):
            if once:
                Path(once).write_text("crashed\n")
            os._exit(86)
    return renderer.render_frame(azimuth, elevation, frame)


def slow_render(renderer, azimuth, elevation, frame):
    """Sleeps ``$NPR_TEST_RENDER_DELAY`` seconds before each frame (to kill a batch part-way)."""
    time.sleep(float(os.environ.get("NPR_TEST_RENDER_DELAY", "0")))
    return renderer.render_frame(azimuth, elevation, frame)
