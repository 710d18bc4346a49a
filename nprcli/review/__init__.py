"""Review pages for people and CI: the gallery page of a batch (``npr gallery --html``,
``npr batch --html``) and the visual diff of two outputs (``npr diff``).

``collect.py`` reads batch reports into cells (job, mesh, style) of ordered frames;
``thumbs.py`` makes each cell's frame strip; ``gallery_page.py`` and ``diff.py`` build
the pages through ``page.py`` (Jinja2, autoescaping) from the templates, CSS and
script in ``assets/``. See docs/review.md.
"""

from __future__ import annotations

from .collect import GALLERY_DIR, PAGE_NAME, Cell, Collection, Frame, collect_reports, collect_result, read_report
from .gallery_page import PageResult, write_gallery_page

__all__ = ["GALLERY_DIR", "PAGE_NAME", "Cell", "Collection", "Frame", "collect_reports", "collect_result",
           "read_report", "PageResult", "write_gallery_page"]
