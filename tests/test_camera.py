"""Pinhole camera conventions, checked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dronecine.camera import Intrinsics, camera_axes, look_at_angles, project


def test_defaults_match_the_spec():
    intr = Intrinsics()
    assert (intr.width, intr.height, intr.hfov_deg) == (1280, 720, 66.0)
    assert intr.focal_px == pytest.approx(640 / math.tan(math.radians(33)))


def test_point_ahead_is_at_the_centre_and_edges_at_half_fov():
    intr = Intrinsics()
    cam = np.array([0.0, 0.0, 2.0])
    uv = project(np.array([[5.0, 0.0, 2.0]]), cam, 0.0, 0.0, intr)[0]
    np.testing.assert_allclose(uv, intr.center)
    # 33 deg to the left (+y when looking along +x) lands on the left edge u = 0
    p = np.array([[5.0, 5.0 * math.tan(math.radians(33)), 2.0]])
    assert project(p, cam, 0.0, 0.0, intr)[0, 0] == pytest.approx(0.0, abs=1e-9)
    # above the optical axis is up in the image (smaller v)
    assert project(np.array([[5.0, 0.0, 3.0]]), cam, 0.0, 0.0, intr)[0, 1] < intr.center[1]
    # behind the camera: NaN
    assert np.isnan(project(np.array([[-5.0, 0.0, 2.0]]), cam, 0.0, 0.0, intr)).all()


def test_axes_are_a_rotation_and_look_at_centres_the_target():
    rng = np.random.default_rng(3)
    for _ in range(20):
        yaw, pitch = rng.uniform(-math.pi, math.pi), rng.uniform(-1.2, 1.2)
        r = camera_axes(yaw, pitch)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
        pos, target = rng.normal(size=3), rng.normal(size=3) * 3
        y, p = look_at_angles(pos, target)
        np.testing.assert_allclose(project(target[None], pos, y, p, Intrinsics())[0], Intrinsics().center,
                                   atol=1e-6)


def test_a_pixel_is_in_the_image_on_its_edges_and_not_beyond_or_behind():
    """camera.pinhole.in_image, the one home of the rule (framing, the screen error, drones in
    view, the monitors): a 640 x 360 image holds (0, 0) and (640, 360), not (-0.001, 10) or
    (10, 360.001), and nothing behind the camera (NaN)."""
    from dronecine.camera.pinhole import in_image
    from dronecine.config import Intrinsics

    intr = Intrinsics(width=640, height=360)
    uv = np.array([[0.0, 0.0], [640.0, 360.0], [320.0, 180.0], [-0.001, 10.0], [10.0, 360.001], [np.nan, 5.0]])
    assert in_image(uv, intr).tolist() == [True, True, True, False, False, False]
    assert in_image(uv.reshape(2, 3, 2), intr).shape == (2, 3)
