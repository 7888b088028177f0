"""Relative sensing, the safety guard and the v2 navigation estimate, against hand-built geometry,
and every stress-test violation found while building them, replayed by its seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dronecine.camera.pinhole import camera_axes, look_at_angles
from dronecine.config import AirframeLimits, EstimateErrorConfig, Intrinsics, RelativeSensingConfig, SafetyConfig
from dronecine.geometry import wrap_pi
from dronecine.guidance import ReferenceShaper
from dronecine.jerk_limited import stopping_speed
from dronecine.records import CameraMeasurement, VehicleState
from dronecine.relative import RelativeSubjectEstimator
from dronecine.safety import SafetyGuard, nearest_joint_distance
from dronecine.vehicles.disturbances import PositionEstimateError

from .conftest import t_pose

DT = 1.0 / 120.0


def test_stopping_speed_is_the_root_of_the_jerk_limited_stopping_distance():
    a, j = 2.4, 12.0
    for d in (0.05, 0.5, 2.0, 10.0):
        v = stopping_speed(d, a, j)
        assert v * v / (2 * a) + v * a / j == pytest.approx(d, rel=1e-12)
    assert stopping_speed(0.0, a, j) == 0.0 and stopping_speed(-1.0, a, j) == 0.0


def _measurement(drone_true, subject_c, yaw, pitch, t=0.0, intr=Intrinsics(), noise=None):
    """The camera's bearing and range to the centroid, built from the true geometry."""
    r = camera_axes(yaw, pitch) @ (subject_c - drone_true)
    bearing = r / np.linalg.norm(r)
    rng = float(np.linalg.norm(r))
    if noise is not None:
        bearing = bearing + noise.normal(0, math.radians(0.5), 3)
        bearing /= np.linalg.norm(bearing)
        rng *= 1 + 0.05 * noise.normal()
    return CameraMeasurement(t, np.array(intr.center), intr, 1 / 30, pitch, bearing, rng)


def test_fusion_finds_the_navigation_error_from_the_camera():
    joints = t_pose()
    c = joints.mean(axis=0)
    truth = np.array([2.5, 0.3, 2.2])
    bias = np.array([0.6, -0.8, 0.2])  # the navigation estimate is off by this
    own = VehicleState(0.0, truth + bias, np.zeros(3), 0.0)
    yaw, pitch = (float(a) for a in look_at_angles(truth, c))
    own.yaw = yaw
    est = RelativeSubjectEstimator(RelativeSensingConfig())
    rng = np.random.default_rng(0)
    assert est.update(_measurement(truth, c, yaw, pitch, noise=rng), own, c, gate=False) is not False
    for k in range(1, 90):  # 3 s at 30 Hz
        for _ in range(4):
            est.predict(k / 30, DT)
        est.update(_measurement(truth, c, yaw, pitch, k / 30, noise=rng), own, c)
    # the subject moved into the drone's frame by the bias: relative position right to a few cm
    np.testing.assert_allclose(est.offset, bias, atol=0.06)
    assert est.fused
    # with the subject out of view the offset decays back to the navigation estimate alone
    for k in range(120 * 30):
        est.predict(3 + k * DT, DT)
    assert np.linalg.norm(est.offset) < 0.1 * np.linalg.norm(bias) and not est.fused


def test_a_drift_beyond_the_filters_prior_is_reacquired():
    """Stress seed 1813554835: a 3.3 m navigation error, every measurement gated out, the drone
    flew blind to 0.21 m of the dancer. Consistent outliers now restart the filter."""
    joints = t_pose()
    c = joints.mean(axis=0)
    truth = np.array([2.5, 0.0, 2.2])
    bias = np.array([0.0, 3.3, 0.0])
    own = VehicleState(0.0, truth + bias, np.zeros(3), math.pi)
    yaw, pitch = (float(a) for a in look_at_angles(truth, c))
    est = RelativeSubjectEstimator(RelativeSensingConfig())
    for k in range(30):
        est.predict(k / 30, 4 * DT)
        est.update(_measurement(truth, c, yaw, pitch, k / 30), own, c)
    np.testing.assert_allclose(est.offset, bias, atol=0.05)
    assert est.restarts == 1


def test_the_guard_routes_around_the_subject():
    guard = SafetyGuard(AirframeLimits(), SafetyConfig())
    joints = t_pose()
    guard.update(joints, np.zeros(2), np.array([2.5, 0.0]), np.array([2.5, 0.0]))
    shaper = ReferenceShaper(AirframeLimits(), np.array([2.5, 0.0, 2.2]), 0.0)
    goal = np.array([-3.5, 0.05, 2.2])  # straight through the subject to the far side
    goal = guard.keep_out(goal)  # onto the routing circle, as the director does
    path = []
    for _ in range(int(8 / DT)):
        sp = shaper.step(goal, np.zeros(3), 0.0, DT, guard=guard)
        guard.update(joints, np.zeros(2), sp.position[:2], sp.position[:2])
        path.append(sp.position.copy())
    path = np.array(path)
    d = np.array([nearest_joint_distance(p[:2], joints) for p in path])
    assert d.min() >= SafetyConfig().safe_distance  # around, never through
    assert np.linalg.norm(path[-1, :2] - goal[:2]) < 0.05  # and it gets there


def test_an_orbit_inside_the_disc_is_flown_on_the_routing_circle():
    """A planner's orbit at 2.5 m around a still subject whose disc is larger: the goal is kept
    out onto the routing circle and the reference follows that circle round (not straight
    tangents flying off it), close behind the goal, never inside the disc."""
    env, safety = AirframeLimits(), SafetyConfig()
    guard = SafetyGuard(env, safety)
    joints = t_pose()
    c = joints[:, :2].mean(axis=0)
    shaper = ReferenceShaper(env, np.array([2.5, 0.0, 2.2]), math.pi)
    omega = math.radians(30.0)  # rad/s, 1.6 m/s round the routing circle
    dist, lag = [], []
    for i in range(int(12 / DT)):
        t = i * DT
        guard.update(joints, np.zeros(2), shaper.p[:2], shaper.p[:2], t)
        a = omega * t
        goal = np.array([2.5 * math.cos(a), 2.5 * math.sin(a), 2.2])
        goal_v = np.array([-2.5 * omega * math.sin(a), 2.5 * omega * math.cos(a), 0.0])
        goal = guard.keep_out(goal)
        sp = shaper.step(goal, goal_v, math.pi, DT, guard=guard)
        rel = sp.position[:2] - c
        if t > 1.0:  # out of the disc it started in (the start pose at 2.5 m), never back in
            assert np.hypot(*rel) >= guard.radius
        if t > 4.0:  # settled
            dist.append(np.hypot(*rel) / guard.routing_radius)
            lag.append(math.degrees(wrap_pi(a - math.atan2(rel[1], rel[0]))))
    assert 0.97 < min(dist) and max(dist) < 1.05  # on the routing circle
    assert max(np.abs(lag)) < 10.0  # degrees behind the goal


def test_the_guard_backs_away_from_a_subject_walking_into_the_drone():
    env, safety = AirframeLimits(), SafetyConfig()
    guard = SafetyGuard(env, safety)
    shaper = ReferenceShaper(env, np.array([2.5, 0.0, 2.2]), math.pi)
    base = t_pose()
    prev_v = np.zeros(2)
    for i in range(int(2 / DT)):  # until the subject reaches the hover point
        t = i * DT
        joints = base + np.array([1.2 * t, 0.0, 0.0])  # walks at the hovering drone at 1.2 m/s
        guard.update(joints, np.array([1.2, 0.0]), shaper.p[:2], shaper.p[:2], t)
        goal = guard.keep_out(np.array([2.5, 0.0, 2.2]))  # the hover point, kept out as the director does
        sp = shaper.step(goal, np.zeros(3), math.pi, DT, guard=guard)
        assert nearest_joint_distance(sp.position[:2], joints) >= safety.safe_distance
        assert math.hypot(*(sp.velocity[:2] - prev_v)) / DT <= env.max_accel_xy + 1e-6
        prev_v = sp.velocity[:2].copy()
    # retreating in front of the subject, at least at its speed (still opening the gap to the
    # routing circle's standoff, 1.3 x the disc)
    assert 1.1 <= sp.velocity[0] <= env.max_speed_xy
    assert abs(sp.position[1]) < 0.1


@pytest.mark.parametrize("weight", [1.0, 0.5, 0.0])
def test_the_disc_grows_with_the_approach_speed_the_offset_weight_keeps(weight):
    """A still skeleton seen through a fused offset that moves at 0.5 m/s towards the drone: the
    disc is 1.5 m + reach + margin + approach x reaction_s, the approach speed counting
    ``approach_offset_weight`` of the offset's rate (hand-computed)."""
    safety = SafetyConfig(approach_offset_weight=weight)
    guard = SafetyGuard(AirframeLimits(), safety)
    joints = t_pose()
    c = joints[:, :2].mean(axis=0)
    reach = float(np.max(np.hypot(*(joints[:, :2] - c).T)))
    drone = c + np.array([3.0, 0.0])
    still = safety.safe_distance + reach + safety.margin  # the disc of a subject that does not approach
    guard.update(joints, np.array([0.5, 0.0]), drone, drone, 0.0, skeleton_velocity=np.zeros(2))
    assert guard.radius == pytest.approx(still + weight * 0.5 * safety.reaction_s)
    guard.update(joints, np.array([0.5, 0.0]), drone, drone, 0.1)  # no skeleton velocity: the navigation frame's
    assert guard.radius == pytest.approx(still + 0.5 * safety.reaction_s)
    guard.update(joints, np.array([0.5, 0.0]), drone, drone, 0.2, skeleton_velocity=np.array([0.3, 0.0]))
    approach = 0.3 + weight * (0.5 - 0.3)  # a skeleton that walks at the drone counts whatever the weight
    assert guard.radius == pytest.approx(still + approach * safety.reaction_s)


def test_the_orbit_probe_is_flown_as_planned(embedded_motion):
    """Closed loop (quadrotor, no wind or estimate error, relative sensing on): a subject standing
    still and a trajectory swinging +-15 deg at 0.25 Hz round it (issue 20's probe). Tracked with
    feed-forward, on a standoff that does not breathe with the estimate's noise, it is flown within
    +-16.5 deg and at most 0.15 s late, on the routing circle (the planned 2.5 m circle is inside
    the disc); with the guard's approach term counting the fused offset's noise (weight 1) too."""
    from dataclasses import replace

    from dronecine.config import EpisodeConfig
    from dronecine.tracking import probe

    for weight in (0.0, 1.0):
        cfg = EpisodeConfig()
        cfg = replace(cfg, safety=replace(cfg.safety, approach_offset_weight=weight))
        r = probe(embedded_motion, 15.0, 0.25, cfg)
        assert 15.0 * 0.95 <= r["swing_deg"] <= 16.5 and r["late_s"] <= 0.15, (weight, r)
        assert cfg.circle.radius < r["distance_m"] < 3.5


def test_the_standoff_goes_out_at_once_and_comes_back_slowly():
    """A trajectory's radius is its own or the routing circle's: an arm swung out towards the
    drone grows the disc and pushes the trajectory out that step; once the disc is back (its reach
    memory is 1 s), the standoff comes back at STANDOFF_RELEASE, so noise cannot make it breathe."""
    from dronecine.safety import REACH_MEMORY_S, STANDOFF_RELEASE

    safety = SafetyConfig()
    guard = SafetyGuard(AirframeLimits(), safety)
    body = t_pose()
    c = body[:, :2].mean(axis=0)
    drone = c + np.array([3.5, 0.0])
    guard.update(body, np.zeros(2), drone, drone, 0.0, np.zeros(2))
    base = guard.standoff(2.5)
    assert base == pytest.approx(max(2.5, guard.routing_radius))
    assert guard.standoff(10.0, hold=False) == 10.0  # a planned radius outside it is flown as planned
    arm = body.copy()
    arm[np.argmax(arm[:, 0])] += np.array([1.2, 0.0, 0.0])  # a hand 1.2 m further towards the drone
    guard.update(arm, np.zeros(2), drone, drone, 0.1, np.zeros(2))
    out = guard.standoff(2.5)
    assert out == pytest.approx(guard.routing_radius) and out > base + 0.3
    t_back = 0.1 + REACH_MEMORY_S + 0.05  # the disc has forgotten the arm
    guard.update(body, np.zeros(2), drone, drone, t_back, np.zeros(2))
    assert guard.routing_radius == pytest.approx(base)
    assert guard.standoff(2.5) == pytest.approx(out - STANDOFF_RELEASE * (t_back - 0.1))
    guard.update(body, np.zeros(2), drone, drone, 30.0, np.zeros(2))
    assert guard.standoff(2.5) == pytest.approx(base)


def test_v2_estimate_is_smooth_and_its_velocity_is_its_derivative():
    e = PositionEstimateError(EstimateErrorConfig(), 600.0, DT, np.random.default_rng(4))
    pos, vel = e._pos, e._vel
    fd = np.diff(pos, axis=0) / DT
    np.testing.assert_allclose(fd, (vel[1:] + vel[:-1]) / 2, atol=0.02)
    # band-limited: no white steps (v1 jumped by the fast error's sigma every 0.1 s)
    assert np.abs(np.diff(pos, axis=0)).max() < 0.02
    v1 = PositionEstimateError(EstimateErrorConfig(fused=False), 600.0, DT, np.random.default_rng(4))
    assert np.abs(np.diff(v1._pos, axis=0)).max() > 0.1
    assert not v1._vel.any()


# every violation `dronecine stress` found while the guard was built, with what it was
FOUND_BY_STRESS = {
    3089648003: "fixed camera, dancer stepping in: the guard saw the subject's velocity through the 1 Hz filter",
    3098419812: "t = 0 with a 1.4 m navigation error and the first detection dropped",
    1813554835: "3.3 m drift, every measurement gated out, true clearance 0.21 m",
    2942714861: "skeleton 0.3 s late: setpoint 1.48 m from a joint by the estimate",
    4253401181: "27 % dropouts, 0.28 s delay, 5.9 m/s wind",
    2353627921: "px4-follow lost the subject for 6.9 s",
    1818466909: "px4-follow circling the routing circle at top speed: the speed clip broke the jerk limit (17 m/s^3)",
    1227189853: "the same at 50 m/s^3, 4 m/s wind",
}


@pytest.mark.parametrize("seed", list(FOUND_BY_STRESS), ids=[str(s) for s in FOUND_BY_STRESS])
def test_stress_episodes_that_once_failed(seed, embedded_motion):
    from dronecine.stress import stress

    result = stress([embedded_motion], episodes=1, replay=seed)
    case = result["cases"][0]
    assert case["violations"] == [], (FOUND_BY_STRESS[seed], case)


def test_stress_checks_its_invariants(embedded_motion):
    """The checker itself: the 3.3 m drift episode flown without relative sensing and without the
    guard must be caught."""
    from dataclasses import replace

    import dronecine.stress as st
    from dronecine.config import SafetyConfig

    orig = st.case_config
    try:
        st.case_config = lambda case, vehicle, safety: replace(
            orig(case, vehicle, safety), relative=RelativeSensingConfig(enabled=False),
            safety=SafetyConfig(safe_distance=0.0, margin=0.0, breach_clearance=1.0))
        out = st.stress([embedded_motion], episodes=1, replay=1813554835)  # the 3.3 m drift
    finally:
        st.case_config = orig
    assert "clearance" in out["cases"][0]["violations"]


def test_a_goal_on_the_routing_circle_is_not_inside_it():
    """The guard puts goals exactly on its routing circle; rounding must not flip the route
    between "straight there" and "round the tangent point" (it did, every other step, and the
    loop chattered)."""
    guard = SafetyGuard(AirframeLimits(), SafetyConfig())
    guard.update(t_pose(), np.zeros(2), np.array([4.0, 0.0]), np.array([4.0, 0.0]))
    r = guard.routing_radius
    drone = np.array([r + 0.4, 0.0])  # outside, seeing the goal below its tangent
    for a in np.radians([3.0, 8.0, 12.0]):
        for wobble in (-1e-12, 0.0, 1e-12):
            goal = guard.keep_out(np.array([2.0 * math.cos(a), 2.0 * math.sin(a) + wobble, 2.2]))
            head_for, dist = guard.route(drone, goal[:2])
            assert np.allclose(head_for, goal[:2]) and dist == pytest.approx(np.hypot(*(goal[:2] - drone)))


@pytest.mark.parametrize("lag", [0.0, 0.3, 0.5, 2.0])
def test_the_disc_is_the_safe_distance_the_reach_the_tracking_error_and_the_margin(lag):
    """Hand-computed: a still T-pose at the origin reaches 0.75 m (its hands); the vehicle is
    ``lag`` metres nearer the subject than its reference, on the +x axis. The disc's radius is
    ``safe_distance + reach + min(lag, 1 m) + margin`` (a reference behind the vehicle adds nothing)."""
    cfg = SafetyConfig(safe_distance=1.5, margin=0.5)
    guard = SafetyGuard(AirframeLimits(), cfg)
    joints = t_pose()
    guard.update(joints, np.zeros(2), np.array([4.0 - lag, 0.0]), np.array([4.0, 0.0]))
    assert guard.radius == pytest.approx(1.5 + 0.75 + min(lag, 1.0) + 0.5, abs=1e-9)
    guard.update(joints, np.zeros(2), np.array([4.0, 0.0]), np.array([4.0 - lag, 0.0]))  # the reference nearer
    assert guard.radius == pytest.approx(1.5 + 0.75 + 0.5, abs=1e-9)
