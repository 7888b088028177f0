"""A MAVLink autopilot, as the live world sees it (pymavlink).

:class:`MavlinkAutopilot` opens the link (a URL as pymavlink spells it: ``udpin:HOST:PORT``,
``udpout:…``, ``tcp:HOST:PORT``, or a serial device ``/dev/ttyACM0[,BAUD]``), waits for the
autopilot's HEARTBEAT, and from then on a reader thread keeps what the autopilot reports (mode,
armed, its position/velocity/heading estimate, SIH's ground truth where it sends it, status
texts, command acknowledgements) and sends the companion's own HEARTBEAT at 1 Hz. The caller
sends setpoints, modes and commands; every send holds one lock.

Autopilots differ in how they name their modes; :class:`Flavour` holds the difference:

========  ===================  =====================================================
autopilot  external control     hold / land / return; take-off
========  ===================  =====================================================
PX4        OFFBOARD (main 6)    AUTO.LOITER / AUTO.LAND / AUTO.RTL; AUTO.TAKEOFF + arm
ArduPilot  GUIDED (copter 4)    BRAKE / LAND / RTL; GUIDED + arm + MAV_CMD_NAV_TAKEOFF
========  ===================  =====================================================

Only PX4 is tested (against the real PX4 SITL); the ArduPilot flavour follows ArduCopter's
documented custom modes and GUIDED-mode commands.

Frames: MAVLink's local frame is North-East-Down; the world is Z up with x north and y west
(:func:`~dronecine.geometry.zup_to_ned`). Ground truth (HIL_STATE_QUATERNION, geodetic) is
projected into the local frame about the EKF origin (GPS_GLOBAL_ORIGIN) the way PX4 projects.
"""

from __future__ import annotations

import math
import os
import re
import struct
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dronecine.config import SafeAction
from dronecine.errors import OptionError
from dronecine.files import atomic_output
from dronecine.geometry import geodetic_to_ned, ned_to_zup, quaternion_yaw, wrap_pi, zup_to_ned
from dronecine.records import VehicleState

os.environ.setdefault("MAVLINK20", "1")

_URL = re.compile(r"^(?P<kind>udpin|udpout|udp|tcp|tcpin):(?P<host>[A-Za-z0-9_.\-]+):(?P<port>[0-9]{1,5})$")
_SERIAL = re.compile(r"^(?P<dev>(/dev/|COM)[^,\s]+)(,(?P<baud>[0-9]+))?$")
HEARTBEAT_PERIOD = 1.0  # s, our own heartbeat
TYPE_MASK = 0b000111000000  # SET_POSITION_TARGET_LOCAL_NED: use x y z, vx vy vz, yaw, yaw rate
TYPE_MASK_ACCEL = 0b000000000000  # ... and the acceleration too (as feed-forward)
FOLLOW_CAPABILITIES = 0b11  # FOLLOW_TARGET.est_capabilities: position and velocity


def parse_mavlink_url(url: str) -> tuple[str, dict]:
    """The pymavlink device string and options of ``url``, or an :class:`OptionError`."""
    m = _URL.match(url)
    if m:
        port = int(m.group("port"))
        if not 1 <= port < 65536:
            raise OptionError(f"--mavlink {url!r}: port {port} is out of range")
        return f"{m.group('kind')}:{m.group('host')}:{port}", {}
    s = _SERIAL.match(url)
    if s:
        return s.group("dev"), {"baud": int(s.group("baud") or 57600)}
    raise OptionError(f"--mavlink {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT "
                      "or a serial device such as /dev/ttyACM0,57600")


@dataclass(frozen=True)
class Flavour:
    """How one autopilot family names and enters its modes, takes off, and leaves the vehicle safe."""

    name: str
    control_mode: str  # the mode in which it follows external setpoints
    modes: dict[str, tuple[float, float, float]]  # name -> DO_SET_MODE (base, custom main, custom sub)
    safe_modes: dict[str, str]  # SafeAction (hold / land / rtl) -> the mode that does it

    def mode_name(self, custom_mode: int) -> str:
        raise NotImplementedError

    def safe_mode(self, action: SafeAction) -> str:
        return self.safe_modes[action]

    def take_off(self, ap: MavlinkAutopilot, altitude: float, deadline: float) -> None:
        """Arm and start the climb to ``altitude`` m (an :class:`OptionError` names the step that failed)."""
        raise NotImplementedError

    def after_take_off(self, ap: MavlinkAutopilot) -> None:
        """Once at altitude: wait for the hover the flavour's take-off ends in."""

    def took_off(self, ap: MavlinkAutopilot, altitude: float) -> bool:
        """The climb is done: at ``altitude`` within 0.3 m."""
        p = ap.state.position_ned
        return p is not None and -p[2] > altitude - 0.3


class Px4Flavour(Flavour):
    def mode_name(self, custom_mode: int) -> str:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        for name, (_, m, s) in self.modes.items():
            if m == main and (s == sub or main != 4):
                return name
        return f"PX4({main},{sub})"

    def take_off(self, ap: MavlinkAutopilot, altitude: float, deadline: float) -> None:
        """AUTO.TAKEOFF to MIS_TAKEOFF_ALT, then arm."""
        ap.param_set("MIS_TAKEOFF_ALT", float(altitude))
        if not ap.set_mode("AUTO.TAKEOFF"):
            raise OptionError(f"--mavlink {ap.url}: AUTO.TAKEOFF refused (mode {ap.mode})")
        if not ap.arm(max(deadline - time.monotonic(), 1.0)):
            raise OptionError(f"--mavlink {ap.url}: arming refused: {ap.last_text()}")

    def after_take_off(self, ap: MavlinkAutopilot) -> None:
        """AUTO.TAKEOFF ends in AUTO.LOITER: wait for it, so OFFBOARD follows a hover."""
        ap.wait_for(lambda: ap.state.mode == "AUTO.LOITER", 10.0)

    def took_off(self, ap: MavlinkAutopilot, altitude: float) -> bool:
        """At altitude, or PX4 says so itself: AUTO.TAKEOFF handed over to AUTO.LOITER, at least half
        way up (its own acceptance ends the climb short of MIS_TAKEOFF_ALT: 1.68 m of 2.2 m, seen
        on SITL under load; the approach then climbs the rest)."""
        p = ap.state.position_ned
        return super().took_off(ap, altitude) or (
            p is not None and ap.state.armed and ap.state.mode == "AUTO.LOITER" and -p[2] > 0.5 * altitude)


class ArduPilotFlavour(Flavour):
    def mode_name(self, custom_mode: int) -> str:
        for name, (_, m, _) in self.modes.items():
            if m == custom_mode:
                return name
        return f"ArduCopter({custom_mode})"

    def take_off(self, ap: MavlinkAutopilot, altitude: float, deadline: float) -> None:
        """GUIDED, arm, MAV_CMD_NAV_TAKEOFF."""
        if not ap.set_mode("GUIDED") or not ap.arm(max(deadline - time.monotonic(), 1.0)):
            raise OptionError(f"--mavlink {ap.url}: GUIDED + arm refused: {ap.last_text()}")
        ap.command(ap.M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude)


_CUSTOM = 1.0  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
PX4 = Px4Flavour("PX4", "OFFBOARD", {
    "MANUAL": (_CUSTOM, 1, 0), "ALTCTL": (_CUSTOM, 2, 0), "POSCTL": (_CUSTOM, 3, 0),
    "AUTO.TAKEOFF": (_CUSTOM, 4, 2), "AUTO.LOITER": (_CUSTOM, 4, 3), "AUTO.MISSION": (_CUSTOM, 4, 4),
    "AUTO.RTL": (_CUSTOM, 4, 5), "AUTO.LAND": (_CUSTOM, 4, 6), "AUTO.FOLLOW_TARGET": (_CUSTOM, 4, 8),
    "AUTO.READY": (_CUSTOM, 4, 1), "AUTO.PRECLAND": (_CUSTOM, 4, 9),
    "ACRO": (_CUSTOM, 5, 0), "OFFBOARD": (_CUSTOM, 6, 0), "STABILIZED": (_CUSTOM, 7, 0),
}, {"hold": "AUTO.LOITER", "land": "AUTO.LAND", "rtl": "AUTO.RTL"})
ARDUPILOT = ArduPilotFlavour("ArduPilot", "GUIDED", {
    "STABILIZE": (_CUSTOM, 0, 0), "ALT_HOLD": (_CUSTOM, 2, 0), "AUTO": (_CUSTOM, 3, 0), "GUIDED": (_CUSTOM, 4, 0),
    "LOITER": (_CUSTOM, 5, 0), "RTL": (_CUSTOM, 6, 0), "LAND": (_CUSTOM, 9, 0), "BRAKE": (_CUSTOM, 17, 0),
    "FOLLOW": (_CUSTOM, 23, 0),
}, {"hold": "BRAKE", "land": "LAND", "rtl": "RTL"})


@dataclass
class LinkState:
    """What the reader thread last heard (monotonic wall-clock stamps)."""

    heartbeat_at: float = -math.inf
    mode: str = "?"
    armed: bool = False
    landed_state: int = 0  # MAV_LANDED_STATE (0 unknown, 1 on ground, 2 in air, 3 taking off, 4 landing)
    position_ned: np.ndarray | None = None
    velocity_ned: np.ndarray | None = None
    yaw_ned: float | None = None
    estimate_boot_s: float = 0.0
    estimate_at: float = -math.inf
    truth: VehicleState | None = None
    truth_at: float = -math.inf
    origin: tuple[float, float, float] | None = None  # lat, lon (deg), alt (m AMSL)
    boot_s: float | None = None  # the autopilot's clock at its latest message
    boot_at: float = -math.inf  # when that message arrived
    prearm_ok: bool = False
    texts: deque = field(default_factory=lambda: deque(maxlen=50))  # (wall, severity, text)
    acks: dict = field(default_factory=dict)  # command -> (result, wall)
    params: dict = field(default_factory=dict)  # name -> value
    gimbal: bool | None = None  # None: not asked; False: the autopilot reports none
    gimbal_pitch: float | None = None  # rad, reported by a gimbal device
    mode_changes: list = field(default_factory=list)  # (wall, mode)
    system_status: int = 0  # HEARTBEAT.system_status (MAV_STATE): CRITICAL or EMERGENCY in a failsafe


SIGNING_EPOCH = 1420070400.0  # 2015-01-01 00:00:00 UTC: MAVLink 2 signing timestamps count from it
SIGNING_TICK_S = 1e-5  # in units of 10 microseconds


@dataclass
class Signing:
    """MAVLink 2 signing with the key in ``path`` (``--mavlink-key``): the key, and its timestamp
    kept between flights in ``<path>.timestamp`` (the signing specification: a link's timestamps
    never go back, so a restarted ground station starts above the last one it used)."""

    path: Path
    key: bytes
    link_id: int = 0

    @property
    def timestamp_file(self) -> Path:
        return self.path.with_name(self.path.name + ".timestamp")

    def initial_timestamp(self) -> int:
        now = int((time.time() - SIGNING_EPOCH) / SIGNING_TICK_S)
        try:
            kept = int(self.timestamp_file.read_text(encoding="ascii").strip())
        except (OSError, ValueError):
            kept = 0
        return max(now, kept + 1)

    def keep_timestamp(self, timestamp: int) -> None:
        try:
            with atomic_output(self.timestamp_file) as fh:
                fh.write(f"{timestamp}\n")
        except OSError:
            pass  # a read-only key folder: the next flight starts from the clock, still above this one


class MavlinkAutopilot:
    """The link to one autopilot. ``with MavlinkAutopilot(url) as ap: ap.wait_heartbeat(10)``."""

    def __init__(self, url: str, clock=time.monotonic, speed: float | None = None,
                 signing: Signing | None = None) -> None:
        from pymavlink import mavutil

        self.url = url
        device, opts = parse_mavlink_url(url)
        self.clock = clock
        self.speed = speed  # the autopilot clock's rate against ours, when it is known (SITL)
        self.M = mavutil.mavlink
        try:
            self.conn = mavutil.mavlink_connection(device, source_system=255, source_component=190,
                                                   dialect="common", autoreconnect=False, **opts)
        except OSError as exc:
            raise OptionError(f"--mavlink {url}: {exc.strerror or exc}") from None
        except Exception as exc:  # pymavlink raises bare exceptions for unresolvable hosts and the like
            raise OptionError(f"--mavlink {url}: {exc}") from None
        self.signing = signing
        self.refused = 0  # incoming messages refused for want of a good signature
        if signing is not None:  # MAVLink 2 signing: ours signed, theirs checked, unsigned ones refused
            def refuse(mav, msg_id: int) -> bool:
                self.refused += 1
                return False

            self.conn.setup_signing(signing.key, sign_outgoing=True, allow_unsigned_callback=refuse,
                                    initial_timestamp=signing.initial_timestamp(), link_id=signing.link_id)
        self.state = LinkState()
        self.flavour: Flavour = PX4
        self.target = (1, 1)
        self._send = threading.Lock()
        self._cond = threading.Condition()
        self._running = True
        self._last_hb_sent = -math.inf
        self.sent_setpoints = 0
        self._thread = threading.Thread(target=self._run, name=f"mavlink-{url}", daemon=True)
        self._thread.start()

    # -- link ------------------------------------------------------------------------------
    def wait_heartbeat(self, timeout: float) -> None:
        """Block until an autopilot's HEARTBEAT arrives; an :class:`OptionError` after ``timeout``."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self.state.heartbeat_at == -math.inf:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise OptionError(f"--mavlink {self.url}: no autopilot HEARTBEAT within {timeout:g} s"
                                      + self._signing_trouble())
                self._cond.wait(min(left, 0.1))

    def _run(self) -> None:
        M = self.M
        while self._running:
            now = self.clock()
            if now - self._last_hb_sent >= HEARTBEAT_PERIOD:
                self._last_hb_sent = now
                self._heartbeat()
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.02)
            except OSError:
                if not self._running:
                    break
                time.sleep(0.02)
                continue
            except Exception:  # a corrupt packet pymavlink could not frame
                continue
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "BAD_DATA":
                continue
            now = self.clock()
            st = self.state
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            with self._cond:
                if kind == "HEARTBEAT":
                    if msg.autopilot == M.MAV_AUTOPILOT_INVALID or msg.type == M.MAV_TYPE_GCS:
                        continue
                    if st.heartbeat_at == -math.inf:
                        self.flavour = ARDUPILOT if msg.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA else PX4
                        self.target = (src[0], src[1])
                    if src != self.target:
                        continue
                    st.heartbeat_at = now
                    mode = self.flavour.mode_name(msg.custom_mode)
                    if mode != st.mode:
                        st.mode_changes.append((now, mode))
                    st.mode = mode
                    st.armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                    st.system_status = int(msg.system_status)
                    self._cond.notify_all()
                    continue
                if src[0] != self.target[0]:
                    continue
                if kind == "LOCAL_POSITION_NED":
                    st.position_ned = np.array([msg.x, msg.y, msg.z])
                    st.velocity_ned = np.array([msg.vx, msg.vy, msg.vz])
                    st.estimate_boot_s = msg.time_boot_ms / 1000.0
                    st.estimate_at = now
                    self._tick(msg.time_boot_ms / 1000.0, now)
                elif kind == "ATTITUDE":
                    st.yaw_ned = float(msg.yaw)
                    self._tick(msg.time_boot_ms / 1000.0, now)
                elif kind == "SYSTEM_TIME":
                    self._tick(msg.time_boot_ms / 1000.0, now)
                elif kind == "HIL_STATE_QUATERNION":
                    if st.origin is not None:
                        st.truth = self._truth(msg, st.origin)
                        st.truth_at = now
                elif kind == "GPS_GLOBAL_ORIGIN":
                    st.origin = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
                elif kind == "EXTENDED_SYS_STATE":
                    st.landed_state = int(msg.landed_state)
                elif kind == "SYS_STATUS":
                    bit = M.MAV_SYS_STATUS_PREARM_CHECK
                    st.prearm_ok = bool(msg.onboard_control_sensors_health & bit)
                elif kind == "COMMAND_ACK":
                    st.acks[int(msg.command)] = (int(msg.result), now)
                elif kind == "STATUSTEXT":
                    st.texts.append((now, int(msg.severity), str(msg.text)))
                elif kind == "PARAM_VALUE":  # integers arrive byte-packed in the float field
                    raw = float(msg.param_value)
                    st.params[str(msg.param_id)] = raw if int(msg.param_type) == M.MAV_PARAM_TYPE_REAL32 else \
                        float(struct.unpack("<i", struct.pack("<f", raw))[0])
                elif kind == "GIMBAL_MANAGER_INFORMATION":
                    st.gimbal = True
                elif kind == "GIMBAL_DEVICE_ATTITUDE_STATUS":
                    w, x, y, z = msg.q
                    st.gimbal_pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
                self._cond.notify_all()

    def _tick(self, boot_s: float, now: float) -> None:
        st = self.state
        if st.boot_s is None or boot_s >= st.boot_s:
            st.boot_s, st.boot_at = boot_s, now

    def _truth(self, msg, origin: tuple[float, float, float]) -> VehicleState:
        north, east = geodetic_to_ned(msg.lat * 1e-7, msg.lon * 1e-7, origin[:2])
        down = -(msg.alt * 1e-3 - origin[2])
        pos = ned_to_zup(np.array([north, east, down]))
        vel = ned_to_zup(np.array([msg.vx, msg.vy, msg.vz]) * 0.01)
        yaw = wrap_pi(-quaternion_yaw(tuple(msg.attitude_quaternion)))
        return VehicleState(msg.time_usec * 1e-6, pos, vel, yaw)

    def _heartbeat(self) -> None:
        M = self.M
        with self._send:
            try:
                self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
            except OSError:
                pass

    def _signing_trouble(self) -> str:
        """Why no message got through a signed link, when that is why."""
        if self.signing is None:
            return ""
        sig = self.conn.mav.signing
        bad = int(sig.badsig_count)
        unsigned = max(self.refused - bad, 0)
        if bad:
            return (f": the autopilot signs with another key ({bad} messages with a bad signature refused; "
                    f"--mavlink-key {self.signing.path})")
        if unsigned:
            return (f": the autopilot does not sign ({unsigned} unsigned messages refused; enable MAVLink 2 signing "
                    f"on it with this key, or fly without --mavlink-key)")
        return ""

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=1.0)
        if self.signing is not None:  # the signing specification: timestamps never go back, across flights too
            self.signing.keep_timestamp(int(self.conn.mav.signing.timestamp))
        try:
            self.conn.close()
        except OSError:
            pass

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
        with self._cond:
            return [t for t in self.state.texts if t[0] > since]

    def wait_for(self, predicate, timeout: float) -> bool:
        """Block until ``predicate()`` holds (checked at every message) or ``timeout`` passes."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not predicate():
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.05))
        return True

    # -- commands ---------------------------------------------------------------------------
    def command(self, command: int, *params: float, timeout: float = 3.0) -> int | None:
        """COMMAND_LONG; the MAV_RESULT of its acknowledgement, or None without one."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        sent = self.clock()
        with self._send:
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
        with self._send:
            self.conn.mav.param_set_send(self.target[0], self.target[1], name.encode(), wire, kind)
        return self.wait_for(lambda: name in self.state.params, timeout)

    def param_get(self, name: str, timeout: float = 2.0) -> float | None:
        """PARAM_REQUEST_READ: the parameter's value (an integer's decoded), None if it never came."""
        self.state.params.pop(name, None)
        for _ in range(3):
            with self._send:
                self.conn.mav.param_request_read_send(self.target[0], self.target[1], name.encode(), -1)
            if self.wait_for(lambda: name in self.state.params, timeout / 3):
                return self.state.params[name]
        return None

    def request_message(self, msg_id: int, timeout: float = 2.0) -> int | None:
        return self.command(self.M.MAV_CMD_REQUEST_MESSAGE, msg_id, timeout=timeout)

    def set_message_interval(self, msg_id: int, hz: float) -> int | None:
        return self.command(self.M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)

    def request_streams(self, truth_hz: float = 50.0) -> None:
        """The estimate at 50 Hz, ground truth where the autopilot has it (SITL), the EKF origin
        (needed to place the truth in the local frame), and whether a gimbal is there."""
        M = self.M
        self.set_message_interval(M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 50.0)
        self.set_message_interval(M.MAVLINK_MSG_ID_ATTITUDE, 50.0)
        self.set_message_interval(M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, truth_hz)
        for _ in range(5):
            self.request_message(M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
            if self.wait_for(lambda: self.state.origin is not None, 1.0):
                break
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
        with self._send:
            self.conn.mav.set_position_target_local_ned_send(
                t_ms, self.target[0], self.target[1], M.MAV_FRAME_LOCAL_NED,
                TYPE_MASK if acceleration is None else TYPE_MASK_ACCEL,
                float(p[0]), float(p[1]), float(p[2]), float(v[0]), float(v[1]), float(v[2]),
                float(a[0]), float(a[1]), float(a[2]), float(yaw_ned), float(-yaw_rate))
        self.sent_setpoints += 1

    def send_gimbal_pitch(self, pitch: float) -> None:
        """Gimbal protocol v2: GIMBAL_MANAGER_SET_PITCHYAW (pitch rad, yaw locked to the vehicle)."""
        with self._send:
            self.conn.mav.gimbal_manager_set_pitchyaw_send(self.target[0], self.target[1], 0, 0,
                                                           float(pitch), float("nan"), float("nan"), float("nan"))

    def send_follow_target(self, lat: float, lon: float, alt: float, vel_ned: np.ndarray | None = None) -> None:
        """FOLLOW_TARGET (#144): position (deg, m AMSL) and, if given, NED velocity of the target
        (otherwise NaN and ``est_capabilities`` says position only: PX4 then estimates the
        velocity from the positions itself)."""
        nan4 = [0.0] * 4
        vel = [float("nan")] * 3 if vel_ned is None else [float(v) for v in vel_ned]
        with self._send:
            self.conn.mav.follow_target_send(
                int((self.autopilot_time() or 0.0) * 1000), FOLLOW_CAPABILITIES if vel_ned is not None else 0b1,
                int(round(lat * 1e7)), int(round(lon * 1e7)), float(alt), vel, [0.0, 0.0, 0.0], nan4,
                [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0)
