"""EGL device enumeration, `--devices` parsing, and how batch workers are spread over devices.

This machine has one (software) device; the multi-GPU logic is tested with a fake
device list.
"""

from __future__ import annotations

import json
import os

import pytest
from cliutil import run
from conftest import SMALL_ARGS, ball, write_mesh

from nprcli import batch
from nprcli.errors import BackendError
from nprcli.gl.devices import EGLDevice, egl_devices, parse_devices

FAKE = [EGLDevice(0, "/dev/dri/renderD128", False, "EGL_EXT_device_drm"),
        EGLDevice(1, "/dev/dri/renderD129", False, "EGL_EXT_device_drm"),
        EGLDevice(2, "software rasteriser (Mesa)", True, "EGL_MESA_device_software")]


def test_enumeration_on_this_machine():
    devs = egl_devices()
    assert devs, "EGL found no device at all"
    assert [d.index for d in devs] == list(range(len(devs)))
    assert all(d.name for d in devs)
    assert parse_devices(None) == [None] and parse_devices("") == [None]
    hw = [d.index for d in devs if not d.software]
    assert parse_devices("all") == (hw or [None])
    assert parse_devices("0") == [0]


def test_parse_devices_with_a_fake_multi_gpu_list():
    assert parse_devices("all", FAKE) == [0, 1]                  # hardware devices only
    assert parse_devices("1,0", FAKE) == [1, 0]
    assert parse_devices(" 2 ", FAKE) == [2]                     # an explicit software device is allowed
    assert parse_devices("all", FAKE[2:]) == [None]              # no GPU: the default device
    with pytest.raises(BackendError) as exc:
        parse_devices("0,5", FAKE)
    assert "EGL device 5 does not exist" in exc.value.line()
    assert "0 (/dev/dri/renderD128)" in exc.value.line() and "npr doctor" in exc.value.line()
    with pytest.raises(BackendError) as exc:
        parse_devices("gpu0", FAKE)
    assert "--devices" in exc.value.line()


def test_workers_are_spread_round_robin():
    assert batch.worker_devices(5, [0, 1]) == [0, 1, 0, 1, 0]
    assert batch.worker_devices(2, [3]) == [3, 3]
    assert batch.worker_devices(3, []) == [None, None, None]
    assert batch.default_workers([0, 1]) == 8                    # four contexts per GPU (then capped by frames)
    # a software rasteriser renders on every core from one process: one worker per 8 cores
    assert batch.default_workers([None]) == max(1, batch.cpu_count() // 8)
    assert batch.default_workers(parse_devices("all", FAKE)) == 8


def test_workers_on_gpus_are_capped_so_that_more_is_never_slower():
    from nprcli.batch.pool import gpu_workers

    # at most 4 GL contexts per GPU; one worker per 64 frames beyond one per GPU
    assert gpu_workers(16, [0], 528) == 4 and gpu_workers(16, [0, 1], 528) == 8
    assert gpu_workers(16, [0], 120) == 2 and gpu_workers(4, [0], 40) == 1
    assert gpu_workers(2, [0, 1], 10) == 2                       # one per GPU stays
    assert gpu_workers(3, [0], 10_000) == 3                      # fewer than the cap: as asked
    # software rasterisers and the in-process mode: as asked
    assert gpu_workers(16, [None], 120) == 16 and gpu_workers(0, [0], 528) == 0


def test_missing_device_is_a_clear_error_before_rendering(tmp_path):
    import trimesh

    write_mesh(trimesh.creation.box(), tmp_path / "b.obj")
    res = run(["batch", str(tmp_path / "b.obj"), "--devices", "7", "-o", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert res.output.startswith("Error: EGL device 7 does not exist") and "available devices" in res.output
    assert not (tmp_path / "o").exists()
    res = run(["batch", str(tmp_path / "b.obj"), "--devices", "0",
                                   "--scheduler", "tcp://127.0.0.1:1"])
    assert res.exit_code == 2 and "--devices" in res.output


#: run at the start of every Python process (a ``sitecustomize`` on PYTHONPATH): logs the
#: EGL device each GL context of the process is created on
_LOG_CONTEXTS = """
import json, os
import moderngl

_create = moderngl.create_context

def create_context(*args, **kwargs):
    ctx = _create(*args, **kwargs)
    with open(os.environ["NPR_TEST_CONTEXT_LOG"], "a") as f:
        f.write(json.dumps({"pid": os.getpid(), "backend": kwargs.get("backend"),
                            "device_index": kwargs.get("device_index")}) + "\\n")
    return ctx

moderngl.create_context = create_context
"""


@pytest.mark.gl
def test_worker_renders_on_the_device_it_was_given(tmp_path, monkeypatch):
    """The worker process makes its GL context on the EGL device it was given (seen by
    logging every context a process creates), renders its frames there and says so."""

    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_LOG_CONTEXTS)
    log = tmp_path / "contexts.jsonl"
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(hook), *filter(None, [os.environ.get("PYTHONPATH")])]))
    monkeypatch.setenv("NPR_TEST_CONTEXT_LOG", str(log))
    write_mesh(ball(2), tmp_path / "ball.obj")
    res = run(["batch", str(tmp_path / "ball.obj"), "--devices", "0", "--frames", "2",
                                   *SMALL_ARGS, "-o", str(tmp_path / "o"), "-q"])
    assert res.exit_code == 0, res.output
    made = [json.loads(line) for line in log.read_text().splitlines()]
    workers = [m for m in made if m["pid"] != os.getpid()]
    assert workers and all(m["backend"] == "egl" and m["device_index"] == 0 for m in workers), made
    rep = json.loads((tmp_path / "o" / "batch-report.json").read_text())
    assert rep["workers"] == 1 and rep["devices"] == [0] and rep["rendered"] == 2
    for k in range(2):
        meta = json.loads((tmp_path / "o" / "ball" / "toon" / f"frame_{k:04d}.png.json").read_text())
        assert meta["batch"]["device"] == 0 and meta["gl"]["renderer"]
    assert os.environ.get("NPR_EGL_DEVICE") is None        # set in the worker, not in this process
