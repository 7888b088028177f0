"""A live crew: several autopilots' frames related by their GPS origins, each told of the others
in its own frame, a silent drone kept clear of where it may have gone, one link carrying several.

Hand-computed facts: on PX4's sphere (R = 6 371 000 m) 1e-4 degree of latitude is R * 1e-4 *
pi / 180 = 11.119 m north, and at latitude 47 degrees 1e-4 degree of longitude is 11.119 *
cos(47 deg) = 7.583 m east (y west: -7.583 m); the crew frame is drone 0's local frame.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from dronecine.config import AirframeLimits, EpisodeConfig, FlightConfig
from dronecine.errors import OptionError
from dronecine.live.crew import FRESH_S, CrewBoard, lost_reach, origin_offsets, tell_from_links
from dronecine.live.devices import FlightAborted
from dronecine.records import VehicleState
from tests.test_mavlink import FakeAutopilots, StandIn, _send_frame, free_udp_port

NORTH_PER_1E4_DEG = 6_371_000.0 * math.radians(1e-4)  # 11.119 m
AIRFRAME = AirframeLimits()  # 4 m/s, 3 m/s^2


def _with_origin(origin, url="stand-in", system_id=1):
    return SimpleNamespace(url=url, system_id=system_id, state=SimpleNamespace(origin=origin))


def test_origin_offsets_against_hand_values():
    aps = [_with_origin((47.0, 8.0, 500.0)), _with_origin((47.0001, 8.0, 502.5)),
           _with_origin((47.0, 8.0001, 499.0))]
    offsets = origin_offsets(aps)  # type: ignore[arg-type]
    np.testing.assert_allclose(offsets[0], [0.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(offsets[1], [NORTH_PER_1E4_DEG, 0.0, 2.5], atol=1e-3)
    east = NORTH_PER_1E4_DEG * math.cos(math.radians(47.0))
    np.testing.assert_allclose(offsets[2], [0.0, -east, -1.0], atol=2e-3)  # y is west
    with pytest.raises(FlightAborted, match=r"drone 1, system id 7\): no GPS origin"):
        origin_offsets([aps[0], _with_origin(None, system_id=7)])  # type: ignore[list-item]


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _state(p, v=(0.0, 0.0, 0.0)) -> VehicleState:
    return VehicleState(0.0, np.array(p, dtype=float), np.array(v, dtype=float), 0.0)


def test_each_drone_is_told_of_the_others_in_its_own_frame_and_a_silent_one_grows():
    clock = Clock()
    board = CrewBoard([np.zeros(3), np.array([10.0, -3.0, 2.0])], airframe=AIRFRAME, hold_after_s=1.5, clock=clock)
    board.say(1, _state([0.0, 0.0, 2.0], [1.0, 0.0, 0.0]), _state([0.1, 0.0, 2.0]), 0.3)
    board.say(0, _state([4.0, 1.0, 2.5]), None, 0.2)
    (p,) = board.peers(0)
    np.testing.assert_allclose(p.position, [10.0, -3.0, 4.0])  # drone 1's own (0, 0, 2), moved by its offset
    np.testing.assert_allclose(p.velocity, [1.0, 0.0, 0.0])
    assert (p.drone, p.tracking_error_m) == (1, 0.3)
    (q,) = board.peers(1)
    np.testing.assert_allclose(q.position, [-6.0, 4.0, 0.5])  # drone 0 in drone 1's frame
    assert board.true_positions(1) is None  # drone 0 has no truth to tell (no SIH)
    np.testing.assert_allclose(board.true_positions(0), [[10.1, -3.0, 4.0]])
    # drone 1 goes silent: after FRESH_S it is kept still where it was, uncertain by how far it could
    # fly: from 1 m/s at 3 m/s^2 to the top speed of 4 m/s in 1 s (2.5 m), 0.5 s on at 4 m/s until
    # its autopilot holds it at 1.5 s (2 m), then 4^2 / (2 * 3) = 2.667 m to stop: 7.167 m
    clock.t += 2.0
    (p,) = board.peers(0)
    np.testing.assert_allclose(p.position, [10.0, -3.0, 4.0])
    np.testing.assert_allclose(p.velocity, 0.0)
    assert p.tracking_error_m == pytest.approx(0.3 + 2.5 + 2.0 + 16.0 / 6.0)
    assert 2.0 > FRESH_S
    # a drone nearest a point: its distance less its uncertainty
    assert board.nearest_drone(0, np.array([10.0, 0.0, 0.0])) == (1, pytest.approx(3.0 - (0.3 + 7.0 + 1.0 / 6.0)))
    # the reach stops growing once the autopilot holds it (still, then braked)
    assert lost_reach(30.0, 1.0, AIRFRAME, 1.5) == pytest.approx(lost_reach(2.0, 1.0, AIRFRAME, 1.5))
    assert lost_reach(1.0, 0.0, AIRFRAME, 1.5) == pytest.approx(1.5)  # from rest: a t^2 / 2


def test_the_links_tell_the_board_between_ticks_and_a_silent_link_ages():
    """A drone taking off (no world ticking) is told of from its link, the tracking error it last
    said kept; one whose link has no heartbeat is not, so its word ages."""
    clock = Clock()
    board = CrewBoard([np.zeros(3), np.array([0.0, 6.0, 0.0])], airframe=AIRFRAME, hold_after_s=1.5, clock=clock)
    climbing, silent = StandIn(np.array([0.0, 0.0, 1.2])), StandIn(np.array([1.0, 1.0, 2.0]))
    silent.heartbeat_age = lambda: 9.0  # type: ignore[method-assign]
    board.say(1, _state([1.0, 1.0, 2.0]), None, 0.4)  # drone 1's last tick, before its link went quiet
    board.say(0, _state([0.0, 0.0, 0.0]), None, 0.3)
    rounds = iter(range(2))
    clock.t += 1.0
    tell_from_links(board, [climbing, silent], 0.0, 1.5, lambda: next(rounds, None) is None)  # type: ignore[list-item]
    (d0,) = board.peers(1)
    np.testing.assert_allclose(d0.position, [0.0, -6.0, 1.2])  # told now, from the link, in drone 1's frame
    assert d0.tracking_error_m == 0.3  # as drone 0 last said
    (d1,) = board.peers(0)
    assert d1.tracking_error_m == pytest.approx(0.4 + 1.5)  # not told: one second old, from rest: 3 * 1^2 / 2


def test_take_off_is_staggered_and_filming_waits_for_every_drone_still_flying():
    board = CrewBoard([np.zeros(3)] * 3, airframe=AIRFRAME, hold_after_s=1.5, clock=Clock())
    assert board.may_take_off(0) and not board.may_take_off(1)
    board.airborne(0)
    assert board.may_take_off(1) and not board.may_take_off(2)
    board.out(1)  # drone 1 left the flight: drone 2 does not wait for it
    assert board.may_take_off(2)
    board.ready(0)
    assert not board.all_ready()
    board.ready(2)
    assert board.all_ready()


def test_a_crew_member_reads_the_stream_and_its_peers_in_its_own_frame():
    """Two LiveWorlds on one receiver: drone 1's local origin is (10, -3, 2) in drone 0's frame, so
    it reads the skeleton 10 m south, 3 m east, 2 m lower than drone 0 does, and is told of drone 0
    where drone 0 says it is, moved into its frame."""
    from dronecine.live.world import LiveWorld
    from dronecine.motion import default_motion_path, load_motion
    from dronecine.motion.live import SkeletonReceiver

    offset = np.array([10.0, -3.0, 2.0])
    rx = SkeletonReceiver(f"udp://127.0.0.1:{free_udp_port()}")
    try:
        board = CrewBoard([np.zeros(3), offset], airframe=AIRFRAME, hold_after_s=1.5, clock=rx.clock)
        flight = FlightConfig()
        worlds = [LiveWorld(StandIn(np.array(p)), rx, EpisodeConfig(), flight,  # type: ignore[arg-type]
                            crew=board.member(k)) for k, p in enumerate([[3.0, 0.0, 2.0], [0.0, 5.0, 2.0]])]
        for w in worlds:
            w.commanding, w.phase = True, "film"
        joints = load_motion(default_motion_path()).joints[0]
        _send_frame(rx, joints)
        obs0 = worlds[0].observe()
        assert obs0 is not None
        worlds[0].say(obs0.own, 0.25)  # what each tick's log tells the crew
        obs1 = worlds[1].observe()
        assert obs1 is not None
        np.testing.assert_allclose(obs0.joints, joints, atol=1e-5)  # the stream carries 5 decimals
        np.testing.assert_allclose(obs1.joints, joints - offset, atol=1e-5)
        # drone 1 is told of drone 0 at (3, 0, 2) - offset, trailing its setpoint by 0.25 m
        (peer,) = obs1.peers
        assert (peer.drone, peer.tracking_error_m) == (0, 0.25)
        np.testing.assert_allclose(peer.position, np.array([3.0, 0.0, 2.0]) - offset)
    finally:
        rx.close()


def test_one_link_given_twice_is_two_autopilots_in_ascending_system_id():
    from dronecine.live.flight import close_crew, connect_crew

    port = free_udp_port()
    url = f"udpin:127.0.0.1:{port}"
    fakes = FakeAutopilots(port, {5: 6 << 16, 2: 6 << 16}, origins={5: (47.0001, 8.0, 500.0), 2: (47.0, 8.0, 500.0)})
    try:
        aps = connect_crew([url, url], 5.0)
        try:
            assert [ap.system_id for ap in aps] == [2, 5] and aps[0].link is aps[1].link
            np.testing.assert_allclose(origin_offsets(aps)[1], [NORTH_PER_1E4_DEG, 0.0, 0.0], atol=1e-2)
        finally:
            close_crew(aps)
        with pytest.raises(OptionError, match="given 3 times, but 2 autopilot"):
            connect_crew([url] * 3, 1.0)
    finally:
        fakes.close()


def test_the_live_editor_cuts_on_the_monitors_and_leaves_a_silent_or_lost_camera(tmp_path):
    """The crew's editor at its camera frames: camera 1 better and eligible goes live at once; camera
    1's monitor silent for longer than FRESH_S, the programme is camera 0's (a silent camera is
    never live); a drone out of the flight likewise. Every frame is logged and read back."""
    from dronecine.editing import Cutter
    from dronecine.live.crew import edit_from_monitors
    from dronecine.live.flightlog import ProgrammeLog, read_programme
    from dronecine.monitor import MonitorReading

    clock = Clock()
    board = CrewBoard([np.zeros(3), np.zeros(3)], airframe=AIRFRAME, hold_after_s=1.5, clock=clock)
    log = ProgrammeLog(tmp_path, 2, 2.0, 25.0)
    events: list[dict] = []
    cutter = Cutter(1)
    frame = [0]

    def script() -> bool:  # before each camera frame: what the cameras tell, and when the flight ends
        k = frame[0]
        frame[0] += 1
        if k == 3:
            assert read_programme(tmp_path) == (pytest.approx([]), pytest.approx([]))  # nothing told: no frame
            board.monitor(0, MonitorReading(0.0, 30.0, True, False))
            board.monitor(1, MonitorReading(0.0, 10.0, True, False))
        elif k == 6:
            clock.t += FRESH_S + 0.1  # camera 1 falls silent, camera 0 tells on
            board.monitor(0, MonitorReading(0.6, 30.0, True, False))
        elif k == 9:
            board.monitor(1, MonitorReading(0.7, 5.0, True, False))
            board.out(1)  # told, but out of the flight
        return k >= 12

    edit_from_monitors(board, cutter, 0.0, script, log.write, events.append)
    log.close()
    wall, live = read_programme(tmp_path)
    assert list(live) == [1, 1, 1, 0, 0, 0, 0, 0, 0] and np.all(np.diff(wall) >= 0)
    assert [e["event"] for e in events] == ["programme: camera 1 live", "programme: camera 0 live"]
