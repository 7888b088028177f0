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


def _asymmetric_pose() -> np.ndarray:
    """A pose with no mirror symmetry: left arm raised forward, right arm down at the side,
    right knee lifted forward, head tilted left (faces +x, left is +y)."""
    j = t_pose()
    idx = {name: k for k, name in enumerate(("head", "spine_shoulder", "spine_base", "shoulder_left", "shoulder_right",
                                              "elbow_left", "elbow_right", "hand_left", "hand_right", "knee_left",
                                              "knee_right", "foot_left", "foot_right"))}
    j[idx["elbow_left"]] = (0.25, 0.22, 1.55)
    j[idx["hand_left"]] = (0.50, 0.25, 1.70)
    j[idx["elbow_right"]] = (0.0, -0.24, 1.15)
    j[idx["hand_right"]] = (0.02, -0.25, 0.88)
    j[idx["knee_right"]] = (0.35, -0.10, 0.75)
    j[idx["foot_right"]] = (0.30, -0.10, 0.35)
    j[idx["head"]] = (0.0, 0.06, 1.69)
    return j


def _pinhole_spread(joints: np.ndarray, azimuth_deg: float, radius: float = 2.5, height: float = 2.2) -> float:
    """var(u) + var(v) in normalized image coordinates, from first principles: a camera on the
    circle at ``azimuth`` looking at the centroid; image x to the right, y down."""
    c = joints.mean(axis=0)
    a = np.radians(azimuth_deg)
    cam = np.array([c[0] + radius * np.cos(a), c[1] + radius * np.sin(a), height])
    forward = (c - cam) / np.linalg.norm(c - cam)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rel = joints - cam
    depth = rel @ forward
    x, y = (rel @ right) / depth, (rel @ down) / depth
    return float(x.var() + y.var())


def test_projection_area_of_an_asymmetric_pose_at_every_azimuth():
    j = _asymmetric_pose()
    q = projection_area(j, normalize=False)
    expected = np.array([_pinhole_spread(j, a) for a in ViewingCircle().azimuths_deg])
    np.testing.assert_allclose(q, expected, rtol=1e-9)
    # the pose is asymmetric, so a mirrored azimuth convention would be caught here
    assert np.abs(expected - expected[(-np.arange(360)) % 360]).max() > 0.05 * expected.max()


def test_a_subject_at_exactly_the_moving_threshold_is_moving():
    """Spec section 3: moving when ``speed >= v_th``. A T-pose gliding 0.25 m/s (exact in binary,
    sampled every 1/8 s) against a threshold of 0.25 m/s over a 0.5 s window: exactly at it, so
    moving, and the active map is ``q_v``; a hair slower is still."""
    from dronecine.viewpoint import QualityConfig

    t = np.arange(40) / 8.0
    cfg = QualityConfig(window_s=0.5, speed_threshold=0.25)
    for speed, moving in ((0.25, True), (0.2499, False)):
        j = np.repeat(t_pose()[None], len(t), axis=0)
        j[:, :, 1] += (speed * t)[:, None]
        qm = quality_maps(t, t, j, cfg=cfg)
        late = slice(8, None)  # past the first window
        if moving:
            assert np.all(qm.speed[late] == 0.25)
        assert np.all(qm.moving[late] == moving), speed
        np.testing.assert_array_equal(qm.active[late], (qm.q_v if moving else qm.q_p)[late])
