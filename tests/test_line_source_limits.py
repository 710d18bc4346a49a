"""The line sources (nprcli.lines.sources) at the limits of what they are given: edge
cases of the selections and parameters that tests/test_line_sources.py does not reach.
No rendering."""

from __future__ import annotations

import nprcli.lines.sources as S


def test_the_default_crease_angle_is_forty_degrees():
    assert S.DEFAULT_CREASE_ANGLE == 40.0
