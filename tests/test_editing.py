"""The crew's editor (dronecine.editing, spec v4 section 10) against hand-made camera sheets and
hand-computed geometry; the offline edit against every programme a brute force can list."""

from __future__ import annotations

import itertools
from dataclasses import replace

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


# -- the monitor: each camera by what its drone knows (dronecine.monitor) ------------------------
def _walker(t: float) -> np.ndarray:
    """A still body of 13 joints 0.2-1.7 m high walking along +x at 1 m/s."""
    from dronecine.motion import default_motion_path, load_motion

    pose = load_motion(default_motion_path()).joints[0]
    pose = pose - np.array([*pose[:, :2].mean(axis=0), 0.0])
    return pose + np.array([t, 0.0, 0.0])


def _obs(t, own_xy, yaw, peers=()):
    from dronecine.records import Observation, PeerState, VehicleState

    own = VehicleState(t, np.array([*own_xy, 2.0]), np.zeros(3), yaw)
    told = tuple(PeerState(1, np.array(p, dtype=float), np.zeros(3), 0.0) for p in peers)
    return Observation(t, _walker(t), own, peers=told)


def _cmd(t, pitch=-0.28):
    from dronecine.records import Command, Setpoint

    return Command(t, Setpoint(np.zeros(3), np.zeros(3), np.zeros(3), 0.0), pitch, 0.0)


def _monitor(margin=10.0):
    from dataclasses import replace

    from dronecine.monitor import Monitor

    cfg = EpisodeConfig()
    return Monitor(replace(cfg, edit=replace(cfg.edit, in_view_margin_deg=margin)))


def test_a_monitor_reads_the_viewpoint_error_from_the_stream_and_its_own_estimate():
    """A subject walking along +x: the optimal viewpoints are perpendicular to the walk (azimuth
    90 and 270, section 3). After 1 s of frames a camera 3.8 m to its side (azimuth 90, facing it)
    is at 0 deg; one 3.8 m ahead of it (azimuth 0) at 90 deg, and its subject framed."""
    for az, expected in ((90.0, 0.0), (0.0, 90.0)):
        mon = _monitor()
        for k in range(31):
            t = k / 30.0
            a = np.radians(az)
            own = (t + 3.8 * np.cos(a), 3.8 * np.sin(a))
            r = mon.read(_obs(t, own, a + np.pi), _cmd(t))
        assert r.error_deg == pytest.approx(expected, abs=1.5), az
        assert r.framed and not r.drone_in_view and r.eligible


def test_monitors_sharing_the_streams_maps_read_the_maps_of_every_frame_so_far():
    """A crew's monitors share one StreamQuality (its maps computed once a frame, from the two
    frames the window reads): two cameras at azimuths 90 and 200 round a walker who stops after
    1 s, read at every frame, give the viewpoint error that the section-3 maps of every frame so
    far give at their azimuths, value for value."""
    from dronecine.monitor import Monitor, StreamQuality
    from dronecine.viewpoint import quality_maps, viewpoint_error

    cfg = EpisodeConfig()
    shared = StreamQuality(cfg)
    monitors = [Monitor(cfg, shared), Monitor(cfg, shared)]
    times, frames = [], []
    for k in range(60):
        t = k / 30.0
        walker = _walker(min(t, 1.0))  # walks, then stands
        times.append(t)
        frames.append(walker)
        maps = quality_maps(np.array([t]), np.array(times), np.stack(frames), cfg.circle, cfg.quality)
        for mon, az_deg in zip(monitors, (90.0, 200.0), strict=True):
            az = np.radians(az_deg)
            c = walker.mean(axis=0)
            obs = replace(_obs(t, (c[0] + 3.8 * np.cos(az), c[1] + 3.8 * np.sin(az)), az + np.pi), joints=walker)
            theta = np.degrees(np.arctan2(3.8 * np.sin(az), 3.8 * np.cos(az))) % 360.0
            want = viewpoint_error(np.array([theta]), maps.optimal_mask(), maps.azimuths_deg)[0]
            assert mon.read(obs, _cmd(t)).error_deg == pytest.approx(want, abs=1e-9), (k, az_deg)


def test_a_monitor_counts_a_drone_near_the_image_in_view_by_its_margin():
    """A camera 3.8 m from the subject facing it (+x), a peer 10 m ahead 38 deg off the axis: 5
    deg outside the 33 deg half field of view. With a margin of 10 deg it is in view (not eligible),
    without a margin it is not; turned away from the subject, the subject is not framed."""
    a = np.radians(38.0)
    peer = [3.8 + 10 * np.cos(np.pi - a), 10 * np.sin(np.pi - a), 2.0]  # 38 deg left of the camera's axis
    for margin, expected in ((10.0, True), (0.0, False)):
        r = _monitor(margin).read(_obs(0.0, (3.8, 0.0), np.pi, [peer]), _cmd(0.0))
        assert r.drone_in_view == expected and r.eligible == (not expected) and r.framed, margin
    r = _monitor().read(_obs(0.0, (3.8, 0.0), 0.0), _cmd(0.0))
    assert not r.framed and not r.eligible


def test_the_cutter_cuts_on_monitors_and_a_silent_camera_is_never_cut_to():
    from dronecine.editing import Cutter
    from dronecine.monitor import MonitorReading

    cutter = Cutter(1)
    assert cutter.cut([MonitorReading(0, 30.0, True, False), None]) == 0
    assert cutter.cut([MonitorReading(0, 30.0, True, True), None]) == 0  # nowhere to go: it stays
    assert cutter.cut([MonitorReading(0, 30.0, True, True), MonitorReading(0, 50.0, True, False)]) == 1
    # the live camera falls silent while the other has a drone in view: no camera is eligible, but a
    # silent camera has no picture, so the programme goes to the one that told (the SITL link cut)
    assert cutter.cut([MonitorReading(0, 30.0, True, True), None]) == 0
    assert cutter.cut([MonitorReading(0, 30.0, True, True), MonitorReading(0, 50.0, True, True)]) == 0


def test_a_crews_programme_is_cut_in_flight_on_the_monitors_and_measured_by_truth():
    """A crew of two on the embedded clip: the programme (the editor's cut in flight) has a camera
    for every frame, its shots last the minimum unless one ended on an ineligible camera (by its
    monitor), and the crew's figures read it; the oracle cut (the rule told the truth) beside it."""
    from dronecine import editing
    from dronecine.editing import crew_summary
    from dronecine.episode import run_crew
    from dronecine.motion import default_motion_path, load_motion

    told: list = []
    cut = editing.Cutter.cut

    def spy(self, readings):
        told.append(readings)
        return cut(self, readings)

    m = load_motion(default_motion_path())
    editing.Cutter.cut = spy
    try:
        recs = run_crew(m, EpisodeConfig(), 2)
    finally:
        editing.Cutter.cut = cut
    programme = recs[0].programme
    assert programme is not None and len(programme) == len(recs[0].t) == len(told)
    assert all(r.programme is programme for r in recs)
    L = min_shot_frames(EpisodeConfig().edit.min_shot_s, EpisodeConfig().camera_rate)
    edges = np.flatnonzero(np.diff(programme)) + 1
    starts = np.concatenate([[0], edges])
    for s0, s1 in zip(starts[:-1], edges, strict=True):  # every cut: the shot lasted, or its camera was left
        assert s1 - s0 >= L or not told[s1][programme[s1 - 1]].eligible
        assert told[s1][programme[s1]].eligible  # never a cut to a camera its monitor calls ineligible
    s = crew_summary(recs, m)
    np.testing.assert_array_equal(s["programme"]["cut"], programme)
    assert s["oracle_cut_viewpoint_error_deg"] >= s["edit_viewpoint_error_deg"] - 1e-9
    assert s["best_camera_viewpoint_error_deg"] <= s["cut_viewpoint_error_deg"]
