"""PX4's Follow Target behaviour as PX4 v1.16 ships it (``FlightTaskAutoFollowTarget`` with its
``TargetEstimator``; evaluation spec v2, section 6).

* **Target estimator**: the target position (here the subject's centroid in the drone's frame,
  as the target's position message would give it) is fused at most every
  ``fusion_period`` (500 ms) by PX4's alpha-beta-gamma filter, whose gains follow from the
  responsiveness ``FLW_TGT_RS``: ``beta = RS^(1/3)``, ``G = 1 - beta^3``,
  ``H = 1.5 (1 - beta)^2 (1 + beta)``, ``K = 0.5 (1 - beta)^3``; between fusions it predicts
  with its constant-acceleration model.
* **Target filter**: a second-order reference model on the estimator's position and velocity
  (natural frequency 1 rad/s, damping 0.707) gives a kinematically feasible target.
* **Course**: the direction of the filtered velocity, updated only while both the filtered and
  the unfiltered speed are at least the dead-band (1 m/s); otherwise the last course is held.
* **Orbit angle**: the setpoint ``course + follow angle`` (``FLW_TGT_FA``: 180 = behind,
  clockwise positive as in PX4's NED frame) is tracked by a jerk-limited trajectory (4 m/s^3 and
  2 m/s^2 at the follow distance, rate ``FLW_TGT_MAX_VEL / distance``) that can stop on it.
* **Setpoint**: the filtered target plus the follow distance (R) along the orbit angle, at height
  H, with the target's filtered velocity plus the orbit's tangential velocity fed forward.

**Engaging.** PX4 starts the orbit angle *and* the target's course at 0 — north, whatever the
drone's bearing from the target — so on engaging it heads for the point R north of the target and,
while the target stays inside the dead-band, orbits from there to ``course + FA`` (FA 180: south),
the way PX4's ``wrap_pi`` (onto ``[-pi, pi)``) and ``unwrap_pi`` pick it: for FA 180, through
west (clockwise seen from above, in NED). Measured on PX4 v1.16 SITL (``tests/test_px4_sitl.py``,
``test_px4_follow_target_engages_north_then_orbits_west_to_south``): engaged with the drone 2.5 m
west of a still target, it first moved towards the point north of it, then orbited through west to
south, cutting inside the follow distance (to 1.8 m) on the way. The world frame's +x is north here, as in SITL,
where the clip is placed in PX4's local frame by a translation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dronecine.config import AirframeLimits, ViewingCircle, check_ranges
from dronecine.geometry import wrap_pi
from dronecine.jerk_limited import JerkLimited, Limits
from dronecine.planners.base import Observation, WorldWaypoint


@dataclass(frozen=True)
class PX4FollowConfig:
    period: float = 0.02  # s, PX4 runs the flight task at 50 Hz
    responsiveness: float = 0.1  # FLW_TGT_RS (PX4 default)
    follow_angle_deg: float = 180.0  # FLW_TGT_FA (PX4 default: behind the target)
    max_tangential_speed: float = 5.0  # FLW_TGT_MAX_VEL, m/s (PX4 default), capped by the airframe
    course_deadband: float = 1.0  # m/s, below this the course is held
    fusion_period: float = 0.5  # s, the target estimator fuses a position at most this often
    filter_frequency: float = 1.0  # rad/s, the target position/velocity reference model
    filter_damping: float = 0.707
    orbit_max_accel: float = 2.0  # m/s^2 at the follow distance
    orbit_max_jerk: float = 4.0  # m/s^3 at the follow distance

    def __post_init__(self) -> None:
        check_ranges(self, "planner", {
            "period": (0.005, 1.0), "responsiveness": (0.0, 1.0), "follow_angle_deg": (-180.0, 180.0),
            "max_tangential_speed": (0.0, 50.0), "course_deadband": (0.0, 10.0), "fusion_period": (0.0, 10.0),
            "filter_frequency": (1e-3, 100.0), "filter_damping": (1e-3, 10.0), "orbit_max_accel": (1e-3, 50.0),
            "orbit_max_jerk": (1e-3, 1000.0)})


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

    def predict(self, dt: float) -> None:
        if self.p is None:
            return
        self.p = self.p + self.v * dt + 0.5 * self.a * dt * dt
        self.v = self.v + self.a * dt

    def correct(self, z: np.ndarray, dt: float) -> None:
        """Fuse a measurement ``dt`` seconds after the previous one (the state already predicted)."""
        if self.p is None:
            self.p = np.array(z, dtype=float)
            return
        r = np.asarray(z) - self.p
        self.p = self.p + self.g * r
        self.v = self.v + self.h / dt * r
        self.a = self.a + 2.0 * self.k / (dt * dt) * r

    def update(self, z: np.ndarray, dt: float) -> None:
        """Predict ``dt`` and fuse ``z``."""
        self.predict(dt)
        self.correct(z, dt)


class SecondOrderReferenceModel:
    """PX4's ``SecondOrderReferenceModel``: ``x'' = w^2 (p - x) + 2 z w (v - x')``, tracking a
    position and velocity with a kinematically feasible one."""

    def __init__(self, natural_frequency: float, damping: float) -> None:
        self.w = natural_frequency
        self.z = damping
        self.x: np.ndarray | None = None
        self.xdot = np.zeros(2)

    def reset(self, p: np.ndarray, v: np.ndarray) -> None:
        self.x = np.array(p, dtype=float)
        self.xdot = np.array(v, dtype=float)

    def update(self, dt: float, p: np.ndarray, v: np.ndarray) -> None:
        if self.x is None:
            self.reset(p, v)
            return
        acc = self.w * self.w * (p - self.x) + 2.0 * self.z * self.w * (v - self.xdot)
        self.xdot = self.xdot + acc * dt
        self.x = self.x + self.xdot * dt


class JerkLimitedAngle:
    """A jerk-limited trajectory of one angle towards a target it can stop on (PX4's orbit angle
    ``VelocitySmoothing`` with ``computeMaxSpeedFromDistance``): the shared
    :class:`~dronecine.jerk_limited.JerkLimited` on one axis."""

    def __init__(self, angle: float) -> None:
        self.state = JerkLimited(np.array([angle]))

    @property
    def angle(self) -> float:
        return float(self.state.p[0])

    @property
    def rate(self) -> float:
        return float(self.state.v[0])

    @property
    def accel(self) -> float:
        return float(self.state.a[0])

    def step(self, target: float, max_rate: float, max_accel: float, max_jerk: float, dt: float) -> None:
        self.state.step(np.array([target]), np.zeros(1), None, Limits(max_rate, max_accel, max_jerk), dt)


def update_course(course: float, velocity: np.ndarray, deadband: float,
                  unfiltered: np.ndarray | None = None) -> float:
    """New course (rad) from the filtered velocity, or the old one inside the dead-band (of the
    filtered and, when given, the unfiltered velocity)."""
    if float(np.hypot(*velocity)) >= deadband and (unfiltered is None or float(np.hypot(*unfiltered)) >= deadband):
        return math.atan2(velocity[1], velocity[0])
    return course


class PX4FollowPlanner:
    """See the module docstring; ``name`` is ``px4-follow`` (FA 180) or ``px4-follow-90``."""

    def __init__(self, cfg: PX4FollowConfig = PX4FollowConfig(), airframe: AirframeLimits = AirframeLimits(),
                 circle: ViewingCircle = ViewingCircle()) -> None:
        self.cfg = cfg
        self.name = "px4-follow" if cfg.follow_angle_deg == 180.0 else f"px4-follow-{cfg.follow_angle_deg:g}"
        self.period = cfg.period
        self.circle = circle
        self.env = airframe
        self.reset_state()

    def reset_state(self) -> None:
        self.estimator = AlphaBetaGammaFilter(self.cfg.responsiveness)
        self.target = SecondOrderReferenceModel(self.cfg.filter_frequency, self.cfg.filter_damping)
        self.course = 0.0
        self.orbit = JerkLimitedAngle(0.0)
        self.last_t = 0.0
        self.last_fusion = -math.inf

    def reset(self, obs: Observation) -> None:
        self.reset_state()
        c = obs.centroid[:2]
        self.estimator.correct(c, self.cfg.fusion_period)
        self.target.reset(c, np.zeros(2))
        self.last_fusion = obs.t
        self.orbit = JerkLimitedAngle(0.0)  # north, as PX4 v1.16 starts it (see the module docstring)
        self.course = 0.0
        self.last_t = obs.t

    def observe(self, obs: Observation) -> None:
        pass

    def plan(self, obs: Observation) -> WorldWaypoint:
        cfg = self.cfg
        dt = max(obs.t - self.last_t, 1e-3)
        self.last_t = obs.t
        self.estimator.predict(dt)
        if obs.t - self.last_fusion >= cfg.fusion_period - 1e-9:
            self.estimator.correct(obs.centroid[:2], obs.t - self.last_fusion)
            self.last_fusion = obs.t
        p_est = self.estimator.p
        if p_est is None:
            raise RuntimeError("PX4FollowPlanner.plan before reset")
        self.target.update(dt, p_est, self.estimator.v)
        p, v = self.target.x, self.target.xdot
        if p is None:
            raise RuntimeError("PX4FollowPlanner.plan before reset")
        self.course = update_course(self.course, v, cfg.course_deadband, self.estimator.v)
        radius = self.circle.radius
        # PX4 works in NED (angles clockwise from north, the world's negated): its raw orbit angle
        # wrap_pi(course + wrap_pi(FA)), unwrapped next to the current one, in [-pi, pi) as PX4 wraps
        ned = -self.orbit.angle
        raw = wrap_pi(-self.course + wrap_pi(math.radians(cfg.follow_angle_deg)))
        target = -(ned + wrap_pi(raw - ned))
        max_rate = min(cfg.max_tangential_speed, self.env.max_speed_xy) / radius
        self.orbit.step(target, max_rate, cfg.orbit_max_accel / radius, cfg.orbit_max_jerk / radius, dt)
        a = self.orbit.angle
        pos = np.array([p[0] + radius * math.cos(a), p[1] + radius * math.sin(a), self.circle.height])
        tangential = radius * self.orbit.rate * np.array([-math.sin(a), math.cos(a)])
        vel = np.array([v[0] + tangential[0], v[1] + tangential[1], 0.0])
        return WorldWaypoint(obs.t, pos, vel, info={"course_deg": math.degrees(self.course),
                                               "orbit_deg": math.degrees(wrap_pi(a))})
