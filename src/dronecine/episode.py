"""The simulated world, and one episode as world + director + recorder.

Clocks: the simulation steps every ``sim_dt`` (120 Hz); the camera (detector, PID, recording)
ticks at ``camera_rate`` (30 Hz); the planner every ``planner.period``. The subject is consumed
frame by frame (the latest frame at or before the current time), never ahead.

:func:`run_episode` builds the parts it is not given from the names in the configuration (the
registries :data:`~dronecine.planners.PLANNERS`, :data:`~dronecine.vehicles.VEHICLES`,
:data:`~dronecine.camera.detectors.FEEDBACKS`), in one visible place; everything else is passed
in.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from dronecine.camera.aim import CameraAim
from dronecine.camera.detectors import FEEDBACKS, CameraView, Detector
from dronecine.camera.gimbal import Gimbal
from dronecine.camera.pinhole import camera_axes
from dronecine.config import EpisodeConfig, Intrinsics, SubjectSensorConfig, ViewingCircle
from dronecine.director import Director
from dronecine.errors import InputError, OptionError
from dronecine.planners import PLANNERS, Planner
from dronecine.records import CameraMeasurement, DetectionRecord, GroundTruth, Observation, Recorder, Recording
from dronecine.skeleton import Motion, centroid, facing, frame_index_at
from dronecine.vehicles import VEHICLES, SimulatedVehicle
from dronecine.world import fly

MIN_DURATION_S = 1.0


def episode_seed(seed: int, clip: str) -> int:
    """The disturbance seed of one clip: derived from the evaluation seed and the clip's name, so
    that every method meets the same wind and estimate error on a clip, while different clips
    meet different ones (a single draw shared by all clips would bias a whole table)."""
    return int(np.random.SeedSequence([seed, zlib.crc32(clip.encode("utf-8"))]).generate_state(1)[0])


def start_pose(motion: Motion, circle: ViewingCircle) -> tuple[np.ndarray, float, float]:
    """Spec section 5: on the circle in front of the subject (azimuth = facing at t = 0), at
    height H, camera on ``c_0``. Returns (position, yaw, pitch)."""
    c0 = centroid(motion.joints[0])
    f = facing(motion.joints[0])
    az = math.atan2(f[1], f[0]) if np.hypot(*f) > 0 else 0.0
    pos = np.array([c0[0] + circle.radius * math.cos(az), c0[1] + circle.radius * math.sin(az), circle.height])
    yaw, pitch = CameraAim.feed_forward(pos, c0)
    return pos, yaw, pitch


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
        idx = np.asarray(frame_index_at(motion.t, np.maximum(ts - cfg.delay_s, 0.0)))
        samples = motion.joints[idx] + rng.normal(0.0, cfg.joint_noise_m, (len(ts),) + motion.joints.shape[1:])
        dropped = rng.random(len(ts)) < cfg.drop_fraction
        dropped[0] = False
        for k in np.flatnonzero(dropped):
            samples[k] = samples[k - 1]
        self.rate = rate
        self.samples = samples

    def joints(self, t: float, k: int) -> np.ndarray:
        if self.samples is None:
            return self.motion.joints[k]
        return self.samples[min(int(math.floor(t * self.rate + 1e-9)), len(self.samples) - 1)]


class SimulatedWorld:
    """The mocap clock, the subject sensor, a simulated vehicle with its disturbances, the
    gimbal, and the camera (a detector, on rendered frames when it needs images; the relative
    measurement of the subject)."""

    def __init__(self, motion: Motion, cfg: EpisodeConfig, vehicle: SimulatedVehicle, detector: Detector,
                 seed: int = 0) -> None:
        self.motion = motion
        self.cfg = cfg
        self.vehicle = vehicle
        self.detector = detector
        # the world's own stream (subject sensor, camera noise): the vehicle's draws are its own
        self.rng = np.random.default_rng([seed, 0x5EED])
        self.subject = SubjectSensor(motion, cfg.subject_sensor, self.rng)
        self.dt = cfg.sim_dt
        self.n_steps = int(math.floor(motion.duration / self.dt + 1e-9)) + 1
        self.cam_every = int(round(1.0 / (cfg.camera_rate * self.dt)))
        if self.cam_every < 1 or abs(self.cam_every * self.dt * cfg.camera_rate - 1.0) > 1e-6:
            raise OptionError(f"the camera period 1/{cfg.camera_rate:g} s must be a whole number of "
                              f"simulation steps of {self.dt:g} s")
        self.renderer = None
        self.camera_intrinsics: Intrinsics = cfg.intrinsics
        if detector.needs_image:
            from dronecine.camera.renderer import CameraRenderer, render_size

            self.camera_intrinsics = render_size(*cfg.render_size, cfg.intrinsics.hfov_deg)
            self.renderer = CameraRenderer(self.camera_intrinsics)
        self._iou: list[float] = []
        self._center_error: list[float] = []
        self.i = 0

    # -- World
    def start(self) -> tuple[Observation, float, float]:
        pos0, yaw0, pitch0 = start_pose(self.motion, self.cfg.circle)
        self.vehicle.reset(pos0, yaw0)
        self.gimbal = Gimbal(self.cfg.gimbal, pitch0)
        self.i = 0
        # the operator framed the shot: the camera sees the subject at the start (no dropout)
        self._k, self._true = 0, self.vehicle.truth()
        camera = self._measure(0.0, self.motion.joints[0], dropout=False)
        return Observation(0.0, self.subject.joints(0.0, 0), self.vehicle.estimate(self._true), camera), yaw0, pitch0

    def observe(self) -> Observation | None:
        if self.i >= self.n_steps:
            return None
        t = self.i * self.dt
        self._k = self.motion.frame_at(t)
        joints = self.motion.joints[self._k]
        self._true = self.vehicle.truth()
        est = self.vehicle.estimate(self._true)
        camera = None
        if self.i % self.cam_every == 0:
            camera = self._measure(t, joints)
        return Observation(t, self.subject.joints(t, self._k), est, camera)

    def truth(self) -> GroundTruth:
        joints = self.motion.joints[self._k]
        return GroundTruth(self.i * self.dt, self._true, self.gimbal.pitch, self._k, centroid(joints), joints)

    def apply(self, command) -> None:
        self.gimbal.step(command.gimbal_pitch, self.dt)
        self.vehicle.step(command.setpoint, self.dt)
        self.i += 1

    @property
    def progress(self) -> float:
        return self.i / self.n_steps

    # -- the camera
    def _measure(self, t: float, joints: np.ndarray, dropout: bool = True) -> CameraMeasurement:
        uv = self._detect(t, joints)
        if dropout and self.cfg.detection_dropout > 0 and self.rng.random() < self.cfg.detection_dropout:
            uv = None
        pitch = self.gimbal.pitch
        base = CameraMeasurement(t, uv, self.camera_intrinsics, self.cam_every * self.dt, pitch)
        rel = self.cfg.relative
        if uv is None or not rel.enabled:
            return base
        if self.renderer is not None:  # vision: the director derives the range from the mask's height
            mask = self.detector.mask
            rows = np.flatnonzero(mask.any(axis=1)) if mask is not None else np.array([])
            return replace(base, extent_px=float(rows[-1] - rows[0] + 1) if rows.size else None)
        # geometric feedback's model: the true bearing and range to the centroid, with noise
        true = self._true
        r = camera_axes(true.yaw, pitch) @ (centroid(joints) - true.position)
        rng_true = float(np.linalg.norm(r))
        az = math.atan2(r[0], r[2]) + math.radians(rel.bearing_sigma_deg) * self.rng.standard_normal()
        el = math.atan2(r[1], math.hypot(r[0], r[2])) + math.radians(rel.bearing_sigma_deg) * self.rng.standard_normal()
        bearing = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
        measured_range = rng_true * (1.0 + rel.range_sigma_frac * self.rng.standard_normal())
        return replace(base, bearing=bearing, range=measured_range)

    def _detect(self, t: float, joints: np.ndarray) -> np.ndarray | None:
        true = self._true
        if self.renderer is None:
            view = CameraView(t, true.position, true.yaw, self.gimbal.pitch, self.camera_intrinsics, joints)
            return self.detector.locate(view)
        from dronecine.camera.renderer import CameraPose

        image, truth_mask = self.renderer.render(joints, CameraPose(true.position, true.yaw, self.gimbal.pitch))
        view = CameraView(t, true.position, true.yaw, self.gimbal.pitch, self.camera_intrinsics, joints, image)
        uv = self.detector.locate(view)
        self._score_mask(self.detector.mask if uv is not None else None, truth_mask, uv)
        return uv

    def _score_mask(self, mask: np.ndarray | None, truth: np.ndarray, uv: np.ndarray | None) -> None:
        """IoU and centre error (px) of a detector mask against the renderer's silhouette (NaN: none)."""
        from dronecine.camera.renderer import silhouette_center

        if mask is None or uv is None:
            self._iou.append(np.nan)
            self._center_error.append(np.nan)
            return
        a, b = mask > 0, truth > 0
        union = np.logical_or(a, b).sum()
        self._iou.append(float(np.logical_and(a, b).sum() / union) if union else np.nan)
        c = silhouette_center(truth)
        self._center_error.append(float(np.linalg.norm(np.asarray(uv) - c)) if c is not None else np.nan)

    def detection_record(self) -> DetectionRecord | None:
        if self.renderer is None:
            return None
        return DetectionRecord(np.asarray(self._iou, dtype=float), np.asarray(self._center_error, dtype=float),
                               int(self.detector.held))


def build_director(cfg: EpisodeConfig, planner: Planner) -> Director:
    """The director of an episode: ``planner`` with the configuration's guidance, safety and aim."""
    return Director(planner, cfg.sim_dt, cfg.airframe, cfg.safety, cfg.framing, cfg.subject_filter_hz, cfg.relative)


def run_episode(motion: Motion, cfg: EpisodeConfig = EpisodeConfig(), planner: Planner | None = None,
                vehicle: SimulatedVehicle | None = None, detector: Detector | None = None,
                progress: Callable[[float], None] | None = None) -> Recording:
    """Fly one episode and record it.

    ``planner``, ``vehicle`` and ``detector`` are built from ``cfg.method``, ``cfg.vehicle`` and
    ``cfg.feedback`` only where the caller gave none; a planner may be any object with the
    :class:`~dronecine.planners.base.Planner` members. ``progress`` receives the fraction done
    now and then.
    """
    if motion.duration < MIN_DURATION_S:
        raise InputError(motion.source or motion.name,
                         f"clip lasts {motion.duration:.2f} s; at least {MIN_DURATION_S:g} s is needed")
    if planner is None:
        planner = PLANNERS[cfg.method](cfg.planner_options, cfg.airframe, cfg.safety, cfg.circle)
    seed = episode_seed(cfg.seed, motion.name)
    if vehicle is None:
        vehicle = VEHICLES[cfg.vehicle](cfg.disturbances, motion.duration, cfg.sim_dt, seed)
    if detector is None:
        detector = FEEDBACKS[cfg.feedback]()
    world = SimulatedWorld(motion, cfg, vehicle, detector, seed)
    recorder = Recorder()
    fly(world, build_director(cfg, planner), recorder, progress, report_every=max(1, world.n_steps // 50))
    return recorder.finish(motion.name, cfg, method=getattr(planner, "name", cfg.method),
                           detection=world.detection_record())
