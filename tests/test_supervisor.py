"""The live flight's phases and fail-safes: the supervisor's table row by row (no clock, no I/O),
and the live world acting on it, stepped on a clock the test owns (no wall clock: nothing here
can flake under load)."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from dronecine.config import EpisodeConfig, FlightConfig
from dronecine.live.supervisor import GEOFENCE_MARGIN_M, RULES, Status, Supervisor

FLIGHT = FlightConfig(duration_s=20.0, lost_timeout_s=1.0, lost_action_after_s=5.0, on_lost="land", at_end="rtl",
                      heartbeat_timeout_s=3.0, geofence_m=8.0)
OK = Status(t=5.0)  # filming, in OFFBOARD, fresh stream, inside the fence


# one case per row: the status that triggers it, and what must follow
ROWS = {
    "interrupted": (Status(t=5.0, interrupted=True), ("end", "rtl", False, "interrupted (Ctrl-C)")),
    "link-lost": (Status(t=5.0, heartbeat_age=3.01), ("end", None, True, "heartbeat lost for 3 s")),
    "autopilot-failsafe": (Status(t=5.0, mode="AUTO.RTL", failsafe="Low battery level!"),
                           ("end", None, True, "failsafe (Low battery level!): the mode changed to AUTO.RTL")),
    "pilot-takeover": (Status(t=5.0, mode="POSCTL"), ("end", None, True, "the mode changed to POSCTL (pilot")),
    "follow-left": (Status(t=5.0, commanding=False, mode="AUTO.LOITER", follow_mode="AUTO.FOLLOW_TARGET"),
                    ("end", None, True, "stopped following")),
    "duration": (Status(t=20.0 + 1e-6), ("end", "rtl", False, "filmed 20 s")),
    "outside-geofence": (Status(t=5.0, fence_excess_m=GEOFENCE_MARGIN_M + 0.01),
                         ("end", "hold", False, "outside the geofence")),
    "approach-stale": (Status(t=5.0, phase="approach", stream_age=1.01), ("end", "hold", False, "during the approach")),
    "stream-stale": (Status(t=5.0, stream_age=1.01), ("hold", None, False, "stream stale for 1 s: holding")),
}


def test_every_row_of_the_table_has_a_case():
    assert {r.name for r in RULES} == set(ROWS) | {"stream-lost"}


@pytest.mark.parametrize("rule", list(ROWS))
def test_each_row_fires_on_its_condition_alone(rule):
    status, (verdict, action, stop, reason) = ROWS[rule]
    d = Supervisor(FLIGHT).decide(status)
    assert (d.rule, d.verdict, d.action, d.stop_commanding) == (rule, verdict, action, stop)
    assert reason in d.reason
    assert Supervisor(FLIGHT).decide(OK).verdict == "film"  # and not without it


def test_the_rows_are_in_priority_order():
    """Several conditions at once: the first row wins (a pilot's takeover is no stream hold; a
    lost link cannot be told to land)."""
    sv = Supervisor(FLIGHT)
    assert sv.decide(Status(t=25.0, interrupted=True, heartbeat_age=9.0)).rule == "interrupted"
    assert sv.decide(Status(t=25.0, heartbeat_age=9.0, mode="POSCTL")).rule == "link-lost"
    assert sv.decide(Status(t=25.0, mode="POSCTL", stream_age=3.0)).rule == "pilot-takeover"
    assert sv.decide(Status(t=25.0, stream_age=3.0, fence_excess_m=2.0)).rule == "duration"
    assert sv.decide(Status(t=5.0, stream_age=3.0, fence_excess_m=2.0)).rule == "outside-geofence"
    # a mode change without a failsafe announced is a pilot's; with one, the autopilot's
    assert sv.decide(Status(t=5.0, mode="AUTO.RTL")).rule == "pilot-takeover"


def test_no_end_row_before_filming_for_the_filming_conditions():
    """During the approach the clock counts from the approach: the duration and the fence do not
    apply yet."""
    sv = Supervisor(FLIGHT)
    assert sv.decide(Status(t=30.0, phase="approach")).verdict == "film"
    assert sv.decide(Status(t=5.0, phase="approach", fence_excess_m=5.0)).verdict == "film"


@pytest.mark.parametrize("timeout", [0.5, 1.0, 2.5])
def test_the_stream_holds_just_past_lost_timeout_then_the_on_lost_action(timeout):
    """Stepped at 50 Hz with the stream's age growing from a last frame at t = 10 s: film while the
    age is at most --lost-timeout, hold from the first tick past it, and the --on-lost action
    ``lost_action_after_s`` after the hold began; a frame in between resumes filming."""
    flight = FlightConfig(lost_timeout_s=timeout, lost_action_after_s=5.0, on_lost="land")
    sv = Supervisor(flight)
    dt = 0.02
    verdicts = []
    for k in range(int(20 / dt)):
        t = 10.0 + k * dt
        d = sv.decide(Status(t=t, stream_age=t - 10.0))
        verdicts.append((t, d))
        if d.verdict == "end":
            break
    first_hold = next(t for t, d in verdicts if d.verdict == "hold")
    assert timeout < first_hold - 10.0 <= timeout + dt + 1e-9
    t_end, end = verdicts[-1]
    assert end.rule == "stream-lost" and end.action == "land" and end.reason.endswith(": land")
    assert t_end - first_hold == pytest.approx(5.0, abs=dt + 1e-9)
    # a fresh frame during the hold: filming again, and the next stale spell starts its own hold
    sv = Supervisor(flight)
    sv.decide(Status(t=1.0, stream_age=timeout + 0.1))
    assert sv.holding
    assert sv.decide(Status(t=3.0, stream_age=0.0)).verdict == "film" and not sv.holding
    assert sv.decide(Status(t=7.5, stream_age=timeout + 0.1)).verdict == "hold"  # 6.5 s after the first: no end


# -- the live world on it, on a clock the test owns -------------------------------------------------
class Clock:
    """A clock that moves only when read: ``step`` seconds each reading (thread-safe)."""

    def __init__(self, step: float = 0.0005) -> None:
        self.t, self.step, self._lock = 100.0, step, threading.Lock()

    def __call__(self) -> float:
        with self._lock:
            self.t += self.step
            return self.t


class Autopilot:
    """What the live world reads and sends, with the autopilot's clock the test's."""

    from dronecine.live.flavours import PX4 as flavour

    url = "stand-in"

    def __init__(self, clock: Clock) -> None:
        from types import SimpleNamespace

        self.clock = clock
        self.speed = 1e6  # the world's sleeps are this much shorter than the clock's (the test's clock)
        self.state = SimpleNamespace(armed=True, gimbal=False)
        self.mode = "OFFBOARD"
        self.modes: list[str] = []
        self.sent = 0

    def autopilot_time(self) -> float:
        return self.clock()

    def heartbeat_age(self) -> float:
        return 0.0

    def failsafe(self, since: float = 0.0) -> str | None:
        return None

    def estimate(self):
        from dronecine.records import VehicleState

        return VehicleState(0.0, np.array([2.5, 0.0, 2.2]), np.zeros(3), math.pi)

    def truth(self):
        return None

    def send_setpoint(self, *args, **kwargs) -> None:
        self.sent += 1

    def set_mode(self, name: str) -> bool:
        self.mode = name
        self.modes.append(name)
        return True


@pytest.mark.parametrize("timeout", [0.5, 1.0])
def test_the_live_world_holds_at_its_first_tick_past_lost_timeout(tmp_path, timeout):
    """One frame, then silence: the world films while the frame is at most --lost-timeout old,
    logs the hold from its first tick past it (facing the subject, the position held), and
    after lost_action_after_s asks the autopilot for the --on-lost mode."""
    from dronecine.live.flightlog import FlightLogWriter, read_flight_log
    from dronecine.live.world import LiveWorld
    from dronecine.motion.live import SkeletonReceiver

    from .conftest import t_pose
    from .test_mavlink import _send_frame, free_udp_port

    clock = Clock()
    ap = Autopilot(clock)
    flight = FlightConfig(clock="autopilot", lost_timeout_s=timeout, lost_action_after_s=2.0, on_lost="land")
    rx = SkeletonReceiver(f"udp://127.0.0.1:{free_udp_port()}", clock=clock)
    log = FlightLogWriter(tmp_path, {"config": EpisodeConfig().flight_dict()})
    try:
        world = LiveWorld(ap, rx, EpisodeConfig(), flight, log)  # type: ignore[arg-type]
        _send_frame(rx, t_pose())
        world.t0 = clock()
        world.commanding, world.phase = True, "film"
        ages = []  # the filming observations' ages (joints_age: the tick's one reading since arrival)
        while (obs := world.observe()) is not None:
            ages.append(obs.joints_age)
            assert len(ages) < 200
        assert world.end_reason == f"skeleton stream lost for {timeout + 2.0:g} s: land"
        assert ap.modes == ["AUTO.LAND"] and not world.commanding
    finally:
        rx.close()
        log.close()
    steps = read_flight_log(tmp_path).steps
    first = next(k for k, s in enumerate(steps) if s["phase"] == "hold")
    period = 1.0 / flight.control_hz
    assert ages and max(ages) <= timeout < steps[first]["age"] <= timeout + period + 0.01
    assert max(ages) > timeout - period - 0.01  # filmed until the tick before
    held = np.array([s["sent"][:3] for s in steps[first:]])
    assert np.ptp(held, axis=0).max() == 0.0  # one position held
    assert steps[-1]["t"] - steps[first]["t"] == pytest.approx(2.0, abs=period + 0.01)


@pytest.mark.parametrize("distance,refused", [(1.0, True), (1.9, True), (2.1, False), (4.0, False)])
def test_no_take_off_with_a_performer_beside_the_vehicle(distance, refused):
    """The autopilot's take-off climbs straight up, no guard flying it: with the nearest joint
    within safe distance + margin (1.5 + 0.5 m) of the vehicle, dronecine refuses to take off."""
    from dronecine.live.devices import FlightAborted
    from dronecine.live.world import LiveWorld
    from dronecine.motion.live import SkeletonReceiver

    from .conftest import t_pose
    from .test_mavlink import _send_frame, free_udp_port

    clock = Clock()
    ap = Autopilot(clock)
    ap.state.armed = False
    took_off: list[float] = []
    ap.takeoff = lambda altitude: took_off.append(altitude)  # type: ignore[attr-defined]
    ap.clock = clock  # type: ignore[assignment]
    vehicle = ap.estimate().position
    # a T-pose's nearest joint to a point on its side is a hand, 0.75 m from its centre along y
    joints = t_pose() + np.array([vehicle[0], vehicle[1] + distance + 0.75, 0.0])
    rx = SkeletonReceiver(f"udp://127.0.0.1:{free_udp_port()}", clock=clock)
    try:
        flight = FlightConfig(clock="autopilot", takeoff=True, warmup_s=0.0)
        world = LiveWorld(ap, rx, EpisodeConfig(), flight)  # type: ignore[arg-type]
        _send_frame(rx, joints)
        if refused:
            with pytest.raises(FlightAborted, match=f"a performer is {distance:.2f} m from the take-off point"):
                world.take_control()
            assert not took_off and not world.commanding
        else:
            world.take_control()
            assert took_off == [EpisodeConfig().circle.height] and world.commanding and ap.mode == "OFFBOARD"
    finally:
        rx.close()
