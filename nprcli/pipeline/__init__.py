"""A style and a configuration compiled for one engine, and its frame loop.

    geometry pass -> G-buffer targets (only those the frame reads)
    style passes  -> each reads named targets, writes one named target
    outline       -> optional, over ``out``, for any style
    final pass    -> box-filter the supersampled ``out`` to the output size,
                     composite over the background, flip rows; read back

See docs/architecture.md.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..camera import Camera
from ..config import Config, size_scale
from ..core.engine import Engine
from ..core.frame import Frame, draw_fullscreen, frame_px, frame_uniforms
from ..core.passkind import AheadView, PassContext, PassKind, PassSpec
from ..core.targets import OUT
from ..errors import PresetError, StyleError
from ..passes import pass_kind
from ..paths import styles_dir
from ..registry import Style
from ..resources import get_generator
from .gbuffer import GeometryPass
from .outline import at_output, final_defines, outline_geometry, outline_passes
from .uniforms import choice_defines, hashable, param_uniforms, resolve_arg, value_defines

if TYPE_CHECKING:
    from ..lines.vector import VectorLines

__all__ = ["Pipeline", "Engine", "prepare_mesh", "MAP_TARGETS"]

#: the G-buffer targets read back as maps with ``--layers`` (nprcli/pipeline/layers.py);
#: N.V comes from ``gbuffer.ndotv`` (one half-float channel), or from ``gbuffer.light``'s z
#: where the frame's passes draw that target anyway: the same bits
MAP_TARGETS = ("gbuffer.depth", "gbuffer.normal", "gbuffer.ids", "gbuffer.ndotv")
#: what styles/_passes/maps.glsl writes, in its outputs' order: (G-buffer target, the
#: converted target's format, the channels read back, their type)
MAP_READS = (("gbuffer.depth", "r32f", 1, "f4"), ("gbuffer.normal", "rgba16f", 3, "f2"),
             ("gbuffer.ndotv", "r16f", 1, "f2"), ("gbuffer.ids", "rg32f", 2, "f4"))


#: moderngl's texture dtypes as numpy's
_DTYPES = {"f1": np.uint8, "f2": np.float16, "f4": np.float32}


def prepare_mesh(style: Style, config: Config, mesh, framing: bool = True) -> None:
    """Compute, without GL, the per-mesh data a frame of ``style`` will read: the points
    that frame the mesh and what each pass kind's ``prepare`` builds (feature edges,
    curvature, hatch fields).  A batch worker runs it on a thread for the next mesh while
    the current one renders; it only fills ``mesh.derived``, so skipping it changes
    nothing but when the work is done.  ``framing`` False leaves out the framing's hull
    (a single view is framed without it)."""
    if framing:
        mesh.hull_points()
    for spec in style.passes:
        pass_kind(spec.kind).prepare(spec, config, mesh)


def passes_dir():
    return styles_dir() / "_passes"


def _default_lookup(name: str) -> Style:
    from ..registry import registry

    return registry().get(name)


def _file_state(value) -> tuple | None:
    """(size, mtime) of a texture argument that names a file (an image screen), so an
    edited file is generated again."""
    if not isinstance(value, str) or not value or len(value) > 4096:
        return None
    try:
        st = os.stat(os.path.expanduser(value))
    except (OSError, ValueError):
        return None
    return (st.st_size, st.st_mtime_ns)


class Pipeline:
    """A style + configuration compiled for one engine: programs, textures, passes.

    ``lookup_style`` finds styles by name for passes that render another style (the
    renderer passes its registry's lookup, so ``--style-path`` applies).  ``one_id``: the
    meshes it will draw have one object and one material id (``MeshData.one_id``), so the
    outline skips its id edges, which could find nothing.
    """

    def __init__(self, engine: Engine, style: Style, config: Config,
                 lookup_style: Callable[[str], Style] | None = None, one_id: bool = False) -> None:
        self.engine = engine
        self.one_id = one_id
        self.style = style
        self.config = config
        self.lookup_style = lookup_style or _default_lookup
        self.key = f"{style.name}"
        self.where = str(style.path / "style.toml")
        self.defines = {**choice_defines(style.params), **value_defines(style.params, config.params),
                        "ONE_ID": int(bool(one_id))}
        self.param_values = param_uniforms(style.params, config.params)
        self.style_textures = self._textures()
        self.passes: list[PassKind] = [pass_kind(spec.kind)(self._context(spec)) for spec in style.passes]
        ssaa = int(config.render["ssaa"])
        px = ssaa * size_scale(config.render, int(config.render["size"][1]))
        self.outline_passes: list[PassKind] = []
        if config.outline["enabled"]:
            self.outline_passes = outline_passes(self._internal_context, config.outline, px, ssaa, one_id)
            self.outline_half_width = outline_geometry(config.outline, px, ssaa)[1]
        self.final_defines = final_defines(config.outline, px, ssaa)
        self.final_program = engine.program(passes_dir() / "final.glsl", self.final_defines)
        self.final_overlay_program = None
        # the outline composited by the final resolve (at the output size), or by a pass of
        # its own over ``out`` (supersampled) -- which rules out an overlay left by the last
        # style pass, as the resolve composites that under the outline
        self.outline_in_final = bool(self.outline_passes) and at_output(config.outline, ssaa)
        self.overlay_allowed = not (self.outline_passes and not self.outline_in_final)
        self.beginners = [p for p in self.passes if type(p).begin is not PassKind.begin]
        needs = {"gbuffer.normal"}  # coverage
        for p in self.passes + self.outline_passes:
            needs |= p.needs()
        # --layers: the G-buffer maps at the output size, point-sampled at pixel centres --
        # the frame's own geometry pass where it is not supersampled, else one more
        self.layers = bool(config.output.get("layers", False))
        self.map_geometry = None
        # a mesh of one object and one material: its ids map is its coverage (no target);
        # N.V from gbuffer.light where the frame draws it, else its own target (on
        # llvmpipe a four-half-float attachment costs 2.3 CPU ms a 512^2 view, one 0.8)
        ndotv = "gbuffer.light" if ssaa == 1 and "gbuffer.light" in needs else "gbuffer.ndotv"
        self.map_targets = tuple(ndotv if t == "gbuffer.ndotv" else t for t in MAP_TARGETS
                                 if not (one_id and t == "gbuffer.ids"))
        if self.layers and ssaa == 1:
            needs |= set(self.map_targets)
        elif self.layers:
            self.map_geometry = GeometryPass(engine, list(self.map_targets))
        # on a GPU the maps and masks are converted to the files' conventions there
        # (styles/_passes/maps.glsl and masks.glsl: cheap draws for the CPU's flips, sign
        # bits and the masks' split and box filter); a software rasteriser converts them
        # faster on the CPU (layers.finish takes either)
        self.maps_on_gpu = self.layers and not engine.info.software
        # a software rasteriser's reads wait for it anyway: read the layers at once into
        # arrays, not through pixel-pack buffers (a second copy)
        self.layers_read_now = bool(engine.info.software)
        self.maps_program = None
        self.masks_programs: dict[int, Any] = {}        # styles/_passes/masks.glsl by ssaa
        self.geometry = GeometryPass(engine, sorted(needs))
        self.gbuffer_targets = self.geometry.targets

    # -- building -------------------------------------------------------------------
    def _context(self, spec: PassSpec) -> PassContext:
        return PassContext(engine=self.engine, spec=spec, style_name=self.style.name, style_dir=self.style.path,
                           where=self.where, config=self.config, defines=self.defines,
                           param_uniforms=self.param_values, textures=self.style_textures, prefix=self.key,
                           lookup_style=self.lookup_style, nested=self._nested)

    def _internal_context(self, spec: PassSpec) -> PassContext:
        """The context of the pipeline's own passes (outline): their own shaders, no style
        parameters or textures."""
        return PassContext(engine=self.engine, spec=spec, style_name=self.style.name, style_dir=passes_dir(),
                           where="pipeline", config=self.config, defines={}, param_uniforms={}, textures={},
                           prefix=self.key, lookup_style=self.lookup_style, nested=self._nested)

    def _nested(self, style: Style, config: Config) -> "Pipeline":
        return Pipeline(self.engine, style, config, self.lookup_style, self.one_id)

    def _textures(self) -> "StyleTextures":
        """The style's generated textures by sampler name, each made (or taken from the
        engine's cache) when a pass first asks for it: a pass binds only the samplers its
        program uses, so a texture no compiled variant samples is never made (hatching's
        tonal art maps with ``direction = "curvature"``, about 1.7 CPU-s cold)."""
        style, config, engine = self.style, self.config, self.engine
        makers: dict[str, Callable[[], Any]] = {}
        for uname, tspec in style.textures.items():
            gen_name = tspec["generator"]
            try:
                gen = get_generator(gen_name)
            except KeyError:
                raise StyleError(f"unknown texture generator {gen_name!r}", self.where,
                                 "use a generator that npr provides") from None
            args = {k: resolve_arg(v, config) for k, v in tspec.get("args", {}).items()}
            key = (gen_name, tuple(sorted((k, hashable(v), _file_state(v)) for k, v in args.items())))

            def make(gen=gen, args=args, gen_name=gen_name):
                try:
                    return gen(**args)
                except (ValueError, TypeError, OSError) as exc:
                    raise PresetError(f"cannot build texture {gen_name!r}: {exc}", f"style {style.name!r}",
                                      "check the style's parameters") from None
            makers[uname] = lambda key=key, make=make: engine.texture(key, make)
        return StyleTextures(makers)

    # -- frames ---------------------------------------------------------------------
    def frame_uniforms(self, camera: Camera, size: tuple[int, int], ssaa: int, frame_index: int) -> dict:
        return frame_uniforms(self.config, camera, size, ssaa, frame_index)

    def ahead(self, mesh, cameras: list[Camera]) -> None:
        """The views a turntable is about to render (frames 0, 1, ...), for the passes
        that start their per-view work early (``PassKind.ahead``)."""
        takers = [p for p in self.passes if type(p).ahead is not PassKind.ahead]
        if not takers:
            return
        ssaa = int(self.config.render["ssaa"])
        views = []
        for k, cam in enumerate(cameras):
            size = (cam.width * ssaa, cam.height * ssaa)
            views.append(AheadView(cam, size, frame_px(self.config, cam, ssaa), ssaa,
                                   self.frame_uniforms(cam, size, ssaa, k)))
        for p in takers:
            p.ahead(mesh, views)

    def end_ahead(self) -> None:
        """The turntable given to :meth:`ahead` is over (or abandoned)."""
        for p in self.passes:
            p.end_ahead()

    def render(self, mesh, camera: Camera, frame_index: int = 0) -> np.ndarray:
        """Render one frame; returns an (H, W, 4) uint8 RGBA array, top row first (its
        layers, where the configuration asks for them, are read back and dropped)."""
        pending = self.submit(mesh, camera, frame_index)
        image = pending.result()
        pending.layers()            # returns the read-back buffers to the engine's pool
        return image

    def submit(self, mesh, camera: Camera, frame_index: int = 0) -> "PendingFrame":
        """Render one frame and start reading it back without waiting for the GPU: the
        next frame can be submitted before :meth:`PendingFrame.result` is asked for."""
        frame = self.render_targets(mesh, camera, frame_index, resolve=True)
        pending = self._final(frame, (camera.width, camera.height), frame.ssaa)
        if frame.layers is not None:
            pending.layer_reads = self._layer_reads(frame)
        self.engine.end_frame()
        return pending

    def line_layer_types(self) -> tuple[int, ...]:
        """The line type codes this pipeline's passes draw (the line layers it can make)."""
        out: dict[int, None] = {}
        for p in self.passes:
            for c in getattr(p, "drawn_types", lambda: ())():
                out.setdefault(c, None)
        return tuple(out)

    def _layer_reads(self, frame: Frame) -> dict:
        """Queue the read-back of the frame's layers (line masks, G-buffer maps) into
        pixel-pack buffers: {key: (buffer, size, components, dtype)}; on a software
        rasteriser read now, into arrays: {key: array} (a read into a buffer waits for the
        rasteriser there too, and its copy out of the buffer is a second copy)."""
        eng = self.engine
        reads = {}
        now = self.layers_read_now

        def read(key, tex) -> None:
            w, h = tex.size
            if now:
                arr = np.empty((h, w, tex.components), _DTYPES[tex.dtype])
                tex.read_into(arr, alignment=1)
                reads[key] = arr
                return
            nbytes = w * h * tex.components * {"f1": 1, "f2": 2, "f4": 4}[tex.dtype]
            pbo = eng.pack_buffer(nbytes)
            tex.read_into(pbo, alignment=1)
            reads[key] = (pbo, (w, h), tex.components, tex.dtype)

        for codes, tex in frame.layers.get("lines", []):
            if tex is None:
                reads[("lines", codes)] = None          # blank: nothing drawn, nothing to read
            elif self.maps_on_gpu:
                self._split_masks(codes, tex, frame.ssaa, reads)
            else:
                read(("lines", codes), tex)
        maps = frame
        if self.map_geometry is not None:
            cam = frame.camera
            size = (cam.width, cam.height)
            maps = Frame(camera=cam, size=size, ssaa=1, uniforms=self.frame_uniforms(cam, size, 1, frame.index),
                         mesh=frame.mesh, mesh_gpu=frame.mesh_gpu, index=frame.index)
            self.map_geometry.run(maps)
        if not self.maps_on_gpu:
            for t in self.map_targets:
                read(t, maps.targets[t])
            return reads
        # one draw converts them (rows flipped, the normal's axes), then each is read with
        # only the channels its file holds
        light = "gbuffer.light" in self.map_targets
        if self.maps_program is None:
            self.maps_program = eng.program(passes_dir() / "maps.glsl",
                                            {**({"IDS": 1} if "gbuffer.ids" in self.map_targets else {}),
                                             **({"NDOTV_IN_LIGHT": 1} if light else {})})
        w, h = maps.camera.width, maps.camera.height
        drawn = [m for m in MAP_READS if m[0] in self.map_targets or (light and m[0] == "gbuffer.ndotv")]
        fbo = eng.fbo(tuple(eng.target("maps." + t, (w, h), fmt) for t, fmt, _, _ in drawn))
        names = {"gbuffer.depth": "u_depth", "gbuffer.normal": "u_normal", "gbuffer.ndotv": "u_ndotv",
                 "gbuffer.ids": "u_ids"}
        source = {t: maps.targets["gbuffer.light" if light and t == "gbuffer.ndotv" else t] for t, *_ in drawn}
        draw_fullscreen(eng, self.maps_program, fbo, (w, h), {}, {names[t]: source[t] for t, *_ in drawn})
        for i, (t, _, n, dtype) in enumerate(drawn):
            pbo = eng.pack_buffer(w * h * n * {"f2": 2, "f4": 4}[dtype])
            fbo.read_into(pbo, components=n, attachment=i, dtype=dtype, alignment=1)
            reads[t] = (pbo, (w, h), n, dtype)
        return reads

    def _split_masks(self, codes: tuple[int, ...], tex, ssaa: int, reads: dict) -> None:
        """On a GPU: one draw (styles/_passes/masks.glsl) box-filters the mask attachment
        of the line types ``codes`` to the output size, a target a type, rows flipped;
        each is read back as its file's pixels, {("mask", code): read} (the CPU's split
        and filter of the whole attachment, done there)."""
        eng = self.engine
        programs = self.masks_programs
        if ssaa not in programs:
            programs[ssaa] = eng.program(passes_dir() / "masks.glsl", {"SSAA": int(ssaa)})
        w, h = tex.size[0] // ssaa, tex.size[1] // ssaa
        fbo = eng.fbo(tuple(eng.target(f"masks.{k}", (w, h), "r8") for k in range(4)))
        draw_fullscreen(eng, programs[ssaa], fbo, (w, h), {}, {"u_mask": tex})
        for k, code in enumerate(codes):
            pbo = eng.pack_buffer(w * h)
            fbo.read_into(pbo, components=1, attachment=k, dtype="f1", alignment=1)
            reads[("mask", code)] = (pbo, (w, h), 1, "f1")

    def render_targets(self, mesh, camera: Camera, frame_index: int = 0, resolve: bool = False) -> Frame:
        """Run the geometry pass, the style's passes and the outline, and return the
        frame: ``frame.targets['out']`` is the supersampled straight-alpha result, not
        resolved or read back (a pass that renders another style as its input reads it
        there, on the GPU).  With the outline at the output resolution, the outline is
        composited when the frame is resolved, not in ``out``; so is the last pass's
        ``frame.overlay`` where ``resolve`` says this pipeline's :meth:`_final` resolves
        the frame (:meth:`submit`)."""
        eng = self.engine
        ssaa = int(self.config.render["ssaa"])
        w, h = camera.width, camera.height
        size = (w * ssaa, h * ssaa)
        limit = eng.info.max_texture_size or 16384
        if max(size) > limit:
            raise PresetError(f"size {w}x{h} at ssaa {ssaa} needs {max(size)}-pixel render targets, "
                              f"more than this GL allows ({limit})", "render.size / render.ssaa",
                              "lower --size or --ssaa")
        uniforms = self.frame_uniforms(camera, size, ssaa, frame_index)
        uniforms["u_uv_density"] = float(getattr(mesh, "uv_density", 1.0))
        frame = Frame(camera=camera, size=size, ssaa=ssaa, uniforms=uniforms, mesh=mesh,
                      mesh_gpu=eng.mesh(mesh), index=frame_index, px=frame_px(self.config, camera, ssaa),
                      layers={} if resolve and self.layers else None)
        self.geometry.run(frame)
        if self.beginners:
            eng.flush()             # the rasteriser starts on the geometry while the CPU works
            for p in self.beginners:
                p.begin(frame)
        last = self.passes[-1] if self.passes else None
        for p in self.passes:
            frame.overlay_ok = resolve and p is last and self.overlay_allowed
            p.run(frame)
        frame.overlay_ok = False
        for p in self.outline_passes:
            p.run(frame)
        if frame.targets.get(OUT) is None:
            raise StyleError("no pass wrote the target 'out'", str(self.style.path), "write 'out' last")
        return frame

    def _final(self, frame: Frame, out_size: tuple[int, int], ssaa: int) -> "PendingFrame":
        eng = self.engine
        src = frame.targets[OUT]
        fbo = eng.fbo((eng.target("final", out_size, "rgba8"),))
        uniforms = {"u_background": frame.uniforms["u_background"]}
        textures = {"u_src": src}
        program = self.final_program
        if frame.overlay is not None:
            if self.final_overlay_program is None:
                self.final_overlay_program = eng.program(passes_dir() / "final.glsl",
                                                         {**self.final_defines, "OVERLAY": 1})
            program = self.final_overlay_program
            textures["u_overlay"] = frame.overlay
        if self.outline_in_final and "outline.dist" in frame.targets:
            o = self.config.outline
            uniforms.update({"u_half_width": self.outline_half_width, "u_color": tuple(o["color"])})
            textures["u_outline_dist"] = frame.targets["outline.dist"]
        draw_fullscreen(eng, program, fbo, out_size, uniforms, textures)
        pbo = eng.pack_buffer(out_size[0] * out_size[1] * 4)
        fbo.read_into(pbo, components=4, alignment=1)      # queued: the GPU copies when it gets there
        return PendingFrame(eng, pbo, out_size)

    # -- vector output --------------------------------------------------------------
    def _vector_pass(self):
        return next((p for p in self.passes if hasattr(p, "vector_lines")), None)

    @property
    def has_vector_output(self) -> bool:
        """Whether the style draws vector lines (a ``lines`` pass): SVG output is possible."""
        return self._vector_pass() is not None

    def vector_lines(self, mesh, camera: Camera) -> "VectorLines | None":
        """The visible strokes of the frame ``camera`` sees, as data (None for a style
        without vector lines): those of the frame just rendered when it is that one (a
        render or a batch asks right after it), else the frame is rendered first."""
        p = self._vector_pass()
        if p is None:
            return None
        if not p.has_frame(mesh, camera):
            self.render(mesh, camera)
        return p.vector_lines(mesh, camera)


class PendingFrame:
    """A frame whose pixels are on their way back from the GPU."""

    def __init__(self, engine: Engine, pbo, size: tuple[int, int]) -> None:
        self._engine, self._pbo, self.size = engine, pbo, size
        self._image: np.ndarray | None = None
        self.layer_reads: dict | None = None
        self._layers: dict | None = None

    def layers(self) -> dict | None:
        """The frame's raw layers (``--layers``; None without): {("lines", codes): (H, W, 4)
        uint8 masks at the internal size as GL stores them (bottom row first; None: the
        types ``codes`` have no segment in the view, blank masks), or on a GPU
        ("mask", code): (H, W, 1) uint8 at the output size, filtered, top row first,
        "gbuffer.depth": (H, W, 1) float32, ...: the G-buffer's maps as GL stores them (N.V
        as "gbuffer.ndotv", or "gbuffer.light" where the frame drew that), or
        on a GPU converted by styles/_passes/maps.glsl (top row first; :data:`MAP_READS`)};
        :func:`nprcli.pipeline.layers.finish` names them."""
        if self._layers is None and self.layer_reads is not None:
            out = {}
            for key, read in self.layer_reads.items():
                if read is None or isinstance(read, np.ndarray):
                    out[key] = read                 # blank, or read already (software)
                    continue
                pbo, (w, h), comps, dtype = read
                arr = np.empty((h, w, comps), _DTYPES[dtype])
                pbo.read_into(arr)
                self._engine.release_pack_buffer(pbo)
                out[key] = arr
            self._layers, self.layer_reads = out, None
        return self._layers

    def result(self) -> np.ndarray:
        """The (H, W, 4) uint8 RGBA array, top row first (waits for the GPU if needed)."""
        if self._image is None:
            w, h = self.size
            self._image = np.empty((h, w, 4), np.uint8)
            self._pbo.read_into(self._image)
            self._engine.release_pack_buffer(self._pbo)
            self._pbo = None
        return self._image


class StyleTextures(Mapping):
    """A style's textures by sampler name, made on first look-up (``Pipeline._textures``):
    iterating names makes nothing; ``textures[name]`` makes that one."""

    def __init__(self, makers: dict[str, Callable[[], Any]]) -> None:
        self._makers = makers
        self._made: dict[str, Any] = {}

    def __getitem__(self, name: str) -> Any:
        tex = self._made.get(name)
        if tex is None:
            tex = self._made[name] = self._makers[name]()
        return tex

    def __iter__(self):
        return iter(self._makers)

    def __len__(self) -> int:
        return len(self._makers)

    def made(self) -> list[str]:
        """The names made so far."""
        return list(self._made)
