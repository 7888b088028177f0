"""The paper's planner (Eq. 1, Eq. 2, the circle, the safe distance) and the baselines."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dronecine.compose import make_planner
from dronecine.config import AirframeLimits, SafetyConfig, ViewingCircle
from dronecine.geometry import wrap180
from dronecine.planners.base import Observation
from dronecine.planners.paper import PaperPlanner, PaperPlannerConfig, action_region, local_optimum, smooth_azimuth
from dronecine.planners.px4_follow import AlphaBetaGammaFilter, abg_gains, update_course
from dronecine.records import VehicleState

from .conftest import t_pose


def test_action_region_of_eq1():
    # default s = v_max T / 2 = 4 * 0.5 / 2 = 1 m on a 2.5 m circle: +-22.9 deg
    lo, hi = action_region(10.0, 0.0, 1.0, 1.0, 2.5)
    assert hi - 10.0 == pytest.approx(math.degrees(0.4))
    assert 10.0 - lo == pytest.approx(math.degrees(0.4))
    lo, hi = action_region(0.0, +1.0, 0.5, 1.0, 2.5)  # orbiting counter-clockwise: s_acc ahead
    assert hi == pytest.approx(math.degrees(0.4)) and lo == pytest.approx(-math.degrees(0.2))
    lo, hi = action_region(0.0, -1.0, 0.5, 1.0, 2.5)
    assert lo == pytest.approx(-math.degrees(0.4)) and hi == pytest.approx(math.degrees(0.2))
    with pytest.raises(ValueError):
        action_region(0.0, 0.0, 1.5, 1.0, 2.5)  # violates s_dec <= s_acc


def test_local_optimum_stays_in_region():
    az = np.arange(360.0)
    q = np.cos(np.radians(az - 200.0))  # global optimum at 200
    assert local_optimum(q, az, -20, 20, 0.0) == -20.0  # the reachable edge nearer 200 (via 340)
    assert local_optimum(q, az, 180, 220, 195.0) == 200.0
    assert local_optimum(q, az, 180, 220, 195.0, "gradient") == 200.0
    bumpy = np.where(np.abs(az - 10) < 3, 0.5, 0.0) + np.where(np.abs(az - 40) < 3, 1.0, 0.0)
    assert local_optimum(bumpy, az, 0, 45, 10.0, "exhaustive") == pytest.approx(40, abs=2)
    assert local_optimum(bumpy, az, 0, 45, 10.0, "gradient") == pytest.approx(10, abs=2)


def test_smoothing_is_eq2_on_the_circle():
    assert smooth_azimuth(10.0, 30.0, 0.25) == pytest.approx(15.0)
    assert smooth_azimuth(350.0, 10.0, 0.5) == pytest.approx(360.0)  # the short way round
    assert smooth_azimuth(10.0, 30.0, 1.0) == pytest.approx(30.0)


def _obs(t, joints, pos, vel=(0.0, 0.0, 0.0)):
    return Observation(t, joints, VehicleState(t, np.asarray(pos, float), np.asarray(vel, float), 0.0))


@settings(max_examples=60, deadline=None)
@given(start=st.floats(-180, 180), facing=st.floats(-180, 180), alpha=st.floats(0.05, 1.0),
       walk=st.floats(-180, 180), speed=st.floats(0.0, 1.5))
def test_paper_waypoints_inside_region_on_circle_and_smoothed(start, facing, alpha, walk, speed):
    cfg = PaperPlannerConfig(alpha=alpha)
    planner = PaperPlanner(cfg)
    circle = ViewingCircle()
    joints = t_pose(facing_deg=facing)
    c = joints.mean(axis=0)
    a = math.radians(start)
    pos = np.array([c[0] + 2.5 * math.cos(a), c[1] + 2.5 * math.sin(a), 2.2])
    planner.reset(_obs(0.0, joints, pos))
    prev = None  # P_{t-1} of the first cycle is where the drone is then
    step = np.array([math.cos(math.radians(walk)), math.sin(math.radians(walk)), 0.0]) * speed
    for k in range(1, 5):
        t = 0.5 * k
        moved = joints + step * t
        for sub in np.linspace(t - 0.5, t, 6)[1:]:
            planner.observe(_obs(sub, joints + step * sub, pos))
        wp = planner.plan(_obs(t, moved, pos))
        info = wp.info
        lo, hi = info["region_lo_deg"], info["region_hi_deg"]
        assert lo - 1e-9 <= info["local_opt_deg"] <= hi + 1e-9
        assert hi - lo == pytest.approx(math.degrees(2 * 1.0 / 2.5))
        # Eq. 2: P_t = P_{t-1} + alpha * wrap(D_t - P_{t-1})
        prev = info["theta0_deg"] if prev is None else prev
        expected = prev + alpha * float(wrap180(info["local_opt_deg"] - prev))
        assert float(wrap180(info["waypoint_deg"] - expected)) == pytest.approx(0.0, abs=1e-9)
        prev = info["waypoint_deg"]
        cm = moved.mean(axis=0)
        for tau in (t, t + 0.25, t + 0.5):
            goal, _ = wp.goal(tau, cm[:2], step[:2])
            assert math.hypot(*(goal[:2] - cm[:2])) == pytest.approx(circle.radius)
            assert goal[2] == pytest.approx(circle.height)
        end, _ = wp.goal(t + 0.5, cm[:2], step[:2])
        reached = math.degrees(math.atan2(end[1] - cm[1], end[0] - cm[0]))
        assert float(wrap180(reached - info["waypoint_deg"])) == pytest.approx(0.0, abs=1e-6)


def test_paper_planner_keeps_safe_distance_even_with_a_small_circle():
    planner = make_planner("paper", AirframeLimits(), SafetyConfig(safe_distance=1.5), ViewingCircle(radius=1.0))
    joints = t_pose()
    c = joints.mean(axis=0)
    pos = np.array([c[0] + 1.0, c[1], 2.2])
    planner.reset(_obs(0.0, joints, pos))
    wp = planner.plan(_obs(0.5, joints, pos))
    goal, _ = wp.goal(0.75, c[:2], np.zeros(2))
    assert math.hypot(*(goal[:2] - c[:2])) >= 1.5 - 1e-12


def test_px4_gains_and_deadband():
    g, h, k = abg_gains(0.1)
    b = 0.1 ** (1 / 3)
    assert (g, h, k) == pytest.approx((1 - b**3, 1.5 * (1 - b) ** 2 * (1 + b), 0.5 * (1 - b) ** 3))
    assert abg_gains(0.0) == abg_gains(0.1)  # PX4 clamps RS to [0.1, 1]
    assert update_course(0.3, np.array([0.0, 0.99]), 1.0) == 0.3  # inside the dead-band: held
    assert update_course(0.3, np.array([0.0, 1.0]), 1.0) == pytest.approx(math.pi / 2)


def test_px4_filter_tracks_a_constant_velocity_target():
    f = AlphaBetaGammaFilter(0.1)
    dt = 0.02
    for k in range(500):
        f.update(np.array([1.5 * k * dt, 0.0]), dt)
    assert f.v == pytest.approx([1.5, 0.0], abs=1e-3)


def test_px4_orbits_behind_a_walking_target_within_rate_limit():
    env = AirframeLimits()
    planner = make_planner("px4-follow", env)
    joints = t_pose()
    pos = np.array([2.5, 0.0, 2.2])  # in front of a target that will walk along +y
    planner.reset(_obs(0.0, joints, pos))
    orbit = []
    for k in range(1, 400):
        t = 0.02 * k
        wp = planner.plan(_obs(t, joints + np.array([0.0, 1.5 * t, 0.0]), pos))
        orbit.append(math.radians(wp.info["orbit_deg"]))
    rate = np.abs(np.diff(np.unwrap(orbit))) / 0.02
    assert rate.max() <= min(5.0, env.max_speed_xy) / 2.5 + 1e-9
    assert math.degrees(orbit[-1]) == pytest.approx(-90.0, abs=1.0)  # behind: opposite the +y course


def test_follow_me_keeps_initial_offset():
    planner = make_planner("follow-me")
    joints = t_pose()
    c = joints.mean(axis=0)
    pos = np.array([c[0] + 1.0, c[1] - 2.0, 2.2])
    planner.reset(_obs(0.0, joints, pos))
    wp = planner.plan(_obs(1.0, joints + np.array([3.0, 1.0, 0.0]), pos))
    goal, vel = wp.goal(1.0, c[:2] + np.array([3.0, 1.0]), np.array([0.5, 0.0]))
    np.testing.assert_allclose(goal, [c[0] + 4.0, c[1] - 1.0, 2.2])
    np.testing.assert_allclose(vel, [0.5, 0.0, 0.0])


def test_px4_target_filter_and_orbit_trajectory_limits():
    from dronecine.planners.px4_follow import JerkLimitedAngle, SecondOrderReferenceModel

    f = SecondOrderReferenceModel(1.0, 0.707)
    f.reset(np.zeros(2), np.zeros(2))
    for _ in range(int(20 / 0.02)):  # a target at rest 1 m away: reached, no more than 5 % overshoot
        f.update(0.02, np.array([1.0, 0.0]), np.zeros(2))
    assert f.x == pytest.approx([1.0, 0.0], abs=1e-3)
    orbit, dt, radius = JerkLimitedAngle(0.0), 0.02, 2.5
    acc_lim, jerk_lim = 2.0 / radius, 4.0 / radius
    prev_acc, angles = 0.0, []
    for _ in range(int(8 / dt)):
        orbit.step(math.pi, 4.0 / radius, acc_lim, jerk_lim, dt)
        assert abs(orbit.accel) <= acc_lim + 1e-12 and abs(orbit.accel - prev_acc) <= jerk_lim * dt + 1e-12
        prev_acc = orbit.accel
        angles.append(orbit.angle)
    assert max(angles) <= math.pi + math.radians(1.0)  # stops on the target, overshooting < 1 deg
    assert angles[-1] == pytest.approx(math.pi, abs=math.radians(0.5))


def test_px4_fuses_the_target_at_most_every_500_ms():
    planner = make_planner("px4-follow")
    joints = t_pose()
    pos = np.array([2.5, 0.0, 2.2])
    planner.reset(_obs(0.0, joints, pos))
    fused = []
    for k in range(1, 101):  # 2 s at 50 Hz, the target walking along +y
        t = 0.02 * k
        before = planner.last_fusion
        planner.plan(_obs(t, joints + np.array([0.0, 1.5 * t, 0.0]), pos))
        if planner.last_fusion != before:
            fused.append(round(t, 2))
    assert fused == [0.5, 1.0, 1.5, 2.0]


def test_px4_engages_north_then_orbits_west_to_south():
    """As measured on PX4 v1.16 SITL (test_px4_sitl.py): with the target still, the orbit
    setpoint starts north of it (+x) whatever the drone's bearing, and turns through west (+y) to
    south (-x), behind a target whose course is the initial north."""
    planner = make_planner("px4-follow")
    joints = t_pose()
    c = joints.mean(axis=0)
    pos = np.array([c[0], c[1] + 2.5, 2.2])  # west of the target
    planner.reset(_obs(0.0, joints, pos))
    orbit = [math.radians(planner.plan(_obs(0.02 * k, joints, pos)).info["orbit_deg"]) for k in range(1, 500)]
    orbit = np.degrees(np.unwrap(orbit))
    assert orbit[0] == pytest.approx(0.0, abs=1.0)
    rising = orbit[: int(np.argmax(orbit > 179.0))]
    assert rising.size and np.all(np.diff(rising) > 0)  # one way round: through west
    assert orbit.max() <= 181.0
    assert orbit[-1] == pytest.approx(180.0, abs=1.0)


def test_the_centroid_history_is_bounded_and_reads_as_an_unbounded_one():
    """A 10-minute walk seen at 30 Hz: the buffer holds about ``keep_s`` seconds, not the whole
    flight, and every window displacement the planners read (up to a second back) is the one a
    buffer of everything gives."""
    from dronecine.planners.base import CentroidHistory

    bounded, everything = CentroidHistory(), CentroidHistory(keep_s=1e9)
    rng = np.random.default_rng(5)
    for k in range(30 * 600):
        t = k / 30.0
        c = np.array([np.sin(0.3 * t), np.cos(0.2 * t)]) + rng.normal(0, 0.01, 2)
        bounded.add(t, c)
        everything.add(t, c)
        if k % 97 == 0:
            for w in (0.2, 0.25, 0.5, 1.0):
                np.testing.assert_array_equal(bounded.displacement(w), everything.displacement(w))
    assert len(everything.t) == 30 * 600
    assert 30 * CentroidHistory.KEEP_S <= len(bounded.t) <= 30 * CentroidHistory.KEEP_S + 2
    assert bounded.t[0] <= bounded.t[-1] - CentroidHistory.KEEP_S


def test_a_trajectorys_velocity_and_acceleration_are_the_derivatives_of_its_position():
    """``OrbitState.world``: the feed-forward the director tracks is the derivative of the path
    (central differences of the position of an AzimuthTrajectory round a centre that accelerates)."""
    from dronecine.planners.base import AzimuthTrajectory, OrbitState

    taus = np.linspace(0.0, 1.5, 16)
    traj = AzimuthTrajectory(10.0, taus, 30.0 + 40.0 * np.sin(2.0 * taus), 2.5, 2.2, start_rate_deg=80.0)

    def state(t: float) -> OrbitState:
        s = traj.orbit(t, np.zeros(2), np.zeros(2))
        c = np.array([0.3 * t * t, -0.2 * t])  # a centre with velocity and acceleration
        return OrbitState(c, np.array([0.6 * t, -0.2]), np.array([0.6, 0.0]), s.azimuth, s.rate, s.accel, s.radius,
                          s.height)

    h = 1e-4
    for t in (10.2, 10.7, 11.3):
        p, v, a = state(t).world()
        pp, pm = state(t + h).world()[0], state(t - h).world()[0]
        assert v == pytest.approx((pp - pm) / (2 * h), abs=1e-5)
        assert a == pytest.approx((pp - 2 * p + pm) / (h * h), abs=1e-3)
    # the plan's own start: the first azimuth and rate
    s0 = traj.orbit(10.0, np.zeros(2), np.zeros(2))
    assert math.degrees(s0.azimuth) == pytest.approx(30.0) and math.degrees(s0.rate) == pytest.approx(80.0)


def test_predictive_hands_over_its_plan_as_a_trajectory_a_lead_early():
    """The trajectory predictive returns is its DP plan (re-planned from where the last plan put
    the reference), shifted ``lead_s`` early."""
    from dronecine.planners.base import AzimuthTrajectory

    planner = make_planner("predictive")
    joints = t_pose()
    c = joints.mean(axis=0)
    pos = np.array([c[0] + 2.5 * math.cos(0.7), c[1] + 2.5 * math.sin(0.7), 2.2])
    obs = Observation(0.0, joints, VehicleState(0.0, pos, np.zeros(3), 0.0))
    planner.reset(obs)
    wp = planner.plan(obs)
    assert isinstance(wp, AzimuthTrajectory)
    lead = planner.cfg.lead_s
    assert wp.t0 == pytest.approx(-lead)
    assert math.degrees(wp.orbit(-lead, c[:2], np.zeros(2)).azimuth) == pytest.approx(wp.info["theta0_deg"])
    assert math.degrees(wp.orbit(planner.period, c[:2], np.zeros(2)).azimuth) == pytest.approx(
        wp.info["waypoint_deg"], abs=0.5)


def test_a_trajectorys_cubic_is_scipys_value_for_value():
    """The planned azimuth's piecewise cubic evaluated by plain floats (planners.base.cubic_at) is
    SciPy's CubicSpline at every point, its value, rate and acceleration, bit for bit: inside the
    pieces, on their breakpoints, at the end and before the start."""
    from scipy.interpolate import CubicSpline

    from dronecine.planners.base import cubic_at

    rng = np.random.default_rng(7)
    for _ in range(40):
        taus = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.5, int(rng.integers(2, 10))))])
        spline = CubicSpline(taus, np.cumsum(rng.normal(0.0, 0.4, len(taus))), bc_type=((1, rng.normal()), (2, 0.0)))
        pieces = (spline.x.tolist(), spline.c.T.tolist())
        for x in [*rng.uniform(0.0, taus[-1], 50), *taus, -0.01]:
            assert cubic_at(*pieces, float(x)) == (float(spline(x)), float(spline(x, 1)), float(spline(x, 2)))
