"""Mesh loading: formats, scenes, materials, normals, normalisation, bad input."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest
import trimesh
from conftest import ball, write_mesh

from nprcli.errors import MeshError
from nprcli.mesh import from_trimesh, load_mesh


@pytest.mark.parametrize("ext", ["obj", "ply", "stl", "off", "glb"])
def test_formats_load_and_normalise(tmp_path, ext):
    m = trimesh.creation.box(extents=(2.0, 4.0, 6.0))
    m.apply_translation((10.0, -5.0, 3.0))
    path = tmp_path / f"box.{ext}"
    write_mesh(m, path)
    md = load_mesh(path)
    assert md.n_faces == 12
    assert np.allclose(np.linalg.norm(md.vertices, axis=1).max(), 1.0)
    assert np.allclose((md.vertices.min(0) + md.vertices.max(0)) / 2, 0.0, atol=1e-9)
    # a box: every corner has 3 distinct normals (creases split)
    assert len(md.r_positions) == 24
    assert md.sha256 and md.source


def test_gltf_scene_instancing_materials(tmp_path):
    a = trimesh.creation.box(extents=(1, 1, 1))
    # UVs (unused): trimesh 4.0's glTF exporter drops the material of a mesh without them
    pbr = trimesh.visual.material.PBRMaterial
    a.visual = trimesh.visual.TextureVisuals(uv=np.zeros((len(a.vertices), 2)),
                                             material=pbr(baseColorFactor=[255, 0, 0, 255], name="red"))
    b = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    b.visual = trimesh.visual.TextureVisuals(uv=np.zeros((len(b.vertices), 2)),
                                             material=pbr(baseColorFactor=[0, 0, 255, 255], name="blue"))
    scene = trimesh.Scene()
    move = trimesh.transformations.translation_matrix
    scene.add_geometry(a, geom_name="cube", node_name="cube0", transform=move((-2, 0, 0)))
    scene.add_geometry(a, geom_name="cube", node_name="cube1", transform=move((2, 0, 0)))
    scene.add_geometry(b, geom_name="ball", node_name="ball")
    path = tmp_path / "scene.glb"
    write_mesh(scene, path)
    md = load_mesh(path)
    assert len(md.objects) == 3                     # instances kept apart
    assert md.n_faces == 12 * 2 + len(b.faces)
    assert sorted(np.unique(md.face_object)) == [1, 2, 3]
    colors = sorted(tuple(round(c, 2) for c in m.base_color[:3]) for m in md.materials)
    assert colors == [(0.0, 0.0, 1.0), (1.0, 0.0, 0.0)]
    # instances are at their node transforms: x extent spans both cubes
    span = md.vertices[:, 0].max() - md.vertices[:, 0].min()
    assert span > 1.8


def test_smooth_normals_on_sphere_and_crease_angle():
    md = from_trimesh(trimesh.creation.icosphere(subdivisions=3))
    assert len(md.r_positions) == len(md.vertices)   # smooth: no splits
    n = md.r_normals
    p = md.r_positions / np.linalg.norm(md.r_positions, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", n, p).min() > 0.995
    cyl = trimesh.creation.cylinder(radius=1, height=2, sections=32)
    md_c = from_trimesh(cyl, crease_angle=30)
    md_all = from_trimesh(cyl, crease_angle=0.0)
    assert len(md_c.r_positions) < len(md_all.r_positions)  # sides smooth, caps split
    # rim corners have both a side normal and a cap normal (the cylinder's axis is z)
    pos, nrm = md_c.r_positions, md_c.r_normals
    radial = np.hypot(pos[:, 0], pos[:, 1])
    rim = (np.abs(np.abs(pos[:, 2]) - np.abs(pos[:, 2]).max()) < 1e-6) & (radial > radial.max() - 1e-6)
    assert rim.sum() >= 2 * 32
    assert (np.abs(nrm[rim, 2]) > 0.99).sum() >= 32 and (np.abs(nrm[rim, 2]) < 0.01).sum() >= 32


def test_uv_seams_are_welded_for_topology():
    from nprcli.mesh import Material, build_mesh_data
    from nprcli.sample import torus_knot

    v, f, uv = torus_knot(samples=60, sides=8)
    md = build_mesh_data(v, f, uv, np.ones((len(v), 4)), np.ones(len(f), np.int32), np.ones(len(f), np.int32),
                         [Material("m")], ["knot"], name="k", source=None, sha256=None)
    assert len(md.vertices) == 60 * 8          # seams welded: a closed tube
    assert len(md.r_positions) > len(md.vertices)  # render vertices keep both UVs at the seam
    # closed surface: every edge has two faces
    e = np.sort(md.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert np.all(counts == 2)
    assert md.has_uv


def test_degenerate_faces_dropped_but_not_all():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], float)
    f = np.array([[0, 1, 2], [0, 1, 3]])  # second is zero-area
    md = from_trimesh(trimesh.Trimesh(v, f, process=False))
    assert md.n_faces == 1


def test_mirrored_instance_keeps_outward_faces():
    box = trimesh.creation.box()
    s = trimesh.Scene()
    s.add_geometry(box, transform=np.diag([-1.0, 1.0, 1.0, 1.0]))
    md = from_trimesh(s)
    c = md.vertices[md.faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", md.face_normals, c) > 0)


def test_texture_and_uvs_from_obj(tmp_path):
    from PIL import Image

    m = trimesh.creation.box()
    uv = np.random.default_rng(0).random((len(m.vertices), 2))
    tex = Image.new("RGB", (8, 8), (0, 255, 0))
    m.visual = trimesh.visual.TextureVisuals(uv=uv, image=tex)
    path = tmp_path / "tex.obj"
    write_mesh(m, path)
    md = load_mesh(path)
    assert md.has_uv
    assert md.materials[0].texture is not None


def test_error_messages_name_the_file(tmp_path):
    p = tmp_path / "nan.obj"
    p.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(MeshError) as e:
        load_mesh(p)
    assert str(p) in e.value.line()


def test_trimesh_placeholder_material_is_neutral(tmp_path):
    """An OBJ with UVs and no mtllib gets trimesh's stand-in grey: npr uses its neutral default."""
    from nprcli.mesh import DEFAULT_COLOR

    p = tmp_path / "uv.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    md = load_mesh(p)
    assert md.has_uv and md.materials[0].base_color == DEFAULT_COLOR and md.materials[0].texture is None
    assert md.uv_density > 0


def test_texture_option_applies_image(tmp_path, engine):
    from PIL import Image

    from nprcli.renderer import Renderer

    p = tmp_path / "uv.obj"
    p.write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                 "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    tex = tmp_path / "red.png"
    Image.new("RGB", (4, 4), (255, 0, 0)).save(tex)
    r = Renderer(str(p), "shaded", size=(64, 64), ssaa=1, azimuth=0.0, elevation=0.0, texture=str(tex),
                 set=["light.direction=[0, 0, 1]", "light.ambient=1.0"])
    img = np.asarray(r.render().convert("RGB")).astype(int)
    c = img[32, 32]
    assert c[0] > 240 and c[1] < 15 and c[2] < 15


def test_connected_components_in_numpy_number_them_as_scipy_does():
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components as scipy_cc

    from nprcli.geometry.components import connected_components

    rng = np.random.default_rng(7)
    for trial in range(60):
        n = int(rng.integers(1, 300))
        if trial % 3 == 0:                      # long paths in a shuffled order
            p = rng.permutation(n)
            a, b = p[:-1], p[1:]
        else:
            m = int(rng.integers(0, 400))
            a, b = rng.integers(0, n, m), rng.integers(0, n, m)
        k, labels = connected_components(n, a, b)
        k2, labels2 = scipy_cc(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)
        assert k == k2 and np.array_equal(labels, labels2)


def _fields(md):
    from nprcli import meshcache

    return {k: np.asarray(getattr(md, k)) for k in meshcache.ARRAYS}


def test_a_mesh_file_read_once_comes_from_the_disk_cache_after(tmp_path, monkeypatch):
    from nprcli import meshcache
    from nprcli.mesh import load_mesh

    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path / "cache"))
    folder = tmp_path / "m"
    folder.mkdir()
    (folder / "skin.png").write_bytes(_png((255, 0, 0)))
    (folder / "part.mtl").write_text("newmtl skin\nKd 1 1 1\nmap_Kd skin.png\n")
    part = trimesh.creation.box(extents=(1, 2, 3))
    body = ["mtllib part.mtl", "usemtl skin"] + [f"v {x} {y} {z}" for x, y, z in part.vertices]
    body += [f"vt {u} {v}" for u, v in np.random.default_rng(3).random((len(part.vertices), 2))]
    body += ["f " + " ".join(f"{i + 1}/{i + 1}" for i in f) for f in part.faces]
    path = folder / "part.obj"
    path.write_text("\n".join(body) + "\n")
    first = load_mesh(path)
    meshcache.flush()
    files = list((tmp_path / "cache" / "meshes").glob("*.npz"))
    assert len(files) == 1

    def no_parse(*a, **k):
        raise AssertionError("parsed again")

    monkeypatch.setattr(trimesh, "load_scene", no_parse, raising=False)  # absent before trimesh 4.6
    again = load_mesh(path)
    for k, v in _fields(first).items():
        assert np.array_equal(v, _fields(again)[k]), k
    # the topology's normals are neither stored nor computed until asked for, then the same
    assert ("normals",) not in again._cache
    with np.load(files[0]) as stored:
        assert not {"face_normals", "vertex_normals"} & set(stored.files)
    for k in ("face_normals", "vertex_normals"):
        assert np.array_equal(getattr(again, k), getattr(first, k)), k
    assert again.name == "part" and again.sha256 == first.sha256 and again.format == "obj"
    assert again.material_groups() == first.material_groups()
    assert [m.name for m in again.materials] == [m.name for m in first.materials]
    assert np.array_equal(np.asarray(again.materials[0].texture), np.asarray(first.materials[0].texture))
    assert np.array_equal(again.hull_points(), first.hull_points())
    # another crease angle, an edited texture, a damaged file: each is read from the file again
    monkeypatch.undo()
    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path / "cache"))
    load_mesh(path, crease_angle=20.0)
    meshcache.flush()
    assert len(list((tmp_path / "cache" / "meshes").glob("*.npz"))) == 2
    (folder / "skin.png").write_bytes(_png((0, 0, 255)))
    blue = load_mesh(path)
    meshcache.flush()
    assert np.asarray(blue.materials[0].texture)[0, 0, 2] == 255
    assert len(list((tmp_path / "cache" / "meshes").glob("*.npz"))) == 3
    for f in (tmp_path / "cache" / "meshes").glob("*.npz"):
        f.write_bytes(f.read_bytes()[:100])
    with pytest.warns(UserWarning, match="not a valid entry"):          # said, and rebuilt
        assert np.array_equal(_fields(load_mesh(path))["r_positions"], _fields(first)["r_positions"])
    meshcache.flush()
    # the folder is kept to its budget, least recently used first
    meshcache.prune(tmp_path / "cache" / "meshes", budget=0)
    assert not list((tmp_path / "cache" / "meshes").glob("*.npz"))
    monkeypatch.setenv("NPR_CACHE_DIR", "off")
    load_mesh(path)
    meshcache.flush()
    assert not list((tmp_path / "cache" / "meshes").glob("*.npz"))


def _png(rgb) -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (4, 4), rgb).save(buf, "PNG")
    return buf.getvalue()


def test_a_derived_build_that_fails_is_not_run_again():
    mesh = from_trimesh(trimesh.creation.box())
    calls = []

    def build():
        calls.append(1)
        raise RuntimeError("singular")
    for _ in range(3):
        with pytest.raises(RuntimeError, match="singular"):
            mesh.derived(("test-failing",), build)
    assert len(calls) == 1 and mesh.derived(("other",), lambda: 7) == 7


@pytest.mark.parametrize("forks", [False, True])
def test_a_large_mesh_builds_its_hull_beside_the_rest_with_the_same_points(monkeypatch, forks):
    """Above HULL_FROM vertices the framing's convex hull is built while the rest of the
    mesh is built (scipy's import and qhull overlap the normals): in a forked process
    where this one may fork, else on a thread.  What ``hull_points`` gives is what
    building it in place gives, in this process, after a pickle, and a failing build
    raises on every call."""
    import pickle

    import nprcli.beside as B
    import nprcli.mesh as M
    from nprcli.mesh import build, data

    for module in (build, data):            # the build's choice and the hull's own
        monkeypatch.setattr(module, "HULL_FROM", 100)
    monkeypatch.setattr(B, "may_fork", lambda: forks)
    mesh = from_trimesh(trimesh.creation.icosphere(subdivisions=3))      # 642 vertices
    pending = mesh._cache[("hull",)]
    assert type(pending) is (B.Forked if forks else B.Building)
    again = pickle.loads(pickle.dumps(mesh))
    got = mesh.hull_points()
    assert isinstance(mesh._cache[("hull",)], np.ndarray)
    assert np.array_equal(got, M.hull_points_of(mesh.vertices)) and 100 < len(got) <= len(mesh.vertices)
    assert np.array_equal(again.hull_points(), got)
    small = from_trimesh(trimesh.creation.box())
    assert ("hull",) not in small._cache and np.array_equal(small.hull_points(), small.vertices)

    def broken():
        raise ValueError("no hull")
    mesh._cache[("hull",)] = B.Building(broken)
    for _ in range(2):
        with pytest.raises(ValueError, match="no hull"):
            mesh.hull_points()


def test_a_file_read_with_the_cache_off_builds_its_hull_only_when_asked(monkeypatch, tmp_path):
    """The hull is built beside the mesh for the cache's writer; with the cache off a
    single view never asks for it (``view_points``: all vertices), so none is started --
    a framing over views builds it when it asks, the same points."""
    import nprcli.mesh as M
    from nprcli.mesh import build, data

    for module in (build, data):
        monkeypatch.setattr(module, "HULL_FROM", 100)
    path = write_mesh(ball(3), tmp_path / "ball.obj")                   # 642 vertices
    monkeypatch.setenv("NPR_CACHE_DIR", "off")
    mesh = load_mesh(path)
    assert ("hull",) not in mesh._cache
    assert mesh.view_points() is not None and ("hull",) not in mesh._cache
    got = mesh.hull_points()
    assert np.array_equal(got, M.hull_points_of(mesh.vertices)) and 100 < len(got) <= len(mesh.vertices)
    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path / "cache"))
    assert ("hull",) in load_mesh(path)._cache                           # started for the writer


def test_a_forked_build_that_fails_or_is_left_is_built_here_or_reaped(monkeypatch):
    """A forked build whose child dies or raises is built in this process instead; a
    value of many pipe-fulls arrives whole; one nobody collects has its child stopped and
    reaped when it is dropped, leaving no process behind.  Forking waits for a process of one
    Python thread (another thread could hold an import lock the child would wait on)."""
    import gc
    import threading
    import time

    import nprcli.beside as B

    if not sys.platform.startswith("linux"):
        pytest.skip("builds fork only on Linux")
    monkeypatch.setattr(B, "may_fork", lambda: True)
    here = os.getpid()

    def dies():
        if os.getpid() != here:
            os._exit(3)
        return "built here"

    def raises_there():
        if os.getpid() != here:
            raise MemoryError("child")
        return np.arange(3)

    assert B.Forked.start(dies).value() == "built here"
    assert np.array_equal(B.Forked.start(raises_there).value(), np.arange(3))
    big = B.Forked.start(lambda: np.arange(300_000, dtype=np.float64))   # 2.4 MB: many pipe fills
    assert np.array_equal(big.value(), np.arange(300_000, dtype=np.float64))
    left = B.Forked.start(lambda: time.sleep(60))
    pid = left._child
    del left
    gc.collect()
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)

    monkeypatch.undo()
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not B.may_fork() and type(B.Forked.start(lambda: 1)) is B.Building
    finally:
        stop.set()
        t.join()


@pytest.mark.parametrize("tol", [0.5, 2.0**-21, 2.0**-40])      # one key, two keys, three columns
def test_weld_merges_by_quantised_position_whatever_the_key(tol):
    """The weld gives what np.unique over the quantised rows gives (first occurrence,
    inverse), whether the rows fit one int64 key, two, or need the three columns."""
    from nprcli.geometry.weld import weld

    rng = np.random.default_rng(7)
    v = rng.uniform(-1, 1, (4000, 3))
    v = np.concatenate([v, v[:500] + tol * 0.1, v[::7]])          # near and exact duplicates
    got, inv = weld(v, tol)
    q = np.round(v / tol).astype(np.int64)
    _, first, want_inv = np.unique(q, axis=0, return_index=True, return_inverse=True)
    assert np.array_equal(got, v[first]) and np.array_equal(inv, want_inv.reshape(-1))
    assert len(got) < len(v)


@pytest.mark.parametrize("case", ["dense", "sparse", "one", "empty", "negative"])
def test_unique_ints_is_numpy_unique_whether_it_counts_or_sorts(case):
    """Counting over the range (dense keys) and the sort it falls back to (sparse or
    negative keys) both give np.unique's first indices and inverse."""
    from nprcli.geometry.weld import unique_ints

    rng = np.random.default_rng(3)
    key = {"dense": rng.integers(0, 5000, 20000), "sparse": rng.integers(0, 2**40, 3000),
           "one": np.full(50, 7), "empty": np.zeros(0, np.int64),
           "negative": rng.integers(-100, 100, 500)}[case].astype(np.int64)
    first, inv = unique_ints(key)
    _, want_first, want_inv = np.unique(key, return_index=True, return_inverse=True)
    assert np.array_equal(first, want_first) and np.array_equal(inv, want_inv.reshape(-1))
    assert first.dtype == np.int64 and inv.dtype.kind == "i"
    if case != "negative":              # render indices are made as uint32 directly
        first32, inv32 = unique_ints(key, np.uint32)
        assert inv32.dtype == np.uint32 and np.array_equal(first32, first) and np.array_equal(inv32, inv)


def test_topology_faces_and_ids_are_derived_from_the_render_mesh(tmp_path):
    """MeshData keeps the render arrays and one topology vertex per render vertex; the
    topology faces and the per-face object and material ids are derived from them on
    first use and match what the build gave each face."""
    a = trimesh.creation.box(extents=(1, 1, 1))
    # UVs (unused): trimesh 4.0's glTF exporter drops the material of a mesh without them
    pbr = trimesh.visual.material.PBRMaterial
    a.visual = trimesh.visual.TextureVisuals(uv=np.zeros((len(a.vertices), 2)),
                                             material=pbr(baseColorFactor=[255, 0, 0, 255], name="red"))
    b = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    scene = trimesh.Scene()
    move = trimesh.transformations.translation_matrix
    scene.add_geometry(a, geom_name="cube", node_name="cube", transform=move((-1, 0, 0)))
    scene.add_geometry(b, geom_name="ball", node_name="ball", transform=move((1, 0, 0)))
    md = from_trimesh(scene)
    assert ("faces",) not in md._cache and md.r_vertex.dtype == np.int32
    from nprcli.views import auto_azimuth
    auto_azimuth(md, "y", None, 20.0)               # the view search gathers no topology faces
    assert ("faces",) not in md._cache
    f = md.faces
    assert f.dtype == np.int64 and md.faces is f and f.shape == (md.n_faces, 3)
    # the render faces and the topology faces are the same triangles
    assert np.allclose(md.r_positions[md.r_indices], md.vertices[f], atol=1e-6)
    assert md.face_object.dtype == np.int32 and md.face_material.dtype == np.int32
    cube = md.face_object == md.objects.index("cube") + 1
    assert cube.sum() == 12 and md.n_faces == 12 + len(b.faces)
    assert len(np.unique(md.face_material[cube])) == 1
    assert md.face_material[cube][0] != md.face_material[~cube][0]
    assert not md.one_id()


def test_objects_touching_at_a_vertex_keep_their_own_render_vertices():
    """Two objects whose closed surfaces share one welded vertex (smooth: no crease splits
    their corners there): each object draws it with a render vertex of its own id and
    its own normal, so the object id of every face (derived from its render vertices) is
    the one it was given."""
    u = trimesh.creation.box(extents=(1, 1, 1))
    u.apply_translation((-0.5, -0.5, -0.5))         # [-1, 0]^3
    w = trimesh.creation.box(extents=(1, 1, 1))
    w.apply_translation((0.5, 0.5, 0.5))            # [0, 1]^3: the origin is their one common point
    scene = trimesh.Scene()
    scene.add_geometry(u, geom_name="u", node_name="u")
    scene.add_geometry(w, geom_name="w", node_name="w")
    md = from_trimesh(scene, crease_angle=100.0)
    origin = -md.center / md.scale
    shared = np.flatnonzero(np.linalg.norm(md.vertices - origin, axis=1) < 1e-9)
    assert len(md.vertices) == 15 and len(shared) == 1          # 8 + 8 corners, one welded
    obj = np.asarray(md.r_ids[:, 0], np.int32)
    assert sorted(np.bincount(md.face_object)[1:]) == [12, 12]
    # each face's render vertices carry its own object, at the shared vertex too
    assert np.all(obj[md.r_indices] == md.face_object[:, None])
    at_shared = np.flatnonzero(md.r_vertex == shared[0])
    assert sorted(obj[at_shared]) == [md.objects.index("u") + 1, md.objects.index("w") + 1]
    for r in at_shared:                 # each cube's corner normal, outward from its cube
        sign = 1.0 if obj[r] == md.objects.index("u") + 1 else -1.0
        assert np.allclose(md.r_normals[r], sign * np.ones(3) / np.sqrt(3), atol=1e-5)


def test_half_edge_pairs_packed_sort_is_the_stable_argsort():
    """The packed (key, id) sort pairs the same half-edges, in the same order, as a
    stable argsort of the edge keys, non-manifold edges (three faces on one edge) and
    boundaries included; so does the fallback for keys too wide to pack."""
    from nprcli.geometry import normals as N

    rng = np.random.default_rng(5)
    f = trimesh.creation.icosphere(subdivisions=3).faces.astype(np.int32)
    f = np.concatenate([f[rng.permutation(len(f))[:-7]], f[:5], f[:3, ::-1]])   # holes, repeats
    a, b = f.reshape(-1), f[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(a, b).astype(np.int64) * (int(f.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    same = np.flatnonzero(key[order][1:] == key[order][:-1])
    h1, h2 = N.half_edge_pairs(f)
    assert h1.dtype == np.int32 and np.array_equal(h1, order[same]) and np.array_equal(h2, order[same + 1])
    wide = f.astype(np.int64) * (2**21)                      # ids too far apart to pack
    w1, w2 = N.half_edge_pairs(wide)
    a, b = wide.reshape(-1), wide[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(a, b) * (int(wide.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    same = np.flatnonzero(key[order][1:] == key[order][:-1])
    assert len(w1) > len(f) and np.array_equal(w1, order[same]) and np.array_equal(w2, order[same + 1])


def test_render_arrays_that_do_not_vary_are_one_row_in_memory_and_in_the_cache(tmp_path, monkeypatch):
    """No UVs, one material without vertex colours, one object: those render arrays are
    views of one row (no 20 MB per million faces on the host, none in the GPU's copy),
    with the values the full arrays had, and the cache stores and restores the row."""
    from nprcli import meshcache
    from nprcli.mesh import constant_row

    monkeypatch.setenv("NPR_CACHE_DIR", str(tmp_path / "cache"))
    path = tmp_path / "ball.ply"
    write_mesh(ball(3), path)
    md = load_mesh(path)
    n = len(md.r_positions)
    for k, row in (("r_uvs", [0, 0]), ("r_colors", md.materials[0].base_color), ("r_ids", [1, 1, 0])):
        a = getattr(md, k)
        assert a.shape[0] == n and constant_row(a) is not None, k
        assert np.array_equal(a, np.tile(np.asarray(row, np.float32), (n, 1))), k
        assert not a.flags.writeable
    assert constant_row(md.r_positions) is None and constant_row(md.r_normals) is None
    meshcache.flush()
    (stored,) = (tmp_path / "cache" / "meshes").glob("*.npz")
    with np.load(stored) as z:
        assert z["r_colors"].shape == (1, 4) and z["r_positions"].shape == (n, 3)
    again = load_mesh(path)
    assert constant_row(again.r_colors) is not None
    for k, v in _fields(md).items():
        assert np.array_equal(v, _fields(again)[k]), k
    # two objects: the ids vary (and stay full), the UVs and colours do not
    two = trimesh.Scene([trimesh.creation.box(), trimesh.creation.box().apply_translation((3, 0, 0))])
    md2 = from_trimesh(two)
    assert constant_row(md2.r_ids) is None and sorted(set(md2.r_ids[:, 0])) == [1.0, 2.0]
    assert constant_row(md2.r_uvs) is not None
