"""The crew's editor (dronecine.editing, spec v4 section 10) against hand-made camera sheets and
hand-computed geometry; the offline edit against every programme a brute force can list."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dronecine.config import EpisodeConfig, Intrinsics
from dronecine.editing import (
    INELIGIBLE_DEG,
    CameraSheet,
    drones_in_view,
    live_cut,
    min_shot_frames,
    offline_edit,
    shots,
)
from dronecine.records import Recording, ReferencePeaks


def sheet(error, framed=None, in_view=None) -> CameraSheet:
    error = np.asarray(error, dtype=float)
    framed = np.ones_like(error, dtype=bool) if framed is None else np.asarray(framed, dtype=bool)
    in_view = np.zeros_like(error, dtype=bool) if in_view is None else np.asarray(in_view, dtype=bool)
    zeros = np.zeros_like(error)
    return CameraSheet(np.arange(error.shape[1]) / 30.0, error, framed, in_view, zeros, framed, zeros)


def test_the_cut_holds_a_shot_its_minimum_then_goes_to_the_better_camera():
    """Camera 0 is better for 3 frames, then camera 1: with shots of at least 5 frames the cut
    stays on camera 0 until its shot has lasted 5 frames, then cuts."""
    s = sheet([[10, 10, 10, 40, 40, 40, 40, 40], [20, 20, 20, 15, 15, 15, 15, 15]])
    np.testing.assert_array_equal(live_cut(s, 5), [0, 0, 0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(live_cut(s, 1), [0, 0, 0, 1, 1, 1, 1, 1])


def test_a_camera_with_a_drone_in_view_or_the_subject_lost_is_left_and_never_cut_to():
    err = [[10, 10, 10, 10, 10, 10], [20, 20, 20, 20, 20, 20]]
    # camera 0 sees the other drone at frame 2: the cut leaves it at once, however short its shot
    s = sheet(err, in_view=[[0, 0, 1, 1, 0, 0], [0] * 6])
    np.testing.assert_array_equal(live_cut(s, 30), [0, 0, 1, 1, 1, 1])
    # camera 1 never eligible (its subject not framed): the cut never goes there, even forced
    s = sheet([[10, 50, 50, 50], [20, 5, 5, 5]], framed=[[1, 1, 1, 1], [0, 0, 0, 0]])
    np.testing.assert_array_equal(live_cut(s, 1), [0, 0, 0, 0])
    np.testing.assert_array_equal(offline_edit(s, 1), [0, 0, 0, 0])


def test_the_edit_sees_ahead_where_the_cut_cannot():
    """Camera 1 is a little worse now and much better later: the edit starts on it; the cut,
    causal, starts on camera 0 and must hold it for the minimum shot."""
    s = sheet([[10, 10, 90, 90, 90, 90], [12, 12, 5, 5, 5, 5]])
    np.testing.assert_array_equal(offline_edit(s, 4), [1, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(live_cut(s, 4), [0, 0, 0, 0, 1, 1])


def _allowed(prog, ok, L) -> bool:
    """The rules, written out: every cut goes to an eligible camera, from a shot of at least L
    frames or from a camera ineligible at the frame of the cut."""
    run = 1
    for i in range(1, len(prog)):
        if prog[i] == prog[i - 1]:
            run += 1
            continue
        if not ok[prog[i], i] or (run < L and ok[prog[i - 1], i]):
            return False
        run = 1
    return True


@pytest.mark.parametrize("seed", range(6))
def test_the_edit_is_the_best_programme_the_rules_allow(seed):
    rng = np.random.default_rng(seed)
    k, n, L = (2, 9, 3) if seed % 2 else (3, 7, 2)
    err = rng.uniform(0.0, 60.0, (k, n))
    in_view = rng.random((k, n)) < 0.2
    s = sheet(err, in_view=in_view)
    cost = err + np.where(s.eligible, 0.0, INELIGIBLE_DEG)
    frames = np.arange(n)
    best = min(cost[list(p), frames].sum() for p in itertools.product(range(k), repeat=n)
               if _allowed(p, s.eligible, L))
    edit = offline_edit(s, L)
    assert _allowed(edit, s.eligible, L)
    assert cost[edit, frames].sum() == pytest.approx(best)
    cut = live_cut(s, L)
    assert _allowed(cut, s.eligible, L)
    assert cost[cut, frames].sum() >= best - 1e-9


def test_shots_and_the_shortest_shot_in_frames():
    t = np.arange(10) / 30.0
    assert shots(np.array([0, 0, 0, 1, 1, 1, 1, 0, 0, 0]), t) == [
        (0, 0.0, pytest.approx(0.1)), (1, pytest.approx(0.1), pytest.approx(4 / 30)),
        (0, pytest.approx(7 / 30), pytest.approx(0.1))]
    assert min_shot_frames(2.0, 30.0) == 60 and min_shot_frames(0.0, 30.0) == 1


def _rec(position, yaw) -> Recording:
    n = len(position)
    position = np.asarray(position, dtype=float)
    z = np.zeros(n)
    return Recording("c", "m", EpisodeConfig(), np.arange(n) / 30.0, position, position, np.zeros((n, 3)),
                     np.asarray(yaw, dtype=float), z, z, np.zeros(n, dtype=int), np.zeros((n, 3)),
                     np.ones(n, dtype=bool), np.zeros(n, dtype=bool), np.zeros((n, 3)), 3.0, 3.0, ReferencePeaks(),
                     [], 0)


def test_a_drone_opposite_on_the_circle_is_in_view_and_one_a_quarter_round_is_not():
    """Both cameras level, 3.8 m round a subject at the origin, each facing it. Drone 1 opposite
    drone 0 (7.6 m ahead, on the axis): in view of both; a quarter round it sits 45 degrees off
    drone 0's axis, outside the 33 degree half field of view; 20 degrees off opposite it is inside."""
    intr = Intrinsics()
    r = 3.8

    def at(az_deg):
        a = np.radians(az_deg)
        return [r * np.cos(a), r * np.sin(a), 2.0], (a + np.pi) % (2 * np.pi)  # facing the subject

    for az1, expected in ((180.0, True), (90.0, False), (160.0, True)):
        (p0, y0), (p1, y1) = at(0.0), at(az1)
        seen = drones_in_view([_rec([p0], [y0]), _rec([p1], [y1])], intr)
        assert seen[0, 0] == expected and seen[1, 0] == expected, az1
