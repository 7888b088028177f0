"""A MAVLink autopilot, as the live world sees it: one system on a link.

:class:`MavlinkAutopilot` is the autopilot of one system id on a
:class:`~dronecine.live.mavlink_connection.MavlinkConnection`: what it reports (its
:class:`~dronecine.live.mavlink_connection.LinkState`) and what the companion sends it —
setpoints, modes, commands, parameters, the gimbal. Opened from a URL it has a link of its own and
binds to the first autopilot heard (or to ``system_id``); several autopilots on one link (PX4 SITL
instances sending to one port) are one :class:`MavlinkAutopilot` each, made with
:meth:`MavlinkAutopilot.on`. How its family names modes and takes off is its
:class:`~dronecine.live.flavours.Flavour`; :func:`hand_over` is the one way into external control.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable

import numpy as np

from dronecine.errors import OptionError
from dronecine.geometry import ned_to_zup, wrap_pi, zup_to_ned
from dronecine.live.flavours import Flavour
from dronecine.live.mavlink_connection import LinkState, MavlinkConnection
from dronecine.live.signing import Signing
from dronecine.records import VehicleState

TYPE_MASK = 0b000111000000  # SET_POSITION_TARGET_LOCAL_NED: use x y z, vx vy vz, yaw, yaw rate
TYPE_MASK_ACCEL = 0b000000000000  # ... and the acceleration too (as feed-forward)
FOLLOW_CAPABILITIES = 0b11  # FOLLOW_TARGET.est_capabilities: position and velocity


class MavlinkAutopilot:
    """The autopilot ``system_id`` (default: the first heard) on the link of ``url``.
    ``with MavlinkAutopilot(url) as ap: ap.wait_heartbeat(10)``."""

    def __init__(self, url: str, clock: Callable[[], float] = time.monotonic, speed: float | None = None,
                 signing: Signing | None = None, system_id: int | None = None,
                 link: MavlinkConnection | None = None) -> None:
        self.owns_link = link is None
        self.link = MavlinkConnection(url, clock, signing) if link is None else link
        self.url = url
        self.clock = self.link.clock
        self.speed = speed  # the autopilot clock's rate against ours, when it is known (SITL)
        self.M = self.link.M
        self.conn = self.link.conn
        self.signing = self.link.signing
        self.system_id = system_id
        # the autopilot's state on the link, bound once (read at every tick: no lookup then);
        # before it is known, an empty one
        self._state = LinkState() if system_id is None else self.link.state_of(system_id)
        self.sent_setpoints = 0

    @classmethod
    def on(cls, link: MavlinkConnection, system_id: int, speed: float | None = None) -> MavlinkAutopilot:
        """The autopilot ``system_id`` on a link shared with others (the link is the caller's to close)."""
        return cls(link.url, speed=speed, system_id=system_id, link=link)

    @property
    def state(self) -> LinkState:
        return self._state

    @property
    def refused(self) -> int:
        return self.link.refused

    @property
    def flavour(self) -> Flavour:
        return self.state.flavour

    @property
    def target(self) -> tuple[int, int]:
        """(system, component) the commands go to."""
        st = self.state
        return (self.system_id or 1, st.component if st.component is not None else 1)

    # -- link ------------------------------------------------------------------------------
    def wait_heartbeat(self, timeout: float) -> None:
        """Block until the autopilot's HEARTBEAT arrives (any autopilot's, binding to it, when no
        system id was given); an :class:`OptionError` after ``timeout``."""
        deadline = time.monotonic() + timeout
        with self.link.cond:
            while True:
                if self.system_id is None and (first := self.link.first_autopilot()) is not None:
                    self.system_id, self._state = first, self.link.state_of(first)
                if self.system_id is not None and self._state.heartbeat_at > -math.inf:
                    return
                left = deadline - time.monotonic()
                if left <= 0:
                    who = "autopilot" if self.system_id is None else f"autopilot of system id {self.system_id}"
                    raise OptionError(f"--mavlink {self.url}: no {who} HEARTBEAT within {timeout:g} s"
                                      + self.link.signing_trouble())
                self.link.cond.wait(min(left, 0.1))

    def close(self) -> None:
        """Close the link, if it is this autopilot's own."""
        if self.owns_link:
            self.link.close()

    def __enter__(self) -> MavlinkAutopilot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- what the autopilot reports ---------------------------------------------------------
    def heartbeat_age(self) -> float:
        return self.clock() - self.state.heartbeat_at

    @property
    def mode(self) -> str:
        return self.state.mode

    @property
    def in_control_mode(self) -> bool:
        return self.state.mode == self.flavour.control_mode

    def failsafe(self, since: float = -math.inf) -> str | None:
        """The autopilot's own failsafe, if it is in one: its latest status text that says so
        (PX4: "Failsafe activated", "Low battery ...") since ``since`` (our clock), or its
        heartbeat's critical state; None otherwise."""
        texts = [t for w, _, t in self.status_texts(since) if "failsafe" in t.lower() or "battery" in t.lower()]
        if texts:
            return texts[-1].strip()
        if self.state.system_status in (self.M.MAV_STATE_CRITICAL, self.M.MAV_STATE_EMERGENCY):
            return "the autopilot reports a critical state"
        return None

    def autopilot_time(self) -> float | None:
        """The autopilot's clock now (s since boot): its latest stamp, advanced by our clock at
        the known speed, never more than 0.1 s of ours beyond that stamp (lockstep SITL stalls
        when starved, and then so do we)."""
        st = self.state
        if st.boot_s is None:
            return None
        ahead = min(self.clock() - st.boot_at, 0.1)
        return st.boot_s + ahead * (self.speed or 1.0)

    def estimate(self) -> VehicleState | None:
        """The autopilot's estimate in the world frame (Z up), or None before its first one."""
        st = self.state
        if st.position_ned is None or st.velocity_ned is None:
            return None
        yaw = 0.0 if st.yaw_ned is None else wrap_pi(-st.yaw_ned)
        return VehicleState(st.estimate_boot_s, ned_to_zup(st.position_ned), ned_to_zup(st.velocity_ned), yaw)

    def truth(self) -> VehicleState | None:
        return None if self.state.truth is None else self.state.truth.copy()

    def status_texts(self, since: float = -math.inf) -> list[tuple[float, int, str]]:
        with self.link.cond:
            return [t for t in self.state.texts if t[0] > since]

    def wait_for(self, predicate, timeout: float) -> bool:
        """Block until ``predicate()`` holds (checked at every message) or ``timeout`` passes."""
        deadline = time.monotonic() + timeout
        with self.link.cond:
            while not predicate():
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self.link.cond.wait(min(left, 0.05))
        return True

    # -- commands ---------------------------------------------------------------------------
    def command(self, command: int, *params: float, timeout: float = 3.0) -> int | None:
        """COMMAND_LONG; the MAV_RESULT of its acknowledgement, or None without one."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        sent = self.clock()
        with self.link.send_lock:
            self.conn.mav.command_long_send(self.target[0], self.target[1], command, 0, *p)
        ok = self.wait_for(lambda: self.state.acks.get(command, (None, -math.inf))[1] >= sent, timeout)
        return self.state.acks[command][0] if ok else None

    def set_mode(self, name: str, timeout: float = 3.0) -> bool:
        """Ask for mode ``name`` and wait until the heartbeat reports it."""
        base, main, sub = self.flavour.modes[name]
        result = self.command(self.M.MAV_CMD_DO_SET_MODE, base, main, sub, timeout=timeout)
        if result not in (None, self.M.MAV_RESULT_ACCEPTED):
            return False
        return self.wait_for(lambda: self.state.mode == name, timeout)

    def arm(self, timeout: float = 30.0) -> bool:
        """Arm, retrying while the pre-arm checks are still failing."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.command(self.M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == self.M.MAV_RESULT_ACCEPTED:
                return self.wait_for(lambda: self.state.armed, 3.0)
            time.sleep(1.0)
        return False

    def takeoff(self, altitude: float, timeout: float = 60.0) -> None:
        """Arm and climb to ``altitude`` m (PX4: AUTO.TAKEOFF to its take-off height; ArduPilot:
        GUIDED + NAV_TAKEOFF); an :class:`OptionError` says which step failed."""
        deadline = time.monotonic() + timeout
        if not self.wait_for(lambda: self.state.position_ned is not None, timeout):
            raise OptionError(f"--mavlink {self.url}: the autopilot sends no local position (no estimate)")
        self.flavour.take_off(self, altitude, deadline)

        if not self.wait_for(lambda: self.flavour.took_off(self, altitude), max(deadline - time.monotonic(), 1.0)):
            p = self.state.position_ned
            up_m = float("nan") if p is None else -float(p[2])
            raise OptionError(f"--mavlink {self.url}: take-off did not reach {altitude:g} m within {timeout:g} s "
                              f"({up_m:.2f} m up, mode {self.mode}, armed {self.state.armed}; "
                              f"last: {self.last_text()})")
        self.flavour.after_take_off(self)

    def last_text(self) -> str:
        texts = self.status_texts()
        return texts[-1][2] if texts else "no status text"

    def param_set(self, name: str, value: float | int, timeout: float = 2.0) -> bool:
        """PARAM_SET (REAL32 for a float, INT32 byte-packed into the float field for an int)."""
        M = self.M
        if isinstance(value, int):
            wire = struct.unpack("<f", struct.pack("<i", value))[0]
            kind = M.MAV_PARAM_TYPE_INT32
        else:
            wire, kind = float(value), M.MAV_PARAM_TYPE_REAL32
        self.state.params.pop(name, None)
        with self.link.send_lock:
            self.conn.mav.param_set_send(self.target[0], self.target[1], name.encode(), wire, kind)
        return self.wait_for(lambda: name in self.state.params, timeout)

    def param_get(self, name: str, timeout: float = 2.0) -> float | None:
        """PARAM_REQUEST_READ: the parameter's value (an integer's decoded), None if it never came."""
        self.state.params.pop(name, None)
        for _ in range(3):
            with self.link.send_lock:
                self.conn.mav.param_request_read_send(self.target[0], self.target[1], name.encode(), -1)
            if self.wait_for(lambda: name in self.state.params, timeout / 3):
                return self.state.params[name]
        return None

    def request_message(self, msg_id: int, timeout: float = 2.0) -> int | None:
        return self.command(self.M.MAV_CMD_REQUEST_MESSAGE, msg_id, timeout=timeout)

    def set_message_interval(self, msg_id: int, hz: float) -> int | None:
        return self.command(self.M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)

    def wait_origin(self, tries: int = 5) -> bool:
        """Ask for the EKF origin (GPS_GLOBAL_ORIGIN) up to ``tries`` times, a second apart; whether it came."""
        for _ in range(tries):
            if self.state.origin is not None:
                return True
            self.request_message(self.M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
            if self.wait_for(lambda: self.state.origin is not None, 1.0):
                return True
        return False

    def request_streams(self, truth_hz: float = 50.0) -> None:
        """The estimate at 50 Hz, ground truth where the autopilot has it (SITL), the EKF origin
        (needed to place the truth in the local frame), and whether a gimbal is there."""
        M = self.M
        self.set_message_interval(M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 50.0)
        self.set_message_interval(M.MAVLINK_MSG_ID_ATTITUDE, 50.0)
        self.set_message_interval(M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, truth_hz)
        self.wait_origin(5)
        result = self.request_message(M.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION, timeout=1.0)
        if result != M.MAV_RESULT_ACCEPTED or not self.wait_for(lambda: self.state.gimbal is True, 1.0):
            self.state.gimbal = False

    def send_setpoint(self, position: np.ndarray, velocity: np.ndarray, yaw: float, yaw_rate: float = 0.0,
                      acceleration: np.ndarray | None = None) -> None:
        """SET_POSITION_TARGET_LOCAL_NED from a world-frame (Z up) position, velocity, heading and
        heading rate, and optionally acceleration (rate and acceleration as feed-forward to the
        autopilot's controllers: without them PX4's velocity loop trails a moving reference by
        about half a second)."""
        M = self.M
        p, v = zup_to_ned(position), zup_to_ned(velocity)
        a = zup_to_ned(acceleration) if acceleration is not None else np.zeros(3)
        yaw_ned = wrap_pi(-yaw)
        t_ms = int((self.autopilot_time() or 0.0) * 1000) & 0xFFFFFFFF
        with self.link.send_lock:
            self.conn.mav.set_position_target_local_ned_send(
                t_ms, self.target[0], self.target[1], M.MAV_FRAME_LOCAL_NED,
                TYPE_MASK if acceleration is None else TYPE_MASK_ACCEL,
                float(p[0]), float(p[1]), float(p[2]), float(v[0]), float(v[1]), float(v[2]),
                float(a[0]), float(a[1]), float(a[2]), float(yaw_ned), float(-yaw_rate))
        self.sent_setpoints += 1

    def send_gimbal_pitch(self, pitch: float) -> None:
        """Gimbal protocol v2: GIMBAL_MANAGER_SET_PITCHYAW (pitch rad, yaw locked to the vehicle)."""
        with self.link.send_lock:
            self.conn.mav.gimbal_manager_set_pitchyaw_send(self.target[0], self.target[1], 0, 0,
                                                           float(pitch), float("nan"), float("nan"), float("nan"))

    def send_follow_target(self, lat: float, lon: float, alt: float, vel_ned: np.ndarray | None = None) -> None:
        """FOLLOW_TARGET (#144): position (deg, m AMSL) and, if given, NED velocity of the target
        (otherwise NaN and ``est_capabilities`` says position only: PX4 then estimates the
        velocity from the positions itself)."""
        nan4 = [0.0] * 4
        vel = [float("nan")] * 3 if vel_ned is None else [float(v) for v in vel_ned]
        with self.link.send_lock:
            self.conn.mav.follow_target_send(
                int((self.autopilot_time() or 0.0) * 1000), FOLLOW_CAPABILITIES if vel_ned is not None else 0b1,
                int(round(lat * 1e7)), int(round(lon * 1e7)), float(alt), vel, [0.0, 0.0, 0.0], nan4,
                [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0)


def hand_over(ap: MavlinkAutopilot, warmup_s: float, send_hold: Callable[[], object], clock: Callable[[], float],
              wait: Callable[[], None]) -> bool:
    """Into external control, the one way: an autopilot accepts it only while setpoints are
    flowing (PX4 refuses OFFBOARD otherwise), so ``send_hold()`` then ``wait()`` until ``warmup_s``
    has passed on ``clock``, then ask for the flavour's control mode; whether it was granted."""
    t_end = clock() + warmup_s
    while clock() < t_end:
        send_hold()
        wait()
    return ap.set_mode(ap.flavour.control_mode)


__all__ = ["FOLLOW_CAPABILITIES", "TYPE_MASK", "TYPE_MASK_ACCEL", "MavlinkAutopilot", "hand_over"]
