"""One MAVLink link and the autopilots on it (pymavlink), told apart by their system id.

:class:`MavlinkConnection` opens the link (a URL as pymavlink spells it: ``udpin:HOST:PORT``,
``udpout:…``, ``tcp:HOST:PORT``, or a serial device ``/dev/ttyACM0[,BAUD]``), signs it where a key
is given, and from then on a reader thread keeps what every autopilot on it reports — mode,
armed, its position/velocity/heading estimate, SIH's ground truth where it sends it, status texts,
command acknowledgements — in one :class:`LinkState` per system id, and sends the companion's own
HEARTBEAT at 1 Hz. Each message type has one handler (``_on_<TYPE>``), as MAVSDK has one per
message. An autopilot is known from its first HEARTBEAT (its component, its flavour); until then
its other messages are not kept. Several PX4 SITL instances of 10 and above send their API link to
one port (14549): one connection serves them all, one :class:`~dronecine.live.mavlink.MavlinkAutopilot`
per system id.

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
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dronecine.errors import OptionError
from dronecine.geometry import geodetic_to_ned, ned_to_zup, quaternion_yaw, wrap_pi
from dronecine.live.flavours import PX4, Flavour, flavour_of
from dronecine.live.signing import Signing
from dronecine.records import VehicleState

os.environ.setdefault("MAVLINK20", "1")

_URL = re.compile(r"^(?P<kind>udpin|udpout|udp|tcp|tcpin):(?P<host>[A-Za-z0-9_.\-]+):(?P<port>[0-9]{1,5})$")
_SERIAL = re.compile(r"^(?P<dev>(/dev/|COM)[^,\s]+)(,(?P<baud>[0-9]+))?$")
HEARTBEAT_PERIOD = 1.0  # s, our own heartbeat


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
    component: int | None = None  # the autopilot's component (its first HEARTBEAT's)
    flavour: Flavour = PX4


class MavlinkConnection:
    """The link of ``url`` and a :class:`LinkState` per autopilot on it (by system id)."""

    def __init__(self, url: str, clock: Callable[[], float] = time.monotonic, signing: Signing | None = None) -> None:
        from pymavlink import mavutil

        self.url = url
        device, opts = parse_mavlink_url(url)
        self.clock = clock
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
        self.states: dict[int, LinkState] = {}  # by system id, in the order their heartbeats came
        self.send_lock = threading.Lock()
        self.cond = threading.Condition()
        self._running = True
        self._last_hb_sent = -math.inf
        self._handlers: dict[str, Callable[[LinkState, object, float], None]] = {
            "LOCAL_POSITION_NED": self._on_local_position_ned, "ATTITUDE": self._on_attitude,
            "SYSTEM_TIME": self._on_system_time, "HIL_STATE_QUATERNION": self._on_hil_state_quaternion,
            "GPS_GLOBAL_ORIGIN": self._on_gps_global_origin, "EXTENDED_SYS_STATE": self._on_extended_sys_state,
            "SYS_STATUS": self._on_sys_status, "COMMAND_ACK": self._on_command_ack, "STATUSTEXT": self._on_statustext,
            "PARAM_VALUE": self._on_param_value, "GIMBAL_MANAGER_INFORMATION": self._on_gimbal_manager_information,
            "GIMBAL_DEVICE_ATTITUDE_STATUS": self._on_gimbal_device_attitude_status,
        }
        self._thread = threading.Thread(target=self._run, name=f"mavlink-{url}", daemon=True)
        self._thread.start()

    def state_of(self, system_id: int) -> LinkState:
        """The state of autopilot ``system_id`` (kept from its first HEARTBEAT on)."""
        with self.cond:
            return self.states.setdefault(system_id, LinkState())

    def first_autopilot(self) -> int | None:
        """The system id of the first autopilot heard, None before any."""
        with self.cond:
            heard = [sid for sid, st in self.states.items() if st.heartbeat_at > -math.inf]
        return heard[0] if heard else None

    def autopilots(self) -> list[int]:
        """The system ids of every autopilot heard so far, ascending."""
        with self.cond:
            return sorted(sid for sid, st in self.states.items() if st.heartbeat_at > -math.inf)

    def send(self, fn: Callable[..., object], *args: object) -> None:
        """``fn(*args)`` (a ``conn.mav.*_send``) under the one send lock."""
        with self.send_lock:
            fn(*args)

    # -- the reader ----------------------------------------------------------------------------
    def _run(self) -> None:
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
            with self.cond:
                if kind == "HEARTBEAT":
                    self._on_heartbeat(msg, now)
                else:
                    st = self.states.get(msg.get_srcSystem())
                    handler = self._handlers.get(kind)
                    if st is None or st.component is None or handler is None:
                        continue
                    handler(st, msg, now)
                self.cond.notify_all()

    def _on_heartbeat(self, msg, now: float) -> None:
        M = self.M
        if msg.autopilot == M.MAV_AUTOPILOT_INVALID or msg.type == M.MAV_TYPE_GCS:
            return
        st = self.states.setdefault(msg.get_srcSystem(), LinkState())
        if st.component is None:  # the autopilot's first heartbeat: its component and its kind
            st.component = msg.get_srcComponent()
            st.flavour = flavour_of(msg.autopilot)
        if msg.get_srcComponent() != st.component:
            return  # another component of that system (a camera, a gimbal)
        st.heartbeat_at = now
        mode = st.flavour.mode_name(msg.custom_mode)
        if mode != st.mode:
            st.mode_changes.append((now, mode))
        st.mode = mode
        st.armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        st.system_status = int(msg.system_status)

    def _on_local_position_ned(self, st: LinkState, msg, now: float) -> None:
        st.position_ned = np.array([msg.x, msg.y, msg.z])
        st.velocity_ned = np.array([msg.vx, msg.vy, msg.vz])
        st.estimate_boot_s = msg.time_boot_ms / 1000.0
        st.estimate_at = now
        _tick(st, msg.time_boot_ms / 1000.0, now)

    def _on_attitude(self, st: LinkState, msg, now: float) -> None:
        st.yaw_ned = float(msg.yaw)
        _tick(st, msg.time_boot_ms / 1000.0, now)

    def _on_system_time(self, st: LinkState, msg, now: float) -> None:
        _tick(st, msg.time_boot_ms / 1000.0, now)

    def _on_hil_state_quaternion(self, st: LinkState, msg, now: float) -> None:
        if st.origin is not None:
            st.truth = _truth(msg, st.origin)
            st.truth_at = now

    def _on_gps_global_origin(self, st: LinkState, msg, now: float) -> None:
        st.origin = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)

    def _on_extended_sys_state(self, st: LinkState, msg, now: float) -> None:
        st.landed_state = int(msg.landed_state)

    def _on_sys_status(self, st: LinkState, msg, now: float) -> None:
        st.prearm_ok = bool(msg.onboard_control_sensors_health & self.M.MAV_SYS_STATUS_PREARM_CHECK)

    def _on_command_ack(self, st: LinkState, msg, now: float) -> None:
        st.acks[int(msg.command)] = (int(msg.result), now)

    def _on_statustext(self, st: LinkState, msg, now: float) -> None:
        st.texts.append((now, int(msg.severity), str(msg.text)))

    def _on_param_value(self, st: LinkState, msg, now: float) -> None:
        raw = float(msg.param_value)  # integers arrive byte-packed in the float field
        st.params[str(msg.param_id)] = raw if int(msg.param_type) == self.M.MAV_PARAM_TYPE_REAL32 else \
            float(struct.unpack("<i", struct.pack("<f", raw))[0])

    def _on_gimbal_manager_information(self, st: LinkState, msg, now: float) -> None:
        st.gimbal = True

    def _on_gimbal_device_attitude_status(self, st: LinkState, msg, now: float) -> None:
        w, x, y, z = msg.q
        st.gimbal_pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))

    def _heartbeat(self) -> None:
        M = self.M
        with self.send_lock:
            try:
                self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
            except OSError:
                pass

    def signing_trouble(self) -> str:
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


def _tick(st: LinkState, boot_s: float, now: float) -> None:
    """The autopilot's clock at its latest timed message, and when that arrived."""
    if st.boot_s is None or boot_s >= st.boot_s:
        st.boot_s, st.boot_at = boot_s, now


def _truth(msg, origin: tuple[float, float, float]) -> VehicleState:
    north, east = geodetic_to_ned(msg.lat * 1e-7, msg.lon * 1e-7, origin[:2])
    down = -(msg.alt * 1e-3 - origin[2])
    pos = ned_to_zup(np.array([north, east, down]))
    vel = ned_to_zup(np.array([msg.vx, msg.vy, msg.vz]) * 0.01)
    yaw = wrap_pi(-quaternion_yaw(tuple(msg.attitude_quaternion)))
    return VehicleState(msg.time_usec * 1e-6, pos, vel, yaw)


__all__ = ["HEARTBEAT_PERIOD", "LinkState", "MavlinkConnection", "parse_mavlink_url"]
