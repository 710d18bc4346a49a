"""The ``fullscreen`` pass kind (the default): one GLSL fragment program over the whole
target, reading named targets.  A style's fullscreen pass also gets the style's
parameter uniforms and generated textures."""

from __future__ import annotations

from typing import Any, Mapping

from ..core.frame import Frame, draw_fullscreen
from ..core.passkind import PassContext, PassKind
from ..core.targets import is_gbuffer


class FullscreenPass(PassKind):
    """Spec: ``shader`` (a file of the style), ``inputs`` (sampler -> target), ``output``,
    ``format``, ``defines``, ``resolution`` (``"internal"``, the default, ``"output"``: the
    target has the output size, a quarter of the pixels at 2x2 supersampling, or
    ``"half"``: half the output size, for a smooth quantity the next pass interpolates;
    the shader reads the supersampled inputs at ``u_ssaa`` (x 2) times its pixel).
    ``uniforms``: extra values for the pipeline's own passes."""

    receives_param_uniforms = True
    spec_keys = ("resolution",)

    @classmethod
    def check_spec(cls, spec) -> None:
        if spec.options.get("resolution", "internal") not in ("internal", "output", "half"):
            raise ValueError(f"pass {spec.name!r}: resolution must be \"internal\", \"output\" or \"half\"")

    def __init__(self, ctx: PassContext, uniforms: Mapping[str, Any] | None = None) -> None:
        super().__init__(ctx)
        self.inputs = dict(ctx.spec.inputs)
        self.program = ctx.program(ctx.shader_path(ctx.spec.shader))
        self.extra_uniforms = dict(uniforms or {})
        # the inputs whose sampler the linked program reads (a path a define compiles
        # out, e.g. a tonal art map's, drops its samplers)
        self.active_inputs = {u: t for u, t in self.inputs.items() if self.program.get(u, None) is not None}

    def needs(self) -> set[str]:
        return {t for t in self.active_inputs.values() if is_gbuffer(t)}

    def target_size(self, frame: Frame) -> tuple[int, int]:
        """The size of the target this pass writes (the frame's internal size, its output
        size with ``resolution = "output"``, half that with ``"half"``)."""
        res = self.spec.options.get("resolution")
        if res == "half":
            w, h = frame.out_size
            return max(1, w // 2), max(1, h // 2)
        return frame.out_size if res == "output" else frame.size

    def run(self, frame: Frame) -> None:
        ctx = self.ctx
        size = self.target_size(frame)
        values = dict(frame.uniforms)
        values.update(ctx.param_uniforms)
        values.update(self.extra_uniforms)
        textures = {uname: self.input(frame, target) for uname, target in self.active_inputs.items()}
        for uname in ctx.textures:           # (made on first use: only those it samples)
            if self.program.get(uname, None) is not None:
                textures[uname] = ctx.textures[uname]
        out = ctx.output_target(size)
        if any(tex is out for tex in textures.values()):
            out = ctx.output_target(size, alternate=True)   # never read and write one texture
        draw_fullscreen(ctx.engine, self.program, ctx.engine.fbo((out,)), size, values, textures)
        if size != frame.size:
            import moderngl

            out.filter = (moderngl.LINEAR, moderngl.LINEAR)     # read interpolated, at the internal size
        frame.targets[self.output] = out
