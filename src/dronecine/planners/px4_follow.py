"""PX4's Follow Target behaviour (``FlightTaskAutoFollowTarget`` and its ``TargetEstimator``).

* The observed target position (here the subject's horizontal centroid, as the target's GPS
  would report it) goes through PX4's alpha-beta-gamma filter, whose gains follow from the
  responsiveness ``FLW_TGT_RS``: ``beta = RS^(1/3)``, ``G = 1 - beta^3``,
  ``H = 1.5 (1 - beta)^2 (1 + beta)``, ``K = 0.5 (1 - beta)^3``.
* The target's course is the direction of its filtered velocity, updated only when the speed is
  at least the dead-band (1.0 m/s); otherwise the last course is held.
* The orbit angle setpoint is ``course + follow angle`` (``FLW_TGT_FA``: 0 = in front, clockwise
  positive, 180 = behind); the drone's orbit angle moves towards it with an angular rate limited
  by ``FLW_TGT_MAX_VEL / distance`` and, to keep it jerk-limited, a bounded angular acceleration.
* The drone sits at ``FLW_TGT_DST`` (= R) from the filtered target at height ``FLW_TGT_HT`` (= H),
  with the target's filtered velocity as feed-forward; yaw and gimbal point at the target.

Before the target first moves faster than the dead-band its course is unknown; the course is
initialised so that the orbit setpoint is the drone's start azimuth (PX4 holds its position
in that case too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dronecine.config import AirframeLimits, ViewingCircle
from dronecine.geometry import wrap_pi
from dronecine.planners.base import Observation, WorldWaypoint


@dataclass(frozen=True)
class PX4FollowConfig:
    period: float = 0.02  # s, PX4 runs the flight task at 50 Hz
    responsiveness: float = 0.1  # FLW_TGT_RS (PX4 default)
    follow_angle_deg: float = 180.0  # FLW_TGT_FA (PX4 default: behind the target)
    max_tangential_speed: float = 5.0  # FLW_TGT_MAX_VEL, m/s (PX4 default), capped by the envelope
    course_deadband: float = 1.0  # m/s, below this the course is held


def abg_gains(responsiveness: float) -> tuple[float, float, float]:
    """PX4 TargetEstimator gains ``(G, H, K)`` from ``FLW_TGT_RS`` (clamped to [0.1, 1])."""
    r = min(max(responsiveness, 0.1), 1.0)
    b = r ** (1.0 / 3.0)
    return 1.0 - b**3, 1.5 * (1.0 - b) ** 2 * (1.0 + b), 0.5 * (1.0 - b) ** 3


class AlphaBetaGammaFilter:
    """Constant-acceleration position filter with PX4's prediction and update steps."""

    def __init__(self, responsiveness: float) -> None:
        self.g, self.h, self.k = abg_gains(responsiveness)
        self.p: np.ndarray | None = None
        self.v = np.zeros(2)
        self.a = np.zeros(2)

    def update(self, z: np.ndarray, dt: float) -> None:
        if self.p is None:
            self.p = np.array(z, dtype=float)
            return
        self.p = self.p + self.v * dt + 0.5 * self.a * dt * dt
        self.v = self.v + self.a * dt
        r = np.asarray(z) - self.p
        self.p = self.p + self.g * r
        self.v = self.v + self.h / dt * r
        self.a = self.a + 2.0 * self.k / (dt * dt) * r


def update_course(course: float, velocity: np.ndarray, deadband: float) -> float:
    """New course (rad) from the filtered velocity, or the old one inside the dead-band."""
    if float(np.hypot(*velocity)) >= deadband:
        return math.atan2(velocity[1], velocity[0])
    return course


class PX4FollowPlanner:
    name = "px4-follow"

    def __init__(self, cfg: PX4FollowConfig = PX4FollowConfig(), airframe: AirframeLimits = AirframeLimits(),
                 circle: ViewingCircle = ViewingCircle()) -> None:
        self.cfg = cfg
        self.period = cfg.period
        self.circle = circle
        self.env = airframe
        self.filter = AlphaBetaGammaFilter(cfg.responsiveness)
        self.course = 0.0
        self.orbit = 0.0
        self.orbit_rate = 0.0
        self.last_t = 0.0

    def reset(self, obs: Observation) -> None:
        self.filter = AlphaBetaGammaFilter(self.cfg.responsiveness)
        self.filter.update(obs.centroid[:2], self.period)
        d = obs.own.position[:2] - obs.centroid[:2]
        self.orbit = math.atan2(d[1], d[0])
        # FA is clockwise-positive from the course; in the Z-up world that is a negative angle
        self.course = wrap_pi(self.orbit + math.radians(self.cfg.follow_angle_deg))
        self.orbit_rate = 0.0
        self.last_t = obs.t

    def observe(self, obs: Observation) -> None:
        pass

    def plan(self, obs: Observation) -> WorldWaypoint:
        dt = max(obs.t - self.last_t, 1e-3)
        self.last_t = obs.t
        self.filter.update(obs.centroid[:2], dt)
        self.course = update_course(self.course, self.filter.v, self.cfg.course_deadband)
        target = wrap_pi(self.course - math.radians(self.cfg.follow_angle_deg))
        radius = self.circle.radius
        max_rate = min(self.cfg.max_tangential_speed, self.env.max_speed_xy) / radius
        max_acc = self.env.max_accel_xy / radius
        err = wrap_pi(target - self.orbit)
        # rate towards the setpoint that can still stop on it, then rate and acceleration limits
        want = math.copysign(min(max_rate, math.sqrt(2 * max_acc * abs(err))), err)
        self.orbit_rate += float(np.clip(want - self.orbit_rate, -max_acc * dt, max_acc * dt))
        self.orbit = wrap_pi(self.orbit + self.orbit_rate * dt)
        p = self.filter.p
        if p is None:
            raise RuntimeError("PX4FollowPlanner.plan before reset")
        pos = np.array([p[0] + radius * math.cos(self.orbit), p[1] + radius * math.sin(self.orbit),
                        self.circle.height])
        vel = np.array([self.filter.v[0], self.filter.v[1], 0.0])
        return WorldWaypoint(obs.t, pos, vel, info={"course_deg": math.degrees(self.course),
                                               "orbit_deg": math.degrees(self.orbit)})
