"""A live crew: several autopilots flown from one process over one skeleton stream.

Each drone is its own :class:`~dronecine.live.world.LiveWorld` — its link, its supervisor and its
fail-safes, its take-off, approach and filming — flown in a thread of its own by
:func:`~dronecine.live.flight.run_flight`; what they share is the skeleton receiver (one stream
for every drone, on the loop clock of drone 0) and the :class:`CrewBoard`, where each drone is
told from its link (:func:`tell_from_links`, from before its take-off until the last drone has
ended) and says at every tick how far it trails its setpoint, so that the others' guards keep
clear of it (:mod:`dronecine.separation`).

**Frames.** Each autopilot navigates in a local frame of its own, centred on its own EKF origin
(GPS_GLOBAL_ORIGIN); two vehicles switched on metres apart have local origins metres apart, and
nothing may assume they coincide. The crew frame is drone 0's local frame; drone k's local origin
sits in it at :func:`origin_offsets`' offset (the geodetic difference of the two origins,
projected as PX4 projects: north, east, and up the difference of the origins' altitudes). The
sensor's calibrated pose is given in the crew frame; each drone reads the skeleton in its own
local frame (the pose moved by the drone's offset) and is told of the others in it.

**A drone that is lost** (its link silent) stops being told of. The others keep it as an obstacle
at its last position, no longer moving, its uncertainty growing with the age of what it was last
told: as far as it could have flown, from its last speed accelerating at the airframe's limit up
to its top speed, until its autopilot holds it (``flight.peer_hold_after_s``: PX4's offboard-loss
timeout and its reaction), and then its stopping distance from there (:func:`lost_reach`). A drone's
take-off waits for the drones before it to be in the air and is refused within the separation of
anyone (a performer, or a drone); filming begins when every drone still flying has settled at its
start pose.

**The live editor** (:func:`edit_from_monitors`): each drone puts its camera's monitor on the board
at every filming tick (:mod:`dronecine.monitor`: its viewpoint error, framing and drones in view by
its own knowledge), and the crew's editor cuts on them at the camera's frames
(:class:`~dronecine.editing.Cutter`); a camera silent for ``FRESH_S`` or out of the flight is never
live, so the others go on filming and cutting when one is lost.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from dronecine.config import AirframeLimits
from dronecine.editing import Cutter
from dronecine.geometry import geodetic_to_ned
from dronecine.live.devices import FlightAborted
from dronecine.live.mavlink import MavlinkAutopilot
from dronecine.monitor import MonitorReading
from dronecine.records import PeerState, VehicleState
from dronecine.start_pose import start_turn

FRESH_S = 0.5  # s: a peer's word older than this is a lost drone's (kept still, its velocity not trusted)


def origin_offsets(autopilots: Sequence[MavlinkAutopilot]) -> list[np.ndarray]:
    """Where each autopilot's local origin lies in the crew frame (drone 0's local frame; Z up,
    x north, y west), from their GPS origins; a one-line error names one that sent none."""
    origins = []
    for k, ap in enumerate(autopilots):
        if ap.state.origin is None:
            raise FlightAborted(f"--mavlink {ap.url} (drone {k}, system id {ap.system_id}): no GPS origin "
                                "(GPS_GLOBAL_ORIGIN) yet; the crew's positions cannot be related without it")
        origins.append(ap.state.origin)
    lat0, lon0, alt0 = origins[0]
    offsets = []
    for lat, lon, alt in origins:
        north, east = geodetic_to_ned(lat, lon, (lat0, lon0))
        offsets.append(np.array([north, -east, alt - alt0]))  # Z up, y west
    return offsets


def lost_reach(age: float, speed: float, airframe: AirframeLimits, hold_after_s: float) -> float:
    """How far (m) a drone last told of ``age`` s ago, flying at ``speed``, may be from where it was:
    speeding up at the airframe's acceleration to its top speed until its autopilot holds it
    (``hold_after_s``), then braking to a stop."""
    a, top = airframe.max_accel_xy, airframe.max_speed_xy
    t = min(age, hold_after_s)
    v0 = min(speed, top)
    ramp = min(t, (top - v0) / a)  # the time it can still speed up
    v1 = v0 + a * ramp
    flown = v0 * ramp + 0.5 * a * ramp * ramp + v1 * (t - ramp)
    return flown + (v1 * v1 / (2.0 * a) if age > hold_after_s else 0.0)


@dataclass
class _Said:
    """What a drone last said of itself, in the crew frame, on the loop clock."""

    t: float
    position: np.ndarray
    velocity: np.ndarray
    tracking_error_m: float
    truth: np.ndarray | None  # its true position where the autopilot reports one (SIH)
    view_quality: float = 0.0  # its viewpoint by its own map (0..1)


class CrewBoard:
    """Each drone's last word of itself, in the crew frame; thread-safe. ``offsets[k]`` is drone
    k's local origin in the crew frame; ``airframe`` and ``hold_after_s`` bound how far a silent drone can
    have flown (:func:`lost_reach`)."""

    def __init__(self, offsets: Sequence[np.ndarray], airframe: AirframeLimits, hold_after_s: float,
                 clock: Callable[[], float]) -> None:
        self.offsets = [np.asarray(o, dtype=float) for o in offsets]
        self.airframe = airframe
        self.hold_after_s = hold_after_s
        self.clock = clock
        self.interrupted = False  # Ctrl-C or SIGTERM: every drone ends with its --at-end action
        self._said: dict[int, _Said] = {}
        self._monitors: dict[int, tuple[float, MonitorReading]] = {}  # (the clock when told, the reading)
        self._airborne: set[int] = set()
        self._ready: set[int] = set()
        self._out: set[int] = set()
        self._lock = threading.Lock()

    @property
    def size(self) -> int:
        return len(self.offsets)

    def member(self, drone: int) -> CrewMember:
        return CrewMember(self, drone)

    def say(self, drone: int, own: VehicleState, truth: VehicleState | None,
            tracking_error_m: float | None = None, view_quality: float | None = None) -> None:
        """Where drone ``drone`` is now (its estimate, and its truth where known), in its own local
        frame; how far it trails its setpoint and how good its viewpoint is by its own map (None:
        as it last said)."""
        o = self.offsets[drone]
        with self._lock:
            last = self._said.get(drone)
            if tracking_error_m is None:
                tracking_error_m = 0.0 if last is None else last.tracking_error_m
            if view_quality is None:
                view_quality = 0.0 if last is None else last.view_quality
            self._said[drone] = _Said(self.clock(), own.position + o, own.velocity.copy(), tracking_error_m,
                                      None if truth is None else truth.position + o, view_quality)

    def peers(self, drone: int) -> tuple[PeerState, ...]:
        """The other drones in drone ``drone``'s local frame; a silent one still, its uncertainty grown."""
        now, o = self.clock(), self.offsets[drone]
        with self._lock:
            said = sorted(self._said.items())
        peers = []
        for k, s in said:
            if k == drone:
                continue
            age = max(now - s.t, 0.0)
            lost = age > FRESH_S  # its link is silent (one out of the flight is told of from its link)
            velocity = np.zeros(3) if lost else s.velocity
            grown = s.tracking_error_m + (lost_reach(age, float(np.hypot(*s.velocity[:2])), self.airframe,
                                                     self.hold_after_s) if lost else 0.0)
            peers.append(PeerState(k, s.position - o, velocity, grown, 0.0 if lost else s.view_quality))
        return tuple(peers)

    def monitor(self, drone: int, reading: MonitorReading) -> None:
        """What drone ``drone``'s camera shows now, by its own knowledge (:mod:`dronecine.monitor`)."""
        with self._lock:
            self._monitors[drone] = (self.clock(), reading)

    def monitors(self) -> list[MonitorReading | None]:
        """Every camera's latest monitor reading; None for one out of the flight or silent for
        ``FRESH_S`` (never cut to)."""
        now = self.clock()
        with self._lock:
            told, out = dict(self._monitors), set(self._out)
        return [None if k in out or k not in told or now - told[k][0] > FRESH_S else told[k][1]
                for k in range(self.size)]

    def true_positions(self, drone: int) -> np.ndarray | None:
        """The other drones' true positions in drone ``drone``'s local frame (None: no truth known)."""
        o = self.offsets[drone]
        with self._lock:
            truths = [s.truth for k, s in sorted(self._said.items()) if k != drone]
        if not truths or any(t is None for t in truths):
            return None
        return np.array([t - o for t in truths if t is not None])

    def nearest_drone(self, drone: int, position: np.ndarray) -> tuple[int, float] | None:
        """The other drone horizontally nearest ``position`` (drone ``drone``'s frame), and how far
        it may be at the nearest (its uncertainty taken off); None before any has spoken."""
        best = None
        for p in self.peers(drone):
            d = float(np.hypot(*(p.position[:2] - position[:2]))) - p.tracking_error_m
            if best is None or d < best[1]:
                best = (p.drone, d)
        return best

    # -- the crew's phases
    def airborne(self, drone: int) -> None:
        with self._lock:
            self._airborne.add(drone)

    def may_take_off(self, drone: int) -> bool:
        """Take-off is staggered: every drone before this one is in the air (or out of the flight)."""
        with self._lock:
            return all(k in self._airborne or k in self._out for k in range(drone))

    def ready(self, drone: int) -> None:
        with self._lock:
            self._ready.add(drone)

    def all_ready(self) -> bool:
        """Every drone still in the flight has settled at its start pose."""
        with self._lock:
            return all(k in self._ready or k in self._out for k in range(self.size))

    def flying(self) -> bool:
        """Some drone is still in the flight."""
        with self._lock:
            return len(self._out) < self.size

    def out(self, drone: int) -> None:
        """Drone ``drone`` has left the flight (it ended, aborted, or was lost): the others stop
        waiting for it, and keep clear of where it was."""
        with self._lock:
            self._out.add(drone)


def tell_from_links(board: CrewBoard, autopilots: Sequence[MavlinkAutopilot], period: float,
                    heartbeat_timeout_s: float, until: Callable[[], bool]) -> None:
    """Tell ``board`` every ``period`` seconds where each drone's autopilot says it is, while its
    link is up (a heartbeat within ``heartbeat_timeout_s``), until ``until()``: a drone taking off,
    handing over, landing or out of the flight is kept clear of as one filming is."""
    while not until():
        for k, ap in enumerate(autopilots):
            est = ap.estimate()
            if est is not None and ap.heartbeat_age() <= heartbeat_timeout_s:
                board.say(k, est, ap.truth())
        time.sleep(period)


def edit_from_monitors(board: CrewBoard, cutter: Cutter, period: float, until: Callable[[], bool],
                       log: Callable[[dict], None] | None = None, status: Callable[[dict], None] | None = None) -> None:
    """The crew's live editor: every ``period`` seconds (a camera frame) until ``until()``, once a
    camera has told its monitor, the live camera cut by ``cutter`` on every camera's monitor; each
    frame to ``log`` (``wall``: the monotonic clock the flight logs keep, ``live``, every camera's
    ``[error_deg, framed, drone_in_view]`` or None; ``t``: the newest monitor's time, s from the
    start of filming), and each cut to ``status`` as an event."""
    live = -1
    while not until():
        readings = board.monitors()
        if any(r is not None for r in readings):
            camera = cutter.cut(readings)
            t = max(r.t for r in readings if r is not None)  # the newest monitor's filming time
            if log is not None:
                log({"kind": "cut", "wall": time.monotonic(), "t": t, "live": camera,
                     "cameras": [None if r is None else [round(r.error_deg, 3), r.framed, r.drone_in_view]
                                 for r in readings]})
            if camera != live and status is not None:
                status({"event": f"programme: camera {camera} live", "t": t})
            live = camera
        time.sleep(period)


@dataclass(frozen=True)
class CrewMember:
    """Drone ``drone``'s place on the board (what its LiveWorld is given)."""

    board: CrewBoard
    drone: int

    @property
    def offset(self) -> np.ndarray:
        return self.board.offsets[self.drone]

    @property
    def turn(self) -> float:
        """How far round the circle from the start azimuth this drone starts (spec v4 section 10)."""
        return start_turn(self.drone, self.board.size)


__all__ = ["FRESH_S", "CrewBoard", "CrewMember", "edit_from_monitors", "lost_reach", "origin_offsets",
           "tell_from_links"]
