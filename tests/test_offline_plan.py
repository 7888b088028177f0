"""The offline plan (``planners/offline.py``): the dynamic program against brute force, the
envelope it promises, the plan file, and ``rehearsed`` flying it."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from dronecine.config import AirframeLimits, EpisodeConfig, ViewingCircle
from dronecine.errors import InputError
from dronecine.guidance import facing_azimuth
from dronecine.planners.offline import OfflinePlanConfig, cost_to_go, dp_azimuth, plan_offline
from dronecine.plans import read_plan
from dronecine.skeleton import Motion

from .conftest import t_pose


def brute_force(cost, i0, big_j, effort, weights):
    """Every speed sequence (changing by at most one a step) from rest at i0, scored."""
    n_steps, n_az = cost.shape[0] - 1, cost.shape[1]
    best = (math.inf, None)
    for deltas in itertools.product((-1, 0, 1), repeat=n_steps):
        j, i, total, ok = 0, i0, cost[0, i0], True
        for k, d in enumerate(deltas, start=1):
            j += d
            if abs(j) > big_j:
                ok = False
                break
            i = (i + j) % n_az
            total += cost[k, i] + effort[j + big_j] * weights[k]
        if ok and total < best[0]:
            best = (total, i)
    return best


@pytest.mark.parametrize("seed", range(4))
def test_cost_to_go_is_the_brute_force_optimum_and_splits_the_dp(seed):
    """From rest at each cell, the cost-to-go is brute force's best total less step 0's own cost;
    and a DP over the first steps with the rest's cost-to-go as terminal finds the whole DP's
    optimum (Bellman's principle, which the recourse planner relies on)."""
    rng = np.random.default_rng(seed)
    n_steps, n_az, big_j = 5, 8, 2
    cost = rng.random((n_steps + 1, n_az))
    weights = rng.random(n_steps + 1)
    effort = 0.3 * np.arange(-big_j, big_j + 1) ** 2
    v = cost_to_go(cost, big_j, effort, weights)
    assert v.shape == (n_az, 2 * big_j + 1)
    for i0 in range(n_az):
        assert v[i0, big_j] == pytest.approx(brute_force(cost, i0, big_j, effort, weights)[0] - cost[0, i0], abs=1e-12)

    def total(path, moves, upto):
        return cost[0, path[0]] + sum(cost[k, path[k]] + effort[moves[k] + big_j] * weights[k]
                                      for k in range(1, upto + 1))

    whole_path, whole_moves = dp_azimuth(cost, 2, big_j, effort, None, weights)
    kb = 2
    tail = cost_to_go(cost[kb:], big_j, effort, weights[kb:])
    path, moves = dp_azimuth(cost[:kb + 1], 2, big_j, effort, None, weights[:kb + 1], terminal=tail)
    split = total(path, moves, kb) + tail[path[kb], moves[kb] + big_j]
    assert split == pytest.approx(total(whole_path, whole_moves, n_steps), abs=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_dp_is_the_brute_force_optimum(seed):
    rng = np.random.default_rng(seed)
    n_steps, n_az, big_j = 6, 10, 2
    cost = rng.random((n_steps + 1, n_az))
    weights = np.full(n_steps + 1, 1.0 / (n_steps + 1))
    effort = 0.3 * np.arange(-big_j, big_j + 1) ** 2
    allowed = np.ones((n_steps + 1, n_az, 2 * big_j + 1), dtype=bool)
    path, moves = dp_azimuth(cost, 3, big_j, effort, allowed, weights)
    total = cost[0, path[0]] + sum(cost[k, path[k]] + effort[moves[k] + big_j] * weights[k]
                                   for k in range(1, n_steps + 1))
    expected, end = brute_force(cost, 3, big_j, effort, weights)
    assert path[0] == 3
    assert total == pytest.approx(expected, abs=1e-12)
    assert np.all(np.abs(np.diff(moves)) <= 1) and np.all(np.abs(moves) <= big_j)
    assert np.all((path[1:] - path[:-1] - moves[1:]) % n_az == 0)


def _turning_still_pose(duration: float = 6.0, fps: float = 30.0) -> Motion:
    """A T-pose standing still, turned by 90 deg at half time: the projection area's best side
    (front or back) jumps by 90 deg."""
    t = np.arange(0.0, duration, 1.0 / fps)
    base = t_pose()
    c = base.mean(axis=0)
    turned = (base - c) @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]).T + c
    joints = np.where((t < duration / 2)[:, None, None], base[None], turned[None])
    return Motion(t, joints, fps, name="turning")


def test_plan_keeps_the_envelope_and_reaches_the_best_side():
    m = _turning_still_pose()
    circle, airframe, cfg = ViewingCircle(), AirframeLimits(), OfflinePlanConfig()
    start = math.degrees(facing_azimuth(m.joints[0]))
    plan = plan_offline(m, start, circle, airframe, cfg=cfg)
    dt = plan.info["dt_s"]
    rate = np.diff(plan.azimuth_deg) / dt
    omega_max = math.degrees(cfg.envelope_fraction * airframe.max_speed_xy / circle.radius)
    alpha_max = math.degrees(cfg.envelope_fraction * airframe.max_accel_xy / circle.radius)
    assert np.abs(rate).max() <= omega_max + 1e-9
    assert np.abs(np.diff(rate)).max() / dt <= alpha_max * (1 + 1e-9)
    # it starts in front (the best side of a still T-pose) and ends on the best side of the turned
    # pose, 90 deg away (modulo 180), having turned the shorter way and settled
    assert plan.azimuth_deg[0] == pytest.approx(start)
    end = plan.azimuth_deg[-1]
    assert abs(((end - start) % 180.0) - 90.0) <= 2.0
    assert abs(end - start) <= 92.0
    assert plan.cost_deg < 15.0


def test_plan_file_round_trip_and_bad_files(tmp_path):
    m = _turning_still_pose()
    plan = plan_offline(m, 0.0)
    path = tmp_path / "plan.json"
    plan.write(path)
    back = read_plan(path)
    np.testing.assert_allclose(back.azimuth_deg, plan.azimuth_deg, atol=1e-3)
    np.testing.assert_allclose(back.centroid_xy, plan.centroid_xy, atol=1e-4)
    assert back.at(1.0)[0] == pytest.approx(plan.at(1.0)[0], abs=1e-3)
    bad = tmp_path / "bad.json"
    for text, message in (("{", "not a plan file"), ('{"version": 9}', "not a version 1 plan file"),
                          ('{"version": 1, "t": [0, 1], "azimuth_deg": [0]}', "'t' must increase"),
                          ('{"version": 1, "t": [0, 0.5], "azimuth_deg": [0, 1], "centroid_xy": [[0, 0]]}',
                           "'centroid_xy' needs 2")):
        bad.write_text(text)
        with pytest.raises(InputError, match=message):
            read_plan(bad)


def test_rehearsed_flies_close_to_its_plan_on_the_embedded_clip():
    """The plan made from the clip itself, flown with the same feedback and guard: the flown
    viewpoint error stays within 1.5x the plan's own, every invariant holds."""
    from dronecine.episode import run_episode
    from dronecine.metrics import frame_metrics, summarize
    from dronecine.motion import default_motion_path, load_motion

    m = load_motion(default_motion_path())
    cfg = EpisodeConfig(method="rehearsed")
    rec = run_episode(m, cfg)
    s = summarize(rec, frame_metrics(rec, m))
    plan = plan_offline(m, None, cfg.circle, cfg.airframe, cfg.quality)
    assert rec.finite and s.safety_breaches == 0
    assert s.viewpoint_error_deg <= 1.5 * plan.cost_deg
    paper = run_episode(m, EpisodeConfig(method="paper"))
    assert s.viewpoint_error_deg < summarize(paper, frame_metrics(paper, m)).viewpoint_error_deg


def test_plan_offline_command_and_bad_plan_option(tmp_path):
    from dronecine.motion import default_motion_path

    out = tmp_path / "plan.json"
    r = subprocess.run([sys.executable, "-m", "dronecine", "plan-offline", str(default_motion_path()), "-o", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert json.loads(out.read_text())["version"] == 1
    bad = tmp_path / "bad.json"
    bad.write_text("nope")
    r = subprocess.run([sys.executable, "-m", "dronecine", "film", "--method", "rehearsed", "--plan", str(bad),
                        "--out", str(tmp_path / "film")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not a plan file" in r.stderr
    assert not (tmp_path / "film").exists()
    r = subprocess.run([sys.executable, "-m", "dronecine", "film", "--plan", str(out), "--out", str(tmp_path / "f2")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--plan is for --method rehearsed" in r.stderr


def test_the_orbit_centre_is_the_travel_without_the_sway():
    """A dancer walking at 0.5 m/s with a 1 Hz, 0.2 m side-to-side sway: the plan's centre is the
    straight walk (a Gaussian of sigma 0.5 s passes exp(-(2 pi 0.5)^2 / 2) = 0.7 % of a 1 Hz sway),
    and without lag (it runs forwards and backwards in time)."""
    fps, duration = 30.0, 8.0
    t = np.arange(int(duration * fps)) / fps
    base = t_pose()
    walk = np.stack([0.5 * t, 0.2 * np.sin(2 * np.pi * t), np.zeros_like(t)], axis=1)
    motion = Motion(t=t, joints=base[None] + walk[:, None, :], fps=fps, name="sway", source="synthetic")
    plan = plan_offline(motion)
    inner = (plan.t > 1.5) & (plan.t < duration - 1.5)  # away from the ends, where the filter holds the edge
    c0 = base[:, :2].mean(axis=0)
    line = c0 + np.stack([0.5 * plan.t, np.zeros_like(plan.t)], axis=1)
    assert plan.centroid_xy is not None
    assert np.abs(plan.centroid_xy[inner] - line[inner]).max() < 0.01  # the walk, not the sway, no lag
    raw = plan_offline(motion, cfg=OfflinePlanConfig(centroid_smoothing_s=0.0))
    assert raw.centroid_xy is not None
    assert np.abs(raw.centroid_xy[inner, 1] - line[inner, 1]).max() > 0.15  # unsmoothed: the sway itself
