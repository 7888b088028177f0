"""Metrics of spec section 4 on hand-computed frames."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dronecine.camera import Intrinsics
from dronecine.config import EpisodeConfig
from dronecine.metrics import frame_metrics, motion_derivatives, pool, screen_error, summarize
from dronecine.records import Recording, ReferencePeaks, Summary
from dronecine.skeleton import Motion

from .conftest import t_pose


def _by_hand(joints, pos, yaw):
    """m_t for a level camera, written out: x_c = d . right, y_c = d . down, z_c = d . forward."""
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    forward = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    down = np.array([0.0, 0.0, -1.0])
    f = 640 / math.tan(math.radians(33))
    d = joints - pos
    u = 640 + f * (d @ right) / (d @ forward)
    v = 360 + f * (d @ down) / (d @ forward)
    return np.array([u.mean(), v.mean()])


def test_screen_error_ratio_by_hand():
    intr = Intrinsics()
    j = t_pose()[None]
    c = j[0].mean(axis=0)
    pos = np.array([[c[0] + 2.5, c[1], c[2]]])  # level with the centroid, looking along -x
    for turn in (0.0, 10.0, -25.0):
        yaw = math.pi + math.radians(turn)
        r, lost, uv = screen_error(j, pos, np.array([yaw]), np.array([0.0]), intr)
        m = _by_hand(j[0], pos[0], yaw)
        np.testing.assert_allclose(uv[0], m, rtol=1e-12)
        assert r[0] == pytest.approx(math.hypot(m[0] - 640, m[1] - 360) / 1280, rel=1e-12)
        assert not lost[0]
    # turning left moves the subject right, by about f tan(10 deg)
    r, _, uv = screen_error(j, pos, np.array([math.pi + math.radians(10)]), np.array([0.0]), intr)
    assert uv[0, 0] > intr.center[0]
    assert r[0] == pytest.approx(intr.focal_px * math.tan(math.radians(10)) / intr.width, rel=0.05)
    # facing away: behind the camera -> ratio 1 and lost
    r, lost, _ = screen_error(j, pos, np.array([0.0]), np.array([0.0]), intr)
    assert r[0] == 1.0 and lost[0]
    # 40 deg off (beyond the 33 deg half field of view): outside the image -> lost
    r, lost, _ = screen_error(j, pos, np.array([math.pi + math.radians(40)]), np.array([0.0]), intr)
    assert r[0] == 1.0 and lost[0]


def _recording(t, pos, yaw, pitch, vel, centroid):
    n = len(t)
    return Recording(clip="c", method="m", config=EpisodeConfig(), t=t, position=pos, position_est=pos, velocity=vel,
                     yaw=yaw, yaw_cmd=yaw, pitch=pitch, frame_index=np.arange(n), centroid=centroid,
                     detected=np.ones(n, bool), fused=np.ones(n, bool), subject_offset=np.zeros((n, 3)),
                     clearance_min=2.0, setpoint_clearance_min=2.5, reference_peaks=ReferencePeaks(), plans=[],
                     sim_steps=n)


def test_frame_metrics_for_a_static_t_pose_seen_face_on_and_side_on():
    t = np.arange(30) / 30.0
    j = np.repeat(t_pose()[None], 30, axis=0)  # faces +x, still
    motion = Motion(t=t, joints=j, fps=30.0)
    c = j[0].mean(axis=0)
    for az, expected_error in ((0.0, 0.0), (90.0, 90.0), (200.0, 20.0)):
        a = math.radians(az)
        p = np.tile([c[0] + 2.5 * math.cos(a), c[1] + 2.5 * math.sin(a), 2.2], (30, 1))
        yaw = np.full(30, a + math.pi)
        pitch = np.full(30, math.atan2(c[2] - 2.2, 2.5))
        rec = _recording(t, p, yaw, pitch, np.zeros((30, 3)), np.tile(c, (30, 1)))
        fm = frame_metrics(rec, motion)
        np.testing.assert_allclose(fm.viewpoint_error_deg, expected_error, atol=1.0)
        # looking at the centroid puts the mean *projected* joint near, not exactly at, the centre
        assert np.all(fm.screen_error_ratio < 0.02)
        s = summarize(rec, fm)
        assert s.min_distance_m == pytest.approx(2.5)
        assert s.jerk_sq == 0.0 and s.mean_abs_yaw_rate_deg == 0.0
        if az == 0.0:
            assert s.quality_ratio == pytest.approx(1.0, abs=1e-3)


def test_derivatives_of_a_cubic_path():
    t = np.arange(0, 2, 1 / 30)
    vel = np.stack([1.5 * t**2, np.zeros_like(t), np.zeros_like(t)], axis=1)  # x = t^3 / 2: jerk 3
    acc, jerk = motion_derivatives(t, vel)
    np.testing.assert_allclose(jerk[:, 0], 3.0, rtol=1e-9)
    np.testing.assert_allclose(acc[:, 0], 3.0 * (t[:-1] + t[1:]) / 2, rtol=1e-9)


def test_pool_weights_frames_equally():
    a = Summary(frames=100, screen_error_ratio=0.1, viewpoint_error_deg=10.0, quality_ratio=0.5,
                lost_fraction=0.0, jerk_sq=1.0, mean_abs_yaw_rate_deg=1.0, moving_fraction=0.5,
                detected_fraction=1.0, peak_speed_xy=1.0, peak_accel_xy=1.0, min_distance_m=2.0,
                setpoint_clearance_min_m=2.0, viewpoint_error_still_deg=5.0, viewpoint_error_moving_deg=15.0,
                reference_jerk_sq=1.0, clearance_min_m=1.2, safety_breaches=0, framed_fraction=1.0, fused_fraction=1.0,
                both_framed_fraction=1.0, occluded_fraction=0.0)
    b = dataclasses.replace(a, frames=300, viewpoint_error_deg=30.0, min_distance_m=1.0, viewpoint_error_still_deg=None,
                            moving_fraction=1.0, viewpoint_error_moving_deg=30.0, clearance_min_m=0.8,
                            safety_breaches=1)
    p = pool([a, b])
    assert p.clips == 2 and p.frames == 400
    assert p.viewpoint_error_deg == pytest.approx((100 * 10 + 300 * 30) / 400)
    assert p.min_distance_m == 1.0
    assert p.clearance_min_m == 0.8 and p.safety_breaches == 1  # the worst episode, and a count
    assert p.viewpoint_error_still_deg == pytest.approx(5.0)
    assert p.viewpoint_error_moving_deg == pytest.approx((50 * 15 + 300 * 30) / 350)
    assert "clips" in p.to_dict(with_clips=True) and "detection" not in p.to_dict()
