"""The Python API: ``Renderer`` (load once, render many cameras) and ``render()``.

    from nprcli import Renderer, render
    r = Renderer("bunny.obj", style="hatching", preset="pen-and-ink")
    for az in range(0, 360, 30):
        r.render(azimuth=az).save(f"bunny_{az:03d}.png")

    img = render("part.stl", style="toon", size=(512, 512), up="z")

    with Renderer("bunny.obj", style="toon") as r:     # close() drops the pipeline and mesh
        r.render().save("bunny.png")

The CLI is a thin layer over this module.  What a ``Renderer`` puts together lives with
its owner: the configuration with the registry (``registry.resolve_config``), the loaded
meshes and their textures with the mesh package (``mesh/cache.py``, ``mesh/textures.py``);
here are the GL size limits, the view's camera and the frame loop.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Iterable, Iterator

import numpy as np

from ._version import __version__
from .camera import Camera, ViewAxes, camera_matrices, framed, resolve_axes, turntable_azimuths
from .config import Config
from .errors import PresetError
from .mesh import MeshData
from .mesh.cache import get_mesh
from .mesh.textures import fit_textures, with_texture
from .registry import OPTION_KEYS, registry, resolve_config  # noqa: F401 (OPTION_KEYS: the API's name)


def view_camera(config, mesh: MeshData, azimuth: float, elevation: float, notes: dict | None = None,
                axes: ViewAxes | None = None) -> Camera:
    """The camera of one view of ``mesh`` under ``config`` (its camera section and render
    size), before :func:`nprcli.camera.framed` fits it; ``axes``: camera.up / camera.front
    resolved for ``mesh`` (:func:`~nprcli.camera.resolve_axes`), resolved here if None."""
    c = config.camera
    w, h = config.render["size"]
    up, front, _ = axes or resolve_axes(c["up"], c["front"], mesh.up_auto)
    return Camera(azimuth=float(azimuth), elevation=float(elevation), fov=c["fov"], projection=c["projection"],
                  up=up, front=front, margin=c["margin"], width=w, height=h, notes={} if notes is None else notes)


def zoomed(cam: Camera, zoom: float) -> Camera:
    """``cam`` (framed) with its eye distance (perspective) or half-height (orthographic)
    times ``zoom``; an eye inside the model's bounding sphere is refused (PresetError): its
    frame would show the inside of the object, or nothing."""
    from dataclasses import replace

    if cam.orthographic:
        return replace(cam, half_height=float(cam.half_height) * zoom)
    d = float(cam.distance) * zoom
    if d <= 1.0:
        raise PresetError(f"the camera at {zoom:g} x the framed distance is inside the object's bounding sphere "
                          f"({d:.3g} radii from its centre)", "views.distance_jitter",
                          "lower distance_jitter (or camera.fov)")
    return replace(cam, distance=d)


def _line_layer_codes(config) -> tuple[int, ...] | None:
    """output.line_layers as line type codes (None: every type drawn); PresetError for an
    unknown name, listing the known ones."""
    from .pipeline.layers import parse_type_names

    where = config.origins.get("output.line_layers", "output.line_layers")
    return parse_type_names(config.output["line_layers"], where if where != "default" else "output.line_layers")


def gl_size_limit(ctx=None) -> int:
    """The largest render target side the OpenGL context allows (the smallest of its
    texture, renderbuffer and viewport limits; 0 when it says none)."""
    if ctx is None:
        from .gl.context import get_context

        ctx = get_context()
    info = ctx.info
    values = [info.get("GL_MAX_TEXTURE_SIZE"), info.get("GL_MAX_RENDERBUFFER_SIZE"),
              *(info.get("GL_MAX_VIEWPORT_DIMS") or ())]
    values = [int(v) for v in values if v]
    return min(values) if values else 0


def check_size(config: Config, limit: int, engine=None) -> None:
    """PresetError naming ``render.size`` / ``render.ssaa`` (and where they were set) when
    the supersampled frame is larger than ``limit`` pixels a side, or (given the
    ``engine``) larger than its driver can allocate."""
    w, h = config.render["size"]
    ssaa = int(config.render["ssaa"])
    fits = not (limit and max(w, h) * ssaa > limit)
    if engine is not None and fits:
        engine.check_target_size((w * ssaa, h * ssaa))
    if not fits:
        origins = {config.origins.get(k, "default") for k in ("render.size", "render.ssaa")} - {"default"}
        raise PresetError(f"render.size {w}x{h} at render.ssaa {ssaa} needs {max(w, h) * ssaa}-pixel render "
                          f"targets; this OpenGL allows {limit}", ", ".join(sorted(origins)) or "render.size",
                          f"lower --size or --ssaa (at most {limit // ssaa} pixels a side at ssaa {ssaa})")


@dataclass
class FrameResult:
    image: np.ndarray                  # (H, W, 4) uint8
    camera: Camera
    seconds: float
    index: int = 0
    #: with output.layers: {name: array} (nprcli/pipeline/layers.py), else None
    layers: dict | None = None

    def pil(self, grayscale: str = "auto", transparent: bool = False):
        from .output import to_pil

        return to_pil(self.image, grayscale, transparent)


class Renderer:
    """Loads a mesh and a style once; renders any number of cameras."""

    def __init__(self, mesh=None, style: str | None = None, *, preset=None, set=None,
                 options: dict | None = None, style_path: Iterable = (), backend: str | None = None,
                 device: int | None = None, **shortcuts) -> None:
        from .pipeline import Engine

        self.timings: dict[str, float] = {}
        t = time.perf_counter()
        opts = dict(options or {})
        opts.update({k: v for k, v in shortcuts.items() if v is not None})
        self.style, self.config, self.layers = resolve_config(style, preset, set, opts, style_path)
        self._line_layers = _line_layer_codes(self.config)
        self.style_path = tuple(style_path)
        self.timings["config"] = time.perf_counter() - t
        t = time.perf_counter()
        self._base = get_mesh(mesh, *self._creases())
        self.mesh_ref = mesh if isinstance(mesh, (str, os.PathLike)) else None
        self.timings["load"] = time.perf_counter() - t
        t = time.perf_counter()
        self.engine = Engine.get(backend, device)
        self.size_limit = gl_size_limit(self.engine.ctx)
        self.timings["context"] = time.perf_counter() - t
        check_size(self.config, self.size_limit, self.engine)       # before anything renders
        self.warnings: list[str] = []
        self._warned: dict[str, None] = {}   # (`set` is a parameter here)
        self._prepared: tuple | None = None
        t = time.perf_counter()
        self._prepare_mesh()
        self.timings["load"] += time.perf_counter() - t
        self._pipeline = None
        self._ahead = None
        self.view_axes = self._resolve_axes()     # up parallel to front: an error now, before anything renders
        self._analyse_ahead()

    # -- lifetime -----------------------------------------------------------------
    def _creases(self) -> tuple[float, float]:
        return float(self.config.render["crease_angle"]), float(self.config.render["crease_length"])

    def close(self) -> None:
        """Drop the pipeline and the mesh and release the engine's render targets
        (idempotent); the Renderer cannot render after it.  The GL context, compiled
        programs and generated textures stay for the next Renderer of the process."""
        if self.mesh is None and self._pipeline is None:
            return
        self._pipeline = None
        self.mesh = self._base = None
        self.engine.trim()

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _analyse_ahead(self) -> None:
        """Start the style's per-mesh analyses (:func:`nprcli.pipeline.prepare_mesh`: hatch
        fields, stipple points, curvature) and the side a default view shows on a thread,
        beside what the first frame does before it draws: the programs and the generated
        textures (a tonal art map).  :meth:`_analysed` waits for it before a frame's camera
        is made; a failure there is kept by the mesh (``MeshData.derived``) and raised by
        the frame."""
        import threading

        from .pipeline import prepare_mesh

        self._analysed()
        style, config, mesh = self.style, self.config, self.mesh

        c = config.camera
        side = c["azimuth"] == "auto" or config.origins.get("camera.azimuth") == "default"

        def choose_side() -> None:  # the side a default view shows (cached on the mesh)
            try:
                self.auto_azimuth(c["elevation"])
            except Exception:
                pass

        def run() -> None:
            # the side's rasters beside the style's analyses (each holds one core for a
            # while: hatching's solves, the stripe phases' two layers)
            chooser = threading.Thread(target=choose_side, name="npr-side", daemon=True) if side else None
            if chooser is not None:
                chooser.start()
            try:
                prepare_mesh(style, config, mesh, framing=False)   # (the hull: not waited for)
            except Exception:
                pass                    # the frame meets the same error and reports it
            if chooser is not None:
                chooser.join()

        self._ahead = threading.Thread(target=run, name="npr-analysis", daemon=True)
        self._ahead.start()

    def _analysed(self) -> None:
        if self._ahead is not None:
            self._ahead.join()
            self._ahead = None

    def _prepare_mesh(self) -> None:
        """``self.mesh``: the loaded mesh with ``render.texture`` applied and textures past
        the GL limit downscaled; ``self.warnings``: what did not stop it (each issued once
        as an ``NprWarning``)."""
        from .errors import warn

        tex = self.config.render["texture"]
        key = (id(self._base), tex, self.size_limit)
        if key != self._prepared:
            mesh, fitted = fit_textures(with_texture(self._base, tex), self.size_limit, tex)
            self.mesh, self._prepared = mesh, key
            self.warnings = [*getattr(self._base, "warnings", []), *fitted]
        for w in self.warnings:
            if w not in self._warned:
                self._warned[w] = None
                warn(w)

    # -- configuration ------------------------------------------------------------
    def restyle(self, style: str | None = None, *, preset=None, set=None, options: dict | None = None,
                **shortcuts) -> "Renderer":
        """Switch style/preset/options, keeping the mesh (reloaded only if its crease settings change)."""
        opts = dict(options or {})
        opts.update({k: v for k, v in shortcuts.items() if v is not None})
        self._live()
        self._analysed()                # the last style's analyses read the settings replaced here
        self.style, self.config, self.layers = resolve_config(style, preset, set, opts, self.style_path)
        self._line_layers = _line_layer_codes(self.config)
        check_size(self.config, self.size_limit, self.engine)
        if self._creases() != (self._base.crease_angle, self._base.crease_length) and self.mesh_ref is not None:
            self._base = get_mesh(self.mesh_ref, *self._creases())
        self._prepare_mesh()
        self._pipeline = None
        self.view_axes = self._resolve_axes()
        self._analyse_ahead()
        return self

    @property
    def pipeline(self):
        if self._pipeline is None:
            from .pipeline import Pipeline

            t = time.perf_counter()
            self._pipeline = Pipeline(self.engine, self.style, self.config, registry(self.style_path).get,
                                      one_id=self.mesh is not None and self.mesh.one_id())
            self.timings["compile"] = self.timings.get("compile", 0.0) + time.perf_counter() - t
        return self._pipeline

    def _resolve_axes(self) -> ViewAxes:
        c = self.config.camera
        return resolve_axes(c["up"], c["front"], self.mesh.up_auto)

    def axes(self) -> ViewAxes:
        """(up, front, why): camera.up / camera.front resolved for this mesh ('auto' up: the
        side it stands on, the file format's convention as the prior,
        :data:`nprcli.mesh.UP_CONVENTIONS`); resolved once per configuration and mesh
        (``view_axes``)."""
        return self._live().view_axes

    def auto_azimuth(self, elevation: float | None = None) -> tuple[float, dict]:
        """The azimuth that shows the most of the mesh at ``elevation`` (cached per mesh), and why."""
        from .views import auto_azimuth

        t = time.perf_counter()
        up, front, _ = self.axes()
        el = self.config.camera["elevation"] if elevation is None else float(elevation)
        out = auto_azimuth(self.mesh, up, front, el)
        self.timings["auto_azimuth"] = self.timings.get("auto_azimuth", 0.0) + time.perf_counter() - t
        return out

    def camera(self, azimuth: float | str | None = None, elevation: float | None = None, *,
               over=None, zoom: float = 1.0) -> Camera:
        """The camera of one view, framed to the mesh's silhouette.

        ``azimuth`` None is camera.azimuth, or 'auto' when no preset or option sets it;
        ``over`` None frames this view alone (the whole turn when camera.fit = 'turn'),
        'turn' frames the union over every azimuth (one distance for all: turntables,
        batches), a list of azimuths frames their union.
        """
        c = self._live().config.camera
        _, _, why = self.axes()
        el = c["elevation"] if elevation is None else float(elevation)
        notes = {"up": why} if why != "set" else {}
        if azimuth is None:
            azimuth = c["azimuth"] if self.config.origins.get("camera.azimuth") != "default" else "auto"
        if azimuth == "auto":
            azimuth, info = self.auto_azimuth(el)
            notes["azimuth"] = {"auto": True, **info}
        cam = view_camera(self.config, self.mesh, float(azimuth), el, notes, self.view_axes)
        cam = framed(cam, self.mesh, "turn" if over is None and c["fit"] == "turn" else over)
        return zoomed(cam, zoom) if zoom != 1.0 else cam

    def _live(self) -> "Renderer":
        if self.mesh is None:
            raise RuntimeError("this Renderer is closed")
        return self

    # -- rendering ----------------------------------------------------------------
    def render_frame(self, azimuth: float | str | None = None, elevation: float | None = None,
                     index: int = 0, *, over=None, zoom: float = 1.0) -> FrameResult:
        """Render one view (see :meth:`camera` for the arguments)."""
        pipe = self.pipeline            # (programs, textures: beside the analyses)
        self._analysed()
        cam = self.camera(azimuth, elevation, over=over, zoom=zoom)
        t = time.perf_counter()
        ticket = pipe.submit(self.mesh, cam, index)
        img = ticket.result()
        layers = self._layer_finish()(ticket)
        dt = time.perf_counter() - t
        self.timings["render"] = self.timings.get("render", 0.0) + dt
        return FrameResult(img, cam, dt, index, layers)

    def vector_lines(self, camera: Camera):
        """The visible strokes of the view ``camera`` sees as data (a
        :class:`~nprcli.lines.vector.VectorLines`; None for a style without vector lines):
        those of the frame just rendered when it is that view, so ``render_frame`` then
        ``vector_lines(frame.camera)`` renders once.  ``.svg_text()`` is its SVG document,
        which ``nprcli.svg.write_svg_text`` writes."""
        return self.pipeline.vector_lines(self._live().mesh, camera)

    def layer_plan(self) -> tuple[tuple[int, ...], list[str]]:
        """With output.layers: (the line types whose masks are written, notes on those
        that cannot be: a style without lines, a type it does not draw)."""
        from .pipeline.layers import plan

        pipe = self.pipeline
        if getattr(pipe, "_layer_plan", None) is None:
            asked = self._line_layers
            pipe._layer_plan = plan(pipe.line_layer_types(), asked, self.style.name)
        return pipe._layer_plan

    def _layer_finish(self):
        """``finish(ticket)``: the named layers of a frame submitted now (the style, mesh and
        settings of now: a frame is collected after the next has been submitted, maybe
        after a restyle)."""
        if not self.config.output["layers"]:
            return lambda ticket: None
        from .pipeline.layers import finish

        ssaa, scale, codes = int(self.config.render["ssaa"]), float(self.mesh.scale), self.layer_plan()[0]

        def done(ticket):
            raw = ticket.layers()
            return None if raw is None else finish(raw, ssaa, scale, codes)
        return done

    def submit_frame(self, azimuth: float | str | None = None, elevation: float | None = None,
                     index: int = 0, *, over=None, zoom: float = 1.0) -> "PendingResult":
        """Start rendering one view without waiting for its pixels: ``.result()`` gives the
        ``FrameResult``.  Submit the next view before asking for this one's result and the
        GPU renders it while this one is read back (what turntables and batches do)."""
        _ = self.pipeline               # (programs, textures: beside the analyses)
        self._analysed()
        return self._submit(self.camera(azimuth, elevation, over=over, zoom=zoom), index)

    def _submit(self, cam: Camera, index: int) -> "PendingResult":
        pipe = self.pipeline
        self._analysed()
        t = time.perf_counter()
        ticket = pipe.submit(self.mesh, cam, index)
        ticket.finish_layers = self._layer_finish()
        return PendingResult(self, ticket, cam, index, time.perf_counter() - t)

    def render_array(self, azimuth: float | str | None = None, elevation: float | None = None) -> np.ndarray:
        """Render one view; returns the (H, W, 4) uint8 RGBA array."""
        return self.render_frame(azimuth, elevation).image

    def render(self, azimuth: float | str | None = None, elevation: float | None = None):
        """Render one view; returns a PIL.Image (RGBA, or RGB/L where exact)."""
        return self.render_frame(azimuth, elevation).pil(self.config.output["grayscale"], self.transparent)

    def turntable_azimuths(self, frames: int, start: float | str | None = None) -> list[float]:
        """The frames' azimuths: from ``start``, else camera.azimuth (0 unless set; 'auto' = the best side)."""
        start = self._live().config.camera["azimuth"] if start is None else start
        if start == "auto":
            start = self.auto_azimuth()[0]
        return turntable_azimuths(frames, float(start))

    def turntable(self, frames: int, start: float | str | None = None, depth: int = 2, *,
                  look_ahead: bool = False) -> Iterator[FrameResult]:
        """Render ``frames`` views around the up axis, all framed alike (the union over the
        turn).  Up to ``depth`` frames are in flight: frame k renders while frame k-1
        is read back (and the caller encodes frame k-2).  ``look_ahead``: the same frames,
        line strokes computed in spawned processes on GPU hosts (:mod:`nprcli.lines.ahead`;
        a script then needs the ``if __name__ == "__main__":`` guard)."""
        from collections import deque

        cams = [self.camera(az, None, over="turn") for az in self.turntable_azimuths(frames, start)]
        pipe = self.pipeline
        if look_ahead:
            pipe.ahead(self.mesh, cams)
        pending: deque = deque()
        try:
            for k, cam in enumerate(cams):
                pending.append(self._submit(cam, k))
                if len(pending) > depth:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:
            pipe.end_ahead()

    @property
    def transparent(self) -> bool:
        return self.config.render["background"] == "transparent"

    # -- metadata -----------------------------------------------------------------
    def metadata(self, camera: Camera | None = None) -> dict:
        info = self.engine.info
        m = self._live().mesh
        meta = {
            "npr_version": __version__,
            "mesh": {"path": m.source or m.name, "sha256": m.sha256, **m.summary()},
            "style": self.style.name,
            "config": self.config.as_dict(),
            "gl": {"renderer": info.renderer, "vendor": info.vendor, "version": info.version},
        }
        if camera is not None:
            meta["camera"] = camera.as_dict()
            meta["camera"].update(camera_matrices(camera, m.center, m.scale))
            if camera.notes:
                meta["camera"]["chosen"] = camera.notes
        if self.warnings:
            meta["warnings"] = list(self.warnings)
        if self.config.output["layers"]:
            codes, notes = self.layer_plan()
            if notes:
                meta["layer_notes"] = list(notes)
        return meta


class PendingResult:
    """A submitted view (:meth:`Renderer.submit_frame`): ``camera`` now, ``result()`` (the
    ``FrameResult``) once the pixels are back.  Its ``seconds`` are the time spent in
    submitting and in waiting for the pixels (what the frame cost its caller; the GPU
    renders one frame while the caller waits for another)."""

    def __init__(self, renderer: Renderer, ticket, camera: Camera, index: int, submit_s: float) -> None:
        self._renderer, self._ticket, self.camera, self.index = renderer, ticket, camera, index
        self._submit_s = submit_s
        self._result: FrameResult | None = None

    def result(self) -> FrameResult:
        if self._result is None:
            t = time.perf_counter()
            img = self._ticket.result()
            layers = self._ticket.finish_layers(self._ticket)
            dt = self._submit_s + time.perf_counter() - t
            timings = self._renderer.timings
            timings["render"] = timings.get("render", 0.0) + dt
            self._result = FrameResult(img, self.camera, dt, self.index, layers)
            self._renderer = self._ticket = None
        return self._result


def render(mesh=None, style: str = "toon", size: tuple[int, int] | None = None, **options):
    """Render one image of ``mesh`` (path, trimesh object, or None for the sample).

    ``options``: preset=, set=[...], params={...}, and any of ssaa, background, seed,
    azimuth (degrees or 'auto', the default), elevation, fov, up, front, projection,
    margin, crease_angle, backend.  A PIL image displays itself in a notebook; use
    ``Renderer(...).render_array()`` for the pixels as an array.
    """
    kw = {k: options.pop(k) for k in ("preset", "set", "style_path", "backend", "device") if k in options}
    r = Renderer(mesh, style, options={"size": size, **options}, **kw)
    return r.render()
