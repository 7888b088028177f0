"""Online alignment against a rehearsal (``planners/alignment.py``) on replays of a real clip
warped in time, and ``rehearsed`` handing over to ``predictive`` when it is lost."""

from __future__ import annotations

import numpy as np
import pytest

from dronecine.motion import default_motion_path, load_motion
from dronecine.planners.alignment import RehearsalAligner
from dronecine.skeleton import centroid

RATE = 30.0


@pytest.fixture(scope="module")
def clip():
    return load_motion(default_motion_path())


def _aligner(m):
    tau = np.arange(0.0, m.duration, 1 / RATE)
    poses = m.joints[[m.frame_at(x) for x in tau]]
    vel = np.gradient(centroid(poses)[:, :2], 1 / RATE, axis=0)
    a = RehearsalAligner(tau, poses, vel)
    a.start_at(0.0)
    return a


@pytest.mark.parametrize("name, rate", [("faster", 1.15), ("slower", 0.85)])
def test_a_tempo_change_is_followed(clip, name, rate):
    a = _aligner(clip)
    rng = np.random.default_rng(1)
    errors = []
    for t in np.arange(0.0, clip.duration / rate, 1 / RATE):
        tau = min(rate * t, clip.duration)
        est = a.update(t, clip.joints[clip.frame_at(tau)] + rng.normal(0, 0.015, (13, 3)))
        errors.append(abs(est - tau))
    e = np.array(errors[int(2 * RATE):])  # after 2 s to lock on
    assert np.median(e) <= 0.15 and np.percentile(e, 95) <= 0.5
    assert a.held


def test_a_held_pause_stops_the_choreography_clock(clip):
    a = _aligner(clip)
    half = clip.duration / 2
    held_at, tempo = [], []
    for t in np.arange(0.0, clip.duration + 1.5, 1 / RATE):
        tau = t if t < half else max(half, t - 1.5)
        est = a.update(t, clip.joints[clip.frame_at(tau)])
        if half + 0.5 <= t <= half + 1.4:
            held_at.append(est)
        if half + 1.2 <= t <= half + 1.4:
            tempo.append(a.tempo)
    assert np.ptp(held_at) <= 0.2  # the estimate stands still through the pause
    assert np.mean(held_at) == pytest.approx(half, abs=0.2)
    assert max(tempo) <= 0.15  # ... and so does the tempo: the present is not carried past the hold


@pytest.mark.parametrize("rate", [0.85, 1.0, 1.15])
def test_the_tempo_is_the_performances(clip, rate):
    """The slope of the estimates is the replay's speed; carried on from the last frame fused,
    the estimate is the rehearsal time now."""
    a = _aligner(clip)
    tempos, now_err = [], []
    for t in np.arange(0.0, clip.duration / rate - 0.5, 1 / RATE):
        a.update(t, clip.joints[clip.frame_at(rate * t)])
        if t >= 2.0:
            tempos.append(a.tempo)
            later = t + 0.07  # a plan between two fused frames
            now_err.append(a.now(later) - rate * later)
    assert np.median(tempos) == pytest.approx(rate, abs=0.08)
    assert abs(np.median(now_err)) <= 0.08  # the filter trails a fast replay by a few hundredths


def test_a_stranger_is_lost_and_rehearsed_hands_over_to_predictive(clip):
    """A performance that is not the rehearsal (another clip's poses): the alignment is lost and
    the planner flies predictive's waypoints instead."""
    from dataclasses import replace

    from dronecine.config import EpisodeConfig
    from dronecine.episode import run_episode
    from dronecine.planners.offline import plan_offline
    from dronecine.planners.rehearsed import RehearsedConfig, RehearsedPlanner
    from dronecine.skeleton import Motion

    plan = plan_offline(clip, 0.0)
    # the rehearsal upside down: no pose of it is near the performance's
    flipped = clip.joints.copy()
    c = centroid(flipped)[:, None, :]
    flipped[..., 2] = 2 * c[..., 2] - flipped[..., 2]
    stranger = Motion(clip.t, flipped, clip.fps, name="stranger")
    cfg = replace(EpisodeConfig(), method="rehearsed")
    rec = run_episode(stranger, cfg, planner=RehearsedPlanner(RehearsedConfig(), plan=plan))
    aligned = [p.info.get("aligned") for p in rec.plans]
    assert aligned.count(False) >= 0.8 * len(aligned)
    assert any("p_moving" in p.info for p in rec.plans)  # predictive's waypoints
    assert rec.finite


def test_the_rehearsed_time_is_carried_to_now_past_the_sensors_delay(clip):
    """Under the kinect profile the pose is 0.1 s old when seen: the planner aligns it at its
    capture time and carries the choreography time on to now, so on the performance as
    rehearsed the time it plans at is the clock's, not 0.1 s behind."""
    from dataclasses import replace

    from dronecine.config import SUBJECT_PROFILES, EpisodeConfig
    from dronecine.episode import run_episode
    from dronecine.planners.offline import plan_offline
    from dronecine.planners.rehearsed import RehearsedConfig, RehearsedPlanner

    plan = plan_offline(clip)
    cfg = replace(EpisodeConfig(vehicle="point-mass", subject_sensor=SUBJECT_PROFILES["kinect"]), method="rehearsed")
    rec = run_episode(clip, cfg, planner=RehearsedPlanner(RehearsedConfig(), plan=plan))
    err = np.array([p.info["plan_t"] - p.t for p in rec.plans if p.info.get("aligned") and p.t >= 1.0])
    assert err.size >= 0.9 * (len(rec.plans) - 10)
    assert abs(np.median(err)) <= 0.04  # 0.1 s behind before the pose's age was known
    assert np.percentile(np.abs(err), 95) <= 0.15


def test_rehearsal_check_phases_by_hand():
    """A 10 s clip replayed with a 1.5 s hold half way: 5 s before, 1.5 s held, the second after
    the hold, and the rest; a late start's first 1.5 s are held; the clip itself holds nothing."""
    from dronecine.rehearsal_check import _warps, phases

    t = np.arange(0.0, 11.5, 1 / 60)
    warps = _warps(10.0)
    m = phases(t, warps["pause 1.5 s"][1], 10.0)
    count = {k: v.sum() / 60 for k, v in m.items()}
    assert count["held"] == pytest.approx(1.5, abs=2 / 60)
    assert count["before half way"] == pytest.approx(5.0, abs=2 / 60)
    assert count["the second after half way"] == pytest.approx(1.0, abs=2 / 60)
    assert count["the rest"] == pytest.approx(4.0, abs=2 / 60)
    assert np.all(np.sum(list(m.values()), axis=0) == 1)  # every frame in exactly one phase
    late = phases(t, warps["late start 1.5 s"][1], 10.0)
    assert late["held"].sum() / 60 == pytest.approx(1.5, abs=2 / 60) and late["held"][:80].all()
    own = phases(t[t < 10.0], warps["as rehearsed"][1], 10.0)
    assert not own["held"].any() and own["the second after half way"].sum() / 60 == pytest.approx(1.0, abs=2 / 60)
