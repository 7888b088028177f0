"""Descriptors and the optimal set against hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest

from dronecine.camera import Intrinsics, project
from dronecine.viewpoint import (
    ViewingCircle,
    delta180,
    projection_area,
    quality_maps,
    read_map,
    velocity_perpendicular,
    viewpoint_error,
)

from .conftest import t_pose


def test_delta180_folds_and_bounds():
    assert delta180(10, 190) == 0
    assert delta180(0, 90) == 90
    assert delta180(0, 100) == 80
    assert delta180(-30, 30) == 60
    a = np.random.default_rng(0).uniform(-720, 720, 1000)
    b = np.random.default_rng(1).uniform(-720, 720, 1000)
    d = delta180(a, b)
    assert d.min() >= 0 and d.max() <= 90


def test_t_pose_face_on_beats_side_on():
    j = t_pose(facing_deg=0.0)  # faces +x: face-on cameras sit at azimuth 0 and 180
    q = projection_area(j, normalize=False)
    assert q[0] > 1.5 * q[90]  # the arms spread across the image face-on, collapse side-on
    assert q[180] > 1.5 * q[270]
    qn = projection_area(j)
    assert qn.max() == 1.0 and qn.min() == 0.0
    assert np.argmax(qn) in (0, 180) or abs(np.argmax(qn) % 180) <= 2
    assert abs(int(np.argmin(qn)) % 180 - 90) <= 2


def test_projection_area_by_hand_at_face_on():
    # camera at azimuth 0: at (2.5, 0, 2.2) looking at the centroid; compare with the pinhole model
    j = t_pose()
    c = j.mean(axis=0)
    pos = np.array([c[0] + 2.5, c[1], 2.2])
    d = c - pos
    yaw = np.arctan2(d[1], d[0])
    pitch = np.arctan2(d[2], np.hypot(d[0], d[1]))
    intr = Intrinsics()
    uv = (project(j, pos, yaw, pitch, intr) - np.array(intr.center)) / intr.focal_px
    expected = uv[:, 0].var() + uv[:, 1].var()
    assert projection_area(j, normalize=False)[0] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("phi", [0.0, 30.0, 135.0, -100.0])
def test_velocity_perpendicular_peaks_at_phi_plus_minus_90(phi):
    d = np.array([np.cos(np.radians(phi)), np.sin(np.radians(phi))])
    q = velocity_perpendicular(d)
    az = ViewingCircle().azimuths_deg
    peaks = az[q >= q.max() - 1e-12]
    expected = {round((phi + 90) % 360), round((phi - 90) % 360)}
    assert {round(p) for p in peaks} == expected
    assert q.max() == pytest.approx(1.0)
    assert q[int(round(phi % 360)) % 360] == pytest.approx(0.0)  # along the motion: worst
    # triangular: halfway between peak and trough is 0.5
    assert q[int(round((phi + 45) % 360)) % 360] == pytest.approx(0.5)


def test_quality_maps_decision_rule_and_optimal_set():
    fps = 30.0
    t = np.arange(60) / fps
    j = np.repeat(t_pose()[None], 60, axis=0)
    j[30:, :, 1] += (t[30:] - t[30])[:, None] * 1.0  # walks along +y from t = 1 s at 1 m/s
    qm = quality_maps(t, t, j)
    assert not qm.moving[:30].any()
    assert qm.moving[35:].all()
    assert qm.speed[-1] == pytest.approx(1.0, rel=1e-6)
    opt = qm.optimal_mask()
    # still: face-on (0 / 180); moving along +y: side-on views are at 0 and 180 too
    assert set(np.flatnonzero(opt[-1])) == {0, 180}
    # window clamped at the clip start: the first frame has no displacement
    assert qm.speed[0] == 0.0


def test_viewpoint_error_and_map_reading():
    az = np.arange(360.0)
    opt = np.zeros((3, 360), bool)
    opt[0, 90] = True
    opt[1, [10, 200]] = True
    opt[2, 0] = True
    theta = np.array([100.0, 30.0, 179.0])
    np.testing.assert_allclose(viewpoint_error(theta, opt, az), [10.0, 10.0, 1.0])
    active = np.tile(np.linspace(0, 1, 360, endpoint=False), (3, 1))
    np.testing.assert_allclose(read_map(active, np.array([0.0, 180.0, 359.5]), az),
                               [0.0, 0.5, (359 / 360 + 0.0) / 2])
