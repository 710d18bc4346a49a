"""The layers' maps and masks come out the same whether the GPU converts them
(styles/_passes/maps.glsl and masks.glsl, on hardware: the masks split a type a target,
box-filtered and flipped there) or the CPU does (software rasterisers): the same bits, on
a mesh of one id and on an assembly, with and without supersampling.  Each path is
forced with its way of reading back too: through pixel-pack buffers (hardware) or at
once into arrays (software)."""

import numpy as np
import pytest
from conftest import write_mesh

from nprcli.renderer import Renderer


def _layers(mesh, ssaa: int, on_gpu: bool, shading: float = 0.0, source: str = "gbuffer.ndotv") -> dict:
    r = Renderer(mesh, "lines", set=["output.layers=true", f"params.fill_shading={shading}"],
                 options={"size": (96, 72), "ssaa": ssaa})
    r.pipeline.maps_on_gpu = on_gpu
    r.pipeline.layers_read_now = not on_gpu
    assert source in r.pipeline.map_targets
    return r.render_frame(35.0, 20.0).layers


@pytest.mark.parametrize("ssaa", [1, 2])
@pytest.mark.parametrize("parts", [1, 2])
def test_maps_converted_on_the_gpu_equal_the_cpu_conversion(tmp_path, ssaa, parts):
    import trimesh

    shapes = [trimesh.creation.icosphere(subdivisions=2, radius=0.6)]
    if parts == 2:
        shapes.append(trimesh.creation.box(extents=(0.5, 1.2, 0.4)).apply_translation((0.8, 0.0, 0.0)))
    path = write_mesh(trimesh.Scene(shapes) if parts == 2 else shapes[0], tmp_path / "m.glb")
    cpu, gpu = _layers(path, ssaa, False), _layers(path, ssaa, True)
    assert list(cpu) == list(gpu)
    assert cpu["line-contour"].max() > 200 and (cpu["line-contour"] % 255 != 0).any()      # inked, antialiased
    for name in cpu:
        assert cpu[name].dtype == gpu[name].dtype and cpu[name].shape == gpu[name].shape, name
        assert cpu[name].tobytes() == gpu[name].tobytes(), name
    depth = cpu["depth"]
    assert 0.1 < (depth > 0).mean() < 0.9                   # the mesh is there, and the background
    assert np.all(cpu["normal"][depth > 0][:, 2] < 0)       # OpenCV axes: visible normals face -z
    assert cpu["ids"][..., 0].max() == parts


@pytest.mark.parametrize("on_gpu", [False, True])
def test_ndotv_from_its_own_target_equals_the_light_targets(tmp_path, on_gpu):
    """N.V is read from gbuffer.light where the frame draws that target (a shaded fill)
    and from gbuffer.ndotv, one half-float channel, where it does not: the same bits."""
    import trimesh

    path = write_mesh(trimesh.creation.icosphere(subdivisions=3, radius=0.6), tmp_path / "m.glb")
    own = _layers(path, 1, on_gpu, 0.0, "gbuffer.ndotv")["ndotv"]
    light = _layers(path, 1, on_gpu, 0.5, "gbuffer.light")["ndotv"]
    assert own.dtype == light.dtype == np.float16 and (own != 0).mean() > 0.2
    assert own.tobytes() == light.tobytes()
