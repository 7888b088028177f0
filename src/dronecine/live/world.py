"""The live world: a skeleton stream in, a MAVLink autopilot out, on one clock.

:class:`LiveWorld` implements :class:`~dronecine.live.loop.World`, so :func:`~dronecine.live.loop.fly`
runs the loop exactly as it runs a simulated episode. Like the simulated stage
(:mod:`dronecine.stage`) it owns the clock and its devices, and nothing else:

* the clock: the wall clock, or the autopilot's own (SITL faster than real time, or slowed by a
  loaded machine in lockstep), ticking at ``flight.control_hz``;
* the devices (:mod:`dronecine.live.devices`): the skeleton sensor, the link to the autopilot
  (setpoints after the geofence, the gimbal, safe modes) and the camera — modelled from SIH's
  ground truth where the autopilot reports it, as in simulation; a video source through the
  vision detector otherwise.

What happens when is the :class:`~dronecine.live.supervisor.Supervisor`'s table, asked once per
tick with one reading of the clock and the link. Before filming the world takes control and flies
to the start pose itself:

1. :meth:`LiveWorld.take_control`: the first skeleton frame; take-off if asked (the flavour's own,
   and only with every performer at least the safe distance and margin from the take-off point);
   hold setpoints streamed for ``flight.warmup_s`` (PX4 accepts OFFBOARD only after setpoints have
   been flowing: :func:`~dronecine.live.mavlink.hand_over`); the flavour's control mode asked for.
2. :meth:`LiveWorld.approach`: the start pose (on the viewing circle in front of the subject) flown
   by the approach's Director (:class:`~dronecine.live.approach.ApproachPlanner`), through the same
   safety guard as filming, until :func:`~dronecine.live.approach.arrived` has settled: held for
   ``flight.settle_s``, or held again that long after it was first reached.

Before filming, anything but the table's "go on" aborts the flight
(:class:`~dronecine.live.devices.FlightAborted`; the caller leaves the vehicle holding). Every tick
is logged as a :class:`~dronecine.live.flightlog.StepRecord`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from dronecine.camera.aim import CameraAim
from dronecine.camera.detectors import GeometricDetector
from dronecine.camera.sensor import ModelledCamera
from dronecine.cast import Cast
from dronecine.config import EpisodeConfig, FlightConfig, SafeAction
from dronecine.director import Director
from dronecine.live.approach import arrived
from dronecine.live.crew import CrewMember
from dronecine.live.devices import AutopilotLink, FlightAborted, Reading, SensorPose, SkeletonSensor
from dronecine.live.flightlog import FlightLogWriter, Sent, StepRecord
from dronecine.live.mavlink import MavlinkAutopilot, hand_over
from dronecine.live.supervisor import Status, Supervisor
from dronecine.monitor import Monitor
from dronecine.motion.live import SkeletonReceiver
from dronecine.records import Command, GroundTruth, Observation, VehicleState
from dronecine.safety import nearest_joint_distance
from dronecine.skeleton import centroid

STALL_S = 0.25  # s behind its tick (a stall of the machine): the loop skips to now, the director re-seeds


class AutopilotFollow(Protocol):
    """A method the autopilot flies itself (PX4's Follow Target): ``begin`` hands it the vehicle
    at the start pose and sets ``active``; ``step`` feeds it every control tick."""

    mode: str
    active: bool

    def begin(self, world: LiveWorld) -> None: ...

    def step(self, world: LiveWorld, obs: Observation) -> None: ...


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
    """The skeleton sensor, the autopilot link and the camera, on one clock."""

    def __init__(self, autopilot: MavlinkAutopilot, receiver: SkeletonReceiver, cfg: EpisodeConfig,
                 flight: FlightConfig, log: FlightLogWriter | None = None, sensor_pose: SensorPose = SensorPose(),
                 subject_truth: Callable[[float], tuple[int, np.ndarray]] | None = None, seed: int = 0,
                 status: Callable[[dict], None] | None = None, video=None,
                 on_filming: Callable[[], None] | None = None, follow: AutopilotFollow | None = None,
                 approach: Director | None = None, crew: CrewMember | None = None) -> None:
        self.ap, self.cfg, self.flight, self.log = autopilot, cfg, flight, log
        self.clock = receiver.clock  # the loop's clock is the receiver's: one for every drone of a crew
        self.crew = crew  # the other drones of a crew, and this drone's place among them (None: alone)
        self.monitor = Monitor(cfg) if crew is not None else None  # what its camera tells the crew's editor
        # the sensor's pose is calibrated in the crew's frame; this drone reads it in its own local frame
        pose = sensor_pose if crew is None else sensor_pose.moved(-crew.offset)
        self.skeleton = SkeletonSensor(receiver, pose, self.clock)
        self.link = AutopilotLink(autopilot, flight, cfg.gimbal, self.event)
        self.camera = ModelledCamera(GeometricDetector(), cfg.intrinsics, cfg.relative,
                                     np.random.default_rng([seed, 0x11FE]))
        self.video = video  # frames for the vision detector, where there is no ground truth
        # (frame index, true joints in the local frame) at a filming time, when the world knows them
        self.subject_truth = subject_truth
        self.on_filming, self.status_sink = on_filming, status
        self.follow = follow  # the autopilot flies itself (PX4's Follow Target), fed instead of setpoints
        self.approach_director = approach  # flies the way to the start pose (None: start where it is)
        self.supervisor = Supervisor(flight)
        self.period = 1.0 / flight.control_hz
        self.events: list[tuple[float, str]] = []
        self.end_reason: str | None = None
        self.interrupted = False
        self.commanding = False
        self.commanding_since = math.inf  # the link's clock when external control began
        self.phase = "approach"
        self.t0 = self.clock()  # the clock at the start of filming (until then: of the phase)
        self.k = 0
        self._obs: Observation | None = None
        self._truth: GroundTruth | None = None
        self._tick_mode = ""  # the autopilot mode the current tick acts under
        self._hold: np.ndarray | None = None
        self._status_at = -math.inf

    # -- the clock --------------------------------------------------------------------------
    def sleep_until(self, t: float) -> None:
        speed = (self.ap.speed or 1.0) if self.flight.clock == "autopilot" else 1.0
        while (left := t - self.clock()) > 0:
            time.sleep(min(left / speed, 0.005))

    def now(self) -> float:
        """The loop's time: seconds since filming began (since the phase began, before)."""
        return self.clock() - self.t0

    def restart_clock(self) -> None:
        self.t0, self.k = self.clock(), 0

    def next_tick(self) -> float:
        """Sleep until the next control tick; its time (a stall skips to now)."""
        self.k += 1
        if self.clock() - (self.t0 + self.k * self.period) > STALL_S:
            self.k = int(math.ceil((self.clock() - self.t0) / self.period))
        self.sleep_until(self.t0 + self.k * self.period)
        return self.k * self.period

    # -- what the tick reads ------------------------------------------------------------------
    def status(self, t: float, est: VehicleState | None = None) -> Status:
        """The tick's one reading of the link (the mode it acts under and logs), for the supervisor."""
        self._tick_mode = self.ap.mode
        last = self.skeleton.last
        interrupted = self.interrupted or (self.crew is not None and self.crew.board.interrupted)
        return Status(t=t, phase=self.phase, interrupted=interrupted, heartbeat_age=self.ap.heartbeat_age(),
                      mode=self._tick_mode, control_mode=self.ap.flavour.control_mode, commanding=self.commanding,
                      follow_mode=self.follow.mode if self.follow is not None and self.follow.active else None,
                      failsafe=self.ap.failsafe(self.commanding_since), stream_age=0.0 if last is None else last.age,
                      fence_excess_m=-math.inf if est is None else self.link.fence_excess(est))

    def observation(self, t: float, est: VehicleState, framed: bool = False) -> Observation:
        """The observation of the tick's reading, with a camera measurement every ``camera_every`` ticks."""
        reading = self.skeleton.last
        assert reading is not None
        joints, truth = reading.joints, self.ap.truth()
        cast = self.cast(reading)
        seen = reading.everyone
        filming = self.phase != "approach" and self.subject_truth is not None
        # the true joints of every performer (the lead's first), where the world knows them
        index, true_joints = self.subject_truth(t) if filming and self.subject_truth else (self.k, seen)
        true_filmed = cast.filmed(true_joints)
        camera = None
        if framed or self.k % self.flight.camera_every == 0:
            interval, pitch = self.period * self.flight.camera_every, self.link.gimbal.pitch
            if truth is not None:
                camera = self.camera.measure(t, truth, pitch, true_filmed, interval, framed=framed)
            elif self.video is not None:
                camera = self.video.measure(t, est, pitch, cast.filmed(seen), interval)
        crew = self.crew
        peers = () if crew is None else crew.board.peers(crew.drone)
        self._truth = GroundTruth(t, truth if truth is not None else est, self.link.gimbal.pitch, index,
                                  centroid(true_filmed), true_joints,
                                  None if crew is None else crew.board.true_positions(crew.drone))
        self._obs = Observation(t, joints, est, camera, joints_age=reading.age + self.flight.sensor_latency_s,
                                others=reading.others, couple=cast.couple, fresh=reading.fresh, peers=peers,
                                drone=0 if crew is None else crew.drone)
        return self._obs

    def cast(self, reading: Reading) -> Cast:
        """Who is on the stage in ``reading`` and who is filmed (spec v3 section 9: every body, or the lead)."""
        return Cast.of(1 if reading.others is None else 1 + len(reading.others), self.cfg.films_couple)

    def filmed_centroid(self, reading: Reading) -> np.ndarray:
        """The centroid of what is filmed in ``reading``: the couple's (every fresh body) or the lead's."""
        return centroid(self.cast(reading).filmed(reading.everyone, reading.fresh))

    # -- before filming (what was live/launch.py) ---------------------------------------------
    def go_on(self, t: float = -math.inf) -> None:
        """Before filming: abort unless the supervisor's table says go on."""
        d = self.supervisor.decide(self.status(t))
        if d.verdict != "film":
            if d.stop_commanding:
                self.commanding = False
            raise FlightAborted(d.reason)

    def take_control(self) -> None:
        """The first frame, take-off if asked, ``warmup_s`` of hold setpoints, then external control."""
        f, ap, link = self.flight, self.ap, self.link
        self.skeleton.wait_first(f.first_frame_timeout_s, lambda: self.go_on())
        est = link.estimate()
        if f.takeoff and not (ap.state.armed and est.position[2] > 0.5):
            self.wait_turn_to_take_off()
            est = link.estimate()
            # the autopilot's take-off climbs straight up, and no guard flies it: nobody may stand there
            safety = self.cfg.safety
            near = nearest_joint_distance(est.position[:2], self.skeleton.read().everyone)  # anyone
            if near < safety.keep_out_radius:
                raise FlightAborted(f"a performer is {near:.2f} m from the take-off point (safety.safe_distance "
                                    f"{safety.safe_distance:g} m + margin {safety.margin:g} m): not taking off")
            if self.crew is not None and (drone := self.crew.board.nearest_drone(self.crew.drone, est.position)):
                if drone[1] < safety.drone_keep_out:
                    raise FlightAborted(f"drone {drone[0]} may be {max(drone[1], 0.0):.2f} m from the take-off point "
                                        f"(safety.drone_separation {safety.drone_separation:g} m + drone_margin "
                                        f"{safety.drone_margin:g} m): not taking off")
            self.event("taking off")
            ap.takeoff(self.cfg.circle.height)
            self.event(f"took off: {ap.mode}")
        elif not ap.state.armed or est.position[2] < 0.3:
            raise FlightAborted(f"--mavlink {ap.url}: the vehicle is not flying (armed {ap.state.armed}, "
                                f"{est.position[2]:.2f} m up); pass --takeoff")
        est = link.estimate()
        if self.crew is not None:
            self.crew.board.airborne(self.crew.drone)

        def tick() -> None:
            self.sleep_until(self.clock() + self.period)
            self.go_on()

        if not hand_over(ap, f.warmup_s, lambda: link.send(est.position, np.zeros(3), est.yaw), self.clock, tick):
            link.safe("hold")
            raise FlightAborted(f"--mavlink {ap.url}: {ap.flavour.control_mode} refused (mode {ap.mode})")
        self.commanding = True
        self.commanding_since = ap.clock()
        self.event(f"{ap.flavour.control_mode}: commanding")

    def wait_turn_to_take_off(self) -> None:
        """A crew takes off one drone after another: until every drone before this one is up."""
        crew = self.crew
        if crew is None or crew.board.may_take_off(crew.drone):
            return
        self.event("waiting for the drones before this one to take off")
        deadline = self.clock() + self.flight.approach_timeout_s
        while not crew.board.may_take_off(crew.drone):
            if self.clock() > deadline:
                raise FlightAborted(f"the drones before drone {crew.drone} were not up within "
                                    f"{self.flight.approach_timeout_s:g} s: not taking off")
            self.sleep_until(self.clock() + self.period)
            self.go_on()

    def say(self, own: VehicleState, tracking_error_m: float, view_quality: float | None = None) -> None:
        """Tell the crew where this drone is at this tick, how far it trails its setpoint and how good
        its viewpoint is (nothing, alone; between ticks, from take-off to landing, its link tells
        the crew)."""
        if self.crew is not None:
            self.crew.board.say(self.crew.drone, own, self.ap.truth(), tracking_error_m, view_quality)

    def approach(self, director: Director) -> None:
        """Fly to the start pose with ``director`` (the guard routes round the subject) until it has
        settled — held for ``settle_s`` on end, or held now ``settle_s`` after it was first reached —
        within ``approach_timeout_s``."""
        f = self.flight
        reading = self.skeleton.read()
        est = self.link.estimate()
        yaw, pitch = CameraAim.feed_forward(est.position, self.filmed_centroid(reading))
        self.restart_clock()
        director.reset(self.observation(0.0, est), yaw, pitch)
        t_end = self.clock() + f.approach_timeout_s
        self.event("approach: flying to the start pose")
        first: float | None = None  # when the start pose was first reached
        since: float | None = None  # since when it has held
        settled = False
        while True:
            t = self.next_tick()
            self.skeleton.read()
            est = self.link.estimate()
            self.go_on(t)
            obs = self.observation(t, est)
            cmd = director.step(obs)
            self.carry_out(obs, cmd)
            # settled: the pose has held for settle_s, or settle_s has passed since it was first reached
            # and it holds now (a dancer on the move may never let it hold that long on end)
            if not arrived(obs, cmd, director.goal, director.subject_velocity, f.approach_tolerance_m):
                since = None
            elif not settled:
                first = t if first is None else first
                since = t if since is None else since
                settled = t - since >= f.settle_s - 1e-9 or t - first >= f.settle_s - 1e-9
                if settled and self.crew is not None:
                    self.crew.board.ready(self.crew.drone)
            # a crew films together: a settled drone holds its start pose until every drone has settled
            if settled and (self.crew is None or self.crew.board.all_ready()):
                return
            if self.clock() > t_end:
                raise FlightAborted(f"the start pose was not reached within {f.approach_timeout_s:g} s")

    # -- World --------------------------------------------------------------------------------
    def start(self) -> tuple[Observation, float, float]:
        self.ap.request_streams()
        self.t0 = self.clock()  # provisional: the times before filming are relative to a phase's start
        self.take_control()
        if self.approach_director is not None:
            self.approach(self.approach_director)
        if self.follow is not None:  # its parameters and mode first: filming time starts once it follows
            self.follow.begin(self)
            self.commanding = False
            self.event(f"{self.follow.mode}: the autopilot follows the subject")
        reading, est = self.skeleton.read(), self.link.estimate()
        self.link.fence_center = est.position[:2].copy()
        self.restart_clock()
        self.phase = "film"
        self.event("filming", fence_center=self.link.fence_center.tolist(), geofence_m=self.flight.geofence_m,
                   max_alt_m=self.flight.max_alt_m)
        if self.on_filming is not None:
            self.on_filming()
        yaw, pitch = CameraAim.feed_forward(est.position, self.filmed_centroid(reading))
        self.link.frame_camera(pitch)
        return self.observation(0.0, est, framed=True), yaw, pitch

    def observe(self) -> Observation | None:
        while True:
            t = self.next_tick()
            self.skeleton.read()
            est = self.ap.estimate()
            holding = self.supervisor.holding
            d = self.supervisor.decide(self.status(t, est))
            if d.verdict == "end":
                self.stop(d.reason, d.action, stop_commanding=d.stop_commanding)
                return None
            if est is None:
                raise FlightAborted(f"--mavlink {self.ap.url}: the autopilot sends no position estimate")
            if d.verdict == "film":
                if holding:
                    self.phase = "film"
                    self.event("skeleton stream back: filming")
                return self.observation(t, est)
            if not holding:  # the stream went stale: hold here, facing the subject's last position
                self._hold, self.phase = est.position.copy(), "hold"
                self.event(d.reason)
            assert self._hold is not None
            last = self.skeleton.last
            joints = last.joints if last is not None else est.position[None]
            yaw, pitch = CameraAim.feed_forward(self._hold, self.filmed_centroid(last) if last else centroid(joints))
            self.link.point_camera(pitch, self.period)
            sent = self.link.send(self._hold, np.zeros(3), yaw) if self.commanding else None
            self._log(Observation(t, joints, est, None), None, sent)

    def truth(self) -> GroundTruth:
        assert self._truth is not None
        return self._truth

    def apply(self, command: Command) -> None:
        assert self._obs is not None
        if self.follow is not None and self.follow.active:
            self.link.point_camera(command.gimbal_pitch, self.period)
            self.follow.step(self, self._obs)
            self._log(self._obs, command, None)
        else:
            self.carry_out(self._obs, command)

    def carry_out(self, obs: Observation, command: Command) -> None:
        """The director's command to the devices — the gimbal, and the setpoint while commanding — and the log."""
        sp = command.setpoint
        self.link.point_camera(command.gimbal_pitch, self.period)
        sent = None
        if self.commanding:
            sent = self.link.send(sp.position, sp.velocity, sp.yaw, sp.yaw_rate, sp.acceleration)
        self._log(obs, command, sent)

    @property
    def progress(self) -> float:
        d = self.flight.duration_s
        return min(self.now() / d, 1.0) if d else 0.0

    # -- the end ----------------------------------------------------------------------------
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
            self.link.safe(action)
        if self.crew is not None:
            self.crew.board.out(self.crew.drone)  # the others keep clear of where it was, and stop waiting
        if self.log is not None:
            self.log.end(self.now(), reason, stream=dict(self.skeleton.rx.counts))

    def abort(self, reason: str) -> None:
        """The flight cannot go on (an error before or during it): hold, log, stop commanding."""
        self.stop(reason, "hold", quiet=True)  # the caller reports it

    # -- events, the log and the status line ----------------------------------------------------
    def event(self, what: str, quiet: bool = False, **extra) -> None:
        t = self.now()
        self.events.append((t, what))
        if self.log is not None:
            self.log.event(t, time.monotonic(), what, **extra)
        if self.status_sink is not None and not quiet:
            self.status_sink({"event": what, "t": t})

    def _log(self, obs: Observation, cmd: Command | None, sent: tuple[Sent, float] | None) -> None:
        reading = self.skeleton.last
        assert reading is not None
        frame = reading.frame
        subject = self.subject_truth(obs.t)[1] if self.subject_truth is not None and self.phase == "film" else None
        step = StepRecord(
            t=obs.t, wall=time.monotonic(), phase=self.phase, mode=self._tick_mode, joints=obs.joints,
            frame_t=frame.t, frame_received=frame.received, frame_received_wall=frame.received_wall, own=obs.own,
            age=reading.age, sent=None if sent is None else sent[0],
            sent_wall=time.monotonic() if sent is None else sent[1], pitch=self.link.gimbal.pitch,
            truth=self.ap.truth(), subject=subject, camera=obs.camera if cmd is not None else None, command=cmd,
            others=reading.others, body_ids=reading.ids)
        if self.log is not None:
            self.log.step(step)
        self.say(obs.own, 0.0 if sent is None else float(np.linalg.norm(sent[0].position - obs.own.position)),
                 None if cmd is None else cmd.view_quality)
        if self.monitor is not None and self.crew is not None and cmd is not None and self.phase == "film":
            self.crew.board.monitor(self.crew.drone, self.monitor.read(obs, cmd))
        wall = time.monotonic()
        if self.status_sink is not None and wall - self._status_at >= 0.5:  # the status line, twice a second
            self._status_at = wall
            self.status_sink({"t": step.t, "phase": step.phase, "mode": step.mode, "armed": self.ap.state.armed,
                              "link_age_s": self.ap.heartbeat_age(), "frames": dict(self.skeleton.rx.counts),
                              "subject_distance_m": float(np.hypot(*(centroid(step.joints)[:2]
                                                                      - step.own.position[:2]))),
                              "setpoints": self.link.sent, "clamped": self.link.clamped})

    @property
    def sent(self) -> int:
        return self.link.sent


__all__ = ["AutopilotFollow", "FlightAborted", "LiveWorld", "SensorPose", "loop_clock"]
