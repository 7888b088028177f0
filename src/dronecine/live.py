"""The live world: a skeleton stream in, a MAVLink autopilot out, the same Director as simulation.

:class:`LiveWorld` implements :class:`~dronecine.world.World`, so :func:`~dronecine.world.fly`
runs the loop exactly as it runs a simulated episode. The world owns the clock — the wall clock,
or the autopilot's own (SITL faster than real time, or slowed by a loaded machine in lockstep) —
and ticks at ``control_hz``; at every tick it takes the newest skeleton frame (moved into the
drone's local frame by the sensor pose), the autopilot's estimate and, at camera ticks, a camera
measurement (modelled from ground truth where the autopilot reports it, as in simulation; from a
video source through the vision detector otherwise), and sends the director's setpoint (position,
velocity, heading: SET_POSITION_TARGET_LOCAL_NED) after the geofence.

Before filming (:meth:`LiveWorld.start`): the first skeleton frame, the autopilot's streams,
take-off if asked, setpoints streamed for ``warmup_s`` before the external-control mode is asked
for, then the approach to the spec's start pose (on the viewing circle in front of the subject)
through the safety guard's routing, so the path keeps the safe distance.

Fail-safes, each logged with its time:

* skeleton stream stale for ``lost_timeout_s`` -> hold position facing the subject's last
  position; after ``lost_action_after_s`` more, the ``on_lost`` action (hold/land/rtl mode);
  a stream that comes back resumes filming;
* autopilot heartbeat lost for ``heartbeat_timeout_s`` -> stop commanding, say so;
* the mode leaves external control (a pilot or another client) -> stop commanding at once, and
  never ask for it again;
* a setpoint outside the geofence (``geofence_m`` around where filming began) or above
  ``max_alt_m`` -> clamped; the vehicle's estimate outside it -> hold mode, end;
* Ctrl-C -> hold mode, end cleanly.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Protocol

import numpy as np

from dronecine.camera.aim import CameraAim
from dronecine.camera.detectors import GeometricDetector
from dronecine.camera.gimbal import Gimbal
from dronecine.camera.sensor import ModelledCamera
from dronecine.config import EpisodeConfig, FlightConfig
from dronecine.errors import DronecineError, OptionError
from dronecine.flightlog import FlightLogWriter
from dronecine.geometry import wrap_pi
from dronecine.guidance import ReferenceShaper, SubjectFilter, circle_point, facing_azimuth
from dronecine.motion.live import SkeletonFrame, SkeletonReceiver
from dronecine.planners.base import Planner
from dronecine.records import Command, GroundTruth, Observation, Recorder, Recording, VehicleState
from dronecine.safety import SafetyGuard
from dronecine.skeleton import centroid
from dronecine.vehicles.mavlink import ON_LOST_MODE, MavlinkAutopilot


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

    def apply(self, joints: np.ndarray) -> np.ndarray:
        c, s = math.cos(math.radians(self.yaw_deg)), math.sin(math.radians(self.yaw_deg))
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return joints @ R.T + np.array([self.x, self.y, self.z])


class AutopilotFollow(Protocol):
    """A method the autopilot flies itself (PX4's Follow Target): ``begin`` hands it the vehicle
    at the start pose and sets ``active``; ``step`` feeds it every control tick."""

    mode: str
    active: bool

    def begin(self, world: LiveWorld) -> None: ...

    def step(self, world: LiveWorld, obs: Observation) -> None: ...


APPROACH_HEADING_TOLERANCE_DEG = 10.0  # the start pose is reached facing the subject


class FlightAborted(DronecineError):
    """The flight could not start (no stream, take-off or mode refused, ...): the vehicle was
    left holding, and the message says why."""


class LiveWorld:
    """Skeleton receiver + MAVLink autopilot + gimbal + camera, on one clock."""

    def __init__(self, autopilot: MavlinkAutopilot, receiver: SkeletonReceiver, cfg: EpisodeConfig,
                 flight: FlightConfig, log: FlightLogWriter | None = None, sensor_pose: SensorPose = SensorPose(),
                 subject_truth: Callable[[float], tuple[int, np.ndarray]] | None = None, seed: int = 0,
                 status: Callable[[dict], None] | None = None, video=None,
                 on_filming: Callable[[], None] | None = None,
                 follow: AutopilotFollow | None = None) -> None:
        self.ap = autopilot
        self.rx = receiver
        self.cfg = cfg
        self.flight = flight
        self.log = log
        self.pose = sensor_pose
        # (frame index, true joints in the local frame) at a filming time, when the world knows them
        self.subject_truth = subject_truth
        self.on_filming = on_filming
        self.status = status
        self.video = video
        self.follow = follow  # the autopilot flies itself (PX4's Follow Target), fed instead of setpoints
        self.period = 1.0 / flight.control_hz
        self.rng = np.random.default_rng([seed, 0x11FE])
        self.camera = ModelledCamera(GeometricDetector(), cfg.intrinsics, cfg.relative, self.rng)
        self.gimbal = Gimbal(cfg.gimbal, 0.0)
        self.events: list[tuple[float, str]] = []
        self.end_reason: str | None = None
        self.interrupted = False
        self.commanding = False
        self.t0 = self.clock()  # the clock at the start of filming (until then: at the start)
        self.k = 0
        self._obs: Observation | None = None
        self._truth: GroundTruth | None = None
        self._age = 0.0  # the tick's one reading of how long ago its frame arrived (decided and logged on)
        self._holding_since: float | None = None
        self._hold: np.ndarray | None = None
        self.fence_center: np.ndarray | None = None
        self.clamped = 0
        self.sent = 0
        self.phase = "approach"
        self._tick_mode = ""  # the autopilot mode the current tick acts under (set by _check_link)
        self._status_at = -math.inf

    # -- clocks ---------------------------------------------------------------------------
    def clock(self) -> float:
        return loop_clock(self.ap, self.flight)()

    def _sleep_until(self, t: float) -> None:
        speed = (self.ap.speed or 1.0) if self.flight.clock == "autopilot" else 1.0
        while True:
            left = t - self.clock()
            if left <= 0:
                return
            time.sleep(min(left / speed, 0.005))

    def now(self) -> float:
        """The loop's time: seconds since filming began (negative before)."""
        return self.clock() - self.t0

    # -- events and status ------------------------------------------------------------------
    def event(self, what: str, quiet: bool = False, **extra) -> None:
        t = self.now()
        self.events.append((t, what))
        if self.log is not None:
            self.log.event(t, time.monotonic(), what, **extra)
        if self.status is not None and not quiet:
            self.status({"event": what, "t": t})

    def _report(self, obs: Observation | None) -> None:
        wall = time.monotonic()
        if self.status is None or wall - self._status_at < 0.5:
            return
        self._status_at = wall
        frame = self.rx.latest()
        own = self.ap.estimate()
        dist = None
        if frame is not None and own is not None:
            c = centroid(self.pose.apply(frame.joints))
            dist = float(np.hypot(*(c[:2] - own.position[:2])))
        self.status({"t": self.now(), "phase": self.phase, "mode": self.ap.mode, "armed": self.ap.state.armed,
                     "link_age_s": self.ap.heartbeat_age(), "frames": dict(self.rx.counts),
                     "subject_distance_m": dist, "setpoints": self.sent, "clamped": self.clamped})

    # -- the checks that end or pause a flight ---------------------------------------------
    def _check_link(self) -> str | None:
        # the mode this tick acts under (and logs): the link's reader may see a change mid-tick
        self._tick_mode = self.ap.mode
        if self.interrupted:
            return "interrupted (Ctrl-C)"
        if self.ap.heartbeat_age() > self.flight.heartbeat_timeout_s:
            self.commanding = False
            return f"autopilot heartbeat lost for {self.flight.heartbeat_timeout_s:g} s: stopped commanding"
        if self.commanding and not self.ap.in_control_mode:
            self.commanding = False  # never ask for it back
            return f"the mode changed to {self.ap.mode} (pilot or another client): stopped commanding"
        if self.follow is not None and self.follow.active and self.ap.mode != self.follow.mode:
            self.follow.active = False
            return f"the mode changed to {self.ap.mode} (pilot or another client): stopped following"
        return None

    def _joints(self, frame: SkeletonFrame) -> np.ndarray:
        return self.pose.apply(frame.joints)

    def _estimate(self) -> VehicleState:
        est = self.ap.estimate()
        if est is None:
            raise FlightAborted(f"--mavlink {self.ap.url}: the autopilot sends no position estimate")
        return est

    # -- sending ----------------------------------------------------------------------------
    def _fence(self, position: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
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

    def _outside_fence(self, own: VehicleState) -> bool:
        margin = 0.5  # m: the vehicle's own tracking error before it counts as outside
        if self.flight.geofence_m is not None and self.fence_center is not None \
                and float(np.hypot(*(own.position[:2] - self.fence_center))) > self.flight.geofence_m + margin:
            return True
        return self.flight.max_alt_m is not None and own.position[2] > self.flight.max_alt_m + margin

    def _send(self, position: np.ndarray, velocity: np.ndarray, yaw: float, yaw_rate: float = 0.0,
              acceleration: np.ndarray | None = None) -> tuple[list, float]:
        p, v, clamped = self._fence(position, velocity)
        if clamped:
            if self.clamped == 0:
                self.event("setpoint outside the geofence / above the ceiling: clamped")
            self.clamped += 1
            acceleration = None  # a clamped setpoint's acceleration is no longer the reference's
        self.ap.send_setpoint(p, v, yaw, yaw_rate, acceleration if self.flight.acceleration_ff else None)
        self.sent += 1
        return [*p.tolist(), *v.tolist(), yaw, yaw_rate], time.monotonic()

    def _gimbal(self, pitch: float) -> None:
        self.gimbal.step(pitch, self.period)
        if self.ap.state.gimbal:
            self.ap.send_gimbal_pitch(pitch)

    def _set_mode(self, name: str) -> None:
        ok = self.ap.set_mode(name)
        self.event(f"mode {name} {'set' if ok else 'refused'}")

    def end_action(self, action: str) -> None:
        """Leave the vehicle safe: the flavour's mode for ``action`` (hold, land or rtl)."""
        if self.ap.heartbeat_age() > self.flight.heartbeat_timeout_s:
            return
        self._set_mode(ON_LOST_MODE[self.ap.flavour.name][action])

    # -- World ------------------------------------------------------------------------------
    def start(self) -> tuple[Observation, float, float]:
        f = self.flight
        ap = self.ap
        ap.request_streams()
        self._first_frame()
        self.t0 = self.clock()  # provisional: approach times are relative to it
        est = self._estimate()
        if f.takeoff and not (ap.state.armed and est.position[2] > 0.5):
            self.event("taking off")
            ap.takeoff(self.cfg.circle.height)
            self.event(f"took off: {ap.mode}")
        elif not ap.state.armed or est.position[2] < 0.3:
            raise FlightAborted(f"--mavlink {ap.url}: the vehicle is not flying (armed {ap.state.armed}, "
                                f"{est.position[2]:.2f} m up); pass --takeoff")
        est = self._estimate()
        hold = est.position.copy()
        hold_yaw = est.yaw
        t_end = self.clock() + f.warmup_s
        while self.clock() < t_end:  # PX4 accepts OFFBOARD only after setpoints have been flowing
            self._send(hold, np.zeros(3), hold_yaw)
            self._sleep_until(self.clock() + self.period)
            if (why := self._check_link()) is not None:
                raise FlightAborted(why)
        if not ap.set_mode(ap.flavour.control_mode):
            self.end_action("hold")
            raise FlightAborted(f"--mavlink {ap.url}: {ap.flavour.control_mode} refused (mode {ap.mode})")
        self.commanding = True
        self.event(f"{ap.flavour.control_mode}: commanding")
        self._approach()
        frame = self._read()
        est = self._estimate()
        joints = self._joints(frame)
        self.fence_center = est.position[:2].copy()
        self.t0 = self.clock()
        self.k = 0
        self.phase = "film"
        if self.follow is not None:
            self.follow.begin(self)
            self.commanding = False
            self.event(f"{self.follow.mode}: the autopilot follows the subject")
        self.event("filming", fence_center=self.fence_center.tolist(), geofence_m=self.flight.geofence_m,
                   max_alt_m=self.flight.max_alt_m)
        if self.on_filming is not None:
            self.on_filming()
        yaw, pitch = CameraAim.feed_forward(est.position, centroid(joints))
        self.gimbal = Gimbal(self.cfg.gimbal, pitch)
        obs = self._observation(0.0, frame, est, framed=True)
        return obs, yaw, pitch

    def _first_frame(self) -> None:
        deadline = time.monotonic() + self.flight.first_frame_timeout_s
        while self.rx.latest() is None:
            if time.monotonic() > deadline:
                bad = {k: v for k, v in self.rx.counts.items() if k != "accepted" and v}
                dropped = ", ".join(f"{v} {k}" for k, v in bad.items()) or "nothing received"
                raise FlightAborted(f"no valid skeleton frame on {self.rx.url} within "
                                    f"{self.flight.first_frame_timeout_s:g} s ({dropped})")
            if (why := self._check_link()) is not None:
                raise FlightAborted(why)
            time.sleep(0.02)

    def _approach(self) -> None:
        """Fly to the start pose on a path the safety guard keeps out of the subject's disc."""
        f = self.flight
        est = self._estimate()
        airframe = replace(self.cfg.airframe, max_speed_xy=min(self.cfg.airframe.max_speed_xy, f.approach_speed))
        shaper = ReferenceShaper(airframe, est.position, est.yaw)
        guard = SafetyGuard(self.cfg.airframe, self.cfg.safety)
        frame = self.rx.latest()
        assert frame is not None
        subject = SubjectFilter(self.cfg.safety.subject_filter_hz * 2 * math.pi, centroid(self._joints(frame)))
        t_end = self.clock() + f.approach_timeout_s
        tick = self.clock()
        # the side of the subject to film from is fixed now (a dancer's facing turns all the time);
        # the pose follows the subject's position
        azimuth = facing_azimuth(self._joints(frame))
        self.event("approach: flying to the start pose")
        while True:
            tick += self.period
            self._sleep_until(tick)
            if (why := self._check_link()) is not None:
                raise FlightAborted(why)
            frame = self._read()
            if self._age > f.lost_timeout_s:
                raise FlightAborted(f"skeleton stream stale for {f.lost_timeout_s:g} s during the approach: "
                                    "holding")
            joints = self._joints(frame)
            est = self._estimate()
            where, vel = subject.update(centroid(joints), self.period)
            guard.update(joints, vel, est.position[:2], shaper.p[:2], tick)
            # the pose rides with the (filtered) subject, its velocity fed forward, so a travelling
            # dancer is caught up with rather than chased
            goal = guard.keep_out(circle_point(where, azimuth, self.cfg.circle))
            yaw, pitch = CameraAim.feed_forward(est.position, centroid(joints))
            sp = shaper.step(goal, np.array([vel[0], vel[1], 0.0]), yaw, self.period, guard=guard)
            self._gimbal(pitch)
            sent, sent_wall = self._send(sp.position, sp.velocity, sp.yaw, sp.yaw_rate, sp.acceleration)
            self._log_step(tick - self.t0, frame, joints, est, None, None, sent, sent_wall)
            self._report(None)
            tol = f.approach_tolerance_m
            if (float(np.linalg.norm(est.position - goal)) < tol and float(np.linalg.norm(sp.position - goal)) < tol
                    and float(np.hypot(*(est.velocity[:2] - vel))) < 1.0
                    and abs(wrap_pi(est.yaw - yaw)) < math.radians(APPROACH_HEADING_TOLERANCE_DEG)):
                return
            if self.clock() > t_end:
                raise FlightAborted(f"the start pose was not reached within {f.approach_timeout_s:g} s")

    def _read(self) -> SkeletonFrame:
        """The stream's latest good frame, and (in ``_age``) how long ago it arrived, from one reading of
        the clock: the tick decides stale-or-not, builds its observation and logs on that one reading."""
        frame = self.rx.latest()
        assert frame is not None
        self._age = max(self.clock() - frame.received, 0.0)
        return frame

    def _observation(self, t: float, frame: SkeletonFrame, est: VehicleState, framed: bool = False) -> Observation:
        joints = self._joints(frame)
        truth_state = self.ap.truth()
        index, true_joints = self.subject_truth(t) if self.subject_truth is not None else (self.k, joints)
        camera = None
        if framed or self.k % self.flight.camera_every == 0:
            interval = self.period * self.flight.camera_every
            if truth_state is not None:
                camera = self.camera.measure(t, truth_state, self.gimbal.pitch, true_joints, interval,
                                             dropout=not framed)
            elif self.video is not None:
                camera = self.video.measure(t, est, self.gimbal.pitch, joints, interval)
        vehicle = truth_state if truth_state is not None else est
        self._truth = GroundTruth(t, vehicle, self.gimbal.pitch, index, centroid(true_joints), true_joints)
        self._frame = frame
        age = self._age + self.flight.sensor_latency_s
        self._obs = Observation(t, joints, est, camera, joints_age=age)
        return self._obs

    def observe(self) -> Observation | None:
        f = self.flight
        while True:
            self.k += 1
            tick = self.t0 + self.k * self.period
            if self.clock() - tick > 0.25:  # far behind (a stall): skip to now, the director re-seeds
                self.k = int(math.ceil((self.clock() - self.t0) / self.period))
                tick = self.t0 + self.k * self.period
            self._sleep_until(tick)
            t = self.k * self.period
            if (why := self._check_link()) is not None:
                self._finish(why, "hold" if self.interrupted else None)
                return None
            if f.duration_s is not None and t > f.duration_s + 1e-9:
                self._finish(f"filmed {f.duration_s:g} s", f.at_end)
                return None
            est = self._estimate()
            if self._outside_fence(est):
                self._finish("the vehicle is outside the geofence: holding", "hold")
                return None
            frame = self._read()
            if self._age > f.lost_timeout_s:
                if self._holding_since is None:
                    self._holding_since = t
                    self._hold = est.position.copy()
                    self.phase = "hold"
                    self.event(f"skeleton stream stale for {f.lost_timeout_s:g} s: holding, facing the subject")
                if t - self._holding_since >= f.lost_action_after_s:
                    self._finish(f"skeleton stream lost for {f.lost_timeout_s + f.lost_action_after_s:g} s: "
                                 f"{f.on_lost}", f.on_lost)
                    return None
                assert self._hold is not None
                c = centroid(self._joints(frame))
                yaw, pitch = CameraAim.feed_forward(self._hold, c)
                self._gimbal(pitch)
                sent: list = []
                sent_wall = time.monotonic()
                if self.commanding:
                    sent, sent_wall = self._send(self._hold, np.zeros(3), yaw)
                self._log_step(t, frame, self._joints(frame), est, None, None, sent, sent_wall)
                self._report(None)
                continue
            if self._holding_since is not None:
                self._holding_since = None
                self.phase = "film"
                self.event("skeleton stream back: filming")
            return self._observation(t, frame, est)

    def truth(self) -> GroundTruth:
        assert self._truth is not None
        return self._truth

    def apply(self, command: Command) -> None:
        assert self._obs is not None
        sp = command.setpoint
        self._gimbal(command.gimbal_pitch)
        sent: list = []
        sent_wall = time.monotonic()
        if self.follow is not None and self.follow.active:
            self.follow.step(self, self._obs)
        elif self.commanding:
            sent, sent_wall = self._send(sp.position, sp.velocity, sp.yaw, sp.yaw_rate, sp.acceleration)
        self._log_step(self._obs.t, self._frame, self._obs.joints, self._obs.own, self._obs, command, sent, sent_wall)
        self._report(self._obs)

    @property
    def progress(self) -> float:
        d = self.flight.duration_s
        return min(self.now() / d, 1.0) if d else 0.0

    # -- the end ----------------------------------------------------------------------------
    def _finish(self, reason: str, action: str | None) -> None:
        self.end_reason = reason
        self.event(reason)
        was = self.commanding or (self.follow is not None and self.follow.active)
        self.commanding = False
        if self.follow is not None:
            self.follow.active = False
        if action is not None and (was or self.interrupted):
            self.end_action(action)
        if self.log is not None:
            self.log.end(self.now(), reason)

    def abort(self, reason: str) -> None:
        """The flight cannot go on (an error before or during it): hold, log, stop commanding."""
        if self.end_reason is None:
            self.end_reason = reason
            self.event(reason, quiet=True)  # the caller reports it
            if self.commanding or (self.follow is not None and self.follow.active):
                self.commanding = False
                if self.follow is not None:
                    self.follow.active = False
                self.end_action("hold")
            if self.log is not None:
                self.log.end(self.now(), reason)

    # -- the log ----------------------------------------------------------------------------
    def _log_step(self, t: float, frame: SkeletonFrame, joints: np.ndarray, own: VehicleState,
                  obs: Observation | None, cmd: Command | None, sent: list, sent_wall: float) -> None:
        if self.log is None:
            return
        truth = self.ap.truth()
        rec: dict = {"t": t, "wall": time.monotonic(), "phase": self.phase, "mode": self._tick_mode, "joints": joints,
                     "frame_t": frame.t, "frame_received": frame.received, "frame_received_wall": self._wall(frame),
                     "own": [*own.position.tolist(), *own.velocity.tolist(), own.yaw],
                     "age": self._age,
                     "sent": sent or None, "sent_wall": sent_wall, "pitch": self.gimbal.pitch}
        if truth is not None:
            rec["truth"] = [*truth.position.tolist(), *truth.velocity.tolist(), truth.yaw]
        if self.subject_truth is not None and self.phase == "film":
            rec["subject"] = self.subject_truth(t)[1]
        cam = obs.camera if obs is not None else None
        rec["camera"] = None if cam is None else {
            "uv": cam.uv, "pitch": cam.pitch, "bearing": cam.bearing, "range": cam.range,
            "extent_px": cam.extent_px, "interval": cam.interval,
            "intrinsics": asdict(cam.intrinsics)}
        if cmd is None:
            rec["setpoint"] = None
        else:
            s = cmd.setpoint
            rec.update(setpoint=[*s.position.tolist(), *s.velocity.tolist(), *s.acceleration.tolist(), s.yaw,
                                 s.yaw_rate],
                       gimbal_pitch=cmd.gimbal_pitch, aim_yaw=cmd.aim_yaw, fused=cmd.fused,
                       offset=cmd.subject_offset, clearance=cmd.setpoint_clearance, guard=cmd.guard_active,
                       projected=cmd.projected_m, plan=None if cmd.plan is None else cmd.plan.to_dict())
        self.log.step(rec)

    def _wall(self, frame: SkeletonFrame) -> float:
        """When the frame arrived on the wall clock (the receiver may stamp on the autopilot's)."""
        return frame.received_wall


class Interrupts:
    """Ctrl-C sets ``world.interrupted`` (the loop then holds and ends cleanly) instead of raising
    in the middle of a MAVLink send; a second Ctrl-C raises as usual."""

    def __init__(self, world: LiveWorld) -> None:
        self.world = world
        self._old = None

    def __enter__(self) -> Interrupts:
        if threading.current_thread() is threading.main_thread():
            self._old = signal.getsignal(signal.SIGINT)  # type: ignore[assignment]

            def handler(signum, frame) -> None:
                if self.world.interrupted:
                    raise KeyboardInterrupt
                self.world.interrupted = True
            signal.signal(signal.SIGINT, handler)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


@dataclass
class FlightResult:
    recording: Recording | None  # None when filming never began
    end_reason: str
    events: list[tuple[float, str]]
    setpoints: int
    frames: dict[str, int]
    log: Path | None


def loop_clock(autopilot: MavlinkAutopilot, flight: FlightConfig) -> Callable[[], float]:
    """The loop's clock: the wall clock, or the autopilot's (which :func:`connect` waited for)."""
    if flight.clock == "autopilot":
        def clock() -> float:
            t = autopilot.autopilot_time()
            if t is None:
                raise FlightAborted(f"--mavlink {autopilot.url}: the autopilot sends no time (--clock autopilot)")
            return t
        return clock
    return time.monotonic


def connect(url: str, timeout: float, speed: float | None = None) -> MavlinkAutopilot:
    """Open the link and wait for the autopilot's heartbeat and its first timed message."""
    ap = MavlinkAutopilot(url, speed=speed)
    try:
        ap.wait_heartbeat(timeout)
        if not ap.wait_for(lambda: ap.state.boot_s is not None, timeout):
            raise OptionError(f"--mavlink {url}: the autopilot sends a heartbeat but no timed messages")
    except BaseException:
        ap.close()
        raise
    return ap


def run_flight(autopilot: MavlinkAutopilot, skeleton_url: str, cfg: EpisodeConfig, flight: FlightConfig,
               planner: Planner, log_dir: str | Path | None = None, sensor_pose: SensorPose = SensorPose(),
               status: Callable[[dict], None] | None = None, video=None,
               subject_truth: Callable[[float], tuple[int, np.ndarray]] | None = None,
               follow: AutopilotFollow | None = None, on_filming: Callable[[], None] | None = None,
               on_listening: Callable[[tuple], None] | None = None, clip: str = "live") -> FlightResult:
    """One live flight with ``planner`` through the same :class:`~dronecine.director.Director` as
    simulation; the autopilot is left in a safe mode whatever ends it (an error included)."""
    from dronecine.compose import build_director
    from dronecine.world import fly

    rx = SkeletonReceiver(skeleton_url, clock=loop_clock(autopilot, flight))
    log = None
    try:
        if on_listening is not None:
            on_listening(rx.address)
        header = {"config": cfg.flight_dict(), "flight": asdict(flight), "method": getattr(planner, "name", cfg.method),
                  "autopilot": {"flavour": autopilot.flavour.name, "url": autopilot.url},
                  "skeleton": skeleton_url, "sensor_pose": asdict(sensor_pose), "clip": clip,
                  "camera": "ground truth model" if subject_truth is not None else ("video" if video else "model")}
        log = FlightLogWriter(log_dir, header) if log_dir is not None else None
        world = LiveWorld(autopilot, rx, cfg, flight, log, sensor_pose, subject_truth, cfg.seed, status, video,
                          on_filming, follow)
        director = build_director(cfg, planner, world.period)
        recorder = Recorder()
        with Interrupts(world):
            try:
                fly(world, director, recorder)
            except BaseException as exc:
                world.abort("interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt) else str(exc))
                raise
        started = world.phase != "approach"
        rec = recorder.finish(clip, cfg, method=getattr(planner, "name", cfg.method)) if started else None
        return FlightResult(rec, world.end_reason or "", world.events, world.sent, rx.counts,
                            None if log is None else log.path)
    finally:
        if log is not None:
            log.close()
        rx.close()
