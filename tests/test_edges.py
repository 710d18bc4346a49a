"""The `edges` style (image-space edges over G-buffer attributes) and the shared
outline code, measured on the images."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import drawn_fraction
from scipy.ndimage import distance_transform_edt

from nprcli.mesh import from_trimesh
from nprcli.renderer import Renderer

pytestmark = pytest.mark.gl   # every test here renders

LUMA = np.array([0.3, 0.59, 0.11])
ONLY = {  # every attribute off; a test switches on the ones it wants
    "color_weight": 0.0, "object_weight": 0.0, "material_weight": 0.0, "normal_weight": 0.0,
    "depth_weight": 0.0, "silhouette_weight": 0.0, "dilation": 0,
}


def only(**on):
    return [f"params.{k}={v}" for k, v in {**ONLY, **on}.items()]


def render(mesh, style="edges", size=160, sets=(), **kw):
    """Widths and dilation in output pixels (render.pixel_sizes = absolute), as measured here;
    the scenes are built +Y up, facing +Z (a slab standing like a sign would rest on its back)."""
    cam = {"azimuth": 0.0, "elevation": 0.0, "up": "y", **kw}
    r = Renderer(mesh, style, size=(size, size), ssaa=1, background="white",
                 set=["render.pixel_sizes=absolute", *sets], **cam)
    img = np.asarray(r.render().convert("RGB")).astype(np.float64) / 255.0
    return r, img @ LUMA


def project(r, points):
    cam = r.camera()
    m = cam.projection_matrix() @ cam.view_matrix() @ cam.model_matrix()
    hom = np.c_[points, np.ones(len(points))] @ m.T
    ndc = hom[:, :2] / hom[:, 3:4]
    return np.c_[(ndc[:, 0] * 0.5 + 0.5) * cam.width, (0.5 - ndc[:, 1] * 0.5) * cam.height]


def to_model(mesh, p):
    """A point of the source geometry in the normalised model space."""
    return (np.asarray(p, float) - mesh.center) / mesh.scale


def ink_near(lum, pts, radius=1.5):
    ink = lum < 0.5
    d = distance_transform_edt(~ink)
    q = np.round(pts - 0.5).astype(int)
    return (d[q[:, 1], q[:, 0]] <= radius).mean()


@pytest.fixture(scope="module")
def touching_boxes():
    """Two boxes of the same colour side by side, their front faces flush: two objects."""
    a = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    a.apply_translation((-0.5, 0, 0))
    b = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    b.apply_translation((0.5, 0, 0))
    scene = trimesh.Scene()
    scene.add_geometry(a, node_name="left")
    scene.add_geometry(b, node_name="right")
    return from_trimesh(scene, name="pair")


@pytest.fixture(scope="module")
def overlapping():
    """A small box floating in front of a large one: one object, one material."""
    big = trimesh.creation.box(extents=(2.0, 2.0, 0.4))
    small = trimesh.creation.box(extents=(0.8, 0.8, 0.2))
    small.apply_translation((0.0, 0.0, 0.6))
    return from_trimesh(trimesh.util.concatenate([big, small]), name="overlap")


def border_points(mesh, r):
    """The shared front edge of the touching boxes (x = 0, z = 0.5), away from its ends."""
    t = np.linspace(-0.35, 0.35, 30)
    pts = np.c_[np.zeros_like(t), t, np.full_like(t, 0.5)]
    return project(r, to_model(mesh, pts))


def outline_points(mesh, r):
    """The small box's front outline (z = 0.7), away from its corners."""
    t = np.linspace(-0.3, 0.3, 13)
    h = np.full_like(t, 0.4)
    z = np.full_like(t, 0.7)
    pts = np.concatenate([np.c_[t, h, z], np.c_[t, -h, z], np.c_[h, t, z], np.c_[-h, t, z]])
    return project(r, to_model(mesh, pts))


def test_object_border_between_same_coloured_objects(touching_boxes):
    r, colour_only = render(touching_boxes, sets=only(color_weight=1.0), elevation=15.0)
    pts = border_points(touching_boxes, r)
    assert ink_near(colour_only, pts) < 0.1  # colour edges miss it: same colour, same light
    _, with_ids = render(touching_boxes, sets=only(color_weight=1.0, object_weight=1.0), elevation=15.0)
    assert ink_near(with_ids, pts) > 0.95
    # and the id border is all it adds inside the front faces
    assert (with_ids < 0.5).sum() - (colour_only < 0.5).sum() < 6 * len(np.unique(np.round(pts[:, 1])))


def test_depth_discontinuity_between_overlapping_parts(overlapping):
    r, depth_only = render(overlapping, sets=only(depth_weight=1.0))
    pts = outline_points(overlapping, r)
    assert ink_near(depth_only, pts) > 0.95
    # parallel front faces under the same light: normals and colour see nothing
    _, others = render(overlapping, sets=only(normal_weight=1.0, color_weight=1.0))
    assert ink_near(others, pts) < 0.1
    # the relative, N.V-compensated depth threshold holds at other distances
    for fov in (15.0, 70.0):
        r2, img = render(overlapping, sets=only(depth_weight=1.0), fov=fov)
        assert ink_near(img, outline_points(overlapping, r2)) > 0.95


def test_slanted_faces_make_no_depth_edges(overlapping):
    # seen at a grazing angle the big box's front face changes depth fast per pixel
    _, img = render(overlapping, sets=only(depth_weight=1.0), azimuth=80.0, elevation=5.0)
    _, full = render(overlapping, sets=only(depth_weight=1.0, normal_weight=1.0, silhouette_weight=1.0),
                     azimuth=80.0, elevation=5.0)
    assert (img < 0.5).sum() <= (full < 0.5).sum()
    inside = full > 0.5  # pixels that are no edge of any kind
    assert (img[inside] < 0.5).mean() < 0.002


def test_roberts_is_thinner_than_sobel_and_dilation_thickens(overlapping):
    sets = only(depth_weight=1.0, silhouette_weight=1.0, normal_weight=1.0)
    _, sobel = render(overlapping, sets=sets)
    _, roberts = render(overlapping, sets=[*sets, 'params.operator="roberts"'])
    ink = lambda img: float((1.0 - img).sum())  # noqa: E731
    assert ink(roberts) < 0.75 * ink(sobel)
    _, d1 = render(overlapping, sets=[*sets, "params.dilation=1"])
    _, d2 = render(overlapping, sets=[*sets, "params.dilation=2"])
    assert ink(sobel) < ink(d1) < ink(d2)
    # the tutorial's threshold: a high one only fills where several neighbours are ink
    _, strict = render(overlapping, sets=[*sets, "params.dilation=1", "params.dilation_threshold=3"])
    assert ink(sobel) <= ink(strict) < ink(d1)
    # round dilation to a radius: the line about 2 x radius wide
    _, rad = render(overlapping, sets=[*sets, "params.radius=3"])
    assert ink(rad) > 2.0 * ink(sobel)


def test_weights_grade_the_ink(touching_boxes):
    r, half = render(touching_boxes, sets=only(object_weight=0.5), elevation=15.0)
    pts = np.round(border_points(touching_boxes, r) - 0.5).astype(int)
    vals = np.array([half[y, x - 2:x + 3].min() for x, y in pts])
    assert np.all((vals > 0.35) & (vals < 0.65))  # a grey line at weight 0.5


def test_edges_with_supersampling_keep_the_width(overlapping):
    sets = only(depth_weight=1.0, silhouette_weight=1.0, dilation=1)
    r1 = Renderer(overlapping, "edges", size=(160, 160), ssaa=1, background="white", set=sets,
                  azimuth=0.0, elevation=0.0)
    r2 = Renderer(overlapping, "edges", size=(160, 160), ssaa=2, background="white", set=sets,
                  azimuth=0.0, elevation=0.0)
    a = 1.0 - np.asarray(r1.render().convert("L")) / 255.0
    b = 1.0 - np.asarray(r2.render().convert("L")) / 255.0
    assert 0.7 < b.sum() / a.sum() < 1.3


def test_toon_outline_still_uses_the_shared_edge_code(overlapping):
    _, img = render(overlapping, style="toon", sets=["outline.attributes=['depth']"])
    r, _ = render(overlapping, style="toon")
    assert ink_near(img, outline_points(overlapping, r), radius=2.0) > 0.9


def test_outline_attribute_weights(engine):
    """Weight 1 makes an outline on its own; a low weight alone does not (needs agreement)."""
    import numpy as np
    import trimesh

    from nprcli.mesh import from_trimesh
    from nprcli.renderer import Renderer

    box = from_trimesh(trimesh.creation.box(extents=(1.0, 1.0, 1.0)), name="box")
    ink = {}
    for w in (1.0, 0.4, 0.0):
        r = Renderer(box, "shaded", size=(128, 128), ssaa=1, set=[
            "outline.enabled=true", 'outline.attributes=["normal"]', "outline.silhouette=false",
            f"outline.normal_weight={w}", "light.ambient=1.0", "light.intensity=0.0"])
        img = np.asarray(r.render().convert("L")).astype(float)
        ink[w] = (255 - img).sum()
    assert ink[1.0] - ink[0.0] > 100 * 150       # an outline over the flat grey faces
    assert ink[0.4] == ink[0.0]


def test_one_id_mesh_skips_the_id_target_with_the_same_outline(overlapping, touching_boxes, engine):
    """A mesh of one object and one material cannot have id edges: its toon pipeline does
    not write the ids target, and the picture is the one the id edges would give."""
    from nprcli.pipeline import Pipeline

    assert overlapping.one_id() and not touching_boxes.one_id()
    r = Renderer(overlapping, "toon", size=(96, 96))
    assert "gbuffer.ids" not in r.pipeline.gbuffer_targets
    fast = r.render_array(azimuth=20)
    r._pipeline = Pipeline(r.engine, r.style, r.config, one_id=False)
    assert "gbuffer.ids" in r.pipeline.gbuffer_targets
    assert np.array_equal(fast, r.render_array(azimuth=20)) and drawn_fraction(fast) > 0.1
    two = Renderer(touching_boxes, "toon", size=(96, 96))
    assert "gbuffer.ids" in two.pipeline.gbuffer_targets


def test_edges_render_only_the_targets_their_parameters_read(overlapping, touching_boxes, engine):
    """The edges style's weights are compile-time constants (PARAM_*_ZERO): at its
    defaults (no colour edges, plain paper) it renders no colour target, and on a mesh of
    one object and material (ONE_ID) no ids target -- the same picture as with them."""
    from nprcli.pipeline import Pipeline

    r = Renderer(overlapping, "edges", size=(96, 96))
    assert r.pipeline.gbuffer_targets == ["gbuffer.normal"]
    lean = r.render_array(azimuth=20)
    r._pipeline = Pipeline(r.engine, r.style, r.config, one_id=False)
    assert r.pipeline.gbuffer_targets == ["gbuffer.normal", "gbuffer.ids"]
    assert np.array_equal(lean, r.render_array(azimuth=20)) and drawn_fraction(lean) > 0.02
    assert "gbuffer.ids" in Renderer(touching_boxes, "edges", size=(96, 96)).pipeline.gbuffer_targets
    shaded = Renderer(overlapping, "edges", size=(96, 96), set=["params.shading=0.5"])
    assert "gbuffer.color" in shaded.pipeline.gbuffer_targets
    coloured = Renderer(overlapping, "edges", size=(96, 96), set=["params.color_weight=1"])
    assert "gbuffer.color" in coloured.pipeline.gbuffer_targets
