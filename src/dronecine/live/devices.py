"""The live world's devices, as :class:`~dronecine.episode.SimulatedWorld` has a vehicle and a camera.

* :class:`SkeletonSensor`: the skeleton stream as the world reads it — the newest good frame,
  moved into the drone's local frame by the sensor's calibrated pose, and how long ago it
  arrived, from one reading of the loop's clock per tick;
* :class:`AutopilotLink`: the autopilot as the world drives it — setpoints kept inside the
  geofence and under the ceiling, the gimbal (the autopilot's, or modelled where it has none), the
  flavour's safe mode for an action, and where the vehicle is against the fence.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dronecine.camera.gimbal import Gimbal
from dronecine.cast import everyone
from dronecine.config import FlightConfig, GimbalLimits, SafeAction
from dronecine.errors import DronecineError, OptionError
from dronecine.live.flightlog import Sent
from dronecine.live.mavlink import MavlinkAutopilot
from dronecine.motion.live import FRAMING_KEEP_S, GUARD_KEEP_S, SkeletonFrame, SkeletonReceiver
from dronecine.records import VehicleState


class FlightAborted(DronecineError):
    """The flight could not start (no stream, take-off or mode refused, ...): the vehicle was
    left holding, and the message says why."""


@dataclass(frozen=True)
class SensorPose:
    """Where the skeleton sensor's world frame sits in the drone's local frame (a calibration):
    joints map as ``R(yaw) p + (x, y, z)``."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    yaw_deg: float = 0.0

    @staticmethod
    def parse(text: str) -> SensorPose:
        parts = text.split(",")
        try:
            values = [float(v) for v in parts]
        except ValueError:
            values = []
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise OptionError(f"--sensor-pose {text!r}: expected X,Y,Z,YAW (metres, degrees)")
        return SensorPose(*values)

    def moved(self, by: np.ndarray) -> SensorPose:
        """The same pose with its origin moved ``by`` (m): the pose in a frame whose origin is ``-by``
        from this one's (a crew's drone k reads the sensor in its own local frame)."""
        return SensorPose(self.x + float(by[0]), self.y + float(by[1]), self.z + float(by[2]), self.yaw_deg)

    def apply(self, joints: np.ndarray) -> np.ndarray:
        c, s = math.cos(math.radians(self.yaw_deg)), math.sin(math.radians(self.yaw_deg))
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return joints @ R.T + np.array([self.x, self.y, self.z])


@dataclass
class Reading:
    frame: SkeletonFrame
    joints: np.ndarray  # (13, 3) in the drone's local frame
    age: float  # s since the frame arrived, on the loop's clock
    # the other bodies (spec v3 section 8), by id: kept at their last pose for the guard while
    # they are at most GUARD_KEEP_S old, ``fresh`` (planner and framing) while FRAMING_KEEP_S
    others: np.ndarray | None = None  # (M, 13, 3) local frame, ids ascending
    fresh: np.ndarray | None = None  # (M,) bool
    ids: tuple[int, ...] = ()

    @property
    def everyone(self) -> np.ndarray:
        """Every body kept, ``(13 (M + 1), 3)`` local frame: the lead's first."""
        return everyone(self.joints, self.others)


class SkeletonSensor:
    """The receiver and the sensor's pose; :meth:`read` is the tick's one reading."""

    def __init__(self, receiver: SkeletonReceiver, pose: SensorPose, clock: Callable[[], float]) -> None:
        self.rx = receiver
        self.pose = pose
        self.clock = clock
        self.last: Reading | None = None

    def read(self) -> Reading:
        """The newest good frame and its age, from one reading of the clock (the tick decides
        stale-or-not, builds its observation and logs on it)."""
        frame = self.rx.latest()
        assert frame is not None, "read() before the first frame"
        now = self.clock()
        kept = [(body, f, max(now - f.received, 0.0)) for body, f in sorted(self.rx.bodies().items())
                if body != frame.body]
        kept = [k for k in kept if k[2] <= GUARD_KEEP_S]
        others = np.stack([self.pose.apply(f.joints) for _, f, _ in kept]) if kept else None
        fresh = np.array([age <= FRAMING_KEEP_S for _, _, age in kept]) if kept else None
        self.last = Reading(frame, self.pose.apply(frame.joints), max(now - frame.received, 0.0), others, fresh,
                            tuple(body for body, _, _ in kept))
        return self.last

    def wait_first(self, timeout: float, check: Callable[[], None]) -> None:
        """Until the first good frame; ``check`` runs meanwhile (it raises to abort)."""
        deadline = time.monotonic() + timeout
        while self.rx.latest() is None:
            if time.monotonic() > deadline:
                bad = {k: v for k, v in self.rx.counts.items() if k != "accepted" and v}
                dropped = ", ".join(f"{v} {k}" for k, v in bad.items()) or "nothing received"
                raise FlightAborted(f"no valid skeleton frame on {self.rx.url} within {timeout:g} s ({dropped})")
            check()
            time.sleep(0.02)


class AutopilotLink:
    """What goes to the autopilot: setpoints (after the geofence), the gimbal, safe modes."""

    def __init__(self, ap: MavlinkAutopilot, flight: FlightConfig, gimbal: GimbalLimits,
                 event: Callable[[str], None]) -> None:
        self.ap = ap
        self.flight = flight
        self.gimbal_limits = gimbal
        self.gimbal = Gimbal(gimbal, 0.0)
        self.event = event
        self.fence_center: np.ndarray | None = None
        self.clamped = 0
        self.sent = 0

    def estimate(self) -> VehicleState:
        est = self.ap.estimate()
        if est is None:
            raise FlightAborted(f"--mavlink {self.ap.url}: the autopilot sends no position estimate")
        return est

    def fence(self, position: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """``position`` onto the geofence's circle and under the ceiling (its velocity out of them)."""
        p, v, clamped = position.copy(), velocity.copy(), False
        if self.flight.geofence_m is not None and self.fence_center is not None:
            d = p[:2] - self.fence_center
            r = float(np.hypot(*d))
            if r > self.flight.geofence_m:
                p[:2] = self.fence_center + d / r * self.flight.geofence_m
                v[:2] = 0.0
                clamped = True
        if self.flight.max_alt_m is not None and p[2] > self.flight.max_alt_m:
            p[2] = self.flight.max_alt_m
            v[2] = min(v[2], 0.0)
            clamped = True
        return p, v, clamped

    def fence_excess(self, own: VehicleState) -> float:
        """How far the vehicle is outside the geofence or above the ceiling (m; negative inside)."""
        out = -math.inf
        if self.flight.geofence_m is not None and self.fence_center is not None:
            out = float(np.hypot(*(own.position[:2] - self.fence_center))) - self.flight.geofence_m
        if self.flight.max_alt_m is not None:
            out = max(out, float(own.position[2]) - self.flight.max_alt_m)
        return out

    def send(self, position: np.ndarray, velocity: np.ndarray, yaw: float, yaw_rate: float = 0.0,
             acceleration: np.ndarray | None = None) -> tuple[Sent, float]:
        """One setpoint, after the fence; what went out and when (wall clock)."""
        p, v, clamped = self.fence(position, velocity)
        if clamped:
            if self.clamped == 0:
                self.event("setpoint outside the geofence / above the ceiling: clamped")
            self.clamped += 1
            acceleration = None  # a clamped setpoint's acceleration is no longer the reference's
        self.ap.send_setpoint(p, v, yaw, yaw_rate, acceleration if self.flight.acceleration_ff else None)
        self.sent += 1
        return Sent(p, v, yaw, yaw_rate), time.monotonic()

    def point_camera(self, pitch: float, dt: float) -> None:
        """The gimbal towards ``pitch`` (modelled at its rate; sent where the autopilot has one)."""
        self.gimbal.step(pitch, dt)
        if self.ap.state.gimbal:
            self.ap.send_gimbal_pitch(pitch)

    def frame_camera(self, pitch: float) -> None:
        """The operator framed the shot: the gimbal at ``pitch`` now."""
        self.gimbal = Gimbal(self.gimbal_limits, pitch)

    def set_mode(self, name: str) -> bool:
        ok = self.ap.set_mode(name)
        self.event(f"mode {name} {'set' if ok else 'refused'}")
        return ok

    def safe(self, action: SafeAction) -> None:
        """Leave the vehicle safe: the flavour's mode for ``action`` (while the link is up)."""
        if self.ap.heartbeat_age() <= self.flight.heartbeat_timeout_s:
            self.set_mode(self.ap.flavour.safe_mode(action))


__all__ = ["AutopilotLink", "FlightAborted", "Reading", "SensorPose", "SkeletonSensor"]
