"""``rehearsed``: fly a plan made offline for a known choreography (``planners/offline.py``).

The plan is the camera azimuth around the subject over the choreography's time. Every
``period`` the planner emits an orbit waypoint that moves the azimuth along the plan from
``t + lead`` to ``t + lead + period`` around the subject *as observed now*, so the director's
guidance, safety guard and camera aim act on it exactly as on any other method: the plan gives
the side to film from, the feedback keeps distance, height and framing. ``lead`` makes up for the
vehicle's lag behind its reference (measured, see docs/method.md).

Without a plan file the planner plans from the performance itself (``rehearse(motion, None)``,
which ``run_episode`` calls): the rehearsal *is* the performance, the offline limit of the spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dronecine.config import AirframeLimits, QualityConfig, SafetyConfig, ViewingCircle
from dronecine.planners.base import Observation, OrbitWaypoint, Waypoint
from dronecine.planners.offline import OfflinePlanConfig, plan_offline
from dronecine.plans import AzimuthPlan, read_plan
from dronecine.skeleton import Motion


@dataclass(frozen=True)
class RehearsedConfig:
    period: float = 0.1  # s
    lead_s: float = 0.3  # s, how far ahead on the plan the reference is put
    offset_tau_s: float = 1.0  # s, low-pass of the rehearsal-to-observation offset


class RehearsedPlanner:
    name = "rehearsed"

    def __init__(self, cfg: RehearsedConfig = RehearsedConfig(), airframe: AirframeLimits = AirframeLimits(),
                 circle: ViewingCircle = ViewingCircle(), safety: SafetyConfig = SafetyConfig(),
                 quality: QualityConfig = QualityConfig()) -> None:
        self.cfg = cfg
        self.period = cfg.period
        self.airframe = airframe
        self.circle = circle
        self.safety = safety
        self.quality = quality
        self.plan_data: AzimuthPlan | None = None
        self.motion: Motion | None = None
        self.offset: np.ndarray | None = None

    def rehearse(self, motion: Motion | None, plan_file: str | None) -> None:
        """The plan file to fly, or else the choreography to plan for at :meth:`reset`."""
        self.plan_data = read_plan(plan_file) if plan_file else None
        self.motion = motion

    def reset(self, obs: Observation) -> None:
        self.offset = None
        if self.plan_data is None:
            if self.motion is None:
                raise RuntimeError("rehearsed: no plan and no rehearsal (rehearse() before reset())")
            d = obs.own.position[:2] - obs.centroid[:2]
            self.plan_data = plan_offline(self.motion, math.degrees(math.atan2(d[1], d[0])), self.circle,
                                          self.airframe, self.quality, OfflinePlanConfig())

    def observe(self, obs: Observation) -> None:
        pass

    def plan(self, obs: Observation) -> Waypoint:
        assert self.plan_data is not None
        t = obs.t + self.cfg.lead_s
        radius = max(self.circle.radius, self.safety.safe_distance)
        if self.plan_data.centroid_xy is None:  # an azimuth-only plan: orbit the subject as observed
            start, _ = self.plan_data.at(t)
            end, _ = self.plan_data.at(t + self.period)
            return OrbitWaypoint(obs.t, start, end, self.period, radius, self.circle.height,
                                 info={"waypoint_deg": end, "plan_t": t})
        # where the rehearsal's subject is in the drone's frame: the offset between the observed
        # centroid and the rehearsal's, low-passed (it is the navigation drift, or the dancer
        # being off their rehearsed marks: both slow)
        c_plan, _ = self.plan_data.centroid_at(obs.t)
        raw = obs.centroid[:2] - c_plan
        if self.offset is None:
            self.offset = raw
        else:
            self.offset = self.offset + (raw - self.offset) * (1.0 - math.exp(-self.period / self.cfg.offset_tau_s))
        return RehearsalWaypoint(obs.t, self.plan_data, self.offset.copy(), self.cfg.lead_s, radius,
                                 self.circle.height, info={"waypoint_deg": self.plan_data.at(t + self.period)[0],
                                                           "plan_t": t})


@dataclass
class RehearsalWaypoint:
    """The plan's azimuth around the rehearsal's subject position ``lead`` ahead, moved into the
    drone's frame by ``offset``: the drone goes where the dancer *will* be, not where the
    filtered observation says they were."""

    t0: float
    plan: AzimuthPlan
    offset: np.ndarray
    lead: float
    radius: float
    height: float
    info: dict = field(default_factory=dict)

    def goal(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tau = t + self.lead
        az_deg, rate_deg = self.plan.at(tau)
        c, c_dot = self.plan.centroid_at(tau)
        a, omega = math.radians(az_deg), math.radians(rate_deg)
        radial = np.array([math.cos(a), math.sin(a)])
        tangent = np.array([-radial[1], radial[0]])
        pos = np.array([*(c + self.offset + self.radius * radial), self.height])
        vel = np.array([*(c_dot + self.radius * omega * tangent), 0.0])
        return pos, vel


__all__ = ["RehearsalWaypoint", "RehearsedConfig", "RehearsedPlanner"]
