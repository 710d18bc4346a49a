"""Which way round the picture is: handedness for every up and front, and the framing of
an asymmetric part (where the lens shift is far from zero)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import alpha_mask

from nprcli.camera import axis_vector
from nprcli.mesh import from_trimesh
from nprcli.renderer import Renderer


def _marked(up: str, front: str) -> trimesh.Trimesh:
    """A cube with a long arm toward its right (up x front, the viewer's right when seen
    from the front) and a short post on top."""
    u, f = axis_vector(up), axis_vector(front)
    right = np.cross(u, f)
    body = trimesh.creation.box((1.0, 1.0, 1.0))
    arm = trimesh.creation.box(np.where(right != 0, 1.2, 0.3))
    arm.apply_translation(right * 1.1)
    post = trimesh.creation.box(np.where(u != 0, 0.6, 0.3))
    post.apply_translation(u * 0.8)
    return trimesh.util.concatenate([body, arm, post])


@pytest.mark.parametrize("up, front", [("y", "z"), ("z", "-y"), ("z", "x"), ("-y", "x"), ("x", "z"), ("-z", "y")])
def test_the_models_right_is_the_images_right_and_its_up_the_top(engine, up, front):
    m = from_trimesh(_marked(up, front), name="marked")
    r = Renderer(m, "shaded", size=(96, 96), ssaa=1, background="transparent", up=up, front=front,
                 azimuth=0.0, elevation=0.0, projection="orthographic")
    a = alpha_mask(r.render())
    ys, xs = np.nonzero(a)
    # the arm is thin: the rightmost columns hold little ink, the leftmost (the cube) much
    left, right = a[:, xs.min():xs.min() + 4].sum(), a[:, xs.max() - 3:xs.max() + 1].sum()
    assert right < left / 2, (up, front, left, right)
    # the post is thin: the top rows hold little ink, the bottom rows (the cube) much
    top, bottom = a[ys.min():ys.min() + 4].sum(), a[ys.max() - 3:ys.max() + 1].sum()
    assert top < bottom / 2, (up, front, top, bottom)


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
@pytest.mark.parametrize("azimuth", [35.0, 200.0, 300.0])
def test_an_asymmetric_part_is_centred_and_fills_the_margin(engine, projection, azimuth):
    """A part with an arm and a post: its silhouette box is off the model's centre in both
    directions, so the lens shift is far from zero (a flipped sign doubles the offset), and
    its longer side spans 1 - margin."""
    a = trimesh.creation.box((1.0, 1.0, 1.0))
    b = trimesh.creation.box((1.6, 0.3, 0.3))
    b.apply_translation((1.3, -0.35, 0.35))           # an arm out to one side, low and in front
    c = trimesh.creation.box((0.3, 1.2, 0.3))
    c.apply_translation((0.35, 1.1, -0.35))           # a post up at the back
    m = from_trimesh(trimesh.util.concatenate([a, b, c]), name="L")
    size, margin = 120, 0.2
    r = Renderer(m, "shaded", size=(size, size), ssaa=1, background="transparent", projection=projection,
                 margin=margin, azimuth=azimuth, elevation=20.0, up="y")
    mask = alpha_mask(r.render())
    ys, xs = np.nonzero(mask)
    w, h = xs.max() - xs.min() + 1, ys.max() - ys.min() + 1
    assert abs(max(w, h) - (1 - margin) * size) <= 2, (w, h)
    assert abs((xs.min() + xs.max() + 1) / 2 - size / 2) <= 1.5, (xs.min(), xs.max())
    assert abs((ys.min() + ys.max() + 1) / 2 - size / 2) <= 1.5, (ys.min(), ys.max())
