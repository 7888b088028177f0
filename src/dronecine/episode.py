"""The closed loop: subject -> planner -> reference -> vehicle -> camera, at fixed rates.

Clocks: the simulation steps every ``sim_dt`` (120 Hz); the camera (detector, PID, recording)
ticks at ``camera_rate`` (30 Hz); the planner every ``planner.period``. The subject is consumed
frame by frame (the latest frame at or before the current time), never ahead.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from dronecine.camera import Intrinsics
from dronecine.disturbances import DisturbanceConfig
from dronecine.errors import InputError, OptionError
from dronecine.framing import (
    CameraAim,
    CameraView,
    Detector,
    FramingConfig,
    GeometricDetector,
    Gimbal,
)
from dronecine.planners import make_planner
from dronecine.planners.base import Observation, Waypoint, WorldWaypoint
from dronecine.skeleton import Motion, centroid, facing
from dronecine.vehicles import make_vehicle
from dronecine.vehicles.base import Envelope
from dronecine.vehicles.guidance import ReferenceShaper, SubjectFilter, keep_out
from dronecine.viewpoint import QualityConfig, ViewingCircle

MIN_DURATION_S = 1.0


@dataclass(frozen=True)
class EpisodeConfig:
    """Everything behind one episode; serialised into every result."""

    method: str = "paper"
    vehicle: str = "quadrotor"
    seed: int = 0
    sim_dt: float = 1.0 / 120.0  # s: the mocap rate, and 4 steps per 30 Hz camera frame
    camera_rate: float = 30.0  # Hz
    envelope: Envelope = field(default_factory=Envelope)
    circle: ViewingCircle = field(default_factory=ViewingCircle)
    intrinsics: Intrinsics = field(default_factory=Intrinsics)
    quality: QualityConfig = field(default_factory=QualityConfig)  # the metric's rule (spec section 3)
    disturbances: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    framing: FramingConfig = field(default_factory=FramingConfig)
    planner_options: dict = field(default_factory=dict)
    feedback: str = "geometric"  # camera adjustment from "geometric" projection or "vision" on rendered frames
    render_size: tuple[int, int] = (640, 360)  # frames rendered for the vision detector
    subject_filter_hz: float = 1.0  # Hz, natural frequency of the guidance's subject filter (inf: raw)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Recording:
    """Per camera frame (``N`` rows) plus per planning cycle (``plans``)."""

    clip: str
    method: str
    t: np.ndarray  # (N,)
    position: np.ndarray  # (N, 3) true
    position_est: np.ndarray  # (N, 3)
    velocity: np.ndarray  # (N, 3) true
    yaw: np.ndarray  # (N,) true heading, rad
    yaw_cmd: np.ndarray  # (N,) commanded heading (estimated frame), rad
    pitch: np.ndarray  # (N,) gimbal pitch, rad
    frame_index: np.ndarray  # (N,) subject frame shown
    detected: np.ndarray  # (N,) bool, the detector had a usable measurement
    setpoint_distance_min: float  # m, min horizontal distance of any commanded position (estimate)
    reference_peaks: dict  # peak speed/acceleration/yaw rate of the commanded reference
    plans: list[dict]
    sim_steps: int
    detection: dict = field(default_factory=dict)  # vision feedback: IoU and centre error per frame


def make_detector(feedback: str) -> Detector:
    if feedback == "geometric":
        return GeometricDetector()
    if feedback == "vision":
        from dronecine.vision import MotionDetector

        return MotionDetector()
    raise OptionError(f"unknown feedback {feedback!r}; use 'geometric' or 'vision'")


def _score_mask(rows: dict, mask: np.ndarray | None, truth: np.ndarray, uv, center_of) -> None:
    """IoU and centre error (px) of a detector mask against the renderer's silhouette (NaN: none)."""
    if mask is None or uv is None:
        rows["iou"].append(np.nan)
        rows["center_error_px"].append(np.nan)
        return
    a, b = mask > 0, truth > 0
    union = np.logical_or(a, b).sum()
    rows["iou"].append(float(np.logical_and(a, b).sum() / union) if union else np.nan)
    c = center_of(truth)
    rows["center_error_px"].append(float(np.linalg.norm(np.asarray(uv) - c)) if c is not None else np.nan)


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


def run_episode(motion: Motion, cfg: EpisodeConfig = EpisodeConfig(), detector: Detector | None = None,
                progress: Callable[[float], None] | None = None) -> Recording:
    """Fly one episode and record it. ``progress`` receives the fraction done now and then."""
    if motion.duration < MIN_DURATION_S:
        raise InputError(motion.source or motion.name,
                         f"clip lasts {motion.duration:.2f} s; at least {MIN_DURATION_S:g} s is needed")
    detector = detector or make_detector(cfg.feedback)
    renderer = None
    if detector.needs_image:
        from dronecine.render.camera_view import CameraPose, CameraRenderer, render_size, silhouette_center

        render_intr = render_size(*cfg.render_size, cfg.intrinsics.hfov_deg)
        renderer = CameraRenderer(render_intr)
        det_rows: dict[str, list] = {"iou": [], "center_error_px": []}
    dt = cfg.sim_dt
    duration = motion.duration
    n_steps = int(math.floor(duration / dt + 1e-9)) + 1
    cam_every = int(round(1.0 / (cfg.camera_rate * dt)))
    if cam_every < 1 or abs(cam_every * dt * cfg.camera_rate - 1.0) > 1e-6:
        raise OptionError(f"the camera period 1/{cfg.camera_rate:g} s must be a whole number of "
                          f"simulation steps of {dt:g} s")
    vehicle = make_vehicle(cfg.vehicle, cfg.disturbances, duration, dt, episode_seed(cfg.seed, motion.name))
    planner = make_planner(cfg.method, cfg.envelope, cfg.circle, cfg.planner_options)
    env = cfg.envelope

    pos0, yaw0, pitch0 = start_pose(motion, cfg.circle)
    vehicle.reset(pos0, yaw0)
    est = vehicle.estimate()
    aim = CameraAim(cfg.framing, cfg.intrinsics)
    ff_yaw, ff_pitch = aim.feed_forward(est.position, centroid(motion.joints[0]))
    # "camera centred on c_0" at the start: the operator framed the shot before take-off
    aim.pid.preset(np.array([ff_yaw - yaw0, ff_pitch - pitch0]))
    gimbal = Gimbal(env, pitch0)
    shaper = ReferenceShaper(env, est.position, est.yaw)
    planner.reset(Observation(0.0, motion.joints[0], est))
    waypoint: Waypoint = WorldWaypoint(0.0, est.position.copy())
    subject = SubjectFilter(cfg.subject_filter_hz * 2 * math.pi, centroid(motion.joints[0]))
    next_plan = 0.0

    rows: dict[str, list] = {k: [] for k in ("t", "position", "position_est", "velocity", "yaw", "pitch",
                                             "frame_index", "detected", "yaw_cmd")}
    plans: list[dict] = []
    sp_min = math.inf
    peaks = {"speed_xy": 0.0, "accel_xy": 0.0, "speed_z": 0.0, "yaw_rate_deg": 0.0}
    report_every = max(1, n_steps // 50)

    for i in range(n_steps):
        t = i * dt
        k = motion.frame_at(t)
        joints = motion.joints[k]
        c = centroid(joints)
        est = vehicle.estimate()
        c_xy, c_vel = subject.update(c, dt)

        obs = Observation(t, joints, est)
        camera_tick = i % cam_every == 0
        if camera_tick:
            true = vehicle.truth()
            if renderer is None:
                view = CameraView(t, true.position, true.yaw, gimbal.pitch, cfg.intrinsics, joints)
                uv = detector.locate(view)
                aim.measure(uv, cam_every * dt)
            else:
                image, truth_mask = renderer.render(joints, CameraPose(true.position, true.yaw, gimbal.pitch))
                view = CameraView(t, true.position, true.yaw, gimbal.pitch, render_intr, joints, image)
                uv = detector.locate(view)
                aim.measure(uv, cam_every * dt, render_intr)
                _score_mask(det_rows, getattr(detector, "mask", None) if uv is not None else None, truth_mask,
                            uv, silhouette_center)
            planner.observe(obs)
            for key, val in (("t", t), ("position", true.position), ("position_est", est.position),
                             ("velocity", true.velocity), ("yaw", true.yaw), ("pitch", gimbal.pitch),
                             ("frame_index", k), ("detected", uv is not None)):
                rows[key].append(val)

        if t >= next_plan - 1e-9:
            waypoint = planner.plan(obs)
            target, _ = waypoint.goal(t + planner.period, c_xy, c_vel)
            plans.append({"t": t, "target": keep_out(target, c[:2], env.safe_distance).tolist(),
                          **waypoint.info})
            next_plan += planner.period

        goal, goal_vel = waypoint.goal(t, c_xy, c_vel)
        goal = keep_out(goal, c[:2], env.safe_distance)
        yaw_cmd, pitch_cmd = aim.command(est.position, c)
        if camera_tick:
            rows["yaw_cmd"].append(yaw_cmd)
        sp = shaper.step(goal, goal_vel, yaw_cmd, dt, keep_out_center=c[:2])
        sp_min = min(sp_min, float(np.hypot(*(sp.position[:2] - c[:2]))))
        peaks["speed_xy"] = max(peaks["speed_xy"], float(np.hypot(*sp.velocity[:2])))
        peaks["accel_xy"] = max(peaks["accel_xy"], float(np.hypot(*sp.acceleration[:2])))
        peaks["speed_z"] = max(peaks["speed_z"], abs(float(sp.velocity[2])))
        peaks["yaw_rate_deg"] = max(peaks["yaw_rate_deg"], abs(math.degrees(sp.yaw_rate)))
        gimbal.step(pitch_cmd, dt)
        vehicle.step(sp, dt)
        if progress is not None and i % report_every == 0:
            progress(i / n_steps)

    if progress is not None:
        progress(1.0)
    arr = {k: np.asarray(v) for k, v in rows.items()}
    detection = {k: np.asarray(v, dtype=float) for k, v in det_rows.items()} if renderer is not None else {}
    if renderer is not None:
        detection["held_frames"] = float(getattr(detector, "held", 0))
    return Recording(clip=motion.name, method=cfg.method, t=arr["t"], position=arr["position"],
                     position_est=arr["position_est"], velocity=arr["velocity"], yaw=arr["yaw"], yaw_cmd=arr["yaw_cmd"],
                     pitch=arr["pitch"], frame_index=arr["frame_index"].astype(int),
                     detected=arr["detected"].astype(bool), detection=detection, setpoint_distance_min=sp_min,
                     reference_peaks=peaks, plans=plans,
                     sim_steps=n_steps)
