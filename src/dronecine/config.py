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
    lost_decay_s: float = 1.0  # s: with no detection the held correction decays with this time constant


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
    """Keep-out around the subject (spec section 5, v2): no commanded position nearer than
    ``safe_distance`` (horizontally) to the subject's nearest joint by the drone's relative
    estimate; the guard's disc adds the body's reach, the vehicle's tracking error and
    ``margin``. An episode whose true clearance (3D, nearest joint) falls below
    ``breach_clearance`` is a safety breach (spec section 4)."""

    safe_distance: float = 1.5  # m
    margin: float = 0.5  # m, for the relative estimate's residual error and the subject's own acceleration
    subject_filter_hz: float = 4.0  # Hz: the guard's own, quicker estimate of the subject's velocity
    reaction_s: float = 0.4  # s: the disc grows by the subject's approach speed times this
    # how much of the fused offset's rate counts in that approach speed: 1, all of it (the subject's
    # velocity in the navigation frame); 0, none (the skeleton's own motion, which the relative
    # estimate's noise does not shake: `python tools/tracking_study.py --probe 15,0.25`,
    # docs/method.md 8c). 1 is what every table in the docs was measured with.
    approach_offset_weight: float = 1.0
    breach_clearance: float = 1.0  # m
    # the routing circle, this factor outside the disc; the planners' goals are kept out onto it,
    # so it is also the standoff an orbit keeps. Chosen by true clearance on ../shared/data/cmu
    # (docs/method.md 8c: `dronecine sweep --grid "safety.route_clearance=1.1,1.2,1.3,1.4"`: the
    # nearest any drone came, over four methods x three seeds, 1.20 / 1.35 / 1.66 / 1.92 m)
    route_clearance: float = 1.3

    def __post_init__(self) -> None:
        bounds = {"safe_distance": (0.0, 100.0), "margin": (0.0, 100.0), "subject_filter_hz": (1e-3, 1e3),
                  "reaction_s": (0.0, 10.0), "approach_offset_weight": (0.0, 1.0), "breach_clearance": (0.0, 100.0),
                  "route_clearance": (1.0, 10.0)}
        for name, (lo, hi) in bounds.items():
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"safety.{name} must be {lo:g}..{hi:g}, got {value!r}")


@dataclass(frozen=True)
class RelativeSensingConfig:
    """The camera's measurement of the subject relative to the drone (spec section 5, v2) and the
    fusion that turns it into the subject's position in the drone's navigation frame.

    Geometric feedback models the measurement (bearing and range noise, only while the subject
    is in the image); vision feedback derives it from the detection (bearing from the mask's
    centre, range from its height and the subject's known height). The fusion is a Kalman filter
    on the offset between the skeleton's frame and the navigation frame, with the navigation
    error's own statistics as its model (``prior_sigma_*``, ``prior_tau``): without
    measurements the offset decays to zero, i.e. back to the navigation estimate alone.
    """

    enabled: bool = True
    bearing_sigma_deg: float = 0.5  # geometric feedback's model (spec)
    range_sigma_frac: float = 0.05  # of the range (spec)
    vision_range_sigma_frac: float = 0.15  # range from the mask's height is coarser
    heading_sigma_deg: float = 2.0  # the estimate's heading error, which rotates every bearing
    prior_sigma_horizontal: float = 0.7  # m
    prior_sigma_vertical: float = 0.3  # m
    prior_tau: float = 10.0  # s
    rate_sigma: float = 0.15  # m/s: how fast the offset may change (the fused drift is smooth)
    gate_sigma: float = 4.0  # measurements farther than this many sigmas are outliers
    reinit_after: int = 10  # ... unless this many in a row agree with each other: then the filter restarts there
    fresh_s: float = 0.5  # s: the estimate counts as camera-fused this long after an update


@dataclass(frozen=True)
class SubjectSensorConfig:
    """How the planner sees the skeleton (spec section 5, v2). Default: the true skeleton of the
    current frame. The ``kinect`` profile: 30 Hz, 0.1 s late, white joint noise 1.5 cm, 5 % of
    the frames dropped (the last one is held)."""

    rate_hz: float | None = None  # None: every frame of the motion
    delay_s: float = 0.0
    joint_noise_m: float = 0.0
    drop_fraction: float = 0.0


SUBJECT_PROFILES: dict[str, SubjectSensorConfig] = {
    "truth": SubjectSensorConfig(),
    "kinect": SubjectSensorConfig(rate_hz=30.0, delay_s=0.1, joint_noise_m=0.015, drop_fraction=0.05),
}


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
    white_sigma: float = 0.05  # m, per axis: the fast error's standard deviation
    gps_rate: float = 10.0  # Hz, v1 only: the fast error as white steps held at the GPS rate
    sigma_heading_deg: float = 2.0
    heading_correlation_time: float = 10.0  # s
    # v2 (spec section 5): the error of the autopilot's *fused* estimate. The drift and the fast
    # error are seen through the estimator's second-order response (natural frequency
    # fusion_hz, damping 0.707), so the estimate is smooth and its velocity is the derivative of
    # the position estimate. fused=False gives v1: white steps at gps_rate, true velocity.
    fused: bool = True
    fusion_hz: float = 1.0  # Hz, the fast error's band limit (spec v2)
    drift_hz: float = 0.2  # Hz, how fast the drift enters the fused estimate (interpretation, docs/method.md)
    imu_hz: float = 5.0  # Hz, first-order pre-filter of the fast error: the velocity estimate has no white part


@dataclass(frozen=True)
class DisturbanceConfig:
    wind: WindConfig = field(default_factory=WindConfig)
    estimate: EstimateErrorConfig = field(default_factory=EstimateErrorConfig)


# `--disturbances` of film/evaluate: the spec's (on) and the ablations
DISTURBANCE_CHOICES: dict[str, DisturbanceConfig] = {
    "on": DisturbanceConfig(),
    "off": DisturbanceConfig(WindConfig(enabled=False), EstimateErrorConfig(enabled=False)),
    "no-wind": DisturbanceConfig(WindConfig(enabled=False), EstimateErrorConfig()),
    "no-estimate": DisturbanceConfig(WindConfig(), EstimateErrorConfig(enabled=False)),
}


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
    relative: RelativeSensingConfig = field(default_factory=RelativeSensingConfig)
    subject_sensor: SubjectSensorConfig = field(default_factory=SubjectSensorConfig)
    planner_options: dict = field(default_factory=dict)
    feedback: str = "geometric"  # camera adjustment from "geometric" projection or "vision" on rendered frames
    render_size: tuple[int, int] = (640, 360)  # frames rendered for the vision detector
    detection_dropout: float = 0.0  # fraction of camera frames whose detection is lost (stress tests)
    subject_filter_hz: float = 1.0  # Hz, natural frequency of the guidance's subject filter (inf: raw)
    px4_speed: float = 1.0  # --vehicle px4: PX4_SIM_SPEED_FACTOR of the SITL instance
    plan: str | None = None  # method rehearsed: a plan file (dronecine plan-offline); None: plan from the clip

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> EpisodeConfig:
        """The inverse of :meth:`to_dict` (a flight log's or a result's ``config``); keys this
        version does not know are ignored, missing ones take their defaults."""
        return _from_dict(cls, data)


def _from_dict(kind, data: dict):
    import dataclasses
    import typing

    hints = typing.get_type_hints(kind)
    values = {}
    for f in dataclasses.fields(kind):
        if f.name not in data:
            continue
        v = data[f.name]
        t = hints[f.name]
        if dataclasses.is_dataclass(t) and isinstance(v, dict):
            v = _from_dict(t, v)
        elif isinstance(v, list) and typing.get_origin(t) is tuple:
            v = tuple(v)
        values[f.name] = v
    return kind(**values)
