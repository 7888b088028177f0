"""Every setting behind a reported number, with the evaluation spec's defaults, in one place.

Each concern has its own frozen dataclass; :class:`EpisodeConfig` gathers them and is serialised
into every result, so that a table can always be traced to its settings. The method's own
parameters (command cycle, smoothing, ...) live beside each planner (``planners/*.py``) and reach
it through ``EpisodeConfig.planner_options``.
"""

from __future__ import annotations

import math
import typing
from dataclasses import asdict, dataclass, field
from typing import Literal

import numpy as np


def check_ranges(obj: object, section: str, bounds: dict[str, tuple[float, float]]) -> None:
    """Every named field of ``obj`` within its ``(lo, hi)`` (None passes where the field allows it);
    a ValueError names the setting as ``--set`` spells it, the value and the range."""
    for name, (lo, hi) in bounds.items():
        value = getattr(obj, name)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int | float) or math.isnan(value) \
                or not lo <= value <= hi:
            raise ValueError(f"{section}.{name} must be {lo:g}..{hi:g}, got {value!r}")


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

    def __post_init__(self) -> None:
        check_ranges(self, "intrinsics", {"width": (16, 7680), "height": (16, 4320), "hfov_deg": (1.0, 179.0)})


@dataclass(frozen=True)
class GimbalLimits:
    """Pitch-only stabilized gimbal (spec section 5): [-90, +30] deg at <= 90 deg/s."""

    pitch_min_deg: float = -90.0
    pitch_max_deg: float = 30.0
    rate_deg: float = 90.0  # deg/s

    def __post_init__(self) -> None:
        check_ranges(self, "gimbal", {"pitch_min_deg": (-180.0, 180.0), "pitch_max_deg": (-180.0, 180.0),
                                      "rate_deg": (1e-3, 1000.0)})
        if not self.pitch_min_deg < self.pitch_max_deg:
            raise ValueError(f"gimbal.pitch_min_deg must be below gimbal.pitch_max_deg ({self.pitch_max_deg:g}), "
                             f"got {self.pitch_min_deg:g}")


FramingError = Literal["aim", "camera"]
FRAMING_ERRORS: tuple[str, ...] = typing.get_args(FramingError)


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
    # what the PID corrects: "aim", the screen error the frame would have shown with the camera where
    # the aim last asked (the measured one less the camera's own lag behind the command), so the
    # loop closes round the aim and not round the autopilot's yaw response; "camera", the error as
    # measured (until issue 21: with PX4's 0.4 s yaw response it cycled at +-25 deg, docs/method.md 21)
    error: FramingError = "aim"
    # the bearing's rate to the subject (from the reference's and the subject's velocities) fed
    # forward to the heading's reference and the autopilot's yaw rate
    yaw_rate_ff: bool = True

    def __post_init__(self) -> None:
        if self.error not in FRAMING_ERRORS:
            raise ValueError(f"framing.error must be one of {', '.join(FRAMING_ERRORS)}, got {self.error!r}")
        check_ranges(self, "framing", {"kp": (0.0, 100.0), "ki": (0.0, 100.0), "kd": (0.0, 10.0),
                                       "integral_limit_deg": (0.0, 180.0), "lost_decay_s": (1e-3, 100.0)})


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

    def __post_init__(self) -> None:
        check_ranges(self, "circle", {"radius": (0.1, 100.0), "height": (0.1, 100.0), "n_azimuths": (4, 3600)})


@dataclass(frozen=True)
class QualityConfig:
    """The still/moving rule. Defaults from the spec: window 0.5 s, threshold 0.3 m/s."""

    window_s: float = 0.5
    speed_threshold: float = 0.3

    def __post_init__(self) -> None:
        check_ranges(self, "quality", {"window_s": (1e-3, 10.0), "speed_threshold": (0.0, 10.0)})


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

    def __post_init__(self) -> None:
        check_ranges(self, "airframe", {"max_speed_xy": (0.01, 50.0), "max_accel_xy": (0.01, 50.0),
                                        "max_jerk_xy": (0.01, 1000.0), "max_speed_z": (0.01, 20.0),
                                        "max_accel_z": (0.01, 50.0), "max_yaw_rate_deg": (1.0, 1000.0)})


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
    # docs/method.md 8c). 0 since issue 20 (a guard that does not breathe; the tables before: 1).
    approach_offset_weight: float = 0.0
    breach_clearance: float = 1.0  # m
    # the routing circle, this factor outside the disc; the planners' goals are kept out onto it,
    # so it is also the standoff an orbit keeps. Chosen by true clearance on ../shared/data/cmu
    # (docs/method.md 8c: `dronecine sweep --grid "safety.route_clearance=1.1,1.2,1.3,1.4"`: the
    # nearest any drone came, over four methods x three seeds, 1.20 / 1.35 / 1.66 / 1.92 m)
    route_clearance: float = 1.3
    drone_separation: float = 2.0  # m: no drone nearer another of the crew by truth (spec v4 section 10)
    # m: the crew guard's allowance for the drones' relative position error (at 0.7 m: p99.9 1.31 m,
    # max 1.53 m per 9 s take, `python tools/crew_margin.py --draws 3000`)
    drone_margin: float = 1.5

    def __post_init__(self) -> None:
        check_ranges(self, "safety", {"safe_distance": (0.0, 100.0), "margin": (0.0, 100.0),
                                      "drone_separation": (0.0, 100.0), "drone_margin": (0.0, 100.0),
                                      "subject_filter_hz": (1e-3, 1e3), "reaction_s": (0.0, 10.0),
                                      "approach_offset_weight": (0.0, 1.0), "breach_clearance": (0.0, 100.0),
                                      "route_clearance": (1.0, 10.0)})

    @property
    def keep_out_radius(self) -> float:
        """How far from every performer's joint a drone starts, takes off and is placed: the safe
        distance and the margin (the guard's disc adds the body's reach and the tracking to it)."""
        return self.safe_distance + self.margin

    @property
    def drone_keep_out(self) -> float:
        """How far a drone keeps, by estimate, from another drone of its crew (their tracking errors
        added): the separation and the margin for the drones' relative position."""
        return self.drone_separation + self.drone_margin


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

    def __post_init__(self) -> None:
        check_ranges(self, "relative", {
            "bearing_sigma_deg": (0.0, 90.0), "range_sigma_frac": (0.0, 10.0), "vision_range_sigma_frac": (0.0, 10.0),
            "heading_sigma_deg": (0.0, 180.0), "prior_sigma_horizontal": (1e-6, 100.0),
            "prior_sigma_vertical": (1e-6, 100.0), "prior_tau": (1e-3, 1e4), "rate_sigma": (0.0, 100.0),
            "gate_sigma": (0.1, 100.0), "reinit_after": (1, 1000), "fresh_s": (0.0, 100.0)})


@dataclass(frozen=True)
class EditConfig:
    """A crew's editor (spec v4 section 10): the cut and the edit keep every shot ``min_shot_s``
    long, unless its camera loses the subject or another drone comes into its view."""

    min_shot_s: float = 2.0  # s
    in_view_margin_deg: float = 5.0  # a monitor counts a drone this far outside the image in view

    def __post_init__(self) -> None:
        check_ranges(self, "edit", {"min_shot_s": (0.0, 3600.0), "in_view_margin_deg": (0.0, 90.0)})


@dataclass(frozen=True)
class SubjectSensorConfig:
    """How the planner sees the skeleton (spec section 5, v2). Default: the true skeleton of the
    current frame. The ``kinect`` profile: 30 Hz, 0.1 s late, white joint noise 1.5 cm, 5 % of
    the frames dropped (the last one is held)."""

    rate_hz: float | None = None  # None: every frame of the motion
    delay_s: float = 0.0
    joint_noise_m: float = 0.0
    drop_fraction: float = 0.0

    def __post_init__(self) -> None:
        check_ranges(self, "subject_sensor", {"rate_hz": (1e-3, 1000.0), "delay_s": (0.0, 10.0),
                                              "joint_noise_m": (0.0, 1.0), "drop_fraction": (0.0, 0.99)})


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

    def __post_init__(self) -> None:
        check_ranges(self, "wind", {"mean_speed": (0.0, 50.0), "sigma_horizontal": (0.0, 20.0),
                                    "sigma_vertical": (0.0, 20.0), "length_horizontal": (0.01, 1e4),
                                    "length_vertical": (0.01, 1e4)})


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
    # a crew: the share of drone 0's slow drift in drone k's (receivers metres apart share most of
    # their GNSS error); each drone's stays 0.7 m, their relative 0.7 sqrt(2 (1 - 0.9)) = 0.31 m
    crew_correlation: float = 0.9

    def __post_init__(self) -> None:
        check_ranges(self, "estimate", {
            "sigma_horizontal": (0.0, 100.0), "sigma_vertical": (0.0, 100.0), "correlation_time": (1e-3, 1e4),
            "white_sigma": (0.0, 10.0), "gps_rate": (1e-3, 1000.0), "sigma_heading_deg": (0.0, 180.0),
            "heading_correlation_time": (1e-3, 1e4), "fusion_hz": (1e-3, 1000.0), "drift_hz": (1e-3, 1000.0),
            "imu_hz": (1e-3, 1000.0), "crew_correlation": (0.0, 1.0)})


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
# EpisodeConfig's fields only a simulation uses: the simulated vehicle and its step, its wind and
# estimate error, the simulated skeleton sensor and camera (a live flight has the real ones)
SIMULATION_ONLY_FIELDS: tuple[str, ...] = ("vehicle", "sim_dt", "camera_rate", "disturbances", "subject_sensor",
                                           "render_size", "detection_dropout", "px4_speed")


SubjectName = Literal["couple", "lead"]
SUBJECTS: tuple[str, ...] = typing.get_args(SubjectName)
# the methods that film a take's lead alone whatever the subject (the couple protocol's baseline)
LEAD_ONLY_METHODS: tuple[str, ...] = ("paper-lead",)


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
    edit: EditConfig = field(default_factory=EditConfig)  # a crew's cut and edit (spec v4 section 10)
    planner_options: dict = field(default_factory=dict)
    feedback: str = "geometric"  # camera adjustment from "geometric" projection or "vision" on rendered frames
    render_size: tuple[int, int] = (640, 360)  # frames rendered for the vision detector
    detection_dropout: float = 0.0  # fraction of camera frames whose detection is lost (stress tests)
    subject_filter_hz: float = 1.0  # Hz, natural frequency of the guidance's subject filter (inf: raw)
    px4_speed: float = 1.0  # --vehicle px4: PX4_SIM_SPEED_FACTOR of the SITL instance
    # an autopilot's parameter profile written for the flight and restored after (live/autopilot_params.py;
    # --autopilot-params NAME): None writes nothing
    autopilot_params: str | None = None
    plan: str | None = None  # method rehearsed: a plan file (dronecine plan-offline); None: plan from the clip
    # who is filmed in a take of several performers (spec v3 section 9): "couple", every performer
    # (the centroid of all, q_P, all of them framed), or "lead", the first alone (the solo Table I's
    # protocol; the safety guard sees everyone either way). A solo take is the same under both.
    subject: SubjectName = "couple"

    def __post_init__(self) -> None:
        if self.subject not in SUBJECTS:
            raise ValueError(f"episode.subject must be one of {', '.join(SUBJECTS)}, got {self.subject!r}")
        check_ranges(self, "episode", {"seed": (0, 2**63 - 1), "sim_dt": (1e-4, 0.1), "camera_rate": (1.0, 1000.0),
                                       "detection_dropout": (0.0, 1.0), "subject_filter_hz": (1e-3, math.inf),
                                       "px4_speed": (0.1, 100.0)})

    @property
    def films_couple(self) -> bool:
        """Whether the planner and the camera see every performer: ``subject`` "couple", and a
        method that is not blind to the partners by definition (``paper-lead``, spec section 9)."""
        return self.subject == "couple" and self.method not in LEAD_ONLY_METHODS

    def to_dict(self) -> dict:
        return asdict(self)

    def flight_dict(self) -> dict:
        """:meth:`to_dict` without what only a simulation uses (:data:`SIMULATION_ONLY_FIELDS`): a
        live flight's log records every setting it flew with, and no wind."""
        d = self.to_dict()
        for name in SIMULATION_ONLY_FIELDS:
            d.pop(name)
        return d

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


# -- a live flight (dronecine fly) -----------------------------------------------------------
# what the vehicle is left doing when filming ends or the stream is lost: the autopilot flavour
# maps each to its own mode (live/: PX4 AUTO.LOITER / AUTO.LAND / AUTO.RTL)
SafeAction = Literal["hold", "land", "rtl"]
SAFE_ACTIONS: tuple[str, ...] = typing.get_args(SafeAction)
# the loop's clock: the wall clock, or the autopilot's own (SITL faster than real time)
ClockName = Literal["wall", "autopilot"]
CLOCKS: tuple[str, ...] = typing.get_args(ClockName)


@dataclass(frozen=True)
class FlightConfig:
    """The live loop's settings (``dronecine fly``'s options, and ``--set flight.NAME=V``),
    defaults in one visible place."""

    control_hz: float = 50.0  # setpoints to the autopilot (>= 20 Hz keeps OFFBOARD)
    camera_every: int = 2  # a camera measurement every this many ticks (25 Hz)
    duration_s: float | None = None  # of filming; None: until stopped
    takeoff: bool = False
    at_end: SafeAction = "hold"  # once filming ends (land after --takeoff)
    lost_timeout_s: float = 1.0
    lost_action_after_s: float = 5.0
    on_lost: SafeAction = "hold"
    geofence_m: float | None = None  # horizontal radius around where filming began
    max_alt_m: float | None = None
    heartbeat_timeout_s: float = 3.0
    # a crew's drone whose link went silent is held by its autopilot after this long (PX4's
    # offboard-loss timeout COM_OF_LOSS_T, 1 s, and its reaction): how long it may fly on unseen
    peer_hold_after_s: float = 1.5
    first_frame_timeout_s: float = 10.0
    warmup_s: float = 1.5  # setpoints streamed before asking for external control
    approach_tolerance_m: float = 0.4
    approach_timeout_s: float = 60.0
    # the way to the start pose is flown gently: an autopilot trails its reference by about half
    # a second (PX4 SIH: 0.45 s, measured), so the speed bounds how far inside its path it cuts
    approach_speed: float = 1.5  # m/s
    # the start pose must hold this long before filming begins: a simulated episode starts hovering,
    # camera centred, and an autopilot still turning when it first faces the subject swings on past
    # it (PX4 SIH: 30 deg into the first second of filming, docs/method.md section 21)
    settle_s: float = 0.5
    # the reference's acceleration fed forward too (type mask 0): predictive's flown-vs-commanded lag
    # on SITL 0.38 s -> 0.08 s (`python tools/live_checks.py tracking`; docs/method.md section 15)
    acceleration_ff: bool = True
    clock: ClockName = "wall"
    # the skeleton sensor's own latency, from the pose to the datagram (s): a calibration like the
    # sensor's pose, since a constant delay cannot be read from the sender's stamps; it tells the
    # planners how old a pose is (Observation.joints_age) together with the time since arrival
    sensor_latency_s: float = 0.0
    # the lead's body id in a stream of several (spec v3 section 8); None: the lowest id of the
    # first frame received
    lead_body: int | None = None

    def __post_init__(self) -> None:
        # the CLI's own option checks come first; these hold for --set flight.* and the Python API
        check_ranges(self, "flight", {
            "control_hz": (20.0, 1000.0),  # PX4 drops OFFBOARD below 2 Hz; 20 Hz keeps the reference smooth
            "camera_every": (1, 100), "duration_s": (1e-3, 1e6), "lost_timeout_s": (1e-3, 60.0),
            "lost_action_after_s": (0.0, 600.0), "geofence_m": (1e-3, 1e4), "max_alt_m": (1e-3, 1e4),
            "heartbeat_timeout_s": (0.1, 60.0), "first_frame_timeout_s": (0.1, 600.0), "warmup_s": (0.0, 60.0),
            "approach_tolerance_m": (0.01, 10.0), "approach_timeout_s": (1.0, 3600.0), "approach_speed": (0.05, 20.0),
            "settle_s": (0.0, 60.0), "peer_hold_after_s": (0.0, 60.0),
            "sensor_latency_s": (0.0, 5.0)})
        for name, allowed in (("at_end", SAFE_ACTIONS), ("on_lost", SAFE_ACTIONS), ("clock", CLOCKS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"flight.{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
