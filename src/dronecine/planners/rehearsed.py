"""``rehearsed``: fly a plan made offline for a known choreography (``planners/offline.py``).

The plan is the camera azimuth around the subject over the choreography's time. Every
``period`` the planner emits an orbit waypoint that moves the azimuth along the plan from
``t + lead`` to ``t + lead + period`` around the subject *as observed now*, so the director's
guidance, safety guard and camera aim act on it exactly as on any other method: the plan gives
the side to film from, the feedback keeps distance, height and framing. ``lead`` makes up for the
vehicle's lag behind its reference (measured, see docs/method.md).

With a plan file (made from a rehearsal recording) the performance is aligned online against the
rehearsal (``planners/alignment.py``: tempo changes, a late start, pauses), and while the
alignment is lost the planner hands over to ``predictive``. Without a plan file it plans from
the performance itself (``rehearse(motion, None)``, which ``run_episode`` calls): the rehearsal
*is* the performance, no alignment, the offline limit of the spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from dronecine.config import AirframeLimits, QualityConfig, SafetyConfig, ViewingCircle, check_ranges
from dronecine.planners.alignment import AlignmentConfig, RehearsalAligner
from dronecine.planners.base import Observation, OrbitGoal, OrbitState, OrbitWaypoint, Waypoint
from dronecine.planners.offline import OfflinePlanConfig, plan_offline
from dronecine.planners.predictive import PredictiveConfig, PredictivePlanner
from dronecine.plans import AzimuthPlan, read_plan
from dronecine.skeleton import Motion, Take


@dataclass(frozen=True)
class RehearsedConfig:
    period: float = 0.1  # s
    lead_s: float = 0.1  # s, how far ahead on the plan the reference is put (the vehicle's lag behind it)
    offset_tau_s: float = 1.0  # s, low-pass of the rehearsal-to-observation offset

    def __post_init__(self) -> None:
        check_ranges(self, "planner", {"period": (0.02, 2.0), "lead_s": (0.0, 5.0), "offset_tau_s": (1e-3, 100.0)})


class RehearsedPlanner:
    name = "rehearsed"

    def __init__(self, cfg: RehearsedConfig = RehearsedConfig(), airframe: AirframeLimits = AirframeLimits(),
                 circle: ViewingCircle = ViewingCircle(), safety: SafetyConfig = SafetyConfig(),
                 quality: QualityConfig = QualityConfig(), plan: AzimuthPlan | None = None) -> None:
        self.cfg = cfg
        self.period = cfg.period
        self.airframe = airframe
        self.circle = circle
        self.safety = safety
        self.quality = quality
        self.given = plan  # a plan from a rehearsal: the performance is aligned against it
        self.plan_data: AzimuthPlan | None = plan
        self.motion: Motion | Take | None = None
        self.offset: np.ndarray | None = None
        self.aligner: RehearsalAligner | None = None
        self.splines: PlanSplines | None = None  # the plan flown, as splines (made at reset)
        self.prepared: AzimuthPlan | None = None  # the choreography's plan made before reset (prepare)
        self.fallback = PredictivePlanner(PredictiveConfig(), airframe, circle, safety, quality)

    def rehearse(self, motion: Motion | Take | None, plan: str | AzimuthPlan | None) -> None:
        """A plan from a rehearsal to fly (a plan file or the plan; aligned against the
        performance), or else the choreography itself to plan for at :meth:`reset` (no alignment:
        the offline limit)."""
        if isinstance(plan, AzimuthPlan):
            self.given = plan
        elif plan:
            self.given = read_plan(plan)
        self.motion = motion

    def prepare(self, start_azimuth_deg: float) -> None:
        if self.given is None and self.motion is not None:
            self.prepared = plan_offline(self.motion, start_azimuth_deg, self.circle, self.airframe, self.quality,
                                         OfflinePlanConfig())

    @property
    def aligned(self) -> bool:
        """Whether the performance is aligned against a rehearsal (else it is its own)."""
        return self.given is not None

    def reset(self, obs: Observation) -> None:
        self.offset = None
        self.fallback.reset(obs)
        if self.given is not None:
            self.plan_data = self.given
            if self.given.rehearsal_t is None or self.given.rehearsal_joints is None:
                raise ValueError("rehearsed: this plan file has no rehearsal poses to align against "
                                 "(written by an older dronecine plan-offline)")
            poses = self.given.rehearsal_joints
            c = poses.mean(axis=1)[:, :2]
            vel = np.gradient(c, self.given.rehearsal_t, axis=0)
            self.aligner = RehearsalAligner(self.given.rehearsal_t, poses, vel, AlignmentConfig())
            self.aligner.start_at(0.0)
            self.aligner.update(obs.joints_t, obs.joints)
            self.splines = PlanSplines(self.plan_data)
            return
        if self.motion is None:
            raise RuntimeError("rehearsed: no plan and no rehearsal (rehearse() before reset())")
        d = obs.own.position[:2] - obs.centroid[:2]
        self.plan_data = self.prepared or plan_offline(self.motion, math.degrees(math.atan2(d[1], d[0])), self.circle,
                                                       self.airframe, self.quality, OfflinePlanConfig())
        self.splines = PlanSplines(self.plan_data)

    def observe(self, obs: Observation) -> None:
        self.fallback.observe(obs)
        if self.aligner is not None:
            self.aligner.update(obs.joints_t, obs.joints)

    def choreography_time(self, t: float) -> float | None:
        """Where in the choreography the performance is at ``t`` (None: alignment lost): the
        aligned time of the last pose fused, carried on to ``t`` at the performance's tempo (the
        pose was captured ``joints_age`` before it was seen, and fused up to a cycle ago)."""
        if self.aligner is None:
            return t
        return self.aligner.now(t) if self.aligner.held else None

    def plan(self, obs: Observation) -> Waypoint:
        assert self.plan_data is not None
        if self.aligner is not None:
            self.aligner.update(obs.joints_t, obs.joints)
        tau = self.choreography_time(obs.t)
        if tau is None:  # lost: a planner that needs no rehearsal, until the alignment holds again
            wp = self.fallback.plan(obs)
            wp.info = {**wp.info, "aligned": False}
            self.offset = None
            return wp
        self.fallback.plan(obs)  # keeps its reference state current for a hand-over
        t = tau + self.cfg.lead_s
        radius = max(self.circle.radius, self.safety.safe_distance)
        if self.plan_data.centroid_xy is None:  # an azimuth-only plan: orbit the subject as observed
            start, _ = self.plan_data.at(t)
            end, _ = self.plan_data.at(t + self.period)
            return OrbitWaypoint(obs.t, start, end, self.period, radius, self.circle.height,
                                 info={"waypoint_deg": end, "plan_t": tau, "aligned": True})
        # where the rehearsal's subject is in the drone's frame: the offset between the observed
        # centroid and the rehearsal's, low-passed (it is the navigation drift, or the dancer
        # being off their rehearsed marks: both slow)
        c_plan, _ = self.plan_data.centroid_at(tau)
        raw = obs.centroid[:2] - c_plan
        if self.offset is None:
            self.offset = raw
        else:
            self.offset = self.offset + (raw - self.offset) * (1.0 - math.exp(-self.period / self.cfg.offset_tau_s))
        assert self.splines is not None
        return RehearsalWaypoint(obs.t, self.splines, self.offset.copy(), self.cfg.lead_s + tau - obs.t, radius,
                                 self.circle.height, info={"waypoint_deg": self.plan_data.at(t + self.period)[0],
                                                           "plan_t": tau, "aligned": True})


class PlanSplines:
    """A plan's azimuth (rad) and centroid track as cubic splines over its time, so a trajectory
    along it has a continuous rate and acceleration to feed forward; held (at rate zero) outside."""

    def __init__(self, plan: AzimuthPlan) -> None:
        self.t0, self.t1 = float(plan.t[0]), float(plan.t[-1])
        self.azimuth = CubicSpline(plan.t, np.radians(plan.azimuth_deg), bc_type="natural")
        self.centroid = None if plan.centroid_xy is None else CubicSpline(plan.t, plan.centroid_xy, bc_type="natural")

    def at(self, tau: float) -> tuple[float, float, float, np.ndarray, np.ndarray, np.ndarray]:
        """Azimuth, rate, acceleration; centroid, its velocity and acceleration at ``tau``."""
        inside = self.t0 < tau < self.t1
        tau = min(max(tau, self.t0), self.t1)
        s, c = self.azimuth, self.centroid
        assert c is not None
        if not inside:
            return float(s(tau)), 0.0, 0.0, c(tau), np.zeros(2), np.zeros(2)
        return float(s(tau)), float(s(tau, 1)), float(s(tau, 2)), c(tau), c(tau, 1), c(tau, 2)


@dataclass
class RehearsalWaypoint(OrbitGoal):
    """The plan's azimuth around the rehearsal's subject position ``lead`` ahead, moved into the
    drone's frame by ``offset``: the drone goes where the dancer *will* be, not where the
    filtered observation says they were. A trajectory: the plan's rate and acceleration, and the
    rehearsal centroid's, are fed forward."""

    t0: float
    plan: PlanSplines
    offset: np.ndarray
    lead: float
    radius: float
    height: float
    info: dict = field(default_factory=dict)

    def orbit(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> OrbitState:
        a, w, dw, c, c_dot, c_ddot = self.plan.at(t + self.lead)
        return OrbitState(c + self.offset, c_dot, c_ddot, a, w, dw, self.radius, self.height)


__all__ = ["RehearsalWaypoint", "RehearsedConfig", "RehearsedPlanner"]
