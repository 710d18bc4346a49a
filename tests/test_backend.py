"""Which OpenGL backend ``auto`` takes on each platform, and what a user is told where none works.

macOS and Windows cannot be run here: their choice is tested with the platform faked and
context creation stubbed.  macOS's OpenGL 4.1 (no compute shaders) is run for real on Mesa
with its version capped at 4.1.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from nprcli.errors import BackendError
from nprcli.gl import context as glc


class FakeContext:
    def __init__(self, backend):
        self.backend = backend
        self.released = False

    def release(self):
        self.released = True


@pytest.fixture
def fresh(monkeypatch):
    """No context yet (the session's real one comes back afterwards), no NPR_BACKEND, and
    context creation recorded: ``fresh(platform, works=...)`` fakes the platform and says
    which backends succeed."""
    monkeypatch.setattr(glc, "_CONTEXT", None)
    monkeypatch.setattr(glc, "_CONTEXT_KEY", None)
    monkeypatch.setattr(glc, "_CHOICE", None)
    monkeypatch.delenv("NPR_BACKEND", raising=False)
    monkeypatch.delenv("NPR_EGL_DEVICE", raising=False)
    tried = []

    def setup(plat, works=("egl", "default")):
        monkeypatch.setattr(glc, "host_platform", lambda: plat)

        def create(backend, device):
            tried.append((backend, device))
            if backend not in works:
                raise Exception(f"{backend} failed\non two lines")
            return FakeContext(backend)

        monkeypatch.setattr(glc, "_create", create)
        return tried

    return setup


def test_default_backend_is_auto(monkeypatch):
    monkeypatch.delenv("NPR_BACKEND", raising=False)
    assert glc.resolve_backend(None) == "auto"
    monkeypatch.setenv("NPR_BACKEND", " EGL ")
    assert glc.resolve_backend(None) == "egl"
    assert glc.resolve_backend("default") == "default"
    with pytest.raises(BackendError) as e:
        glc.resolve_backend("vulkan")
    assert "auto, egl, default" in e.value.line()


def test_candidates_per_platform():
    assert [b for b, _ in glc.candidates("auto", "linux")] == ["egl", "default"]
    assert [b for b, _ in glc.candidates("auto", "linux", device=1)] == ["egl"]   # a GPU index: EGL only
    (mac,) = glc.candidates("auto", "darwin")
    assert mac[0] == "default" and "macOS" in mac[1] and "CGL" in mac[1]
    (win,) = glc.candidates("auto", "win32")
    assert win[0] == "default" and "Windows" in win[1] and "WGL" in win[1]
    assert [b for b, _ in glc.candidates("egl", "darwin")] == ["egl"]
    assert [b for b, _ in glc.candidates("default", "linux")] == ["default"]


def test_host_platform(monkeypatch):
    for raw, plat in (("linux", "linux"), ("linux2", "linux"), ("darwin", "darwin"), ("win32", "win32")):
        monkeypatch.setattr(sys, "platform", raw)
        assert glc.host_platform() == plat


@pytest.mark.parametrize("plat,context", [("darwin", "CGL"), ("win32", "WGL")])
def test_auto_never_tries_egl_off_linux(fresh, plat, context):
    tried = fresh(plat)
    ctx = glc.get_context()
    assert ctx.backend == "default" and tried == [("default", None)]
    choice = glc.context_choice()
    assert choice["asked"] == "auto" and choice["backend"] == "default" and choice["context"] == context
    assert choice["failed"] == []


def test_auto_on_linux_egl_first_then_glx(fresh):
    tried = fresh("linux")
    assert glc.get_context().backend == "egl" and tried == [("egl", None)]
    assert glc.context_choice()["context"] == "EGL"
    glc.release_context()
    assert glc.context_choice() is None

    tried = fresh("linux", works=("default",))
    assert glc.get_context().backend == "default"
    assert [b for b, _ in tried[-2:]] == ["egl", "default"]
    choice = glc.context_choice()
    assert choice["context"] == "GLX" and "EGL failed" in choice["why"]
    assert choice["failed"] == ["egl: egl failed on two lines"]


def test_gpu_selection_stays_on_egl(fresh):
    tried = fresh("linux", works=())
    with pytest.raises(BackendError) as e:
        glc.get_context(device=3)
    assert tried == [("egl", 3)]
    assert "context could be created" in e.value.line()


@pytest.mark.parametrize("plat,needle", [
    ("darwin", "pip install --force-reinstall moderngl glcontext"),
    ("win32", "graphics driver"),
    ("linux", "apt-get install libegl1"),
    ("freebsd13", "OpenGL 3.3 driver"),
])
def test_none_works_one_line_naming_what_to_install(fresh, plat, needle):
    fresh(plat, works=())
    with pytest.raises(BackendError) as e:
        glc.get_context()
    line = e.value.line()
    assert "\n" not in line and needle in line and "no OpenGL 3.3 context" in line
    assert "--backend auto" not in line          # auto is what failed


def test_explicit_backend_failure_suggests_auto(fresh):
    fresh("linux", works=("default",))
    with pytest.raises(BackendError) as e:
        glc.get_context("egl")
    assert "try --backend auto" in e.value.line()


def test_cli_error_when_no_context(fresh, tmp_path):
    from cliutil import one_error_line, run

    from nprcli.core.engine import Engine

    fresh("darwin", works=())
    engine = Engine._instance
    Engine._instance = None
    try:
        res = run(["render", "--style", "toon", "-o", str(tmp_path / "x.png")])
    finally:
        Engine._instance = engine
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert "moderngl glcontext" in one_error_line(res)


def test_batch_spreads_over_egl_devices_only_where_egl_is_tried(monkeypatch):
    from nprcli.gl import devices

    monkeypatch.delenv("NPR_BACKEND", raising=False)
    assert glc.may_use_egl(None, "linux") and glc.may_use_egl("egl", "darwin")
    assert not glc.may_use_egl(None, "darwin") and not glc.may_use_egl("default", "linux")

    from nprcli.batch.pool import hardware_devices

    class Dev:
        index, software = 0, False

    monkeypatch.setattr(devices, "egl_devices", lambda: (Dev(),))
    monkeypatch.setattr(glc, "host_platform", lambda: "linux")
    assert hardware_devices() == [0]
    monkeypatch.setattr(glc, "host_platform", lambda: "darwin")
    assert hardware_devices() == []


def test_fragment_path_where_gl_stops_below_4_3(monkeypatch):
    """macOS's 4.1: asking for 4.3 fails, 3.3 is asked for next, and no pass runs as compute."""
    import moderngl

    from nprcli.core.engine import compute_passes_wanted

    asked = []

    def create_context(standalone, require, **kw):
        asked.append(require)
        if require > 410:
            raise Exception("requested OpenGL 4.30, got 4.10")
        return FakeContext("default")

    monkeypatch.setattr(moderngl, "create_context", create_context)
    assert glc._create("default", None).backend == "default" and asked == [430, 330]
    monkeypatch.setenv("NPR_COMPUTE_PASSES", "1")
    assert not compute_passes_wanted(False, 410)
    assert compute_passes_wanted(False, 430)


@pytest.mark.slow
@pytest.mark.gl
def test_renders_on_a_gl_4_1_context(tmp_path):
    """Mesa capped at OpenGL 4.1 / GLSL 4.10, as on a Mac: the fragment path renders."""
    env = dict(os.environ, MESA_GL_VERSION_OVERRIDE="4.1FC", MESA_GLSL_VERSION_OVERRIDE="410",
               NPR_COMPUTE_PASSES="1")
    probe = ("from nprcli.core.engine import Engine; e = Engine.get(); "
             "print(e.ctx.version_code, e.compute_passes)")
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    if res.stdout.split()[0] != "410":
        pytest.skip(f"the driver ignores MESA_GL_VERSION_OVERRIDE ({res.stdout.strip()})")
    assert res.stdout.split() == ["410", "False"]
    out = tmp_path / "x.png"
    res = subprocess.run([sys.executable, "-m", "nprcli", "render", "--style", "toon", "--size", "128x128",
                          "--quiet", "-o", str(out)], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    from PIL import Image

    img = Image.open(out)
    assert img.size == (128, 128) and len(img.convert("L").getcolors(256) or ()) > 8


def test_doctor_says_which_backend_and_why():
    from cliutil import run

    res = run(["doctor", "--json"])
    if res.exit_code != 0:
        pytest.skip("no OpenGL context here")
    choice = json.loads(res.output)["context"]
    assert choice["backend"] in ("egl", "default") and choice["why"]
    res = run(["doctor"])
    assert "backend:" in res.output and choice["why"] in res.output
