"""The simulated stage and its drones: what every drone of a crew shares, and what each has.

The **stage** is the performance and what is common to everyone over it: the mocap clock, the
performers, their subject sensor (one skeleton stream feeds every drone), and one wind field
(spatially uniform: every drone feels a gust at once). A **drone** is its vehicle (with its own
navigation estimate and its errors), its gimbal, its camera (a detector, the relative
measurement) and its :class:`~dronecine.director.Director`. One :meth:`SimulatedStage.tick` steps
every drone: all of them observe the same instant, then each director decides, then every vehicle
and gimbal moves. Each drone's observation names the others (:class:`~dronecine.records.PeerState`:
their estimated positions and velocities, how far each trails its setpoint); its ground truth names
their true positions, so the separation is recorded by truth.

Clocks: the simulation steps every ``sim_dt`` (120 Hz); the camera (detector, PID, recording)
ticks at ``camera_rate`` (30 Hz); the planner every ``planner.period``. The subject is consumed
frame by frame (the latest frame at or before the current time), never ahead.

With one drone this is the loop of :func:`dronecine.live.loop.fly` with the simulated world of before,
value for value: drone 0 draws from the streams the single drone did (its vehicle from the take's
seed, its camera from the stage's stream after the subject sensor's draws); drone ``k > 0`` has
streams of its own and flies in drone 0's wind.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from dronecine.camera.base import Detector
from dronecine.camera.gimbal import Gimbal
from dronecine.camera.sensor import ModelledCamera
from dronecine.cast import Cast
from dronecine.config import EpisodeConfig
from dronecine.director import Director
from dronecine.editing import Cutter
from dronecine.errors import OptionError
from dronecine.monitor import Monitor, MonitorReading
from dronecine.records import (
    Command,
    DetectionRecord,
    GroundTruth,
    Observation,
    PeerState,
    Recorder,
    Recording,
    VehicleState,
)
from dronecine.skeleton import Motion, centroid
from dronecine.start_pose import start_pose, start_turn
from dronecine.subject_sensor import SubjectSensor
from dronecine.vehicles import SimulatedVehicle
from dronecine.vehicles.disturbances import WindField

MAX_DRONES = 3  # a crew of 1 to 3 (spec v4 section 10)


def check_crew(drones: int) -> None:
    """A crew's size is 1 to :data:`MAX_DRONES` (a one-line error otherwise)."""
    if not 1 <= drones <= MAX_DRONES:
        raise OptionError(f"a crew has 1 to {MAX_DRONES} drones, got {drones}")


def drone_seed(seed: int, drone: int) -> int:
    """The vehicle seed of drone ``drone`` in a take of seed ``seed``: drone 0's is the take's own
    (the single drone of before), every other drone's a stream of its own."""
    if drone == 0:
        return seed
    return int(np.random.SeedSequence([seed, drone]).generate_state(1)[0])


@dataclass
class SimulatedDrone:
    """One drone of a simulated stage: a vehicle, a Director, a detector; the stage gives it a
    camera, a gimbal and a recorder when it joins."""

    vehicle: SimulatedVehicle
    director: Director
    detector: Detector
    index: int = 0
    camera: ModelledCamera | None = None
    gimbal: Gimbal | None = None
    recorder: Recorder = field(default_factory=Recorder)
    monitor: Monitor | None = None  # what its camera tells a crew's editor (None: no editor)
    command: Command | None = None  # the last one (its setpoint: the drone's tracking error)
    true: VehicleState | None = None  # this step's
    estimate: VehicleState | None = None

    def peer_state(self) -> PeerState:
        """What this drone tells the others of itself this step."""
        assert self.estimate is not None
        est = self.estimate
        lag = 0.0 if self.command is None else float(np.linalg.norm(self.command.setpoint.position - est.position))
        quality = 0.0 if self.command is None else self.command.view_quality
        return PeerState(self.index, est.position, est.velocity, lag, quality, self.vehicle.error.accuracy_m)


class SimulatedStage:
    """The mocap clock, the performers and their subject sensor, the wind; the drones over them."""

    def __init__(self, motion: Motion, cfg: EpisodeConfig, drones: Sequence[SimulatedDrone], seed: int = 0,
                 others: list[Motion] | None = None, editor: Cutter | None = None) -> None:
        check_crew(len(drones))
        # a crew's live editor: at every camera frame it cuts on the drones' monitors
        self.editor = editor
        self.programme: list[int] = []
        self.motion = motion
        self.cfg = cfg
        self.drones = list(drones)
        self.wind: WindField = self.drones[0].vehicle.wind  # the stage's one field
        if any(d.vehicle.wind is not self.wind for d in self.drones):
            raise ValueError("every drone of a stage flies in its one wind field (build them with wind=)")
        # the stage's own stream (subject sensor, then drone 0's camera): a vehicle's draws are its own
        self.rng = np.random.default_rng([seed, 0x5EED])
        self.subject = SubjectSensor(motion, cfg.subject_sensor, self.rng)
        # the take's other performers (on the subject's clock), each seen by a sensor like the
        # subject's with a stream of its own (so the subject's draws are the solo take's)
        self.others = list(others or [])
        self.partners = [SubjectSensor(m, cfg.subject_sensor, np.random.default_rng([seed, 0x5EED, 1 + i]))
                         for i, m in enumerate(self.others)]
        # the couple protocol: the planner, the camera and its aim see every performer
        self.cast = Cast.of(1 + len(self.others), cfg.films_couple)
        self.dt = cfg.sim_dt
        self.n_steps = int(math.floor(motion.duration / self.dt + 1e-9)) + 1
        self.cam_every = int(round(1.0 / (cfg.camera_rate * self.dt)))
        self._interval = self.cam_every * self.dt
        if self.cam_every < 1 or abs(self.cam_every * self.dt * cfg.camera_rate - 1.0) > 1e-6:
            raise OptionError(f"the camera period 1/{cfg.camera_rate:g} s must be a whole number of "
                              f"simulation steps of {self.dt:g} s")
        for k, drone in enumerate(self.drones):
            drone.index = k
            rng = self.rng if k == 0 else np.random.default_rng([seed, 0x5EED, 0, k])
            drone.camera = ModelledCamera(drone.detector, cfg.intrinsics, cfg.relative, rng, cfg.detection_dropout,
                                          cfg.render_size)
        self.i = 0
        self._k = 0
        self._told: list[PeerState] | None = None  # this tick's peer states, once told

    # -- the performers
    def everyone(self, k: int) -> np.ndarray:
        """Every performer's true joints at frame ``k``, the subject's first."""
        joints = self.motion.joints[k]
        return joints if not self.others else np.concatenate([joints, *(m.joints[k] for m in self.others)])

    def filmed(self, k: int) -> np.ndarray:
        """The true joints the cameras film at frame ``k``: the lead's, or every performer's."""
        return self.cast.filmed(self.everyone(k))

    def _partners(self, t: float, k: int) -> np.ndarray | None:
        if not self.partners:
            return None
        return np.stack([p.joints(t, k) for p in self.partners])

    def _peers(self, drone: SimulatedDrone) -> tuple[PeerState, ...]:
        """What the other drones tell ``drone`` (within a tick, each told once for all)."""
        told = self._told if self._told is not None else [d.peer_state() for d in self.drones]
        return tuple(p for p in told if p.drone != drone.index)

    def _truth(self, drone: SimulatedDrone, everyone: np.ndarray, filmed_centroid: np.ndarray) -> GroundTruth:
        assert drone.true is not None and drone.gimbal is not None
        peers = None if len(self.drones) == 1 else \
            np.array([d.true.position for d in self.drones if d is not drone and d.true is not None])
        return GroundTruth(self.i * self.dt, drone.true, drone.gimbal.pitch, self._k, filmed_centroid, everyone,
                           peers)

    # -- the loop
    def start(self) -> None:
        """Every drone at its start pose, its director reset on the framed first view."""
        others = np.stack([m.joints[0] for m in self.others]) if self.others else None
        self.i, self._k = 0, 0
        self.programme = []
        poses = []
        safety = self.cfg.safety
        placed: list[np.ndarray] = []  # the crew's start positions so far: none nearer than the separation
        for drone in self.drones:
            pos0, yaw0, pitch0 = start_pose(self.motion, self.cfg.circle, others, safety.keep_out_radius,
                                            self.cast.couple, start_turn(drone.index, len(self.drones)),
                                            np.array(placed) if placed else None,
                                            safety.drone_keep_out)
            placed.append(pos0)
            drone.vehicle.reset(pos0, yaw0)
            drone.gimbal = Gimbal(self.cfg.gimbal, pitch0)
            drone.true = drone.vehicle.truth()
            drone.estimate = drone.vehicle.estimate(drone.true)
            poses.append((yaw0, pitch0))
        for drone, (yaw0, pitch0) in zip(self.drones, poses, strict=True):
            assert drone.camera is not None and drone.gimbal is not None and drone.true is not None
            assert drone.estimate is not None
            # the operator framed the shot: the camera sees the subject at the start (no dropout)
            camera = drone.camera.measure(0.0, drone.true, drone.gimbal.pitch, self.filmed(0), self._interval,
                                          framed=True)
            first = Observation(0.0, self.subject.joints(0.0, 0), drone.estimate, camera,
                                joints_age=self.subject.age(0.0), others=self._partners(0.0, 0),
                                couple=self.cast.couple, peers=self._peers(drone), drone=drone.index,
                                accuracy_m=drone.vehicle.error.accuracy_m)
            drone.director.reset(first, yaw0, pitch0)

    def tick(self) -> bool:
        """One step of every drone; False (nothing done) once the performance is over."""
        if self.i >= self.n_steps:
            return False
        t = self.i * self.dt
        self._k = self.motion.frame_at(t)
        for drone in self.drones:
            drone.true = drone.vehicle.truth()
            drone.estimate = drone.vehicle.estimate(drone.true)
        joints, age, partners = self.subject.joints(t, self._k), self.subject.age(t), self._partners(t, self._k)
        camera_frame = self.i % self.cam_every == 0
        everyone = self.everyone(self._k)  # the performers' true joints, once for every drone
        filmed = self.cast.filmed(everyone)
        filmed_c = centroid(filmed)
        # what each drone tells the others this step (its estimate, its last command): once for all
        self._told = [d.peer_state() for d in self.drones] if len(self.drones) > 1 else []
        steps = []
        for drone in self.drones:
            assert drone.camera is not None and drone.gimbal is not None and drone.true is not None
            camera = None
            if camera_frame:
                camera = drone.camera.measure(t, drone.true, drone.gimbal.pitch, filmed, self._interval)
            assert drone.estimate is not None
            obs = Observation(t, joints, drone.estimate, camera, joints_age=age, others=partners,
                              couple=self.cast.couple, peers=self._peers(drone), drone=drone.index,
                              accuracy_m=drone.vehicle.error.accuracy_m)
            steps.append((drone, obs, drone.director.step(obs)))
        for drone, obs, cmd in steps:
            drone.recorder.record(obs, cmd, self._truth(drone, everyone, filmed_c))
        if camera_frame and self.editor is not None:
            readings: list[MonitorReading | None] = [None if d.monitor is None else d.monitor.read(obs, cmd)
                                                     for d, obs, cmd in steps]
            self.programme.append(self.editor.cut(readings))
        for drone, _, cmd in steps:
            assert drone.gimbal is not None
            drone.gimbal.step(cmd.gimbal_pitch, self.dt)
            drone.vehicle.step(cmd.setpoint, self.dt)
            drone.command = cmd
        self._told = None
        self.i += 1
        return True

    @property
    def progress(self) -> float:
        return self.i / self.n_steps

    def run(self, progress: Callable[[float], None] | None = None, report_every: int = 50) -> None:
        """The whole performance: :meth:`start`, then :meth:`tick` until it ends."""
        self.start()
        while self.tick():
            if progress is not None and self.i % report_every == 0:
                progress(self.progress)
        if progress is not None:
            progress(1.0)

    def detection_record(self, drone: int = 0) -> DetectionRecord | None:
        camera = self.drones[drone].camera
        return None if camera is None else camera.detection_record()

    def recordings(self, clip: str, method: str) -> list[Recording]:
        """Every drone's recording of the performance flown (a crew's with its editor's programme)."""
        programme = np.array(self.programme, dtype=int) if self.editor is not None else None
        return [replace(d.recorder.finish(clip, self.cfg, method=method, detection=self.detection_record(d.index),
                                          drone=d.index), programme=programme) for d in self.drones]


__all__ = ["MAX_DRONES", "SimulatedDrone", "SimulatedStage", "check_crew", "drone_seed"]
