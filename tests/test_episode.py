"""End-to-end episodes: invariants of the closed loop, determinism, all methods and vehicles."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dronecine.config import AirframeLimits, EpisodeConfig, SafetyConfig
from dronecine.episode import run_episode
from dronecine.errors import InputError
from dronecine.guidance import ReferenceShaper, keep_out
from dronecine.metrics import frame_metrics, summarize
from dronecine.planners import PLANNERS
from dronecine.skeleton import Motion, centroid, facing
from dronecine.start_pose import start_pose

from .conftest import walking_motion

SPEED_MARGIN = 0.8  # m/s: gusts (0.4 m/s sigma), the drift rate of the estimate (~0.3 m/s) and its 10 Hz steps


@pytest.fixture(scope="module")
def clip(embedded_motion):
    """The first 4 s of the embedded CMU 05_02 clip (no ../shared needed)."""
    m = embedded_motion
    n = int(4.0 * m.fps)
    return Motion(t=m.t[:n], joints=m.joints[:n], fps=m.fps, name="05_02", source=m.source)


@pytest.mark.parametrize("method", PLANNERS.names)
def test_every_method_flies_the_point_mass(clip, method):
    rec = run_episode(clip, EpisodeConfig(method=method, vehicle="point-mass"))
    fm = frame_metrics(rec, clip)
    s = summarize(rec, fm)
    assert len(rec.t) == 120  # 30 Hz over the 4 s (the last frame at 3.967 s)
    assert s.lost_fraction < 0.05
    assert 0 <= s.viewpoint_error_deg <= 90
    assert s.setpoint_clearance_min_m >= SafetyConfig().safe_distance - 1e-9
    assert s.clearance_min_m >= SafetyConfig().breach_clearance and s.safety_breaches == 0


def test_quadrotor_episode_respects_the_envelope_and_is_reproducible(clip):
    cfg = EpisodeConfig(method="paper", vehicle="quadrotor", seed=3)
    a = run_episode(clip, cfg)
    b = run_episode(clip, cfg)
    np.testing.assert_array_equal(a.position, b.position)
    env, gimbal = cfg.airframe, cfg.gimbal
    peaks = a.reference_peaks
    assert peaks.speed_xy <= env.max_speed_xy + 1e-9
    assert peaks.accel_xy <= env.max_accel_xy + 1e-9
    assert peaks.speed_z <= env.max_speed_z + 1e-9
    assert peaks.yaw_rate_deg <= env.max_yaw_rate_deg + 1e-9
    assert a.setpoint_clearance_min >= cfg.safety.safe_distance - 1e-9
    assert a.clearance_min >= cfg.safety.breach_clearance and a.finite
    assert np.all(np.degrees(a.pitch) >= gimbal.pitch_min_deg - 1e-9)
    assert np.all(np.degrees(a.pitch) <= gimbal.pitch_max_deg + 1e-9)
    assert np.all(np.isfinite(a.position)) and np.all(np.isfinite(a.velocity))
    # the true vehicle tracks its reference: it may overshoot the commanded peak speed only by
    # what the gusts (0.4 m/s sigma) and the estimate's drift rate add
    true_peak = np.hypot(a.velocity[:, 0], a.velocity[:, 1]).max()
    assert true_peak <= peaks.speed_xy + SPEED_MARGIN
    s = summarize(a, frame_metrics(a, clip))
    assert s.lost_fraction == 0.0 and s.screen_error_ratio < 0.2


def test_start_state_is_in_front_on_the_circle(clip):
    pos, yaw, pitch = start_pose(clip, EpisodeConfig().circle)
    c = centroid(clip.joints[0])
    f = facing(clip.joints[0])
    assert math.hypot(*(pos[:2] - c[:2])) == pytest.approx(2.5)
    assert pos[2] == 2.2
    assert np.dot((pos[:2] - c[:2]) / 2.5, f) == pytest.approx(1.0)
    assert math.cos(yaw - math.atan2(c[1] - pos[1], c[0] - pos[0])) == pytest.approx(1.0)


def test_a_subject_walking_into_the_drone_never_brings_a_command_inside_the_safe_distance():
    # walks straight at the drone, which starts in front of it
    m = walking_motion(duration=6.0, speed=1.4)
    for method in ("paper", "follow-me", "fixed"):
        rec = run_episode(m, EpisodeConfig(method=method, vehicle="point-mass"))
        assert rec.setpoint_clearance_min >= 1.5 - 1e-9  # by the relative estimate, nearest joint
        assert rec.clearance_min >= 1.0  # by truth


def test_paper_goes_side_on_to_a_walking_subject_without_disturbances():
    from dronecine.config import DisturbanceConfig, EstimateErrorConfig, WindConfig

    calm = DisturbanceConfig(WindConfig(enabled=False), EstimateErrorConfig(enabled=False))
    m = walking_motion(duration=8.0, speed=0.8, heading_deg=0.0)
    errs = {}
    for method in ("paper", "follow-me"):
        rec = run_episode(m, EpisodeConfig(method=method, vehicle="point-mass", disturbances=calm))
        fm = frame_metrics(rec, m)
        errs[method] = fm.viewpoint_error_deg[-60:].mean()  # the last 2 s
    assert errs["paper"] < 10.0  # side-on: perpendicular to the walk
    assert errs["follow-me"] > 80.0  # stays in front: along the walk


def test_too_short_a_clip_is_refused():
    m = walking_motion(duration=0.5)
    with pytest.raises(InputError, match="at least 1 s"):
        run_episode(m, EpisodeConfig())


@settings(max_examples=40, deadline=None)
@given(goals=st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(0.5, 6)), min_size=1, max_size=6),
       yaw_goal=st.floats(-10, 10))
def test_reference_never_exceeds_the_envelope(goals, yaw_goal):
    env = AirframeLimits()
    shaper = ReferenceShaper(env, np.array([0.0, 0.0, 2.2]), 0.0)
    dt = 0.01
    prev_v = np.zeros(3)
    for g in goals:
        for _ in range(150):
            sp = shaper.step(np.array(g), np.zeros(3), yaw_goal, dt)
            assert math.hypot(sp.velocity[0], sp.velocity[1]) <= env.max_speed_xy + 1e-9
            assert abs(sp.velocity[2]) <= env.max_speed_z + 1e-9
            a = (sp.velocity - prev_v) / dt
            assert math.hypot(a[0], a[1]) <= env.max_accel_xy + 1e-6
            assert abs(math.degrees(sp.yaw_rate)) <= env.max_yaw_rate_deg + 1e-9
            prev_v = sp.velocity.copy()


def test_keep_out():
    p = keep_out(np.array([0.5, 0.0, 2.0]), np.zeros(2), 1.5)
    np.testing.assert_allclose(p, [1.5, 0.0, 2.0])
    p = keep_out(np.array([3.0, 0.0, 2.0]), np.zeros(2), 1.5)
    np.testing.assert_allclose(p, [3.0, 0.0, 2.0])


def test_config_serialises(clip):
    d = EpisodeConfig().to_dict()
    assert d["airframe"]["max_speed_xy"] == 4.0
    assert d["gimbal"]["pitch_min_deg"] == -90.0 and d["safety"]["safe_distance"] == 1.5
    assert d["disturbances"]["estimate"]["sigma_horizontal"] == 0.7
    assert dataclasses.is_dataclass(EpisodeConfig())


def test_kinect_profile_subject_sensor(clip):
    """30 Hz samples, 0.1 s late, 1.5 cm joint noise, 5 % of the frames dropped (held)."""
    from dronecine.config import SUBJECT_PROFILES
    from dronecine.subject_sensor import SubjectSensor

    cfg = SUBJECT_PROFILES["kinect"]
    sensor = SubjectSensor(clip, cfg, np.random.default_rng(0))
    assert sensor.samples is not None and sensor.rate == 30.0
    k = 60  # the sample at t = 2 s shows the frame of t = 1.9 s, plus noise
    t = k / 30.0
    late = clip.joints[clip.frame_at(t - cfg.delay_s)]
    held = np.all(sensor.samples[1:] == sensor.samples[:-1], axis=(1, 2))
    assert 0.02 < held.mean() < 0.09  # about 5 % dropped
    if not held[k - 1]:
        assert np.abs(sensor.joints(t, 0) - late).max() < 5 * cfg.joint_noise_m
    from dronecine.skeleton import frame_index_at

    shown = frame_index_at(clip.t, np.maximum(np.arange(1, len(held) + 1)[~held] / 30.0 - cfg.delay_s, 0.0))
    noise = sensor.samples[1:][~held] - clip.joints[shown]
    assert noise.std() == pytest.approx(cfg.joint_noise_m, rel=0.1)
    rec = run_episode(clip, EpisodeConfig(vehicle="point-mass", subject_sensor=cfg))
    s = summarize(rec, frame_metrics(rec, clip))
    assert s.safety_breaches == 0 and s.lost_fraction == 0.0 and rec.finite


def test_the_subject_sensor_says_how_old_its_pose_is(clip):
    """A 30 Hz sample taken at k/30 s shows the pose of k/30 - 0.1 s: at t it is
    t - k/30 + 0.1 s old, older by a sample for every dropped frame it stands in for; the true
    skeleton is never old."""
    from dronecine.config import SUBJECT_PROFILES
    from dronecine.subject_sensor import SubjectSensor

    cfg = SUBJECT_PROFILES["kinect"]
    sensor = SubjectSensor(clip, cfg, np.random.default_rng(0))
    assert sensor.samples is not None
    held = np.r_[False, np.all(sensor.samples[1:] == sensor.samples[:-1], axis=(1, 2))]
    for t in (1.0 + 1 / 60, 2.51, 3.5):
        k = int(np.floor(t * 30 + 1e-9))
        j = k
        while held[j]:
            j -= 1  # the sample shown was taken at j / 30
        assert sensor.age(t) == pytest.approx(t - j / 30 + cfg.delay_s, abs=1e-9)
    truth = SubjectSensor(clip, SUBJECT_PROFILES["truth"], np.random.default_rng(0))
    assert truth.age(2.0) == 0.0
    rec = run_episode(clip, EpisodeConfig(vehicle="point-mass", subject_sensor=cfg))
    assert rec.finite
