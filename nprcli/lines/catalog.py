"""The catalogue of line sources a ``lines`` pass may list, by name, and which it draws
when it names none (:mod:`nprcli.lines.sources`, :mod:`nprcli.lines.shape_lines`)."""

from __future__ import annotations

from .shape_lines import ApparentRidges, CurvatureRidges, Isophotes, PrincipalHighlights
from .sources import Borders, Boundaries, Contours, Creases, Highlights, LineSource, Silhouettes, Suggestive

#: the sources a ``lines`` pass may list, by name
SOURCES: dict[str, type[LineSource]] = {s.name: s for s in (
    Creases, Boundaries, Borders, Silhouettes, Contours, Suggestive, Highlights, CurvatureRidges, ApparentRidges,
    PrincipalHighlights, Isophotes)}

#: sources every ``lines`` pass has, listed or not, off until their switch is set
#: (``--set params.curvature_ridges=true`` in any line style)
OPTIONAL_SOURCES = ("curvature_ridges", "apparent_ridges", "principal_highlights", "isophotes")

#: what a ``lines`` pass draws when its spec names no sources
DEFAULT_SOURCES = ("creases", "boundaries", "borders", "silhouettes", "contours")
