"""The simulated world, and one episode as world + director + recorder.

Clocks: the simulation steps every ``sim_dt`` (120 Hz); the camera (detector, PID, recording)
ticks at ``camera_rate`` (30 Hz); the planner every ``planner.period``. The subject is consumed
frame by frame (the latest frame at or before the current time), never ahead.

:func:`run_episode` builds the parts it is not given from the names in the configuration, through
:func:`~dronecine.compose.compose` (the one place parts are built); everything else is passed in.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable

import numpy as np

from dronecine.camera.aim import CameraAim
from dronecine.camera.base import Detector
from dronecine.camera.gimbal import Gimbal
from dronecine.camera.sensor import ModelledCamera
from dronecine.compose import compose
from dronecine.config import EpisodeConfig, SubjectSensorConfig, ViewingCircle
from dronecine.errors import OptionError
from dronecine.guidance import circle_point, facing_azimuth
from dronecine.planners import Planner
from dronecine.records import DetectionRecord, GroundTruth, Observation, Recorder, Recording
from dronecine.safety import clear_azimuth
from dronecine.skeleton import Motion, Take, centroid, frame_index_at
from dronecine.vehicles import SimulatedVehicle
from dronecine.world import fly


def episode_seed(seed: int, clip: str) -> int:
    """The disturbance seed of one clip: derived from the evaluation seed and the clip's name, so
    that every method meets the same wind and estimate error on a clip, while different clips
    meet different ones (a single draw shared by all clips would bias a whole table)."""
    return int(np.random.SeedSequence([seed, zlib.crc32(clip.encode("utf-8"))]).generate_state(1)[0])


def start_pose(motion: Motion, circle: ViewingCircle, others: np.ndarray | None = None,
               clearance: float = 0.0, couple: bool = False) -> tuple[np.ndarray, float, float]:
    """Spec section 5: on the circle in front of the subject (azimuth = facing at t = 0), at
    height H, camera on ``c_0``. Returns (position, yaw, pitch).

    With ``others`` (the take's other performers at t = 0, ``(M, 13, 3)``) the azimuth turns from
    the facing by the smallest angle (1 degree steps, either way) that puts every joint of theirs
    at least ``clearance`` away horizontally. A deviation from the spec, which places the drone in
    front of the subject alone: in a couple that is where the partner stands (0.77-0.96 m from
    it in the five shared salsa takes), a breach before anything has flown. With ``couple`` the
    circle is centred on the couple centroid and the camera looks at it (section 9), and the turn
    clears every performer, the lead too (round the couple centroid the lead is nearer than R);
    the azimuth still starts from the lead's facing."""
    lead = motion.joints[0]
    theirs = None if others is None or not len(others) else np.asarray(others, dtype=float).reshape(-1, 3)
    c0 = centroid(lead) if theirs is None or not couple else centroid(np.concatenate([lead, theirs]))
    # round the couple centroid the lead is no longer 2.5 m away either: clear of everyone then
    keep_clear = theirs if theirs is None or not couple else np.concatenate([lead, theirs])
    pos = circle_point(c0, clear_azimuth(c0, facing_azimuth(lead), circle, keep_clear, clearance), circle)
    yaw, pitch = CameraAim.feed_forward(pos, c0)
    return pos, yaw, pitch


def start_azimuth_deg(position: np.ndarray, motion: Motion | Take, couple: bool = False) -> float:
    """The azimuth (deg) of ``position`` round what an episode of ``motion`` films at t = 0: the
    couple's centroid with ``couple`` (a take), else the lead's (the start of an offline plan)."""
    lead = motion.lead if isinstance(motion, Take) else motion
    c0 = (motion.centroid() if couple and isinstance(motion, Take) else centroid(lead.joints))[0]
    return math.degrees(math.atan2(position[1] - c0[1], position[0] - c0[0]))


class SubjectSensor:
    """What the director sees of the skeleton (spec section 5, v2): the true frame now, or a
    sensor profile's samples — at its rate, late by its delay, with white joint noise, some
    frames dropped (the last one held). Pre-drawn from the world's seeded stream."""

    def __init__(self, motion: Motion, cfg: SubjectSensorConfig, rng: np.random.Generator) -> None:
        self.motion = motion
        self.cfg = cfg
        self.samples: np.ndarray | None = None
        if cfg.rate_hz is None and cfg.delay_s == 0 and cfg.joint_noise_m == 0 and cfg.drop_fraction == 0:
            return
        rate = cfg.rate_hz or motion.fps
        ts = np.arange(0.0, motion.duration + 1.0 / rate, 1.0 / rate)
        captured = np.maximum(ts - cfg.delay_s, 0.0)
        idx = np.asarray(frame_index_at(motion.t, captured))
        samples = motion.joints[idx] + rng.normal(0.0, cfg.joint_noise_m, (len(ts),) + motion.joints.shape[1:])
        dropped = rng.random(len(ts)) < cfg.drop_fraction
        dropped[0] = False
        for k in np.flatnonzero(dropped):
            samples[k] = samples[k - 1]
            captured[k] = captured[k - 1]
        self.rate = rate
        self.samples = samples
        self.captured = captured  # when each sample's pose happened: the sensor's calibrated latency

    def _sample(self, t: float) -> int:
        assert self.samples is not None
        return min(int(math.floor(t * self.rate + 1e-9)), len(self.samples) - 1)

    def joints(self, t: float, k: int) -> np.ndarray:
        if self.samples is None:
            return self.motion.joints[k]
        return self.samples[self._sample(t)]

    def age(self, t: float) -> float:
        """How old the pose :meth:`joints` gives at ``t`` is (s)."""
        if self.samples is None:
            return 0.0
        return max(t - float(self.captured[self._sample(t)]), 0.0)


class SimulatedWorld:
    """The mocap clock, the subject sensor, a simulated vehicle with its disturbances, the
    gimbal, and the camera (a detector, on rendered frames when it needs images; the relative
    measurement of the subject)."""

    def __init__(self, motion: Motion, cfg: EpisodeConfig, vehicle: SimulatedVehicle, detector: Detector,
                 seed: int = 0, others: list[Motion] | None = None) -> None:
        self.motion = motion
        self.cfg = cfg
        self.vehicle = vehicle
        self.detector = detector
        # the world's own stream (subject sensor, camera noise): the vehicle's draws are its own
        self.rng = np.random.default_rng([seed, 0x5EED])
        self.subject = SubjectSensor(motion, cfg.subject_sensor, self.rng)
        # the take's other performers (on the subject's clock), each seen by a sensor like the
        # subject's with a stream of its own (so the subject's draws are the solo take's)
        self.others = list(others or [])
        self.partners = [SubjectSensor(m, cfg.subject_sensor, np.random.default_rng([seed, 0x5EED, 1 + i]))
                         for i, m in enumerate(self.others)]
        # the couple protocol: the planner, the camera and its aim see every performer
        self.couple = bool(self.others) and cfg.films_couple
        self.dt = cfg.sim_dt
        self.n_steps = int(math.floor(motion.duration / self.dt + 1e-9)) + 1
        self.cam_every = int(round(1.0 / (cfg.camera_rate * self.dt)))
        self._interval = self.cam_every * self.dt
        if self.cam_every < 1 or abs(self.cam_every * self.dt * cfg.camera_rate - 1.0) > 1e-6:
            raise OptionError(f"the camera period 1/{cfg.camera_rate:g} s must be a whole number of "
                              f"simulation steps of {self.dt:g} s")
        self.camera = ModelledCamera(detector, cfg.intrinsics, cfg.relative, self.rng, cfg.detection_dropout,
                                     cfg.render_size)
        self.i = 0

    # -- World
    def start(self) -> tuple[Observation, float, float]:
        others = np.stack([m.joints[0] for m in self.others]) if self.others else None
        safety = self.cfg.safety
        pos0, yaw0, pitch0 = start_pose(self.motion, self.cfg.circle, others, safety.safe_distance + safety.margin,
                                        self.couple)
        self.vehicle.reset(pos0, yaw0)
        self.gimbal = Gimbal(self.cfg.gimbal, pitch0)
        self.i = 0
        # the operator framed the shot: the camera sees the subject at the start (no dropout)
        self._k, self._true = 0, self.vehicle.truth()
        camera = self.camera.measure(0.0, self._true, self.gimbal.pitch, self._filmed(0), self._interval,
                                     framed=True)
        return (Observation(0.0, self.subject.joints(0.0, 0), self.vehicle.estimate(self._true), camera,
                            joints_age=self.subject.age(0.0), others=self._partners(0.0, 0), couple=self.couple),
                yaw0, pitch0)

    def _filmed(self, k: int) -> np.ndarray:
        """The true joints the camera films at frame ``k``: the lead's, or every performer's."""
        joints = self.motion.joints[k]
        return np.concatenate([joints, *(m.joints[k] for m in self.others)]) if self.couple else joints

    def _partners(self, t: float, k: int) -> np.ndarray | None:
        if not self.partners:
            return None
        return np.stack([p.joints(t, k) for p in self.partners])

    def observe(self) -> Observation | None:
        if self.i >= self.n_steps:
            return None
        t = self.i * self.dt
        self._k = self.motion.frame_at(t)
        self._true = self.vehicle.truth()
        est = self.vehicle.estimate(self._true)
        camera = None
        if self.i % self.cam_every == 0:
            camera = self.camera.measure(t, self._true, self.gimbal.pitch, self._filmed(self._k), self._interval)
        return Observation(t, self.subject.joints(t, self._k), est, camera, joints_age=self.subject.age(t),
                           others=self._partners(t, self._k), couple=self.couple)

    def truth(self) -> GroundTruth:
        joints = self.motion.joints[self._k]
        everyone = joints if not self.others else np.concatenate([joints, *(m.joints[self._k] for m in self.others)])
        filmed = everyone if self.couple else joints
        return GroundTruth(self.i * self.dt, self._true, self.gimbal.pitch, self._k, centroid(filmed), everyone)

    def apply(self, command) -> None:
        self.gimbal.step(command.gimbal_pitch, self.dt)
        self.vehicle.step(command.setpoint, self.dt)
        self.i += 1

    @property
    def progress(self) -> float:
        return self.i / self.n_steps

    def detection_record(self) -> DetectionRecord | None:
        return self.camera.detection_record()


def run_episode(motion: Motion | Take, cfg: EpisodeConfig = EpisodeConfig(), planner: Planner | None = None,
                vehicle: SimulatedVehicle | None = None, detector: Detector | None = None,
                progress: Callable[[float], None] | None = None) -> Recording:
    """Fly one episode and record it.

    ``motion`` is one performer, or a :class:`~dronecine.skeleton.Take` of several: then the
    planner and the camera film the couple (spec v3 section 9), or its lead alone with
    ``cfg.subject`` "lead" or the method ``paper-lead`` (the solo protocol); the safety guard and
    the recorded clearance see every performer either way.

    ``planner``, ``vehicle`` and ``detector`` are built from ``cfg.method``, ``cfg.vehicle`` and
    ``cfg.feedback`` only where the caller gave none; a planner may be any object with the
    :class:`~dronecine.planners.base.Planner` members. ``progress`` receives the fraction done
    now and then.
    """
    others: list[Motion] = []
    filmed: Motion | Take = motion
    if isinstance(motion, Take):  # the lead names the episode's seed, the guard sees all
        others = [motion.performer(k) for k in range(1, motion.performers)]
        filmed = motion if others and cfg.films_couple else motion.lead
        motion = motion.lead
    seed = episode_seed(cfg.seed, motion.name)
    # without a plan file a rehearsed method's rehearsal is the performance itself (the couple's)
    parts = compose(cfg, filmed, cfg.sim_dt, seed=seed, planner=planner, vehicle=vehicle, detector=detector)
    assert parts.vehicle is not None
    world = SimulatedWorld(motion, cfg, parts.vehicle, parts.detector, seed, others)
    recorder = Recorder()
    fly(world, parts.director, recorder, progress, report_every=max(1, world.n_steps // 50))
    return recorder.finish(motion.name, cfg, method=getattr(parts.planner, "name", cfg.method),
                           detection=world.detection_record())
