"""The tube frame of the sample's knot at the precision its construction gives, each test
once a surviving mutant of nprcli/sample.py (docs/testing.md, "Surviving mutants"): the
rings square on to the curve itself (not to a difference of ring centres), and the frame
the same as a ten times finer tube's, closing twist included.  No GL."""

from __future__ import annotations

import numpy as np

from nprcli.sample import torus_knot

TUBE = 0.28


def _rings(samples, sides=8):
    """(samples, sides, 3) ring points, without the duplicated seams."""
    verts, _, _ = torus_knot(samples=samples, sides=sides, tube=TUBE)
    return verts.reshape(samples + 1, sides + 1, 3)[:-1, :-1]


def _knot_tangent(samples, p=2, q=3):
    """The unit tangent of the (p, q) torus knot's centre curve, from its derivative."""
    t = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    r, dr = 2.0 + np.cos(q * t), -q * np.sin(q * t)
    d = np.stack([dr * np.cos(p * t) - r * p * np.sin(p * t), -q * np.cos(q * t),
                  dr * np.sin(p * t) + r * p * np.cos(p * t)], axis=-1)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_rings_are_circles_of_the_tube_radius_square_on_to_the_curve():
    """Every ring point is the tube's radius from the ring's centre, in the plane normal to
    the curve's own tangent (a frame kept square by both reflections, to 1e-6)."""
    rings = _rings(480)
    offsets = rings - rings.mean(axis=1, keepdims=True)
    assert np.abs(np.linalg.norm(offsets, axis=2) - TUBE).max() < 1e-9
    assert np.abs(np.einsum("sjk,sk->sj", offsets, _knot_tangent(480))).max() < 1e-6 * TUBE


def test_the_frame_is_the_finer_tubes_frame():
    """Sampled ten times finer, the tube's rings at the same points of the curve turn the
    same way to within 0.01 degrees: the frame is the curve's rotation-minimising one with
    its closing twist spread evenly, not an artefact of the step (a frame built from the
    wrong chord, or a closing twist measured a step off, is out by 0.02 to 0.03 degrees)."""
    def sides_0(samples):
        rings = _rings(samples)
        return (rings[:, 0] - rings.mean(axis=1)) / TUBE

    coarse, fine = sides_0(480), sides_0(4800)[::10]
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", coarse, fine), -1.0, 1.0)))
    assert angle.max() < 0.01, angle.max()
