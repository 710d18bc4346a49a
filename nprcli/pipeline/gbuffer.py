"""The geometry pass: the mesh rasterised once per frame into exactly the G-buffer
targets the frame's passes read (``styles/_include/gbuffer.glsl``, one colour
attachment per target, split into several passes past ``GL_MAX_DRAW_BUFFERS``)."""

from __future__ import annotations

from ..core.frame import Frame, set_uniforms
from ..core.targets import GBUFFER, ZBUFFER
from ..paths import include_dir


class GeometryPass:
    """Writes ``targets`` (G-buffer names) and the depth buffer of a frame."""

    def __init__(self, engine, targets: list[str]) -> None:
        self.engine = engine
        self.targets = [t for t in GBUFFER if t in set(targets)]
        limit = max(1, engine.info.max_draw_buffers or 4)
        chunks = [self.targets[i:i + limit] for i in range(0, len(self.targets), limit)]
        self.programs = []
        for chunk in chunks:
            defines = {f"OUT_{t.split('.')[1].upper()}": i for i, t in enumerate(chunk)}
            self.programs.append((chunk, engine.program(include_dir() / "gbuffer.glsl", defines)))

    def run(self, frame: Frame) -> None:
        import moderngl

        eng = self.engine
        ctx = eng.ctx
        zbuf = eng.depth_target(frame.size)
        gpu = frame.mesh_gpu
        for chunk, prog in self.programs:
            colors = tuple(eng.target(t, frame.size, GBUFFER[t][0]) for t in chunk)
            fbo = eng.fbo(colors, zbuf)
            fbo.use()
            fbo.viewport = (0, 0, *frame.size)
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.disable(moderngl.CULL_FACE)
            set_uniforms(prog, frame.uniforms)
            vao = gpu.vao(ctx, prog)
            for first, count, mat in gpu.groups:
                tex = gpu.textures.get(mat)
                if tex is not None:
                    tex.use(0)
                    set_uniforms(prog, {"u_albedo_tex": 0, "u_has_texture": 1.0})
                else:
                    set_uniforms(prog, {"u_has_texture": 0.0})
                eng.draw_triangles(vao, first, count)
            for t, tex in zip(chunk, colors):
                frame.targets[t] = tex
        ctx.disable(moderngl.DEPTH_TEST)
        frame.targets[ZBUFFER] = zbuf
