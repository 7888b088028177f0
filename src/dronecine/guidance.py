"""From waypoints to a smooth, feasible reference (shared by every vehicle and planner).

:class:`ReferenceShaper` moves a reference point towards the current waypoint with the
envelope's speed, acceleration and jerk limits (braking early enough to stop on the waypoint),
and turns the yaw towards its command within the yaw-rate limit. :func:`keep_out` enforces the
safe distance on every commanded position.
"""

from __future__ import annotations

import math

import numpy as np

from dronecine.config import AirframeLimits
from dronecine.geometry import wrap_pi
from dronecine.records import Setpoint

POSITION_GAIN = 4.0  # 1/s: near the goal the reference closes the gap with a 0.25 s time constant
BRAKE_FRACTION = 0.8  # of the acceleration limit used when planning to stop (the rest is margin)
YAW_GAIN = 8.0  # 1/s: the yaw reference closes a heading error with a 0.125 s time constant


def keep_out(point: np.ndarray, center_xy: np.ndarray, radius: float) -> np.ndarray:
    """``point`` pushed radially (horizontally) out of the disc of ``radius`` around ``center_xy``."""
    p = np.array(point, dtype=float)
    d = p[:2] - center_xy
    n = float(np.hypot(*d))
    if n >= radius:
        return p
    direction = d / n if n > 1e-9 else np.array([1.0, 0.0])
    p[:2] = center_xy + direction * radius
    return p


class SubjectFilter:
    """Second-order (alpha-beta) filter of the subject's horizontal centroid.

    ``x' = v + 2 w (z - x)``, ``v' = w^2 (z - x)``: critically damped, and of type 2, so it
    follows a subject walking at constant velocity without lag while ignoring the quick sway of
    the hips that the drone could not follow anyway (like PX4's target filter).
    ``natural_frequency`` in rad/s; ``inf`` passes the raw centroid through.
    """

    def __init__(self, natural_frequency: float, position: np.ndarray) -> None:
        self.w = natural_frequency
        self.p = np.array(position, dtype=float)[:2]
        self.v = np.zeros(2)

    def update(self, z: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        z = np.asarray(z, dtype=float)[:2]
        if not math.isfinite(self.w):
            self.v = (z - self.p) / dt
            self.p = z.copy()
        else:
            r = z - self.p
            self.v = self.v + self.w * self.w * r * dt
            self.p = self.p + (self.v + 2.0 * self.w * r) * dt
        return self.p.copy(), self.v.copy()


def _limit(v: np.ndarray, m: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v if n <= m or n == 0.0 else v * (m / n)


class ReferenceShaper:
    """Kinematic reference generator within the :class:`~dronecine.config.AirframeLimits`,
    kept ``safe_distance`` (horizontally) away from a keep-out centre when one is given."""

    def __init__(self, airframe: AirframeLimits, safe_distance: float, position: np.ndarray, yaw: float) -> None:
        self.env = airframe
        self.safe_distance = safe_distance
        self.p = np.array(position, dtype=float)
        self.v = np.zeros(3)
        self.a = np.zeros(3)
        self.yaw = float(yaw)
        self.yaw_rate = 0.0

    def step(self, goal: np.ndarray, goal_velocity: np.ndarray, yaw_goal: float, dt: float,
             keep_out_center: np.ndarray | None = None) -> Setpoint:
        env = self.env
        # horizontal: brake-aware desired velocity, then acceleration and jerk limits
        e = goal[:2] - self.p[:2]
        dist = float(np.hypot(*e))
        a_brake = BRAKE_FRACTION * env.max_accel_xy
        speed = min(env.max_speed_xy, math.sqrt(2.0 * a_brake * dist), POSITION_GAIN * dist)
        v_des = (e / dist * speed if dist > 1e-9 else np.zeros(2)) + goal_velocity[:2]
        v_des = _limit(v_des, env.max_speed_xy)
        a_des = _limit((v_des - self.v[:2]) / max(dt, 1e-6), env.max_accel_xy)
        a_new = self.a[:2] + _limit(a_des - self.a[:2], env.max_jerk_xy * dt)
        a_new = _limit(a_new, env.max_accel_xy)
        v_new = _limit(self.v[:2] + a_new * dt, env.max_speed_xy)
        a_new = (v_new - self.v[:2]) / dt
        # vertical: same idea, one axis, no jerk limit
        ez = goal[2] - self.p[2]
        vz_des = math.copysign(min(env.max_speed_z, math.sqrt(2 * 0.7 * env.max_accel_z * abs(ez)),
                                   2.0 * abs(ez)), ez)
        az = float(np.clip((vz_des - self.v[2]) / dt, -env.max_accel_z, env.max_accel_z))
        vz = float(np.clip(self.v[2] + az * dt, -env.max_speed_z, env.max_speed_z))
        az = (vz - self.v[2]) / dt

        self.a = np.array([a_new[0], a_new[1], az])
        self.p = self.p + np.array([v_new[0], v_new[1], vz]) * dt
        self.v = np.array([v_new[0], v_new[1], vz])
        if keep_out_center is not None:
            pushed = keep_out(self.p, keep_out_center, self.safe_distance)
            if not np.array_equal(pushed, self.p):
                radial = pushed[:2] - keep_out_center
                radial /= max(np.linalg.norm(radial), 1e-9)
                inward = min(float(self.v[:2] @ radial), 0.0)
                self.v[:2] -= inward * radial
                self.p = pushed
        # yaw: rate-limited turn towards the goal heading
        max_rate = math.radians(env.max_yaw_rate_deg)
        err = wrap_pi(yaw_goal - self.yaw)
        rate = float(np.clip(YAW_GAIN * err, -max_rate, max_rate))
        self.yaw = self.yaw + rate * dt
        self.yaw_rate = rate
        return Setpoint(self.p.copy(), self.v.copy(), self.a.copy(), self.yaw, self.yaw_rate)
