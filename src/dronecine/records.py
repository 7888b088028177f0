"""What flows through the closed loop and what an episode leaves behind.

The bottom of the house: plain, typed data, importing nothing but the configuration. Both sides
of the loop speak in these types:

* World -> Director: an :class:`Observation` (the subject's joints as observed now, the drone's
  own :class:`VehicleState` estimate, and at camera frames a :class:`CameraMeasurement`).
* Director -> World: a :class:`Command` (a :class:`Setpoint` for the flight controller, a gimbal
  pitch, and for the record the aim and any new plan).
* The World alone knows the :class:`GroundTruth`; a :class:`Recorder` keeps both sides and turns
  them into a :class:`Recording`, which metrics, files, figures and footage read.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from dronecine.cast import Cast, everyone
from dronecine.config import EpisodeConfig, Intrinsics
from dronecine.skeleton import centroid


class once:  # noqa: N801 (a decorator, named as ``property`` is)
    """A property computed on first use and kept in the instance (``functools.cached_property``
    without its lock, which costs a frozen observation's every read a microsecond)."""

    def __init__(self, fn) -> None:
        self.fn = fn
        self.__doc__ = fn.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.fn(obj)
        return value


@dataclass
class VehicleState:
    t: float
    position: np.ndarray  # (3,) m
    velocity: np.ndarray  # (3,) m/s
    yaw: float  # rad

    def copy(self) -> VehicleState:
        return VehicleState(self.t, self.position.copy(), self.velocity.copy(), self.yaw)


@dataclass
class Setpoint:
    """A reference for the flight controller, in the vehicle's estimated frame."""

    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0
    yaw_rate: float = 0.0


@dataclass(frozen=True)
class CameraMeasurement:
    """One camera frame's detection: pixel ``uv`` of the subject's centre in ``intrinsics``
    (None: no usable detection), the frame interval (s) it closes, and the gimbal's pitch (rad)
    when it was taken.

    Relative sensing (spec section 5, v2) comes either as a modelled ``bearing`` (unit vector in
    the camera frame: x right, y down, z forward) and ``range`` (m) to the subject's centroid,
    or, from a vision detector, as the mask's vertical ``extent_px`` for the director to turn
    into a range with the subject's known height.
    """

    t: float
    uv: np.ndarray | None
    intrinsics: Intrinsics
    interval: float
    pitch: float = 0.0
    bearing: np.ndarray | None = None
    range: float | None = None
    extent_px: float | None = None


@dataclass(frozen=True)
class PeerState:
    """Another drone of the crew as this one is told of it: where it believes it is and how fast it
    flies (its own estimate, in this drone's navigation frame), and how far it trails its setpoint
    (its tracking error), so a guard can keep clear of where it may be rather than where it says."""

    drone: int
    position: np.ndarray  # (3,) m
    velocity: np.ndarray  # (3,) m/s
    tracking_error_m: float = 0.0
    # how good its viewpoint is by its own map (its quality there over the map's best, 0..1; 0: not told)
    view_quality: float = 0.0
    # the horizontal accuracy its estimator reports (1 sigma, m; 0: not told)
    accuracy_m: float = 0.0


@dataclass(frozen=True)
class Observation:
    """What the drone knows at time ``t``: the subject's joints as observed now (no future
    frames), its *estimated* own state, and at camera frames the camera's measurement.

    The director hands planners the joints in the drone's navigation frame, moved there by the
    fused ``offset`` (skeleton frame -> navigation frame); ``joints - offset`` is the skeleton in
    its sensor's fixed frame, where the subject's own *motion* is measured without the drift of
    the drone's frame (:attr:`sensor_centroid`).
    """

    t: float
    joints: np.ndarray  # (13, 3) world metres
    own: VehicleState
    camera: CameraMeasurement | None = None
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    # how old the joints are at ``t`` (s): from their capture, as the sensor's calibrated latency
    # and the frame's arrival tell (0: captured now)
    joints_age: float = 0.0
    # the take's other performers as observed, ``(M, 13, 3)`` in the same frame as ``joints``
    # (spec v3 section 9); None: a solo take. The safety guard keeps clear of them too.
    others: np.ndarray | None = None
    # the filmed subject is every performer (spec v3 section 9's couple protocol): the centroid,
    # the performers and the subject's joints below are the couple's; False: ``joints`` alone
    couple: bool = False
    # which of ``others`` the planner and the framing see (M,) (a live body that stopped arriving is
    # kept by the guard for longer, spec v3 section 8); None: all of them
    fresh: np.ndarray | None = None
    # the crew's other drones (a solo drone: none), and which drone of the crew observes
    peers: tuple[PeerState, ...] = ()
    drone: int = 0
    accuracy_m: float = 0.0  # the horizontal accuracy the drone's estimator reports (1 sigma, m; 0: not told)

    # the derived views below are computed once per observation (it is frozen; a world makes a new one)
    @once
    def everyone(self) -> np.ndarray:
        """Every performer's joints, ``(13 (M + 1), 3)``: the subject's first."""
        return everyone(self.joints, self.others)

    @property
    def cast(self) -> Cast:
        return Cast(1 if self.others is None else 1 + len(self.others), self.couple)

    @once
    def filmed(self) -> np.ndarray:
        """The filmed subject's joints, ``(13 K, 3)``: every (fresh) performer's in the couple protocol."""
        return self.cast.filmed(self.everyone, self.fresh)

    @property
    def performers(self) -> np.ndarray:
        """The filmed performers, ``(K, 13, 3)`` (K = 1 unless the couple is filmed)."""
        return self.filmed.reshape(-1, *self.joints.shape[-2:])

    @property
    def joints_t(self) -> float:
        """When the joints were captured, on the observation's clock."""
        return self.t - self.joints_age

    @once
    def centroid(self) -> np.ndarray:
        """The filmed subject's centroid: the couple centroid (the mean of the performers'
        centroids, every performer having 13 joints) in the couple protocol."""
        return centroid(self.filmed)

    @property
    def sensor_centroid(self) -> np.ndarray:
        """The centroid in the skeleton sensor's frame (for displacements and velocities)."""
        return self.centroid - self.offset


@dataclass(frozen=True)
class PlanRecord:
    """One planning cycle: when, where the waypoint leads a cycle later (keep-out applied), and
    the planner's reasoning (azimuths, region, ...)."""

    t: float
    target: np.ndarray
    info: dict

    def to_dict(self) -> dict:
        return {"t": self.t, "target": self.target.tolist(), **self.info}


@dataclass(frozen=True)
class Command:
    """The director's output for one control step, with what it believed when it made it."""

    t: float
    setpoint: Setpoint  # estimated frame
    gimbal_pitch: float  # rad, commanded
    aim_yaw: float  # rad, the heading the camera aim asks for (before the yaw-rate limit)
    plan: PlanRecord | None = None  # a new plan made at this step
    subject_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))  # skeleton -> navigation frame
    fused: bool = False  # the subject's relative position is camera-fused (else: navigation estimate alone)
    setpoint_clearance: float = math.inf  # m, horizontal, setpoint to the nearest joint, by the relative estimate
    guard_active: bool = False  # the safety guard bounded the reference at this step
    projected_m: float = 0.0  # how far the guard's last resort moved the setpoint out (m)
    view_quality: float = 0.0  # the planner's last word on its viewpoint (0..1, its own map; 0: none)


@dataclass(frozen=True)
class GroundTruth:
    """What only the world knows at one step (simulation, or a SITL's ground truth)."""

    t: float
    vehicle: VehicleState
    gimbal_pitch: float  # rad
    frame_index: int  # the subject frame shown
    centroid: np.ndarray  # (3,) true subject centroid
    joints: np.ndarray | None = None  # (13 K, 3) every performer's true joints, the subject's first (the clearance)
    peers: np.ndarray | None = None  # (D - 1, 3) the crew's other drones' true positions (the separation)


@dataclass
class ReferencePeaks:
    """Peaks of the commanded reference (never of the true vehicle)."""

    speed_xy: float = 0.0
    accel_xy: float = 0.0
    speed_z: float = 0.0
    yaw_rate_deg: float = 0.0
    jerk_xy: float = 0.0


@dataclass(frozen=True)
class DetectionRecord:
    """Vision feedback: the detector's mask against the renderer's silhouette, per camera frame
    (NaN where there was no mask), and how many frames it followed by colour alone."""

    iou: np.ndarray
    center_error_px: np.ndarray
    held_frames: int


@dataclass
class Recording:
    """One episode: per camera frame (``N`` rows) plus per planning cycle (``plans``)."""

    clip: str
    method: str
    config: EpisodeConfig
    t: np.ndarray  # (N,)
    position: np.ndarray  # (N, 3) true
    position_est: np.ndarray  # (N, 3)
    velocity: np.ndarray  # (N, 3) true
    yaw: np.ndarray  # (N,) true heading, rad
    yaw_cmd: np.ndarray  # (N,) commanded heading (estimated frame), rad
    pitch: np.ndarray  # (N,) gimbal pitch, rad
    frame_index: np.ndarray  # (N,) subject frame shown
    centroid: np.ndarray  # (N, 3) true subject centroid of that frame
    detected: np.ndarray  # (N,) bool, the detector had a usable measurement
    fused: np.ndarray  # (N,) bool, the subject's relative position was camera-fused
    subject_offset: np.ndarray  # (N, 3) the director's skeleton -> navigation frame offset
    clearance_min: float  # m, min over every step of the true 3D distance to the nearest true joint
    setpoint_clearance_min: float  # m, min horizontal setpoint-to-nearest-joint distance, by the relative estimate
    reference_peaks: ReferencePeaks
    plans: list[PlanRecord]
    sim_steps: int
    detection: DetectionRecord | None = None
    finite: bool = True  # every state and command was finite
    guard_steps: int = 0  # steps at which the safety guard bounded the reference
    reference_jerk_sq: float = 0.0  # m^2/s^6, mean squared jerk of the commanded reference
    projected_max: float = 0.0  # m, the largest last-resort move of a setpoint out of the safe distance
    retried: tuple[str, ...] = ()  # why each earlier attempt failed (an SITL episode flown again)
    drone: int = 0  # which drone of the crew flew it
    separation_min: float = math.inf  # m, min over every step of the true 3D distance to another drone
    # a crew's programme: the live camera at each frame, as the crew's editor cut it in flight from
    # the cameras' monitors (dronecine.monitor); every drone's recording holds the crew's. None: one drone
    programme: np.ndarray | None = None


class Recorder:
    """Keeps both sides of the loop: truth and estimate at every camera frame, the commands'
    extremes at every step, every plan. What is measured over every step (the true clearance and
    separation, the reference's peaks and jerk, finiteness) is kept per step and computed once, in
    :meth:`finish`, with the arithmetic a step at a time would have used."""

    _ROWS = ("t", "position", "position_est", "velocity", "yaw", "pitch", "frame_index", "centroid", "detected",
             "yaw_cmd", "fused", "subject_offset")

    def __init__(self) -> None:
        self.rows: dict[str, list] = {k: [] for k in self._ROWS}
        self.plans: list[PlanRecord] = []
        self.setpoint_clearance_min = math.inf
        self.steps = 0
        self.guard_steps = 0
        self.projected_max = 0.0
        # per step: the command's time and setpoint, the true position, the true joints and peers
        self._steps: list[tuple[float, Setpoint, np.ndarray, np.ndarray | None, np.ndarray | None]] = []

    def record(self, obs: Observation, cmd: Command, truth: GroundTruth) -> None:
        if obs.camera is not None:
            true = truth.vehicle
            for key, val in (("t", obs.t), ("position", true.position), ("position_est", obs.own.position),
                             ("velocity", true.velocity), ("yaw", true.yaw), ("pitch", truth.gimbal_pitch),
                             ("frame_index", truth.frame_index), ("centroid", truth.centroid),
                             ("detected", obs.camera.uv is not None), ("yaw_cmd", cmd.aim_yaw), ("fused", cmd.fused),
                             ("subject_offset", cmd.subject_offset)):
                self.rows[key].append(val)
        if cmd.plan is not None:
            self.plans.append(cmd.plan)
        peers = truth.peers if truth.peers is not None and len(truth.peers) else None
        self._steps.append((cmd.t, cmd.setpoint, truth.vehicle.position, truth.joints, peers))
        self.setpoint_clearance_min = min(self.setpoint_clearance_min, cmd.setpoint_clearance)
        self.guard_steps += cmd.guard_active
        self.projected_max = max(self.projected_max, cmd.projected_m)
        self.steps += 1

    @staticmethod
    def _nearest(points: list[np.ndarray | None], position: np.ndarray) -> float:
        """The least true 3D distance over the steps from each step's ``position`` to its ``points``
        (``(M, 3)`` or None: none that step)."""
        rows = [k for k, p in enumerate(points) if p is not None]
        if not rows:
            return math.inf
        each = [np.asarray(points[k]) for k in rows]
        try:
            d = np.stack(each) - position[rows][:, None, :]
            return float(np.min(np.linalg.norm(d, axis=2)))
        except ValueError:  # not the same number every step (a live body come and gone)
            return min(float(np.min(np.linalg.norm(p - position[k], axis=1))) for p, k in zip(each, rows, strict=True))

    def _measured(self) -> tuple[float, float, bool, ReferencePeaks, float]:
        """Over every step: (clearance, separation, finite, the reference's peaks, its summed squared jerk)."""
        peaks = ReferencePeaks()
        if not self._steps:
            return math.inf, math.inf, True, peaks, 0.0
        t = np.array([s[0] for s in self._steps])
        pos = np.array([s[1].position for s in self._steps])
        vel = np.array([s[1].velocity for s in self._steps])
        acc = np.array([s[1].acceleration for s in self._steps])
        true = np.array([s[2] for s in self._steps])
        clearance = self._nearest([s[3] for s in self._steps], true)
        separation = self._nearest([s[4] for s in self._steps], true)
        finite = bool(np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)) and np.all(np.isfinite(true)))

        def peak(values: np.ndarray) -> float:  # max(0, ...) as a running max would keep it (NaN skipped)
            return max(0.0, float(np.fmax.reduce(values))) if len(values) else 0.0

        peaks.speed_xy = peak(np.hypot(vel[:, 0], vel[:, 1]))
        peaks.accel_xy = peak(np.hypot(acc[:, 0], acc[:, 1]))
        peaks.speed_z = peak(np.abs(vel[:, 2]))
        peaks.yaw_rate_deg = peak(np.abs(np.degrees(np.array([s[1].yaw_rate for s in self._steps]))))
        later = np.diff(t) > 0  # a step's jerk from the step before, when time went on
        j = (acc[1:] - acc[:-1])[later] / np.diff(t)[later][:, None]
        jerk_sq = float(np.cumsum(np.add.reduce(j * j, axis=1))[-1]) if len(j) else 0.0  # summed in step order
        peaks.jerk_xy = peak(np.hypot(j[:, 0], j[:, 1]))
        return clearance, separation, finite, peaks, jerk_sq

    def finish(self, clip: str, config: EpisodeConfig, method: str | None = None,
               detection: DetectionRecord | None = None, drone: int = 0) -> Recording:
        a = {k: np.asarray(v) for k, v in self.rows.items()}
        clearance, separation, finite, peaks, jerk_sq = self._measured()
        return Recording(clip=clip, method=config.method if method is None else method, config=config, t=a["t"],
                         position=a["position"], position_est=a["position_est"], velocity=a["velocity"],
                         yaw=a["yaw"], yaw_cmd=a["yaw_cmd"], pitch=a["pitch"],
                         frame_index=a["frame_index"].astype(int), centroid=a["centroid"],
                         detected=a["detected"].astype(bool), fused=a["fused"].astype(bool),
                         subject_offset=a["subject_offset"].reshape(-1, 3), clearance_min=clearance,
                         setpoint_clearance_min=self.setpoint_clearance_min, reference_peaks=peaks,
                         plans=self.plans, sim_steps=self.steps, detection=detection, finite=finite,
                         guard_steps=self.guard_steps, projected_max=self.projected_max,
                         reference_jerk_sq=jerk_sq / max(self.steps - 1, 1), drone=drone,
                         separation_min=separation)


# -- summaries (spec section 4), filled by dronecine.metrics ------------------------------------
@dataclass(frozen=True)
class DetectionSummary:
    """Vision feedback only: the mask against the renderer's silhouette."""

    no_mask_fraction: float
    held_by_colour_fraction: float
    mask_iou_mean: float | None
    mask_center_error_median_px: float | None
    center_errors_px: np.ndarray  # per frame with a mask, for pooled medians
    ious: np.ndarray


@dataclass(frozen=True)
class Summary:
    """An episode's (or, pooled, a method's) shot-quality figures. ``clips`` is 1 for an episode."""

    frames: int
    screen_error_ratio: float
    viewpoint_error_deg: float
    quality_ratio: float
    lost_fraction: float
    jerk_sq: float
    reference_jerk_sq: float  # of the commanded reference: the method's own smoothness, free of estimate noise
    peak_speed_xy: float
    peak_accel_xy: float
    min_distance_m: float
    mean_abs_yaw_rate_deg: float
    viewpoint_error_still_deg: float | None
    viewpoint_error_moving_deg: float | None
    moving_fraction: float
    detected_fraction: float
    clearance_min_m: float  # v2: true 3D distance to the nearest joint, minimum
    safety_breaches: int  # v2: episodes whose clearance fell below the breach clearance
    framed_fraction: float  # v2: frames with all 13 joints inside the image (the couple's: all of them)
    both_framed_fraction: float  # v3: frames with every joint of every performer inside the image
    occluded_fraction: float  # v3: mean share of all performers' joints hidden by another's body
    fused_fraction: float  # frames whose subject position was camera-fused
    setpoint_clearance_min_m: float  # by the drone's relative estimate (what the guard kept)
    detection: DetectionSummary | None = None
    mean_distance_m: float = float("nan")  # issue 20: the mean horizontal distance to the centroid filmed
    retries: int = 0  # attempts that failed before this one (SITL flown again on a fresh instance)
    retry_reasons: tuple[str, ...] = ()  # an episode's: why each of them failed
    clips: int = 1

    def to_dict(self, with_clips: bool = False) -> dict[str, Any]:
        """JSON-ready: every figure, the detector's (when there is one) flattened in."""
        d = asdict(self)
        d.pop("detection")
        if not self.retry_reasons:
            d.pop("retry_reasons")
        else:
            d["retry_reasons"] = list(self.retry_reasons)
        if not with_clips:
            d.pop("clips")
        if self.detection is not None:
            det = self.detection
            d.update(no_mask_fraction=det.no_mask_fraction, held_by_colour_fraction=det.held_by_colour_fraction,
                     mask_iou_mean=det.mask_iou_mean, mask_center_error_median_px=det.mask_center_error_median_px)
        return d
