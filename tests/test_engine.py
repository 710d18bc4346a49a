"""The engine's resource lifetime: render targets stay within a budget over many sizes,
and a closed Renderer leaves none behind."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import drawn_fraction

from nprcli.renderer import Renderer


def test_targets_stay_within_the_budget_over_many_sizes(engine, sphere_mesh, monkeypatch):
    r = Renderer(sphere_mesh, "toon", size=(64, 64))
    engine = r.engine    # the renderer's own (another test may have made a context of its own device)
    monkeypatch.setattr(engine, "target_budget", 2 * 2**20)
    held, made = [], 0
    for k in range(16):
        w, h = 96 + 7 * k, 80 + 5 * k            # a new size every frame
        r.restyle("toon", size=(w, h))
        img = r.render_array()
        assert img.shape == (h, w, 4) and img[..., 3].max() == 255
        one_frame = sum(b for key, b in engine._target_bytes.items()
                        if engine._target_used[key] == engine._tick - 1)
        made += one_frame
        held.append(engine.target_bytes())
        assert engine.target_bytes() <= max(engine.target_budget, 3 * one_frame)
    assert held[-1] < 0.5 * made                 # without eviction: every size's targets


def test_close_releases_the_targets_and_rendering_goes_on(engine, sphere_mesh):
    with Renderer(sphere_mesh, "toon", size=(64, 64)) as r:
        engine = r.engine
        first = r.render_array()
        assert engine.target_bytes() > 0
    assert engine.target_bytes() == 0
    again = Renderer(sphere_mesh, "toon", size=(64, 64)).render_array()
    assert np.array_equal(first, again) and drawn_fraction(first) > 0.1


@pytest.mark.parametrize("style", ["toon", "hatching"])
def test_large_draws_in_runs_draw_the_same_image(engine, sphere_mesh, monkeypatch, style):
    """A software rasteriser gets a mesh's triangles in runs (one rasterised while the next
    is binned, so its scene stays small): the same fragments in the same order, so the
    same image as one draw call, with fences or (where there are none) glFinish between
    runs; a GPU gets one call."""
    from nprcli.core import engine as E

    # the engine the renderer will use: a test before may have made another device's
    # context the process-wide one (``--devices 0`` on a GPU host)
    engine = E.Engine.get()

    def frame(run: int, software: bool, fences: bool = True):
        monkeypatch.setattr(E, "SOFTWARE_DRAW_RUN", run)
        monkeypatch.setattr(engine.info, "software", software)
        if not fences:
            monkeypatch.setattr(engine, "_fences", None)
        calls = []
        real = engine.flush
        monkeypatch.setattr(engine, "flush", lambda: (calls.append(1), real())[1])
        with Renderer(sphere_mesh, style, size=(96, 96), azimuth=30.0) as r:
            assert r.engine is engine
            img = r.render_array()
        monkeypatch.undo()
        return img, len(calls)

    whole, n0 = frame(1 << 30, True)
    runs, n1 = frame(997, True)             # 20480 faces: 21 runs of the geometry pass
    gpu, n2 = frame(997, False)
    finished, _ = frame(997, True, fences=False)
    assert engine._fences, "llvmpipe and GPUs have fence syncs"
    assert n1 >= n0 + 20 and n2 == n0
    for img in (runs, gpu, finished):
        assert np.array_equal(whole, img)
    assert (whole[..., 3] > 0).mean() > 0.3


# ------------------------------------------------------- image-space passes as compute


STYLES = ["shaded", "toon", "gooch", "hatching", "stipple", "charcoal", "dither", "edges", "silhouette",
          "painterly", "lines", "suggestive"]


def _compute_meshes():
    import trimesh

    from nprcli.mesh import from_trimesh

    blob = trimesh.creation.icosphere(subdivisions=3)
    blob.vertices *= 1.0 + 0.15 * np.sin(3.0 * blob.vertices[:, :1]) * np.cos(2.0 * blob.vertices[:, 1:2])
    cyl = trimesh.creation.cylinder(radius=0.3, height=0.6, sections=32)
    cyl.apply_translation((0.3, 0.0, 0.55))
    part = trimesh.util.concatenate([trimesh.creation.box(extents=(1.6, 1.0, 0.5)), cyl])
    return [from_trimesh(blob, name="blob"), from_trimesh(part, name="part")]


@pytest.mark.slow
@pytest.mark.parametrize("style", STYLES)
def test_every_style_draws_the_same_with_its_passes_as_compute_shaders(engine, monkeypatch, style):
    """Forced on here (a software rasteriser runs fragments faster, so compute is off by
    default on it): each image-space pass that can runs as its compute twin, and the
    style's frame of a scan-like blob and of a creased part is the very same (and not blank)."""
    for mesh in _compute_meshes():
        r = Renderer(mesh, style, size=(80, 72))
        eng = r.engine
        monkeypatch.setattr(eng, "compute_passes", False)
        plain = r.render_array(azimuth=35)
        monkeypatch.setattr(eng, "compute_passes", True)
        computed = r.render_array(azimuth=35)
        assert np.array_equal(plain, computed), (mesh.name, style)
        assert plain[..., :3].reshape(-1, 3).std(axis=0).max() > 8, (mesh.name, style)     # a picture, not blank


@pytest.mark.slow
def test_most_image_space_programs_have_a_compute_twin(engine, monkeypatch):
    monkeypatch.setattr(engine, "compute_passes", True)
    mesh = _compute_meshes()[1]
    for style in STYLES:
        Renderer(mesh, style, size=(24, 24)).render_array(azimuth=35)
    used = [k for k, t in engine.twins.items() if t is not None]
    assert len(used) >= 15 and len(used) >= 0.7 * len(engine.twins)   # most image-space programs have one


def test_compute_twins_only_of_passes_that_can_run_so(tmp_path, monkeypatch):
    """A fragment stage with discard, varyings, several outputs or a vertex stage of its
    own keeps running as fragments; a plain one becomes a compute shader; one whose
    derivatives a define leaves in fails to compile as one and keeps its fragments."""
    from nprcli.core.engine import Engine
    from nprcli.gl.program import ProgramSource, compute_twin_source

    def twin(body: str, vertex: str = "") -> str | None:
        p = tmp_path / "p.glsl"
        p.write_text(vertex + "#if defined FRAGMENT_SHADER\nuniform sampler2D u_src;\n" + body + "\n#endif\n")
        return compute_twin_source(ProgramSource(p), "rgba16f")

    plain = twin("out vec4 o;\nvoid main() { o = texelFetch(u_src, ivec2(gl_FragCoord.xy), 0); }")
    assert plain is not None and "layout(rgba16f, binding = 0)" in plain and "imageStore(npr_target, p, o)" in plain
    assert "gl_FragCoord" not in plain.split("#line 1", 1)[1]
    for body in ["out vec4 o;\nvoid main() { if (gl_FragCoord.x < 2.0) discard; o = vec4(1.0); }",
                 "out vec4 a;\nout vec4 b;\nvoid main() { a = b = vec4(1.0); }",
                 "in vec2 v_pos;\nout vec4 o;\nvoid main() { o = vec4(v_pos, 0.0, 1.0); }"]:
        assert twin(body) is None, body
    vertex = "#if defined VERTEX_SHADER\nvoid main() { gl_Position = vec4(0.0); }\n#endif\n"
    assert twin("out vec4 o;\nvoid main() { o = vec4(1.0); }", vertex) is None
    engine = Engine.get()
    if engine.ctx.version_code >= 430:
        body = ("out vec4 o;\nvoid main() {\n#if defined SOFT\n o = vec4(fwidth(gl_FragCoord.x));\n#else\n"
                " o = vec4(1.0);\n#endif\n}")
        for defines, compiles in (({}, True), ({"SOFT": 1}, False)):
            p = tmp_path / "d.glsl"
            p.write_text("#if defined FRAGMENT_SHADER\n" + body + "\n#endif\n")
            prog = engine.program(p, defines)
            monkeypatch.setattr(engine, "compute_passes", True)
            assert (engine.compute_twin(prog, "rgba8") is not None) == compiles


def test_compute_passes_are_on_for_hardware_opengl_4_3_unless_the_environment_says(engine, monkeypatch):
    from nprcli.core.engine import COMPUTE_ENV, compute_passes_wanted

    monkeypatch.delenv(COMPUTE_ENV, raising=False)
    assert engine.compute_passes == compute_passes_wanted(engine.info.software, engine.ctx.version_code)
    assert compute_passes_wanted(False, 460) and not compute_passes_wanted(True, 450)
    assert not compute_passes_wanted(False, 330)
    monkeypatch.setenv(COMPUTE_ENV, "1")
    assert compute_passes_wanted(True, 450) and not compute_passes_wanted(True, 330)
    monkeypatch.setenv(COMPUTE_ENV, "0")
    assert not compute_passes_wanted(False, 460)


@pytest.mark.parametrize("style", ["toon", "gooch", "hatching"])
def test_attributes_held_as_one_row_draw_as_their_full_arrays(engine, sphere_mesh, style):
    """UVs, colours and ids that do not vary go to the GPU as one row read per instance:
    the vertex buffer holds positions and normals only, and the image is the one the full
    arrays draw."""
    import copy

    from nprcli.mesh import constant_row

    assert all(constant_row(getattr(sphere_mesh, k)) is not None for k in ("r_uvs", "r_colors", "r_ids"))
    full = copy.copy(sphere_mesh)
    full._cache = dict(sphere_mesh._cache)
    for k in ("r_uvs", "r_colors", "r_ids"):
        setattr(full, k, np.array(getattr(sphere_mesh, k)))
    images = []
    for md in (sphere_mesh, full):
        with Renderer(md, style, size=(96, 96), azimuth=30.0) as r:
            images.append(r.render_array())
            gpu = r.engine.mesh(md)
            per_vertex = 24 if md is sphere_mesh else 60
            assert gpu.vbo.size == len(md.r_positions) * per_vertex
    assert np.array_equal(images[0], images[1])
    assert (images[0][..., 3] > 0).mean() > 0.3


def test_only_large_targets_are_probed_before_a_render(engine, monkeypatch):
    """A size the driver may not hold is tried with one widest-format target before
    anything renders; a 1024^2 frame at ssaa 2 (2048^2 targets, 64 MB of page faults on
    llvmpipe) is not probed, a 2896^2 one is, once."""
    made = []
    real = engine.ctx.texture
    monkeypatch.setattr(engine.ctx, "texture", lambda size, *a, **k: made.append(tuple(size)) or real(size, *a, **k))
    engine.check_target_size((2048, 2048))
    engine.check_target_size((1000, 4000))
    assert made == []
    engine.check_target_size((2896, 2896))
    engine.check_target_size((2896, 2896))
    assert made == [(2896, 2896)]
