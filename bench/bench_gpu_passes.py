#!/usr/bin/env python3
"""Where a frame's GPU time goes: each pass of a style timed alone, and a full-screen
pass as a fragment shader against the same work as a compute shader.

    python bench/bench_gpu_passes.py [MESH] [--styles shaded,toon,hatching] [--size 1024]
                                     [--ssaa 2] [--frames 10] [--probe 1024,2048,4096]

Per pass: ``ctx.finish()`` before and after it, so each number is that pass's GPU time
(plus one synchronisation, ~0.05 ms on a GPU); "total" is a whole frame timed the same
way (the sum of its passes and the CPU work between them), mean of ``--frames`` views.
The probe renders one 9-tap full-screen pass (an RGBA16F texture in, RGBA8 out) at each
``--probe`` size as a fragment shader and as a compute shader: on data-centre GPUs with
few graphics units (the H100 and H200 rasterise on a small part of the chip) the compute
shader is many times faster, on Mesa llvmpipe slower.  The default mesh is the Stanford
bunny from ../shared/meshes, else the built-in sample.
"""

from __future__ import annotations

import argparse
import collections
import time
from pathlib import Path

import numpy as np
from benchutil import add_json_argument, report

HERE = Path(__file__).resolve().parent
BUNNY = HERE.parent.parent / "shared" / "meshes" / "stanford-bunny.obj"

PROBE_BODY = """
vec4 work(ivec2 p) {
    vec4 acc = vec4(0.0);
    for (int dy = -1; dy <= 1; dy++) for (int dx = -1; dx <= 1; dx++)
        acc += texelFetch(u_src, clamp(p + ivec2(dx, dy), ivec2(0), textureSize(u_src, 0) - 1), 0);
    return clamp(acc / 9.0, 0.0, 1.0);
}
"""


def pass_times(mesh, style: str, size: int, ssaa: int, frames: int) -> tuple[dict, float]:
    """({pass label: mean GPU ms}, mean ms of a whole frame) for ``frames`` views."""
    from nprcli.pipeline import Pipeline
    from nprcli.pipeline.gbuffer import GeometryPass
    from nprcli.renderer import Renderer

    r = Renderer(mesh, style, size=(size, size), ssaa=ssaa)
    r.render_array()                                   # compile, upload, first-frame driver work
    gl = r.engine.ctx
    spent: dict[str, float] = collections.defaultdict(float)
    undo = []

    def timed(cls, meth, label):
        orig = getattr(cls, meth)

        def run(self, *a, **k):
            gl.finish()
            t = time.perf_counter()
            out = orig(self, *a, **k)
            gl.finish()
            spent[label(self)] += time.perf_counter() - t
            return out
        setattr(cls, meth, run)
        undo.append((cls, meth, orig))

    pipe = r.pipeline
    for kind in {type(p) for p in pipe.passes + pipe.outline_passes}:
        timed(kind, "run", lambda s: f"{type(s).__name__} {s.ctx.spec.name}")
    timed(GeometryPass, "run", lambda s: "geometry: " + ", ".join(t.split(".", 1)[-1] for t in s.targets))
    timed(Pipeline, "_final", lambda s: "final resolve")
    try:
        total = 0.0
        for i in range(frames):
            gl.finish()
            t = time.perf_counter()
            r.render_array(azimuth=i * 360.0 / frames)
            total += time.perf_counter() - t
    finally:
        for cls, meth, orig in reversed(undo):
            setattr(cls, meth, orig)
        r.close()
    return {k: v / frames * 1e3 for k, v in spent.items()}, total / frames * 1e3


def probe(sizes: list[int]) -> list[tuple[int, float, float]]:
    """(size, fragment ms, compute ms) of the 9-tap pass; empty without GL 4.3."""
    import moderngl

    from nprcli.gl.context import may_use_egl

    try:
        kw = {"backend": "egl"} if may_use_egl(None) else {}
        ctx = moderngl.create_context(standalone=True, require=430, **kw)
    except Exception:
        return []
    head = "#version 430\nuniform sampler2D u_src;\n"
    frag = ctx.program(vertex_shader="#version 430\nin vec2 pos;\nvoid main() { gl_Position = vec4(pos, 0.0, 1.0); }",
                       fragment_shader=head + "out vec4 o;\n" + PROBE_BODY +
                       "void main() { o = work(ivec2(gl_FragCoord.xy)); }")
    comp = ctx.compute_shader(head + "layout(local_size_x = 16, local_size_y = 16) in;\n"
                              "layout(rgba8, binding = 0) writeonly uniform image2D u_dst;\n" + PROBE_BODY +
                              "void main() { ivec2 p = ivec2(gl_GlobalInvocationID.xy);\n"
                              "  if (all(lessThan(p, imageSize(u_dst)))) imageStore(u_dst, p, work(p)); }")
    quad = ctx.buffer(np.array([-1, -1, 1, -1, -1, 1, 1, 1], "f4").tobytes())
    vao = ctx.vertex_array(frag, [(quad, "2f", "pos")])
    rows = []
    for size in sizes:
        src = ctx.texture((size, size), 4, dtype="f2")
        src.write(np.random.default_rng(0).random((size, size, 4)).astype("f2").tobytes())
        dst = ctx.texture((size, size), 4)
        fbo = ctx.framebuffer([dst])
        src.use(0)

        def frag_run(fbo=fbo, size=size):
            fbo.use()
            fbo.viewport = (0, 0, size, size)
            vao.render(moderngl.TRIANGLE_STRIP)

        def comp_run(dst=dst, size=size):
            dst.bind_to_image(0, read=False, write=True)
            comp.run((size + 15) // 16, (size + 15) // 16)

        out = []
        for run in (frag_run, comp_run):
            for _ in range(3):
                run()
            n = 20
            ctx.finish()
            t = time.perf_counter()
            for _ in range(n):
                run()
            ctx.finish()
            out.append((time.perf_counter() - t) / n * 1e3)
        rows.append((size, *out))
        for obj in (fbo, dst, src):
            obj.release()
    ctx.release()
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mesh", nargs="?", default=str(BUNNY) if BUNNY.exists() else None)
    ap.add_argument("--styles", default="shaded,toon,hatching,gooch,edges,charcoal")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--ssaa", type=int, default=2)
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--probe", default="1024,2048,4096", help="probe sizes (comma list; empty: no probe)")
    add_json_argument(ap)
    args = ap.parse_args()

    from nprcli.gl.context import get_context

    info = get_context(None, None).info
    rows = []
    for style in [s.strip() for s in args.styles.split(",") if s.strip()]:
        passes, total = pass_times(args.mesh, style, args.size, args.ssaa, args.frames)
        rows += [[style, label, round(ms, 3)] for label, ms in passes.items()]
        rows.append([style, "whole frame", round(total, 3)])
    sizes = [int(s) for s in args.probe.split(",") if s.strip()]
    probed = [[f"{size}x{size}", round(f, 4), round(c, 4), round(f / c, 1)] for size, f, c in probe(sizes)] \
        if sizes else []
    notes = [f"GL {info.get('GL_VERSION')}; mesh {args.mesh or 'built-in sample'}; {args.size}x{args.size} at "
             f"ssaa {args.ssaa}, mean of {args.frames} views, ctx.finish() around each pass"]
    if sizes and not probed:
        notes.append("no OpenGL 4.3 context here: no compute shaders")
    report("gpu_passes", ["style", "pass", "GPU ms"], rows, args.json, notes=notes,
           tables={"9-tap full-screen pass": (["size", "fragment shader ms", "compute shader ms", "ratio"], probed)}
           if probed else None)

if __name__ == "__main__":
    main()
