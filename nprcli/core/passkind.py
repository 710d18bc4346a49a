"""The pass-kind contract: ``PassSpec`` (a parsed ``[[passes]]`` table), ``PassContext``
(what a pass may use) and ``PassKind`` (what a kind implements).  docs/architecture.md
has a worked example of a new kind.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Mapping

from ..errors import StyleError
from ..paths import include_dir
from .targets import is_gbuffer

if TYPE_CHECKING:  # pragma: no cover
    from ..config import Config, Field
    from .engine import Engine
    from .frame import Frame

#: keys every [[passes]] table may have; a kind adds its own in ``PassKind.spec_keys``
COMMON_SPEC_KEYS = ("name", "kind", "shader", "inputs", "output", "format", "defines")


@dataclass(frozen=True)
class PassSpec:
    """One ``[[passes]]`` table of a style, parsed and checked once by the registry.

    ``inputs`` maps a sampler uniform to the target it reads (a list in the file means
    each target under its default uniform name, ``gbuffer.light`` -> ``gbuffer_light``);
    ``options`` holds the keys of the kind's own ``spec_keys``.
    """

    name: str
    kind: str = "fullscreen"
    shader: str | None = None
    inputs: Mapping[str, str] = field(default_factory=dict)
    output: str = "out"
    format: str = "rgba8"
    defines: Mapping[str, Any] = field(default_factory=dict)
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def gbuffer_inputs(self) -> set[str]:
        return {t for t in self.inputs.values() if is_gbuffer(t)}


@dataclass
class PassContext:
    """What a pass sees when it is built: everything it may use, and nothing of the
    pipeline's internals.

    ``params`` are the resolved style parameters (``config.params``), ``config`` the
    whole resolved configuration; ``defines`` the style-wide GLSL defines (choice
    constants, line types); ``param_uniforms`` the ``u_NAME`` values of the parameters;
    ``textures`` the style's generated textures by sampler name; ``lookup_style`` finds a
    style by name through the renderer's search path; ``nested(style, config)`` builds
    another pipeline on the same engine (a pass that renders a reference image).
    """

    engine: "Engine"
    spec: PassSpec
    style_name: str
    style_dir: Path
    where: str
    config: "Config"
    defines: Mapping[str, Any]
    param_uniforms: Mapping[str, Any]
    textures: Mapping[str, Any]
    prefix: str
    lookup_style: Callable[[str], Any]
    nested: Callable[[Any, "Config"], Any]

    @property
    def params(self) -> Mapping[str, Any]:
        return self.config.params

    def target(self, name: str, size: tuple[int, int], fmt: str = "rgba8"):
        """A render target private to this pass (``name`` is local to it)."""
        return self.engine.target(f"{self.prefix}:{self.spec.name}:{name}", size, fmt)

    def output_target(self, size: tuple[int, int], alternate: bool = False):
        """The target this pass writes its output to (``alternate``: a second one, for a
        pass that reads the target it writes)."""
        key = f"{self.prefix}:{self.spec.output}" + (":alt" if alternate else "")
        return self.engine.target(key, size, self.spec.format)

    def shader_path(self, file: str | None, default: str | None = None) -> Path:
        """``file`` in the style's folder, else ``default`` in the shared include folder."""
        if file is not None:
            return self.style_dir / file
        if default is None:
            raise self.error(f"pass {self.spec.name!r} needs a shader", 'add shader = "x.glsl"')
        return include_dir() / default

    def program(self, path: Path, defines: Mapping[str, Any] | None = None):
        """A program of ``path`` with the style's defines, the pass's and ``defines``."""
        d = dict(self.defines)
        d.update(self.spec.defines)
        d.update(defines or {})
        return self.engine.program(Path(path), d)

    def error(self, what: str, hint: str | None = None) -> StyleError:
        return StyleError(what, self.where, hint)


@dataclass(frozen=True)
class AheadView:
    """One view of a turntable, as its frame will be: the camera, the internal size,
    internal pixels per size unit, the supersampling and the frame's common uniforms."""

    camera: Any
    size: tuple[int, int]
    px: float
    ssaa: int
    uniforms: Mapping[str, Any]


class PassKind:
    """A kind of pass.  The contract, in the order the pipeline uses it:

    * ``param_schema(spec)`` (classmethod) -- the parameters the kind reads, as
      ``{name: Field}``; they join the style's parameters (``--set params.NAME=...``,
      ``npr styles show``).  A style changes their defaults in ``[defaults.params]``.
    * ``spec_keys`` -- extra ``[[passes]]`` keys the kind accepts; ``check_spec(spec)``
      (classmethod) validates them when the style loads (raise ``ValueError``).
    * ``__init__(ctx)`` -- once per pipeline: compile programs, make textures.
    * ``needs()`` -- the ``gbuffer.*`` targets the pass reads; the geometry pass writes
      exactly the union of its frame's passes' needs.  Other inputs are outputs of
      earlier passes.
    * ``run(frame)`` -- render, then set ``frame.targets[spec.output]`` to the texture
      written (``frame.size``, the spec's format).  A pass binds its own framebuffer and
      leaves the GL state as it found it: depth test, blending and face culling off,
      blend equation ``FUNC_ADD``, default blend function.
    * ``prepare(spec, config, mesh)`` (classmethod, optional) -- compute the per-mesh
      data ``run()`` will read (through ``mesh.derived``) without GL, so that a batch can
      do it on a thread while the previous mesh renders; the default does nothing.  It
      must not touch GL or anything but ``mesh``.
    * ``ahead(mesh, views)`` / ``end_ahead()`` (optional) -- the views a turntable is
      about to render, before the first (``views``: :class:`AheadView` per frame, in
      order), and the end of that turntable: a kind whose per-view CPU work is large may
      start it for every view now (the lines pass does, in worker processes); ``run()``
      must give the same image whether or not it was started.  The defaults do nothing.
    * ``begin(frame)`` (optional) -- called for every pass of a frame once the geometry
      pass is submitted and flushed, before any pass runs: per-view CPU work that needs
      no GPU result (the lines pass computes the view's strokes) then overlaps the
      rasterisation of the geometry instead of following it.  The default does nothing.
    * ``referenced_styles(spec, params)`` (classmethod, optional) -- the names of the
      styles the pass renders besides its own (a painterly pass paints another style's
      frame), given the style's resolved parameters: their files are part of the style's
      inputs (``stylefiles.style_files``, for ``--resume``).  The default names none.
    * ``receives_param_uniforms`` -- whether its shader gets the style's parameters as
      ``u_NAME`` uniforms; a style parameter that no such shader reads, no texture
      argument names and no kind declares is an error when the style loads.
    """

    spec_keys: ClassVar[tuple[str, ...]] = ()
    #: whether the pass's shader gets the style parameters as ``u_NAME`` uniforms (the
    #: registry then counts a parameter its shader reads as used)
    receives_param_uniforms: ClassVar[bool] = False

    def __init__(self, ctx: PassContext) -> None:
        self.ctx = ctx
        self.spec = ctx.spec
        self.name = ctx.spec.name
        self.output = ctx.spec.output
        self.format = ctx.spec.format

    @classmethod
    def param_schema(cls, spec: PassSpec) -> dict[str, "Field"]:
        return {}

    @classmethod
    def check_spec(cls, spec: PassSpec) -> None:
        return None

    @classmethod
    def prepare(cls, spec: PassSpec, config: "Config", mesh) -> None:
        return None

    @classmethod
    def referenced_styles(cls, spec: PassSpec, params: Mapping[str, Any]) -> tuple[str, ...]:
        return ()

    def ahead(self, mesh, views: list["AheadView"]) -> None:
        return None

    def end_ahead(self) -> None:
        return None

    def begin(self, frame: "Frame") -> None:
        return None

    def needs(self) -> set[str]:
        return set(self.spec.gbuffer_inputs)

    def run(self, frame: "Frame") -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def input(self, frame: "Frame", target: str):
        """The texture of ``target`` in this frame; a clear error if nothing wrote it."""
        tex = frame.targets.get(target)
        if tex is None:
            raise self.ctx.error(f"pass {self.name!r} reads target {target!r}, which nothing writes",
                                 "write it in an earlier pass or read a gbuffer.* target")
        return tex
