"""GLSL program loading: one file per pass, ``#include``, injected defines, ``#line``.

A pass is one ``.glsl`` file whose stages are fenced with ``#if defined
VERTEX_SHADER`` / ``FRAGMENT_SHADER`` (and optionally ``GEOMETRY_SHADER``).  A file
with no vertex stage gets the shared full-screen-triangle vertex shader, so an
image-space pass is only its fragment code.

``#include`` is expanded by the GL-free ``nprcli/glsl.py`` (the registry and the style
fingerprint read shaders through it too).  The assembler keeps, for every line of the
assembled source, the file and line it came from, and puts a single ``#line 1`` after
the injected preamble; a driver message such as ``0:57(12): error: ...`` (Mesa) or
``0(57) : error ...`` (NVIDIA) is mapped back through that table and reported as
``styles/toon/toon.glsl:42: error: ...``.  (``#line`` directives around includes are
not portable: NVIDIA rejects source-string numbers beyond the strings passed and
line numbers past a limit.)
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Mapping

from ..errors import StyleError
from ..glsl import SourceTable, display_path, expand
from ..paths import include_dir

GLSL_VERSION = "#version 330 core"
_STAGES = ("VERTEX_SHADER", "GEOMETRY_SHADER", "FRAGMENT_SHADER")
FULLSCREEN_VS = "fullscreen_vs.glsl"


def _define_lines(defines: Mapping[str, object]) -> list[str]:
    lines = []
    for key, value in defines.items():
        if isinstance(value, bool):
            value = int(value)
        if isinstance(value, float):
            value = repr(value) if "." in repr(value) or "e" in repr(value) else f"{value}.0"
        lines.append(f"#define {key} {value}")
    return lines


_MSG_RE = re.compile(r"^\s*(?:ERROR:\s*)?(\d+)[:(](\d+)\)?(?:\(\d+\))?\s*:?\s*(.*)$")


_STAGE_HEADERS = {"vertex_shader": "VERTEX_SHADER", "geometry_shader": "GEOMETRY_SHADER",
                  "fragment_shader": "FRAGMENT_SHADER"}


def map_errors(message: str, table: SourceTable, origins: dict[str, list[tuple[int, int]]]) -> list[str]:
    """Rewrite driver messages (Mesa ``0:12(3): error``, NVIDIA ``0(12) : error``) to
    ``file:line: error`` through the per-stage line origins; moderngl heads each
    stage's messages with its name."""
    lines = []
    stage = "FRAGMENT_SHADER"
    for raw in message.splitlines():
        head = raw.strip().lower()
        if head in _STAGE_HEADERS:
            stage = _STAGE_HEADERS[head]
            continue
        m = _MSG_RE.match(raw)
        if m:
            line, rest = int(m.group(2)), m.group(3).strip()
            table_lines = origins.get(stage, [])
            if 1 <= line <= len(table_lines):
                fid, fline = table_lines[line - 1]
                lines.append(f"{table.name(fid)}:{fline}: {rest}")
            else:
                lines.append(f"{stage.lower()}:{line}: {rest}")
    return lines


class ProgramSource:
    """The assembled per-stage sources of one pass file."""

    def __init__(self, path: Path, defines: Mapping[str, object] | None = None,
                 search: list[Path] | None = None) -> None:
        self.path = Path(path).resolve()
        self.table = SourceTable()
        search = list(search or []) + [include_dir()]
        self.search = search
        body = expand(self.path, self.table, search)
        text = "\n".join(t for t, _, _ in body)
        self.defines = dict(defines or {})
        self.stages: dict[str, str] = {}
        self.origins: dict[str, list[tuple[int, int]]] = {}
        present = [s for s in _STAGES if re.search(rf"\b{s}\b", text)]
        if "FRAGMENT_SHADER" not in present:
            raise StyleError("shader has no FRAGMENT_SHADER stage", display_path(self.path),
                             "fence the fragment code with `#if defined FRAGMENT_SHADER`")
        for stage in present:
            self._assemble(stage, body)
        self.vertex_custom = "VERTEX_SHADER" in present
        if "VERTEX_SHADER" not in present:
            vs_path = (include_dir() / FULLSCREEN_VS).resolve()
            self._assemble("VERTEX_SHADER", expand(vs_path, self.table, search))

    def _assemble(self, stage: str, body: list[tuple[str, int, int]]) -> None:
        pre = [GLSL_VERSION, f"#define {stage} 1", *_define_lines(self.defines), "#line 1"]
        self.stages[stage] = "\n".join(pre + [t for t, _, _ in body]) + "\n"
        self.origins[stage] = [(fid, line) for _, fid, line in body]


#: what a fragment stage may not hold to run as a compute shader (no discarded fragments,
#: no varyings: image-space passes read targets by pixel).  Derivatives (dFdx, fwidth) a
#: compute stage does not have: where a define leaves them in, the twin fails to compile
#: and the pass keeps its fragments.
_FRAGMENT_ONLY = re.compile(r"\b(discard|gl_FragDepth|gl_SamplePosition|gl_FrontFacing|gl_SampleID"
                            r"|interpolateAt\w*)\b|^\s*(?:flat\s+|smooth\s+|noperspective\s+)?in\s+\w+\s+\w+",
                            re.M)
_OUT_RE = re.compile(r"^\s*out\s+vec4\s+(\w+)\s*;", re.M)
_MAIN_RE = re.compile(r"\bvoid\s+main\s*\(\s*(?:void)?\s*\)")
#: invocations of a compute twin's work group (x, y)
COMPUTE_GROUP = (8, 8)


def compute_twin_source(source: ProgramSource, image_format: str) -> str | None:
    """The fragment stage of an image-space pass as a compute shader writing its one
    ``out vec4`` to an ``image_format`` image (``npr_target``, unit 0) at each pixel of
    ``npr_size``, with ``gl_FragCoord`` the pixel's centre as the full-screen triangle
    gives it; None for a stage that cannot run so (``discard``, varyings, several
    outputs; one that keeps derivatives fails to compile).  The same arithmetic on the
    same inputs: on GPUs whose graphics units are a small part of the chip (data-centre
    parts) it runs many times faster."""
    fs = source.stages.get("FRAGMENT_SHADER")
    if fs is None or "GEOMETRY_SHADER" in source.stages or source.vertex_custom:
        return None
    head, sep, body = fs.partition("\n#line 1\n")
    # one output; defines may choose between declarations of it (and between mains): a
    # stage where more than one is left fails to compile and keeps its fragments
    outs = set(_OUT_RE.findall(body))
    if not sep or len(outs) != 1 or _FRAGMENT_ONLY.search(body) or not _MAIN_RE.search(body):
        return None
    out = outs.pop()
    body = _OUT_RE.sub(lambda m: f"vec4 {m.group(1)};", body)
    body = re.sub(r"\bgl_FragCoord\b", "npr_FragCoord", _MAIN_RE.sub("void npr_main()", body))
    head = head.replace(GLSL_VERSION, "#version 430 core", 1)
    gx, gy = COMPUTE_GROUP
    return (f"{head}\n#define NPR_COMPUTE 1\nvec4 npr_FragCoord;\n#line 1\n{body}\n"
            f"layout(local_size_x = {gx}, local_size_y = {gy}) in;\n"
            f"layout({image_format}, binding = 0) writeonly uniform image2D npr_target;\n"
            "uniform ivec2 npr_size;\n"
            "void main() {\n"
            "    ivec2 p = ivec2(gl_GlobalInvocationID.xy);\n"
            "    if (p.x >= npr_size.x || p.y >= npr_size.y) return;\n"
            "    npr_FragCoord = vec4(vec2(p) + 0.5, 0.5, 1.0);\n"
            "    npr_main();\n"
            f"    imageStore(npr_target, p, {out});\n"
            "}\n")


def build_program(ctx, path: Path, defines: Mapping[str, object] | None = None,
                  search: list[Path] | None = None, varyings=(), source: ProgramSource | None = None):
    """Compile and link a pass file (or its already assembled ``source``); shader errors
    name the file and line."""
    import moderngl

    src = source if source is not None else ProgramSource(path, defines, search)
    try:
        return ctx.program(
            vertex_shader=src.stages["VERTEX_SHADER"],
            geometry_shader=src.stages.get("GEOMETRY_SHADER"),
            fragment_shader=src.stages["FRAGMENT_SHADER"],
            varyings=varyings,
        )
    except moderngl.Error as exc:
        text = str(exc)
        mapped = map_errors(text, src.table, src.origins)
        if mapped:
            first = mapped[0]
            more = f" (+{len(mapped) - 1} more)" if len(mapped) > 1 else ""
            raise StyleError(f"GLSL error: {first}{more}", display_path(src.path),
                             "fix the shader; run with --debug for every message") from exc
        summary = " ".join(text.split())[:300]
        raise StyleError(f"GLSL program failed to build: {summary}", display_path(src.path),
                         "fix the shader") from exc
