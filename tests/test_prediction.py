"""The subject prediction (``planners/prediction.py``) and the predictive planner on it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dronecine.compose import make_planner
from dronecine.planners.base import Observation
from dronecine.planners.prediction import (
    MovingFraction,
    SwitchingPrior,
    brier_scores,
    brier_window,
    fit_switching,
    fit_switching_series,
    moving_probability,
    predicted_window,
)
from dronecine.records import VehicleState

from .conftest import t_pose

CMU = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"


def markov_chain(p: float, T: float, rate: float, n: int, seed: int) -> np.ndarray:
    """A two-state chain with moving fraction p and correlation time T (rates a = p/T, b = (1-p)/T)."""
    rng = np.random.default_rng(seed)
    up, down = p / T / rate, (1 - p) / T / rate
    x = np.empty(n, dtype=bool)
    x[0] = rng.random() < p
    u = rng.random(n)
    for k in range(1, n):
        x[k] = (u[k] >= down) if x[k - 1] else (u[k] < up)
    return x


def test_the_fit_recovers_a_known_chain():
    series = [markov_chain(0.6, 0.7, 30.0, 30_000, s) for s in range(4)]
    prior = fit_switching_series(series, 30.0)
    assert prior.moving_fraction == pytest.approx(0.6, abs=0.02)
    assert prior.correlation_time_s == pytest.approx(0.7, rel=0.1)


def test_moving_probability_from_now_to_the_base_rate():
    prior = SwitchingPrior(0.6, 0.7, 0.08)
    tau = np.array([0.0, 0.7, 50.0])
    fast, still = moving_probability(1.0, tau, prior), moving_probability(0.0, tau, prior)
    assert fast[0] > 0.99 and still[0] < 0.03
    assert fast[-1] == pytest.approx(0.6) and still[-1] == pytest.approx(0.6)
    # one correlation time: the way to the base rate 1/e covered... 1 - 1/e of it
    assert (fast[1] - 0.6) == pytest.approx((fast[0] - 0.6) / math.e, rel=1e-9)


def test_the_window_prediction_reads_what_it_has_seen():
    """A centroid walking at 1 m/s along x: the 0.5 s window displacement is 0.5 m now and at
    every horizon (seen part from the history, the rest extended at the same velocity)."""
    t = np.arange(0.0, 2.0, 1 / 30)
    c = np.stack([1.0 * t, np.zeros_like(t)], axis=1)
    d = predicted_window(t, c, np.array([0.0, 0.2, 0.5, 1.0]))
    np.testing.assert_allclose(d, [[0.5, 0.0]] * 4, atol=1e-9)
    # stopped 0.2 s ago: the window still holds 0.3 m of walking now, none 0.5 s from now
    c2 = np.stack([np.minimum(t, t[-1] - 0.2), np.zeros_like(t)], axis=1)
    d2 = predicted_window(t, c2, np.array([0.0, 0.5]))
    assert d2[0, 0] == pytest.approx(0.3, abs=1 / 30 + 1e-9) and d2[1, 0] == pytest.approx(0.0, abs=1e-9)


def independent_fit(indicators: list[np.ndarray], rate_hz: float, max_lag_s: float = 1.0) -> tuple[float, float]:
    """The switching prior's definition computed another way: ``p`` as moving frames over all
    frames; the pooled normalized autocovariance from ``np.correlate`` of each centred series;
    ``T`` from ``np.linalg.lstsq`` of ``log acf = -tau / T`` (through the origin) where acf > 0.05."""
    frames = sum(s.size for s in indicators)
    p = sum(int(s.sum()) for s in indicators) / frames
    lags = np.arange(1, int(max_lag_s * rate_hz) + 1)
    num = np.zeros(lags.size)
    cnt = np.zeros(lags.size)
    for s in indicators:
        x = s.astype(float) - p
        full = np.correlate(x, x, mode="full")[x.size:]  # lag 1, 2, ...
        m = min(lags.size, full.size)
        num[:m] += full[:m]
        cnt[:m] += x.size - lags[:m]
    acf = num / np.maximum(cnt, 1) / (p * (1 - p))
    ok = acf > 0.05
    tau = lags[ok] / rate_hz
    (slope,), *_ = np.linalg.lstsq(tau[:, None], np.log(acf[ok]), rcond=None)
    return p, -1.0 / slope


@pytest.mark.skipif(not CMU.exists(), reason="needs ../shared/data/cmu")
def test_the_fit_agrees_with_an_independent_computation_on_every_shared_recording():
    """Whatever the folder holds (solo clips, a couple's partners): the code's fit is the
    definition's, computed independently."""
    from dronecine.motion import find_motion_files, load_motion
    from dronecine.planners.prediction import moving_series

    motions = [load_motion(f) for f in find_motion_files([str(CMU)])]
    assert len(motions) >= 15
    fitted = fit_switching(motions)
    p, T = independent_fit([moving_series(m, 30.0) for m in motions], 30.0)
    assert fitted.moving_fraction == pytest.approx(p, abs=1e-12)
    assert fitted.correlation_time_s == pytest.approx(T, rel=1e-9)


@pytest.mark.skipif(not CMU.exists(), reason="needs ../shared/data/cmu")
def test_the_defaults_are_the_fit_on_their_named_clips_and_beat_persistence():
    from dronecine.motion import load_motion
    from dronecine.planners.prediction import PRIOR_FIT_CLIPS

    motions = [load_motion(CMU / f"{name}.amc") for name in PRIOR_FIT_CLIPS]
    fitted = fit_switching(motions)
    prior = SwitchingPrior()
    assert prior.moving_fraction == pytest.approx(fitted.moving_fraction, abs=0.001)
    assert prior.correlation_time_s == pytest.approx(fitted.correlation_time_s, abs=0.001)
    b = brier_scores(motions, [0.3, 1.0], prior)
    assert b["prior"][0] < b["persistence"][0] and b["prior"][1] < b["persistence"][1]
    assert b["prior"][1] < b["base rate"][1]
    assert brier_window(motions[:3], [0.3], prior)[0] < brier_scores(motions[:3], [0.3], prior)["prior"][0]


@pytest.mark.parametrize("recourse_s", [0.0, 0.75])
def test_predictive_turns_to_a_still_subjects_best_side_within_the_envelope(recourse_s):
    planner = make_planner("predictive", options={"recourse_s": recourse_s})
    joints = t_pose()
    c = joints.mean(axis=0)
    az0 = math.radians(40.0)  # 40 deg off the T-pose's best side (front, 0 deg)
    pos = np.array([c[0] + 2.5 * math.cos(az0), c[1] + 2.5 * math.sin(az0), 2.2])
    obs = Observation(0.0, joints, VehicleState(0.0, pos, np.zeros(3), 0.0))
    planner.reset(obs)
    ends, waypoints = [], []
    for k in range(30):
        obs = Observation(0.1 * k, joints, VehicleState(0.1 * k, pos, np.zeros(3), 0.0))
        wp = planner.plan(obs)
        ends.append(wp.info["horizon_end_deg"])
        waypoints.append(wp.info["waypoint_deg"])
        assert np.isfinite(wp.info["waypoint_deg"])
        a = math.radians(wp.info["waypoint_deg"])  # a vehicle that follows its reference
        pos = np.array([c[0] + 2.5 * math.cos(a), c[1] + 2.5 * math.sin(a), 2.2])
    assert abs(ends[0]) <= 10.0  # heading for the best side from the first plan
    assert abs(waypoints[-1]) <= 2.0 and abs(ends[-1]) <= 2.0  # and there after 3 s
    rate = np.diff(waypoints) / 0.1
    # the grid's top speed, plus the speed cell a re-plan may round to and the one it may add
    cell = planner.cfg.step_deg / planner.dt
    assert np.abs(rate).max() <= (planner.big_j + 2) * cell + 1e-9


def test_predictive_predicts_from_when_the_poses_happened_not_when_they_were_seen():
    """A subject walking at 0.5 m/s that stops at 2 s, seen 0.2 s late (joints_age 0.2): the
    moving probability ahead is the one an on-time observer had 0.2 s earlier, read 0.2 s
    further ahead — the prediction is about the same instants."""
    from dronecine.planners.predictive import PredictivePlanner

    joints = t_pose()

    def pose(t: float) -> np.ndarray:
        j = joints.copy()
        j[:, 0] += 0.5 * min(t, 2.0)
        return j

    own = VehicleState(0.0, np.array([2.5, 0.0, 2.2]), np.zeros(3), math.pi)
    late, on_time = PredictivePlanner(), PredictivePlanner()
    late.reset(Observation(0.2, pose(0.0), own, joints_age=0.2))
    on_time.reset(Observation(0.0, pose(0.0), own))
    for k in range(1, 22):  # poses of 0.1 .. 2.1 s
        tc = 0.1 * k
        late.observe(Observation(tc + 0.2, pose(tc), own, joints_age=0.2))
        on_time.observe(Observation(tc, pose(tc), own))
    p_late = late.expected_parts(Observation(2.3, pose(2.1), own, joints_age=0.2))[0]
    p_last_pose = on_time.expected_parts(Observation(2.1, pose(2.1), own))[0]
    on_time.taus = late.taus + 0.2  # the on-time observer asked about the same instants
    p_on = on_time.expected_parts(Observation(2.1, pose(2.1), own))[0]
    np.testing.assert_allclose(p_late, p_on, atol=1e-12)
    assert p_late[0] < p_last_pose[0] - 0.05  # now, 0.3 s after the stop, the window has slowed more


def test_moving_fraction_weighs_the_performance_against_the_prior_by_hand():
    f = MovingFraction(0.6, 5.0)
    assert f.value == 0.6 and f.update(0.0, True) == 0.6  # the first verdict holds for no time yet
    for k in range(1, 101):  # 10 s still
        f.update(0.1 * k, False)
    assert f.value == pytest.approx(0.6 * 5.0 / 15.0)
    for k in range(101, 151):  # then 5 s moving
        f.update(0.1 * k, True)
    assert f.value == pytest.approx((3.0 + 5.0) / 20.0)
    f.update(12.0, True)  # a time already past adds nothing
    assert f.value == pytest.approx(0.4) and f.seen_s == pytest.approx(15.0)
    assert MovingFraction(0.6, 0.0).value == 0.6  # no prior weight and nothing seen: the prior


def test_predictive_learns_a_still_performance_moves_less():
    """Adapted online (``adapt_prior_s``), 10 s of a still subject pull the far horizon's moving
    probability from the fitted p (0.601) towards the performance's own 0; off (the default), it
    stays at p."""
    from dronecine.planners.predictive import PredictiveConfig, PredictivePlanner

    joints = t_pose()
    own = VehicleState(0.0, np.array([2.5, 0.0, 2.2]), np.zeros(3), math.pi)
    fixed, learnt = PredictivePlanner(), PredictivePlanner(PredictiveConfig(adapt_prior_s=5.0))
    for planner in (fixed, learnt):
        planner.reset(Observation(0.0, joints, own))
        for k in range(1, 101):
            planner.plan(Observation(0.1 * k, joints, own))
    last = Observation(10.1, joints, own)
    p_fixed, p_learnt = fixed.expected_parts(last)[0], learnt.expected_parts(last)[0]
    assert learnt.fraction.value == pytest.approx(0.601 * 5.0 / (5.0 + 9.9))  # seen from the first plan, 0.1 s
    # a still subject's present state: the logistic of (0 - 0.3 m/s) / 0.08 m/s; then the chain
    p0, decay = 1.0 / (1.0 + math.exp(0.3 / 0.08)), np.exp(-fixed.taus / 0.676)
    assert p_fixed == pytest.approx(0.601 + (p0 - 0.601) * decay)
    assert p_learnt == pytest.approx(learnt.fraction.value + (p0 - learnt.fraction.value) * decay)
    assert p_learnt[-1] < p_fixed[-1] - 0.3
