"""The built-in sample is built once and then read from the cache folder, the same mesh."""

import numpy as np

import nprcli.sample
from nprcli import meshcache
from nprcli.mesh import cache as mesh_cache


def test_the_sample_is_read_back_as_it_was_built(tmp_path, monkeypatch):
    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path / "cache"))
    builds = []
    real = nprcli.sample.sample_mesh

    def counted(**kw):
        builds.append(kw)
        return real(**kw)

    monkeypatch.setattr(nprcli.sample, "sample_mesh", counted)
    mesh_cache.forget()
    built = mesh_cache.get_mesh(None)
    meshcache.flush()                               # the entry is written on a thread
    mesh_cache.forget()
    read = mesh_cache.get_mesh(None)
    assert len(builds) == 1 and read is not built
    for k in meshcache.ARRAYS:
        assert np.array_equal(getattr(read, k), getattr(built, k)), k
    assert read.name == built.name == nprcli.sample.SAMPLE_NAME and read.source is None
    assert [m.base_color for m in read.materials] == [m.base_color for m in built.materials]
    assert read.objects == built.objects and read.has_uv == built.has_uv
    assert read.up_evidence() == built.up_evidence()
    mesh_cache.forget()
    mesh_cache.get_mesh(None, crease_angle=30.0)    # other crease settings: another entry
    assert len(builds) == 2
    mesh_cache.forget()
