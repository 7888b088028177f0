"""From waypoints to a smooth, feasible reference (shared by every vehicle and planner).

:class:`ReferenceShaper` moves a reference point towards the current goal within the airframe's
speed, acceleration and jerk limits, braking early enough to stop on the goal *with* the jerk
limit (a stopping curve that includes the time the acceleration needs to turn round, and a
velocity loop that predicts where the current acceleration will take the velocity), and turns
the yaw towards its command within the yaw-rate limit. A :class:`~dronecine.safety.SafetyGuard`
may route the goal around the subject and bound the reference's inward speed.
:func:`keep_out` pushes a point out of a disc (for the planners' targets).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from dronecine.config import AirframeLimits, ViewingCircle
from dronecine.geometry import wrap_pi
from dronecine.jerk_limited import Limits, Vec, accelerate, approach_velocity, vec
from dronecine.records import Setpoint
from dronecine.skeleton import facing

YAW_GAIN = 8.0  # 1/s: the yaw reference closes a heading error with a 0.125 s time constant


def facing_azimuth(joints: np.ndarray) -> float:
    """The azimuth (rad) the subject faces: the start pose's side (spec section 5)."""
    f = facing(joints)
    return math.atan2(f[1], f[0]) if np.hypot(*f) > 0 else 0.0


def circle_point(center: np.ndarray, azimuth: float, circle: ViewingCircle) -> np.ndarray:
    """The viewpoint at ``azimuth`` on the viewing circle around ``center``, at the circle's height."""
    return np.array([center[0] + circle.radius * math.cos(azimuth), center[1] + circle.radius * math.sin(azimuth),
                     circle.height])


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
        self._p = (float(position[0]), float(position[1]))  # the state as floats (one step is ~10 flops)
        self._v = (0.0, 0.0)

    def update(self, z: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The filtered position and velocity after ``dt`` with the measurement ``z`` (its x, y)."""
        zx, zy = float(z[0]), float(z[1])
        (px, py), (vx, vy) = self._p, self._v
        w = self.w
        if not math.isfinite(w):
            vx, vy = (zx - px) / dt, (zy - py) / dt
            px, py = zx, zy
        else:
            rx, ry = zx - px, zy - py
            vx, vy = vx + w * w * rx * dt, vy + w * w * ry * dt
            px, py = px + (vx + 2.0 * w * rx) * dt, py + (vy + 2.0 * w * ry) * dt
        self._p, self._v = (px, py), (vx, vy)
        return np.array(self._p), np.array(self._v)


def clamp(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]`` (for scalars; ``np.clip`` costs microseconds a call)."""
    return lo if x < lo else hi if x > hi else x


class VelocityGuard(Protocol):
    """Bounds the reference's desired horizontal velocity (a safety guard); points and velocities
    as plain floats ``(x, y)`` (:data:`~dronecine.jerk_limited.Vec`)."""

    def route(self, position_xy: Vec, goal_xy: Vec) -> tuple[Vec, float]:
        """The point to head for now and the path length to the goal (around what it guards)."""
        ...

    def constrain(self, position_xy: Vec, velocity_xy: Vec) -> Vec:
        """The desired velocity, bounded."""
        ...


class ReferenceShaper:
    """Kinematic reference generator within the :class:`~dronecine.config.AirframeLimits`: the
    horizontal reference is a :class:`~dronecine.jerk_limited` state tracking the goal (routed and
    bounded by the guard), with the goal's velocity and acceleration fed forward."""

    def __init__(self, airframe: AirframeLimits, position: np.ndarray, yaw: float) -> None:
        self.env = airframe
        self.limits = Limits(airframe.max_speed_xy, airframe.max_accel_xy, airframe.max_jerk_xy)
        self.p = np.array(position, dtype=float)
        self.v = np.zeros(3)
        self.a = np.zeros(3)
        self.yaw = float(yaw)
        self.yaw_rate = 0.0

    def desired_velocity(self, goal: np.ndarray, goal_velocity: np.ndarray, guard: VelocityGuard | None = None,
                         goal_acceleration_xy: np.ndarray | None = None) -> Vec:
        """Horizontal velocity towards ``goal``: stopping-aware, plus the goal's own velocity."""
        here = vec(self.p)
        if guard is None:
            head_for = vec(goal)
            dist = math.hypot(head_for[0] - here[0], head_for[1] - here[1])
        else:
            head_for, dist = guard.route(here, vec(goal))
        v_des = approach_velocity((head_for[0] - here[0], head_for[1] - here[1]), dist, vec(self.v), vec(self.a),
                                  vec(goal_velocity), self.limits,
                                  None if goal_acceleration_xy is None else vec(goal_acceleration_xy))
        return v_des if guard is None else guard.constrain(here, v_des)

    def step(self, goal: np.ndarray, goal_velocity: np.ndarray, yaw_goal: float, dt: float,
             guard: VelocityGuard | None = None, goal_acceleration: np.ndarray | None = None,
             yaw_goal_rate: float = 0.0) -> Setpoint:
        env = self.env
        ff = None if goal_acceleration is None else np.asarray(goal_acceleration, dtype=float)[:2]
        v_des = self.desired_velocity(goal, goal_velocity, guard, ff)
        v_new, a_new = accelerate(vec(self.v), vec(self.a), v_des, (0.0, 0.0) if ff is None else vec(ff),
                                  self.limits, dt)
        # vertical: same idea, one axis, no jerk limit
        ez = goal[2] - self.p[2]
        vz_des = math.copysign(min(env.max_speed_z, math.sqrt(2 * 0.7 * env.max_accel_z * abs(ez)),
                                   2.0 * abs(ez)), ez)
        az = clamp(float(vz_des - self.v[2]) / dt, -env.max_accel_z, env.max_accel_z)
        vz = clamp(float(self.v[2]) + az * dt, -env.max_speed_z, env.max_speed_z)
        az = (vz - self.v[2]) / dt

        self.a = np.array([a_new[0], a_new[1], az])
        self.p = self.p + np.array([v_new[0], v_new[1], vz]) * dt
        self.v = np.array([v_new[0], v_new[1], vz])
        # yaw: rate-limited turn towards the goal heading, the goal's own rate fed forward
        max_rate = math.radians(env.max_yaw_rate_deg)
        err = wrap_pi(yaw_goal - self.yaw)
        rate = clamp(yaw_goal_rate + YAW_GAIN * err, -max_rate, max_rate)
        self.yaw = self.yaw + rate * dt
        self.yaw_rate = rate
        return Setpoint(self.p.copy(), self.v.copy(), self.a.copy(), self.yaw, self.yaw_rate)


__all__ = ["ReferenceShaper", "SubjectFilter", "VelocityGuard", "circle_point", "clamp", "facing_azimuth",
           "keep_out"]
