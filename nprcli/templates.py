"""Output file names made from data: templates (``{mesh}/{style}/frame_{frame:04d}.png``),
labels made safe for paths, and the check that a name stays inside its output root.

A template may use only its known fields, each written ``{name}`` or ``{name:spec}``
(no attribute or index access, no conversions, no nested fields); it is relative to the
output root and never leaves it.  See docs/security.md.
"""

from __future__ import annotations

import os
import re
import string
from pathlib import Path
from typing import Iterable, Mapping

from .errors import PresetError, did_you_mean


def safe_component(text: str) -> str:
    """``text`` as one path component: separators, NUL and control characters become
    ``_``, a leading ``~`` becomes ``_``, and ``.``, ``..`` or an empty name become
    underscores -- a label never names a folder above or a home folder."""
    out = "".join("_" if (c in "/\\" or ord(c) < 32 or c == "\x7f") else c for c in str(text))
    if out.startswith("~"):
        out = "_" + out[1:]
    if out.strip(".") == "":
        out = "_" * max(1, len(out))
    return out


#: the format specs a template field may have: Python's mini-language without the ``c``
#: (character) and ``n`` (locale) types, a fill character from letters, digits, ``_`` and
#: ``-`` (no separator, control character or newline: one name, one component), and a
#: width and precision that make a name, not megabytes of one
_SPEC = re.compile(r"(?:(?P<fill>.)?(?P<align>[<>=^]))?[-+ ]?z?#?0?(?P<width>\d+)?[,_]?(?:\.(?P<prec>\d+))?"
                   r"(?P<type>[bdoxXeEfFgGs%])?", re.S)
_FILL = set(string.ascii_letters + string.digits + "_-")
MAX_WIDTH, MAX_PRECISION = 64, 20


def spec_problem(spec: str) -> str | None:
    """Why the format spec ``spec`` of a template field is refused, or None."""
    m = _SPEC.fullmatch(spec)
    if m is None:
        return ("is not a format spec npr writes names with (digits, width, precision and a type of "
                "b d o x X e E f F g G s %; no c)")
    if m.group("fill") is not None and m.group("fill") not in _FILL:
        return f"fills with {m.group('fill')!r} (a fill character is a letter, a digit, _ or -)"
    if int(m.group("width") or 0) > MAX_WIDTH or int(m.group("prec") or 0) > MAX_PRECISION:
        return f"is wider than names are ({MAX_WIDTH} characters, {MAX_PRECISION} digits)"
    return None


def _fields_text(fields: Iterable[str]) -> str:
    return ", ".join("{" + f + "}" for f in fields)


def template_fields(template: str) -> list[str]:
    """The field names a (checked) template uses."""
    return [name for _, name, _, _ in string.Formatter().parse(template) if name is not None]


def check_template(template, samples: Mapping[str, object], *, where: str, key: str,
                   required: Iterable[str] = (), suffixes: Iterable[str] | None = None,
                   example: str = "", spec_hint: str = "") -> str:
    """Check an output template against its fields (``samples``: field -> a sample value):
    only known fields, plain ``{name}`` / ``{name:spec}``, ``required`` fields present, a
    relative name (no absolute path, no leading ``~``), formatting with the samples, and
    (with ``suffixes``) one of those suffixes.  PresetError naming ``where``, ``key`` and the
    template otherwise."""
    fields = list(samples)
    listing = "fields: " + _fields_text(fields)
    loc = f"{where} ({key})" if key else where
    if not isinstance(template, str) or not template.strip():
        raise PresetError(f"{key} must be a file name template string", where,
                          f"e.g. {example!r}" if example else None)
    try:
        parsed = list(string.Formatter().parse(template))
    except ValueError as exc:
        raise PresetError(f"bad output template {template!r} ({exc})", loc,
                          f"write fields as {{name}} and literal braces as {{{{ }}}}; {listing}") from None
    for _, name, spec, conv in parsed:
        if name is None:
            continue
        bare = name.split(".")[0].split("[")[0]
        if name != bare:
            raise PresetError(f"field {{{name}}} in output template {template!r} uses attribute or index access",
                              loc, f"write the field alone, e.g. {{{bare}}}; {listing}")
        if name not in samples:
            close = did_you_mean(name, fields)     # quotes names ('mesh'); a template writes {mesh}
            for f in fields:
                close = close.replace(repr(f), "{" + f + "}")
            raise PresetError(f"unknown field {{{name}}} in output template {template!r}", loc,
                              (close + " " if close else "") + listing)
        if conv is not None:
            raise PresetError(f"field {{{name}!{conv}}} in output template {template!r} has a conversion", loc,
                              f"write {{{name}}} or {{{name}:spec}}")
        if spec and ("{" in spec or "}" in spec):
            raise PresetError(f"field {{{name}:{spec}}} in output template {template!r} nests a field", loc,
                              "write a literal format spec, e.g. {frame:04d}")
        problem = spec_problem(spec) if spec else None
        if problem:
            raise PresetError(f"format spec {spec!r} of field {{{name}}} in output template {template!r} {problem}",
                              loc,
                              "write e.g. {frame:04d} or {azimuth:.0f}")
    used = {name for _, name, _, _ in parsed if name is not None}
    for need in required:
        if need not in used:
            raise PresetError(f"output template {template!r} has no {{{need}}}", loc,
                              f"every frame needs its own file: put {{{need}}} in it, e.g. {example!r}")
    try:
        sample = template.format(**samples)
    except (ValueError, TypeError, KeyError, IndexError) as exc:
        raise PresetError(f"bad output template {template!r} ({exc})", loc, spec_hint or None) from None
    if os.path.isabs(sample) or sample.startswith("~") or template.lstrip().startswith(("/", "~", "\\")):
        raise PresetError(f"output template {template!r} is not relative to the output root", loc,
                          "write a name below the output folder; choose the folder with -o")
    if suffixes is not None:
        suffixes = sorted(suffixes)
        if Path(sample).suffix.lower() not in suffixes:
            raise PresetError(f"output template {template!r} does not end in an image format", loc,
                              f"end it in one of {', '.join(suffixes)}")
    return template


def inside(root: Path, name: str, *, where: str, template: str | None = None) -> Path:
    """``root / name``, normalised; a PresetError naming the template and the value when
    that is not strictly inside ``root`` (absolute names, ``~``, ``..`` escaping it)."""
    root = Path(os.path.abspath(root))
    what = f"output template {template!r} gives {name!r}" if template is not None else f"output name {name!r}"
    if os.path.isabs(name) or name.startswith("~"):
        raise PresetError(f"{what}, which is not below the output root {root}", where,
                          "output names are relative to the output folder (-o)")
    out = Path(os.path.normpath(root / name))
    if out == root or root not in out.parents:
        raise PresetError(f"{what}, which is outside the output root {root}", where,
                          "remove '..' from the template; choose another folder with -o")
    return out


def check_real_folders(root: Path, files: Iterable[str | os.PathLike], *, where: str) -> None:
    """The folders of ``files`` (names below ``root``, as :func:`inside` gives them) stay
    inside ``root`` on the disk too: a folder on the way that is a symbolic link leading
    out of the root (``pack/ball -> ~/Pictures``, planted in a downloaded model pack) is a
    PresetError naming it, before anything is written.  Links that stay inside are fine."""
    root = Path(os.path.abspath(root))
    real_root = os.path.realpath(root)
    seen: set[Path] = set()
    for f in files:
        folder = Path(os.path.abspath(f)).parent
        try:
            parts = folder.relative_to(root).parts
        except ValueError:
            continue
        cur = root
        for part in parts:
            cur = cur / part
            if cur in seen:
                continue
            seen.add(cur)
            if os.path.islink(cur):
                target = os.path.realpath(cur)
                if os.path.commonpath([target, real_root]) != real_root:
                    raise PresetError(f"output folder {cur} is a symbolic link to {target}, outside the output "
                                      f"root {root}", where,
                                      "npr writes below its root only: remove the link, or give that folder as -o")
            elif not os.path.lexists(cur):
                break


def check_distinct(template: str, values: Iterable[Mapping[str, object]], *, where: str, key: str) -> list[str]:
    """The template filled with each of ``values``; a PresetError when two give one name."""
    seen: dict[str, int] = {}
    names = []
    for i, v in enumerate(values):
        name = template.format(**v)
        if name in seen:
            raise PresetError(f"output template {template!r} gives {name!r} for two frames ({seen[name]} and {i})",
                              f"{where} ({key})", "put {frame} in it, e.g. frame_{frame:04d}.png")
        seen[name] = i
        names.append(name)
    return names
