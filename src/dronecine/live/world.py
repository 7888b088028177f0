"""The live world: a skeleton stream in, a MAVLink autopilot out, on one clock.

:class:`LiveWorld` implements :class:`~dronecine.world.World`, so :func:`~dronecine.world.fly`
runs the loop exactly as it runs a simulated episode. Like
:class:`~dronecine.episode.SimulatedWorld` it owns the clock and the devices, and nothing else:

* the clock: the wall clock, or the autopilot's own (SITL faster than real time, or slowed by a
  loaded machine in lockstep), ticking at ``flight.control_hz``;
* the sensors: the newest skeleton frame (moved into the drone's local frame by the sensor pose),
  the autopilot's estimate (and SIH's ground truth where it sends it) and, every
  ``flight.camera_every`` ticks, a camera measurement (modelled from ground truth where the
  autopilot reports it, as in simulation; from a video source through the vision detector
  otherwise);
* the link: the director's setpoint (position, velocity, heading; SET_POSITION_TARGET_LOCAL_NED)
  after the geofence, the gimbal's pitch, and the flavour's safe mode at the end.

What happens when — take-off, the hand-over to external control, filming, holding, ending — is
the :class:`~dronecine.live.supervisor.Supervisor`'s table, asked once per tick with one reading
of the clock and the link. The way to the start pose is a planner
(:class:`~dronecine.live.approach.ApproachPlanner`) flown by a Director passed in, like the one
that films. Every tick is logged as a :class:`~dronecine.live.flightlog.StepRecord`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dronecine.camera.aim import CameraAim
from dronecine.camera.detectors import GeometricDetector
from dronecine.camera.gimbal import Gimbal
from dronecine.camera.sensor import ModelledCamera
from dronecine.config import EpisodeConfig, FlightConfig, SafeAction
from dronecine.director import Director
from dronecine.errors import DronecineError, OptionError
from dronecine.live.approach import arrived
from dronecine.live.flightlog import FlightLogWriter, Sent, StepRecord
from dronecine.live.mavlink import MavlinkAutopilot
from dronecine.live.supervisor import Decision, Status, Supervisor
from dronecine.motion.live import SkeletonFrame, SkeletonReceiver
from dronecine.records import Command, GroundTruth, Observation, VehicleState
from dronecine.skeleton import centroid

STALL_S = 0.25  # s behind its tick (a stall of the machine): the loop skips to now, the director re-seeds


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


class FlightAborted(DronecineError):
    """The flight could not start (no stream, take-off or mode refused, ...): the vehicle was
    left holding, and the message says why."""


def loop_clock(autopilot: MavlinkAutopilot, flight: FlightConfig) -> Callable[[], float]:
    """The loop's clock: the wall clock, or the autopilot's (which the link waited for)."""
    if flight.clock == "autopilot":
        def clock() -> float:
            t = autopilot.autopilot_time()
            if t is None:
                raise FlightAborted(f"--mavlink {autopilot.url}: the autopilot sends no time (--clock autopilot)")
            return t
        return clock
    return time.monotonic


class LiveWorld:
    """Skeleton receiver + MAVLink autopilot + gimbal + camera, on one clock."""

    def __init__(self, autopilot: MavlinkAutopilot, receiver: SkeletonReceiver, cfg: EpisodeConfig,
                 flight: FlightConfig, log: FlightLogWriter | None = None, sensor_pose: SensorPose = SensorPose(),
                 subject_truth: Callable[[float], tuple[int, np.ndarray]] | None = None, seed: int = 0,
                 status: Callable[[dict], None] | None = None, video=None,
                 on_filming: Callable[[], None] | None = None, follow: AutopilotFollow | None = None,
                 approach: Director | None = None) -> None:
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
        self.approach_director = approach  # flies the way to the start pose (None: start there)
        self.supervisor = Supervisor(flight)
        self.period = 1.0 / flight.control_hz
        self.rng = np.random.default_rng([seed, 0x11FE])
        self.camera = ModelledCamera(GeometricDetector(), cfg.intrinsics, cfg.relative, self.rng)
        self.gimbal = Gimbal(cfg.gimbal, 0.0)
        self.events: list[tuple[float, str]] = []
        self.end_reason: str | None = None
        self.interrupted = False
        self.commanding = False
        self.commanding_since = math.inf  # the link's clock when external control began (failsafes count after)
        self.t0 = self.clock()  # the clock at the start of filming (until then: at the start)
        self.k = 0
        self.phase = "approach"
        self.fence_center: np.ndarray | None = None
        self.clamped = 0
        self.sent = 0
        self._obs: Observation | None = None
        self._truth: GroundTruth | None = None
        self._frame: SkeletonFrame | None = None
        self._age = 0.0  # the tick's one reading of how long ago its frame arrived (decided and logged on)
        self._tick_mode = ""  # the autopilot mode the current tick acts under
        self._hold: np.ndarray | None = None
        self._status_at = -math.inf

    # -- the clock --------------------------------------------------------------------------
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
        """The loop's time: seconds since filming began (since the start, before)."""
        return self.clock() - self.t0

    def _next_tick(self) -> float:
        """Sleep until the next control tick; its time (a stall skips to now)."""
        self.k += 1
        tick = self.t0 + self.k * self.period
        if self.clock() - tick > STALL_S:
            self.k = int(math.ceil((self.clock() - self.t0) / self.period))
            tick = self.t0 + self.k * self.period
        self._sleep_until(tick)
        return self.k * self.period

    # -- events and status ------------------------------------------------------------------
    def event(self, what: str, quiet: bool = False, **extra) -> None:
        t = self.now()
        self.events.append((t, what))
        if self.log is not None:
            self.log.event(t, time.monotonic(), what, **extra)
        if self.status is not None and not quiet:
            self.status({"event": what, "t": t})

    def _report(self, step: StepRecord) -> None:
        wall = time.monotonic()
        if self.status is None or wall - self._status_at < 0.5:
            return
        self._status_at = wall
        dist = float(np.hypot(*(centroid(step.joints)[:2] - step.own.position[:2])))
        self.status({"t": step.t, "phase": step.phase, "mode": step.mode, "armed": self.ap.state.armed,
                     "link_age_s": self.ap.heartbeat_age(), "frames": dict(self.rx.counts),
                     "subject_distance_m": dist, "setpoints": self.sent, "clamped": self.clamped})

    # -- sensors ----------------------------------------------------------------------------
    def _read(self) -> SkeletonFrame:
        """The stream's latest good frame, and (in ``_age``) how long ago it arrived, from one reading of
        the clock: the tick decides stale-or-not, builds its observation and logs on that one reading."""
        frame = self.rx.latest()
        assert frame is not None
        self._age = max(self.clock() - frame.received, 0.0)
        self._frame = frame
        return frame

    def _joints(self, frame: SkeletonFrame) -> np.ndarray:
        return self.pose.apply(frame.joints)

    def _estimate(self) -> VehicleState:
        est = self.ap.estimate()
        if est is None:
            raise FlightAborted(f"--mavlink {self.ap.url}: the autopilot sends no position estimate")
        return est

    def _observation(self, t: float, frame: SkeletonFrame, est: VehicleState, framed: bool = False) -> Observation:
        joints = self._joints(frame)
        truth_state = self.ap.truth()
        filming = self.phase != "approach"
        index, true_joints = self.subject_truth(t) if self.subject_truth is not None and filming else (self.k, joints)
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
        self._obs = Observation(t, joints, est, camera, joints_age=self._age + self.flight.sensor_latency_s)
        return self._obs

    def _fence_excess(self, own: VehicleState) -> float:
        """How far the vehicle is outside the geofence or above the ceiling (m; negative inside)."""
        out = -math.inf
        if self.flight.geofence_m is not None and self.fence_center is not None:
            out = float(np.hypot(*(own.position[:2] - self.fence_center))) - self.flight.geofence_m
        if self.flight.max_alt_m is not None:
            out = max(out, float(own.position[2]) - self.flight.max_alt_m)
        return out

    def _status(self, t: float, est: VehicleState | None) -> Status:
        """The tick's one reading of the link (the mode it acts under and logs) for the supervisor."""
        self._tick_mode = self.ap.mode
        following = self.follow.mode if self.follow is not None and self.follow.active else None
        return Status(t=t, phase=self.phase, interrupted=self.interrupted, heartbeat_age=self.ap.heartbeat_age(),
                      mode=self._tick_mode, control_mode=self.ap.flavour.control_mode, commanding=self.commanding,
                      follow_mode=following, failsafe=self.ap.failsafe(self.commanding_since),
                      stream_age=self._age, fence_excess_m=-math.inf if est is None else self._fence_excess(est))

    # -- the link ---------------------------------------------------------------------------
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
        return Sent(p, v, yaw, yaw_rate).to_json(), time.monotonic()

    def _command(self, command: Command) -> tuple[Sent | None, float]:
        """The director's command to the devices: the gimbal, and the setpoint while commanding."""
        sp = command.setpoint
        self._gimbal(command.gimbal_pitch)
        if self.commanding:
            sent, wall = self._send(sp.position, sp.velocity, sp.yaw, sp.yaw_rate, sp.acceleration)
            return Sent.from_json(sent), wall
        return None, time.monotonic()

    def _gimbal(self, pitch: float) -> None:
        self.gimbal.step(pitch, self.period)
        if self.ap.state.gimbal:
            self.ap.send_gimbal_pitch(pitch)

    def _set_mode(self, name: str) -> None:
        ok = self.ap.set_mode(name)
        self.event(f"mode {name} {'set' if ok else 'refused'}")

    def end_action(self, action: SafeAction) -> None:
        """Leave the vehicle safe: the flavour's mode for ``action`` (hold, land or rtl)."""
        if self.ap.heartbeat_age() > self.flight.heartbeat_timeout_s:
            return
        self._set_mode(self.ap.flavour.safe_mode(action))

    # -- before filming -----------------------------------------------------------------------
    def _first_frame(self) -> None:
        deadline = time.monotonic() + self.flight.first_frame_timeout_s
        while self.rx.latest() is None:
            if time.monotonic() > deadline:
                bad = {k: v for k, v in self.rx.counts.items() if k != "accepted" and v}
                dropped = ", ".join(f"{v} {k}" for k, v in bad.items()) or "nothing received"
                raise FlightAborted(f"no valid skeleton frame on {self.rx.url} within "
                                    f"{self.flight.first_frame_timeout_s:g} s ({dropped})")
            self._abort_unless_film(self._status(-math.inf, None))
            time.sleep(0.02)

    def _abort_unless_film(self, status: Status) -> None:
        """Before filming, anything but "go on" aborts the flight (the caller leaves it holding)."""
        d = self.supervisor.decide(status)
        if d.verdict != "film":
            if d.stop_commanding:
                self.commanding = False
            raise FlightAborted(d.reason)

    def _take_control(self) -> None:
        """Take off if asked, stream setpoints for ``warmup_s``, then ask for external control."""
        f, ap = self.flight, self.ap
        est = self._estimate()
        if f.takeoff and not (ap.state.armed and est.position[2] > 0.5):
            self.event("taking off")
            ap.takeoff(self.cfg.circle.height)
            self.event(f"took off: {ap.mode}")
        elif not ap.state.armed or est.position[2] < 0.3:
            raise FlightAborted(f"--mavlink {ap.url}: the vehicle is not flying (armed {ap.state.armed}, "
                                f"{est.position[2]:.2f} m up); pass --takeoff")
        est = self._estimate()
        hold, hold_yaw = est.position.copy(), est.yaw
        t_end = self.clock() + f.warmup_s
        while self.clock() < t_end:  # PX4 accepts OFFBOARD only after setpoints have been flowing
            self._send(hold, np.zeros(3), hold_yaw)
            self._sleep_until(self.clock() + self.period)
            self._abort_unless_film(self._status(-math.inf, None))
        if not ap.set_mode(ap.flavour.control_mode):
            self.end_action("hold")
            raise FlightAborted(f"--mavlink {ap.url}: {ap.flavour.control_mode} refused (mode {ap.mode})")
        self.commanding = True
        self.commanding_since = ap.clock()
        self.event(f"{ap.flavour.control_mode}: commanding")

    def _approach(self) -> None:
        """Fly to the start pose with the approach director (the guard routes round the subject)."""
        director = self.approach_director
        if director is None:
            return
        f = self.flight
        frame = self._read()
        est = self._estimate()
        yaw, pitch = CameraAim.feed_forward(est.position, centroid(self._joints(frame)))
        self.k = 0
        self.t0 = self.clock()
        director.reset(self._observation(0.0, frame, est), yaw, pitch)
        t_end = self.clock() + f.approach_timeout_s
        self.event("approach: flying to the start pose")
        while True:
            t = self._next_tick()
            frame = self._read()
            est = self._estimate()
            self._abort_unless_film(self._status(t, est))
            obs = self._observation(t, frame, est)
            cmd = director.step(obs)
            sent, wall = self._command(cmd)
            self._log_step(obs, cmd, sent, wall)
            if arrived(obs, cmd, director.goal, director.subject_velocity, f.approach_tolerance_m):
                return
            if self.clock() > t_end:
                raise FlightAborted(f"the start pose was not reached within {f.approach_timeout_s:g} s")

    # -- World --------------------------------------------------------------------------------
    def start(self) -> tuple[Observation, float, float]:
        self.ap.request_streams()
        self._first_frame()
        self.t0 = self.clock()  # provisional: the times before filming are relative to it
        self._take_control()
        self._approach()
        frame = self._read()
        est = self._estimate()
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
        yaw, pitch = CameraAim.feed_forward(est.position, centroid(self._joints(frame)))
        self.gimbal = Gimbal(self.cfg.gimbal, pitch)
        return self._observation(0.0, frame, est, framed=True), yaw, pitch

    def observe(self) -> Observation | None:
        while True:
            t = self._next_tick()
            frame = self._read()
            est = self.ap.estimate()
            holding = self.supervisor.holding
            d = self.supervisor.decide(self._status(t, est))
            if d.verdict == "end":
                self._end(d)
                return None
            if est is None:
                raise FlightAborted(f"--mavlink {self.ap.url}: the autopilot sends no position estimate")
            if d.verdict == "hold":
                if not holding:
                    self._hold = est.position.copy()
                    self.phase = "hold"
                    self.event(d.reason)
                self._hold_step(t, frame, est)
                continue
            if holding:
                self.phase = "film"
                self.event("skeleton stream back: filming")
            return self._observation(t, frame, est)

    def _hold_step(self, t: float, frame: SkeletonFrame, est: VehicleState) -> None:
        """Hold where the stream went stale, facing the subject's last position."""
        assert self._hold is not None
        joints = self._joints(frame)
        yaw, pitch = CameraAim.feed_forward(self._hold, centroid(joints))
        self._gimbal(pitch)
        sent: Sent | None = None
        wall = time.monotonic()
        if self.commanding:
            raw, wall = self._send(self._hold, np.zeros(3), yaw)
            sent = Sent.from_json(raw)
        self._log_step(Observation(t, joints, est, None, joints_age=self._age), None, sent, wall)

    def truth(self) -> GroundTruth:
        assert self._truth is not None
        return self._truth

    def apply(self, command: Command) -> None:
        assert self._obs is not None
        if self.follow is not None and self.follow.active:
            self._gimbal(command.gimbal_pitch)
            self.follow.step(self, self._obs)
            sent, wall = None, time.monotonic()
        else:
            sent, wall = self._command(command)
        self._log_step(self._obs, command, sent, wall)

    @property
    def progress(self) -> float:
        d = self.flight.duration_s
        return min(self.now() / d, 1.0) if d else 0.0

    # -- the end ----------------------------------------------------------------------------
    def _end(self, decision: Decision) -> None:
        self.stop(decision.reason, decision.action, stop_commanding=decision.stop_commanding)

    def stop(self, reason: str, action: SafeAction | None, quiet: bool = False, stop_commanding: bool = False) -> None:
        """The one stop sequence: log why, stop commanding, and — while dronecine still had the
        vehicle (or a Ctrl-C asks for it) — the safe ``action``. Once only."""
        if self.end_reason is not None:
            return
        self.end_reason = reason
        self.event(reason, quiet=quiet)
        had = (self.commanding or (self.follow is not None and self.follow.active)) and not stop_commanding
        self.commanding = False
        if self.follow is not None:
            self.follow.active = False
        if action is not None and (had or (self.interrupted and not stop_commanding)):
            self.end_action(action)
        if self.log is not None:
            self.log.end(self.now(), reason)

    def abort(self, reason: str) -> None:
        """The flight cannot go on (an error before or during it): hold, log, stop commanding."""
        self.stop(reason, "hold", quiet=True)  # the caller reports it

    # -- the log ----------------------------------------------------------------------------
    def _log_step(self, obs: Observation, cmd: Command | None, sent: Sent | None, sent_wall: float) -> None:
        frame = self._frame
        assert frame is not None
        step = StepRecord(
            t=obs.t, wall=time.monotonic(), phase=self.phase, mode=self._tick_mode, joints=obs.joints,
            frame_t=frame.t, frame_received=frame.received, frame_received_wall=frame.received_wall, own=obs.own,
            age=self._age, sent=sent, sent_wall=sent_wall, pitch=self.gimbal.pitch, truth=self.ap.truth(),
            subject=self.subject_truth(obs.t)[1] if self.subject_truth is not None and self.phase == "film" else None,
            camera=obs.camera if cmd is not None else None, command=cmd)
        if self.log is not None:
            self.log.step(step)
        self._report(step)


__all__ = ["AutopilotFollow", "FlightAborted", "LiveWorld", "SensorPose", "loop_clock"]
