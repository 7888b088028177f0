"""Every setting behind a reported number, with the evaluation spec's defaults, in one place.

Each concern has its own frozen dataclass; :class:`EpisodeConfig` gathers them and is serialised
into every result, so that a table can always be traced to its settings. The method's own
parameters (command cycle, smoothing, ...) live beside each planner (``planners/*.py``) and reach
it through ``EpisodeConfig.planner_options``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np


# -- the camera (spec section 2) -------------------------------------------------------------
@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics. Defaults: 1280 x 720, 66 deg horizontal field of view (spec section 2;
    a DJI Mavic Pro's 78.8 deg diagonal is about 66 deg horizontal at 16:9)."""

    width: int = 1280
    height: int = 720
    hfov_deg: float = 66.0

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (square pixels): ``(W / 2) / tan(hfov / 2)``."""
        return (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def center(self) -> tuple[float, float]:
        return (self.width / 2.0, self.height / 2.0)

    @property
    def vfov_deg(self) -> float:
        return math.degrees(2.0 * math.atan((self.height / 2.0) / self.focal_px))


@dataclass(frozen=True)
class GimbalLimits:
    """Pitch-only stabilized gimbal (spec section 5): [-90, +30] deg at <= 90 deg/s."""

    pitch_min_deg: float = -90.0
    pitch_max_deg: float = 30.0
    rate_deg: float = 90.0  # deg/s


@dataclass(frozen=True)
class FramingConfig:
    """Camera adjustment (paper Sec. III-C): PID on the screen error, expressed as angles (rad)
    so the gains do not depend on the image size. Output is a correction to yaw and gimbal
    pitch (rad)."""

    enabled: bool = True
    kp: float = 0.5
    ki: float = 2.0  # 1/s
    kd: float = 0.0  # s
    integral_limit_deg: float = 30.0


# -- viewpoint quality (spec sections 2-3) ---------------------------------------------------
@dataclass(frozen=True)
class ViewingCircle:
    """Where viewpoints are scored (paper Sec. III-A: fixed distance 2.5 m, height 2.2 m)."""

    radius: float = 2.5
    height: float = 2.2
    n_azimuths: int = 360

    @property
    def azimuths_deg(self) -> np.ndarray:
        return np.arange(self.n_azimuths) * (360.0 / self.n_azimuths)


@dataclass(frozen=True)
class QualityConfig:
    """The still/moving rule. Defaults from the spec: window 0.5 s, threshold 0.3 m/s."""

    window_s: float = 0.5
    speed_threshold: float = 0.3


# -- the vehicle and its safety (spec section 5) ---------------------------------------------
@dataclass(frozen=True)
class AirframeLimits:
    """What the airframe may be asked to do (spec section 5 defaults)."""

    max_speed_xy: float = 4.0  # m/s
    max_accel_xy: float = 3.0  # m/s^2
    max_jerk_xy: float = 12.0  # m/s^3, reference smoothing (not in the spec; see docs/method.md)
    max_speed_z: float = 2.0  # m/s
    max_accel_z: float = 2.0  # m/s^2
    max_yaw_rate_deg: float = 100.0  # deg/s


@dataclass(frozen=True)
class SafetyConfig:
    """Keep-out around the subject: no commanded position nearer than ``safe_distance``
    (horizontal) to the subject's centroid as the director observes it."""

    safe_distance: float = 1.5  # m


# -- disturbances (spec section 5) -----------------------------------------------------------
@dataclass(frozen=True)
class WindConfig:
    """Defaults: 2 m/s mean from a seeded direction, light low-altitude Dryden turbulence."""

    enabled: bool = True
    mean_speed: float = 2.0  # m/s
    sigma_horizontal: float = 0.4  # m/s, turbulence intensity along and across the wind
    sigma_vertical: float = 0.2  # m/s
    length_horizontal: float = 16.9  # m, MIL-HDBK-1797 low altitude L_u = h / (0.177 + 0.000823 h)^1.2 at h = 2.2 m
    length_vertical: float = 2.2  # m, L_w = h


@dataclass(frozen=True)
class EstimateErrorConfig:
    """Defaults from spec section 5: sigma 0.7 m horizontal (tau 10 s) + 0.05 m white,
    0.3 m vertical, 2 deg heading."""

    enabled: bool = True
    sigma_horizontal: float = 0.7  # m, stationary std of the drifting bias per axis
    sigma_vertical: float = 0.3  # m
    correlation_time: float = 10.0  # s
    white_sigma: float = 0.05  # m, per axis, redrawn at gps_rate
    gps_rate: float = 10.0  # Hz
    sigma_heading_deg: float = 2.0
    heading_correlation_time: float = 10.0  # s


@dataclass(frozen=True)
class DisturbanceConfig:
    wind: WindConfig = field(default_factory=WindConfig)
    estimate: EstimateErrorConfig = field(default_factory=EstimateErrorConfig)


# -- one episode -----------------------------------------------------------------------------
@dataclass(frozen=True)
class EpisodeConfig:
    """Everything behind one episode; serialised into every result.

    ``method``, ``vehicle`` and ``feedback`` name the parts that ``run_episode`` builds when the
    caller passes none (see the registries ``PLANNERS``, ``VEHICLES`` and ``FEEDBACKS``).
    """

    method: str = "paper"
    vehicle: str = "quadrotor"
    seed: int = 0
    sim_dt: float = 1.0 / 120.0  # s: the mocap rate, and 4 steps per 30 Hz camera frame
    camera_rate: float = 30.0  # Hz
    airframe: AirframeLimits = field(default_factory=AirframeLimits)
    gimbal: GimbalLimits = field(default_factory=GimbalLimits)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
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
