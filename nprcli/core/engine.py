"""The engine: one per GL context, owning every GL resource npr creates.

Programs (by file and defines), generated textures (by generator and arguments), mesh
buffers (released when the mesh is garbage-collected), render targets and framebuffers
(evicted least-recently-used past a memory budget, so a long batch over many sizes does
not grow without bound) and readback buffers.  Nothing is compiled, generated or uploaded
per frame that can be done once.  See docs/architecture.md.
"""

from __future__ import annotations

import weakref
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..gl.context import get_context, gl_info
from ..gl.program import ProgramSource, build_program, compute_twin_source
from .meshgpu import MeshGPU
from .targets import TARGET_FORMATS, ZBUFFER

#: targets of up to this many pixels are not probed before a render (check_target_size)
PROBE_FROM = 2048 * 2048
#: bytes of render targets kept alive between frames (at least 3x one frame's use)
TARGET_BUDGET = 512 * 1024 * 1024

_BYTES_PER_COMPONENT = {"f1": 1, "f2": 2, "f4": 4}
#: environment switch of image-space passes as compute shaders ("1" on, "0" off; unset:
#: on for hardware OpenGL 4.3+, off on software rasterisers, where fragments are faster)
COMPUTE_ENV = "NPR_COMPUTE_PASSES"


#: triangles a draw hands a software rasteriser at a time (:meth:`Engine.draw_triangles`),
#: where it has more than twice as many
SOFTWARE_DRAW_RUN = 1 << 16


def compute_passes_wanted(software: bool, version_code: int) -> bool:
    """Whether image-space passes run as compute shaders: ``$NPR_COMPUTE_PASSES`` if set,
    else on hardware with OpenGL 4.3 or later: on data-centre GPUs (graphics units on a
    small part of the chip) image-space passes run far faster as compute, on Mesa llvmpipe
    slower (docs/performance.md, bench/bench_gpu_passes.py)."""
    from ..environment import switch

    asked = switch(COMPUTE_ENV)
    if asked is not None:
        return asked and version_code >= 430
    return not software and version_code >= 430


class Engine:
    """Process-wide GL state: the context, and caches of programs, textures, targets, meshes."""

    _instance: "Engine | None" = None

    def __init__(self, backend: str | None = None, device: int | None = None) -> None:
        self.ctx = get_context(backend, device)
        self.info = gl_info(self.ctx)
        self.programs: dict[tuple, Any] = {}
        self._sizes_ok: set[tuple[int, int]] = set()
        self.textures: dict[tuple, Any] = {}
        self.targets: dict[tuple, Any] = {}
        self.fbos: dict[tuple, Any] = {}
        self.meshes: dict[int, MeshGPU] = {}
        self.fullscreen_vaos: dict[int, Any] = {}
        self.readback: dict[tuple, bytearray] = {}
        self.shared_objects: dict[str, Any] = {}
        self._pack_pool: dict[int, list] = {}
        self.target_budget = TARGET_BUDGET
        self._target_used: dict[tuple, int] = {}    # key -> tick of last use
        self._target_bytes: dict[tuple, int] = {}
        self._tick = 0
        self._gl_flush = None
        self._fences = False            # the fence sync functions, looked up when first needed
        self.program_sources: dict[int, tuple] = {}     # program glo -> (program, its ProgramSource)
        self.twins: dict[tuple, Any] = {}
        self.compute_passes = compute_passes_wanted(self.info.software, self.ctx.version_code)

    @classmethod
    def get(cls, backend: str | None = None, device: int | None = None) -> "Engine":
        """The engine of the process-wide context (made on first use)."""
        ctx = get_context(backend, device)
        if cls._instance is None or cls._instance.ctx is not ctx:
            cls._instance = Engine(backend, device)
        return cls._instance

    # -- programs -----------------------------------------------------------------
    def program(self, path: Path, defines: dict | None = None, varyings=()):
        """The linked program of one pass file with ``defines`` (compiled once per source text)."""
        src = ProgramSource(path, defines, [path.parent])   # the files as they are now
        key = (str(path), tuple(sorted((defines or {}).items())), tuple(varyings),
               hash(tuple(sorted(src.stages.items()))))
        prog = self.programs.get(key)
        if prog is None:
            prog = build_program(self.ctx, path, defines, [path.parent], varyings, source=src)
            self.programs[key] = prog
            self.program_sources[prog.glo] = (prog, src)
            for k in [k for k in self.twins if k[0] == prog.glo]:     # a name the driver gave again
                del self.twins[k]
        return prog

    def compute_twin(self, program, image_format: str):
        """The compute shader that does what the image-space ``program`` does, writing a
        target of ``image_format`` (:func:`nprcli.gl.program.compute_twin_source`), or None
        where it has none or this context runs image-space passes as fragments
        (:attr:`compute_passes`)."""
        if not self.compute_passes:
            return None
        entry = self.program_sources.get(program.glo)
        if entry is None or entry[0] is not program:
            return None
        key = (program.glo, image_format)
        if key not in self.twins:
            twin = None
            text = compute_twin_source(entry[1], image_format)
            if text is not None:
                try:
                    twin = self.ctx.compute_shader(text)
                except Exception:        # a stage this compiler will not take as compute: fragments
                    twin = None
            self.twins[key] = twin
        return self.twins[key]

    def fullscreen_vao(self, program):
        vao = self.fullscreen_vaos.get(program.glo)
        if vao is None:
            vao = self.ctx.vertex_array(program, [])
            self.fullscreen_vaos[program.glo] = vao
        return vao

    def shared(self, key: str, make: Callable[[], Any]) -> Any:
        """A GL object that pass kinds share on this engine (e.g. a dynamic vertex
        buffer), made once by ``make()``."""
        obj = self.shared_objects.get(key)
        if obj is None:
            obj = self.shared_objects[key] = make()
        return obj

    # -- meshes -------------------------------------------------------------------
    def mesh(self, mesh) -> MeshGPU:
        """The GPU buffers of ``mesh`` (a MeshData), uploaded once, released with the mesh."""
        key = id(mesh)
        gpu = self.meshes.get(key)
        if gpu is None or gpu.mesh_ref() is not mesh:
            if gpu is not None:
                gpu.release()
            gpu = MeshGPU(self, mesh)
            self.meshes[key] = gpu
            weakref.finalize(mesh, self._drop_mesh, key, gpu)
        return gpu

    def _drop_mesh(self, key: int, gpu: MeshGPU) -> None:
        if self.meshes.get(key) is gpu:
            del self.meshes[key]
            try:
                gpu.release()
            except Exception:
                pass

    # -- textures -----------------------------------------------------------------
    def texture(self, spec_key: tuple, make: Callable) -> Any:
        """The uploaded texture of ``make()`` (a TextureSpec), built once per ``spec_key``."""
        tex = self.textures.get(spec_key)
        if tex is None:
            tex = upload_texture(self.ctx, make())
            self.textures[spec_key] = tex
        return tex

    # -- targets ------------------------------------------------------------------
    def target(self, name: str, size: tuple[int, int], fmt: str):
        """A render target (nearest filtering, clamped), one per (name, size, format)."""
        key = (name, size, fmt)
        tex = self.targets.get(key)
        if tex is None:
            import moderngl

            comps, dtype = TARGET_FORMATS[fmt]
            tex = self.ctx.texture(size, comps, dtype=dtype)
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            tex.repeat_x = tex.repeat_y = False
            self.targets[key] = tex
            self._target_bytes[key] = size[0] * size[1] * comps * _BYTES_PER_COMPONENT[dtype]
        self._target_used[key] = self._tick
        return tex

    def check_target_size(self, size: tuple[int, int]) -> None:
        """Allocate, and release, one target of the widest format (rgba32f) at ``size``: a
        size this driver cannot hold (its memory per target can be less than its size limit
        says) is a PresetError naming render.size before anything renders.  Once per size;
        not for sizes of up to PROBE_FROM pixels (a 2048x2048 target: 64 MB, 70 ms of
        llvmpipe's page faults in every cold 1024^2 render at ssaa 2), which every driver
        that reports them as within its limit holds."""
        if size in self._sizes_ok or size[0] * size[1] <= PROBE_FROM:
            return
        import moderngl

        tex = fbo = None
        try:
            tex = self.ctx.texture(size, 4, dtype="f4")
            fbo = self.ctx.framebuffer(color_attachments=[tex])
        except moderngl.Error as exc:
            from ..errors import PresetError

            raise PresetError(f"the OpenGL renderer cannot make {size[0]}x{size[1]} render targets ({exc})",
                              "render.size / render.ssaa",
                              "lower --size or --ssaa: this renderer cannot hold targets as large as its size "
                              "limit suggests") from None
        finally:
            for obj in (fbo, tex):
                if obj is not None:
                    obj.release()
            _ = self.ctx.error          # reading it clears a failed allocation's GL_OUT_OF_MEMORY
        self._sizes_ok.add(size)

    def depth_target(self, size: tuple[int, int]):
        """A depth texture of ``size``, readable as plain depth values (comparison off)."""
        key = (ZBUFFER, size, "depth")
        tex = self.targets.get(key)
        if tex is None:
            tex = self.ctx.depth_texture(size)
            tex.repeat_x = tex.repeat_y = False
            # passes read it as plain depth values (sampler2D); with comparison on, that is
            # undefined and some drivers flag the draw as an error
            tex.compare_func = ""
            self.targets[key] = tex
            self._target_bytes[key] = size[0] * size[1] * 4
        self._target_used[key] = self._tick
        return tex

    def fbo(self, colors: tuple, depth=None):
        """The framebuffer of these attachments (made once)."""
        key = (tuple(c.glo for c in colors), depth.glo if depth is not None else None)
        fbo = self.fbos.get(key)
        if fbo is None:
            import moderngl

            try:
                fbo = self.ctx.framebuffer(color_attachments=list(colors), depth_attachment=depth)
            except moderngl.Error as exc:      # the driver could not allocate targets this large
                from ..errors import PresetError

                w, h = (colors[0] if colors else depth).size
                raise PresetError(f"the OpenGL renderer cannot make {w}x{h} render targets ({exc})",
                                  "render.size / render.ssaa",
                                  "lower --size or --ssaa: this renderer cannot hold targets as large as its size "
                                  "limit suggests") from None
            self.fbos[key] = fbo
        return fbo

    def readback_buffer(self, size: tuple[int, int]) -> bytearray:
        """A reused RGBA8 host buffer of ``size``."""
        buf = self.readback.get(size)
        if buf is None:
            buf = self.readback[size] = bytearray(size[0] * size[1] * 4)
        return buf

    def pack_buffer(self, nbytes: int):
        """A pixel-pack buffer of ``nbytes`` from the pool (return it with
        :meth:`release_pack_buffer`): reads into it do not wait for the GPU."""
        pool = self._pack_pool.setdefault(nbytes, [])
        return pool.pop() if pool else self.ctx.buffer(reserve=nbytes, dynamic=True)

    def release_pack_buffer(self, buf) -> None:
        pool = self._pack_pool.setdefault(buf.size, [])
        if len(pool) < 8:
            pool.append(buf)
        else:
            buf.release()

    def draw_triangles(self, vao, first: int, count: int) -> None:
        """Draw triangles ``first`` .. ``first + count`` of ``vao``.  A software rasteriser
        (llvmpipe) bins every triangle of a draw into its scene before it rasterises any,
        and keeps the scene until then: 150-250 MB of host memory for a million triangles
        at 2048^2.  A draw of more than twice :data:`SOFTWARE_DRAW_RUN` triangles goes there
        in runs of that many, each flushed with a fence, and the run before it is waited
        for: one run is rasterised while the next is binned (a glFlush alone queues them
        all side by side).  The same fragments in the same order, so the same image.  A
        GPU, and a smaller draw, get one call."""
        import moderngl

        step = SOFTWARE_DRAW_RUN if self.info.software and count > 2 * SOFTWARE_DRAW_RUN else count
        if step >= count:
            vao.render(moderngl.TRIANGLES, vertices=3 * count, first=3 * first)
            return
        sync = self._fence_functions()
        pending = None
        for s in range(first, first + count, step):
            vao.render(moderngl.TRIANGLES, vertices=3 * min(step, first + count - s), first=3 * s)
            if sync is None:
                self.ctx.finish()
                continue
            fence_sync, client_wait, delete_sync = sync
            self.flush()
            fence = fence_sync(0x9117, 0)          # GL_SYNC_GPU_COMMANDS_COMPLETE
            if pending is not None:
                # 0x911A / 0x911C: signalled; 0x911B: timed out, wait on; 0x911D: failed
                while client_wait(pending, 0, 10**9) == 0x911B:
                    pass
                delete_sync(pending)
            pending = fence
        if pending is not None:
            sync[2](pending)

    def _fence_functions(self):
        """(glFenceSync, glClientWaitSync, glDeleteSync) as ctypes functions, or None."""
        if self._fences is False:
            import ctypes

            from ..gl.context import gl_function

            fns = (gl_function("glFenceSync", ctypes.c_void_p, (ctypes.c_uint, ctypes.c_uint)),
                   gl_function("glClientWaitSync", ctypes.c_uint, (ctypes.c_void_p, ctypes.c_uint, ctypes.c_uint64)),
                   gl_function("glDeleteSync", None, (ctypes.c_void_p,)))
            self._fences = fns if all(f is not None for f in fns) else None
        return self._fences

    # -- lifetime -------------------------------------------------------------------
    def flush(self) -> None:
        """glFlush: hand the commands issued so far to the GPU (or the software
        rasteriser's threads) without waiting for them."""
        fn = self._gl_flush
        if fn is None:
            from ..gl.context import gl_function

            fn = self._gl_flush = gl_function("glFlush") or (lambda: None)
        fn()

    def end_frame(self) -> None:
        """Called after every frame: evicts the least recently used targets (never the
        current frame's) while their memory exceeds the budget."""
        current = {k for k, t in self._target_used.items() if t == self._tick}
        used_now = sum(self._target_bytes[k] for k in current)
        budget = max(self.target_budget, 3 * used_now)
        total = sum(self._target_bytes.values())
        if total > budget:
            for key in sorted(self._target_used, key=self._target_used.get):
                if total <= budget or key in current:
                    break
                total -= self._target_bytes[key]
                self._release_target(key)
            if len(self.readback) > 4:
                self.readback.clear()
        self._tick += 1

    def _park(self) -> None:
        """Bind a framebuffer that is never released: moderngl re-binds the current one
        after making a framebuffer, which must not be one released since."""
        park = self.shared_objects.get("engine.park")
        if park is None:
            park = self.shared_objects["engine.park"] = self.ctx.framebuffer([self.ctx.renderbuffer((1, 1))])
        park.use()

    def _release_target(self, key: tuple) -> None:
        self._park()
        tex = self.targets.pop(key)
        self._target_used.pop(key, None)
        self._target_bytes.pop(key, None)
        glo = tex.glo
        for fkey in [k for k in self.fbos if glo in k[0] or k[1] == glo]:
            self.fbos.pop(fkey).release()
        tex.release()

    def trim(self, textures: bool = False) -> None:
        """Release every render target, framebuffer and readback buffer (and with
        ``textures`` the generated textures); they are made again when next needed."""
        self._park()
        for key in list(self.targets):
            self._release_target(key)
        for fbo in self.fbos.values():
            fbo.release()
        self.fbos.clear()
        self.readback.clear()
        for pool in self._pack_pool.values():
            for buf in pool:
                buf.release()
        self._pack_pool.clear()
        if textures:
            for tex in self.textures.values():
                tex.release()
            self.textures.clear()

    def target_bytes(self) -> int:
        """Bytes held by render targets now."""
        return sum(self._target_bytes.values())


def upload_texture(ctx, spec):
    """Upload a :class:`~nprcli.resources.TextureSpec` (explicit mip levels kept as given)."""
    import moderngl

    base = spec.levels[0]
    h, w = base.shape[:2]
    comps = base.shape[2] if base.ndim == 3 else 1
    dtype = "f4" if spec.dtype == "f32" else "f1"

    def to_bytes(a):
        if dtype == "f4":
            return np.ascontiguousarray(a, dtype="f4").tobytes()
        if a.dtype != np.uint8:
            a = np.clip(np.round(np.asarray(a) * 255.0), 0, 255).astype(np.uint8)
        return np.ascontiguousarray(a).tobytes()

    tex = ctx.texture((w, h), comps, to_bytes(base), dtype=dtype, alignment=1)
    if len(spec.levels) > 1 or spec.filter == "mipmap":
        # explicit levels: never build_mipmaps(), which would blur strokes away.  GL
        # needs a complete chain down to 1x1, so levels past the given ones are box
        # averages of the coarsest given level (only reached under extreme
        # minification, where the mean tone is what should show).
        levels = list(spec.levels)
        while levels[-1].shape[0] > 1 or levels[-1].shape[1] > 1:
            a = np.asarray(levels[-1], dtype=np.float32)
            if levels[-1].dtype == np.uint8:
                a = a / 255.0
            lh, lw = max(1, a.shape[0] // 2), max(1, a.shape[1] // 2)
            a = a[: lh * 2 if a.shape[0] > 1 else 1, : lw * 2 if a.shape[1] > 1 else 1]
            fy, fx = (2 if a.shape[0] > 1 else 1), (2 if a.shape[1] > 1 else 1)
            a = a.reshape(lh, fy, lw, fx, *a.shape[2:]).mean(axis=(1, 3))
            levels.append(a)
        tex.build_mipmaps()  # allocates the chain; every level is overwritten below
        for lvl, a in enumerate(levels[1:], start=1):
            tex.write(to_bytes(a), level=lvl, alignment=1)
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    elif spec.filter == "nearest":
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    else:
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    if spec.wrap == "clamp":
        tex.repeat_x = tex.repeat_y = False
    elif spec.wrap == "repeat-x":
        tex.repeat_x, tex.repeat_y = True, False
    else:
        tex.repeat_x = tex.repeat_y = True
    return tex
