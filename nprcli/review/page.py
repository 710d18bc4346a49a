"""Static review pages: HTML from Jinja2 templates with autoescaping on.

Every string that comes from a user (mesh names and paths, style labels, errors, file
names) reaches the page through the template engine, which escapes it in text and in
attributes, or through the page's JSON data block (``tojson``, which escapes ``<``,
``>``, ``&`` and quotes, so no value can end the block); the page's script puts values
into the document with ``textContent`` and attributes only, never as markup. Paths
become relative URLs, percent-encoded (a ``#`` or ``?`` in a file name stays a file
name). The CSS and script are the package's own files, inlined: the page needs no
server, no network and nothing beside it but the images it shows.
"""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path
from urllib.parse import quote

ASSETS = Path(__file__).with_name("assets")


@functools.lru_cache(maxsize=1)
def environment():
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(ASSETS)), autoescape=True,
                             undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.globals["asset"] = _asset
    env.policies["json.dumps_kwargs"] = {"sort_keys": True, "separators": (",", ":")}
    return env


@functools.lru_cache(maxsize=None)
def _asset_text(name: str) -> str:
    return (ASSETS / name).read_text(encoding="utf-8")


def _asset(name: str):
    """The package's own CSS or script, inlined as is (trusted text: never user data)."""
    import markupsafe

    text = _asset_text(name)
    if "</" + "script" in text.lower() or "</" + "style" in text.lower():   # would end its element early
        raise ValueError(f"asset {name} contains a closing tag")
    return markupsafe.Markup(text)


def render_template(name: str, **context) -> str:
    return environment().get_template(name).render(**context)


def url(path: str | os.PathLike, base: str | os.PathLike) -> str:
    """``path`` as a relative URL from the folder ``base`` (percent-encoded, ``/``-separated)."""
    rel = os.path.relpath(os.path.abspath(path), os.path.abspath(base))
    return quote(Path(rel).as_posix(), safe="/")


def now_text() -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S %Z", time.localtime())
