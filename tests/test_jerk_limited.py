"""The one jerk-limited mechanism (``dronecine.jerk_limited``): limits, stopping on a still target
without overshoot, following a feasible trajectory without lag, and PX4's orbit angle on it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dronecine.jerk_limited import JerkLimited, Limits, ramp_distance, stopping_speed

LIM = Limits(4.0, 3.0, 12.0)  # the spec's horizontal envelope, the reference's jerk bound
DT = 0.01


def fly(state: JerkLimited, target, lim: Limits = LIM, seconds: float = 6.0):
    """Step ``state`` towards ``target(t) -> (p, v, a)``; the positions, velocities, accelerations."""
    ps, vs, acs = [], [], []
    for k in range(int(seconds / DT)):
        p, v, a = target(k * DT)
        state.step(p, v, a, lim, DT)
        ps.append(state.p.copy())
        vs.append(state.v.copy())
        acs.append(state.a.copy())
    return np.array(ps), np.array(vs), np.array(acs)


def check_limits(vs: np.ndarray, acs: np.ndarray, lim: Limits = LIM) -> None:
    assert np.all(np.isfinite(vs)) and np.all(np.isfinite(acs))
    assert np.linalg.norm(vs, axis=1).max() <= lim.speed * (1 + 1e-9)
    assert np.linalg.norm(acs, axis=1).max() <= lim.accel * (1 + 1e-9)
    jerk = np.linalg.norm(np.diff(acs, axis=0), axis=1) / DT
    assert jerk.max() <= lim.jerk * (1 + 1e-6)


def test_the_ramp_distance_and_the_stop_it_makes_room_for():
    # a = 3 m/s^2 ramped to 0 at 12 m/s^3 takes 0.25 s; from 2 m/s: 2 * 0.25 + 3 * 0.0625 / 2 - 12 * 0.25^3 / 6
    assert ramp_distance(2.0, 3.0, 12.0) == pytest.approx(0.5 + 0.09375 - 0.03125)
    # braking at 1 m/s^2 from 2 m/s: t = 1/12 s, 2 t - t^2 / 2 + 12 t^3 / 6
    assert ramp_distance(2.0, -1.0, 12.0) == pytest.approx(2.0 / 12 - 0.5 / 144 + 2.0 / 1728)
    # stopping_speed solves v^2 / (2 a) + v a / j = d
    v = stopping_speed(1.0, 2.4, 12.0)
    assert v * v / (2 * 2.4) + v * 2.4 / 12.0 == pytest.approx(1.0)


def test_a_step_to_a_still_target_stops_on_it_without_overshoot():
    """A 2 m step: the state accelerating towards it used to reach it with speed left (3.5 cm past
    it); now the distance the acceleration still covers while it ramps down is planned for."""
    state = JerkLimited(np.zeros(2))
    goal = np.array([2.0, 0.0])
    ps, vs, acs = fly(state, lambda t: (goal, np.zeros(2), None))
    check_limits(vs, acs)
    assert ps[:, 0].max() <= 2.0 + 1e-3
    assert ps[-1] == pytest.approx(goal, abs=1e-3)
    assert np.linalg.norm(vs, axis=1).max() > 1.5  # a real move, not a crawl


def test_a_feasible_trajectory_is_followed_without_lag():
    """An orbit of 2.5 m at 0.5 rad/s started on it: position, velocity and acceleration fed
    forward, the state is the trajectory (without the acceleration it lags)."""
    r, w = 2.5, 0.5

    def orbit(t, with_acc=True):
        c, s = math.cos(w * t), math.sin(w * t)
        return (np.array([r * c, r * s]), np.array([-r * w * s, r * w * c]),
                np.array([-r * w * w * c, -r * w * w * s]) if with_acc else None)

    state = JerkLimited(np.array([r, 0.0]), np.array([0.0, r * w]))
    state.a = np.array([-r * w * w, 0.0])
    ps, vs, acs = fly(state, orbit)
    check_limits(vs, acs)
    truth = np.array([orbit((k + 1) * DT)[0] for k in range(len(ps))])
    assert np.abs(ps - truth).max() < 2e-3
    lagging = JerkLimited(np.array([r, 0.0]), np.array([0.0, r * w]))
    ps2, _, _ = fly(lagging, lambda t: orbit(t, with_acc=False))
    assert np.abs(ps2 - truth).max() > 5 * np.abs(ps - truth).max()


@pytest.mark.parametrize("seed", [112, 185, 206, 379, 380])
def test_driven_to_the_speed_limit_while_turning_the_jerk_limit_holds(seed):
    """A target whose velocity (2 to 6 m/s) takes a new direction every 0.5 s: the state runs at
    the speed limit while it turns, and the acceleration that adds speed comes down within the jerk
    limit. Without that rule these five of 400 seeds break it (by up to 33 m/s^3; in stress
    episodes of two dancers, by up to 94)."""
    rng = np.random.default_rng(seed)
    p, v = np.zeros(2), np.zeros(2)

    def target(t):
        nonlocal p, v
        if round(t / DT) % 50 == 0:
            ang = rng.uniform(0.0, 2.0 * math.pi)
            v = rng.uniform(2.0, 6.0) * np.array([math.cos(ang), math.sin(ang)])
        p = p + v * DT
        return p, v, None

    _, vs, acs = fly(JerkLimited(np.zeros(2)), target)
    assert np.linalg.norm(vs, axis=1).max() > LIM.speed - 0.01  # it does reach the limit
    check_limits(vs, acs)


def test_px4_s_orbit_angle_is_the_same_mechanism_on_one_axis():
    from dronecine.planners.px4_follow import JerkLimitedAngle

    angle, state = JerkLimitedAngle(0.0), JerkLimited(np.zeros(1))
    lim = Limits(1.6, 0.8, 1.6)
    for _ in range(300):
        angle.step(math.pi, lim.speed, lim.accel, lim.jerk, 0.02)
        state.step(np.array([math.pi]), np.zeros(1), None, lim, 0.02)
        assert angle.angle == state.p[0] and angle.rate == state.v[0] and angle.accel == state.a[0]
