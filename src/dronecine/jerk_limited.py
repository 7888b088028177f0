"""Jerk-limited tracking: the one mechanism behind every reference dronecine generates.

A state ``(p, v, a)`` (any number of axes: the horizontal reference, an orbit angle) follows a
target ``(p*, v*, a*)`` within a speed ``V``, an acceleration ``A`` and a jerk ``J`` limit.
Each step of ``dt``:

1. **Desired velocity** (:func:`approach_velocity`): the target's velocity plus a closing velocity
   along the error ``e = p* - p`` of size ``min(V, s(d), k_p d)``, where ``s(d)`` is the largest
   speed from which a jerk-limited stop ends within ``d`` (:func:`stopping_speed`, decelerating at
   ``BRAKE_FRACTION · A``) and ``d`` is the distance *less what the current acceleration still
   covers while it ramps down to zero* (:func:`ramp_distance`). Without that correction a state
   accelerating towards a still target reaches it with speed left and overshoots it (by 3.5 cm
   for a 2 m step at the spec's limits).
2. **Desired acceleration**: the target's acceleration fed forward, plus ``k_v (v_des - v_pred)``.
   ``v_pred = v + (a - a*) |a - a*| / (2 J)`` is the velocity the state will have once its
   acceleration has been ramped onto the target's at the jerk limit, so the loop never overshoots
   the velocity it asks for. On a target that is itself feasible (a planned trajectory) the
   feedback terms are zero and the state *is* the target: no lag.
3. **Limits**: the change of acceleration within ``J dt``; near the speed limit the acceleration
   that adds speed is held under ``sqrt(2 · SPEED_JERK_FRACTION · J · (V - speed))`` (the speed at
   which the jerk limit can still bring it to zero by ``V``) and bringing it there comes first in
   the jerk budget, since a clip of the velocity at ``V`` would be a jerk spike; then ``A`` and ``V``.

With ``k_v = 4 k_p`` the linear loop is critically damped. ``guidance.ReferenceShaper`` runs it on
the horizontal reference (routed by the safety guard) and ``planners.px4_follow`` on PX4's orbit
angle (whose ``VelocitySmoothing`` is the same kind of jerk-limited trajectory).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

POSITION_GAIN = 2.5  # 1/s: near the target the state closes the gap with a 0.4 s time constant
VELOCITY_GAIN = 10.0  # 1/s: the velocity loop, 4x the position gain (critically damped)
SPEED_JERK_FRACTION = 0.8  # of the jerk limit, for ramping the speed-adding acceleration to zero at max speed
BRAKE_FRACTION = 0.8  # of the acceleration limit used when planning to stop (the rest is margin)


@dataclass(frozen=True)
class Limits:
    """Speed ``V``, acceleration ``A`` and jerk ``J`` bounds of one tracked state (norms over its axes)."""

    speed: float
    accel: float
    jerk: float


def stopping_speed(distance: float, accel: float, jerk: float) -> float:
    """The largest speed from which a jerk-limited stop (decelerating at ``accel`` after a ramp
    of ``accel / jerk`` seconds) ends within ``distance``: the root of
    ``v^2 / (2 a) + v a / j = d``."""
    if distance <= 0.0:
        return 0.0
    tj = accel / jerk
    return accel * (-tj + math.sqrt(tj * tj + 2.0 * distance / accel))


def ramp_distance(speed: float, accel: float, jerk: float) -> float:
    """How far a state moving at ``speed`` and accelerating at ``accel`` (both along the way it
    goes; a negative ``accel`` is braking) still travels while the acceleration ramps to zero at
    ``jerk``: ``v t + a t^2 / 2 - sign(a) j t^3 / 6`` with ``t = |a| / j``."""
    t = abs(accel) / jerk
    return speed * t + accel * t * t / 2.0 - math.copysign(jerk * t**3 / 6.0, accel)


# Vectors are the horizontal plane's, as plain floats ``(x, y)``: a step is some forty flops, which
# NumPy's per-call cost on two-element arrays would multiply tenfold (issue 31). One axis (an orbit
# angle) is ``(x, 0.0)``.
Vec = tuple[float, float]


def norm(v: np.ndarray | Vec) -> float:
    """The Euclidean norm of a short vector (``np.linalg.norm`` costs microseconds a call)."""
    return math.hypot(*(float(x) for x in v))


def vec(v: np.ndarray | Vec) -> Vec:
    """The first two components of ``v`` as floats (one axis: ``(v[0], 0.0)``)."""
    x = v.tolist() if isinstance(v, np.ndarray) else v  # (an array's items read one by one cost more)
    return (float(x[0]), float(x[1])) if len(x) > 1 else (float(x[0]), 0.0)


def limit(v: Vec, m: float) -> Vec:
    """``v`` scaled down to norm ``m`` if longer."""
    n = math.hypot(v[0], v[1])
    if n <= m or n == 0.0:
        return v
    k = m / n
    return v[0] * k, v[1] * k


def approach_velocity(error: Vec, distance: float, velocity: Vec, acceleration: Vec, target_velocity: Vec,
                      lim: Limits, target_acceleration: Vec | None = None) -> Vec:
    """Step 1 (module docstring): the target's velocity plus the closing velocity along ``error``
    (the way to head now) for a stop within ``distance`` (the path length left, which a route
    round an obstacle makes longer than ``|error|``)."""
    n = math.hypot(error[0], error[1])
    if n <= 1e-9:
        return limit(target_velocity, lim.speed)
    ux, uy = error[0] / n, error[1] / n
    relative_v = (velocity[0] - target_velocity[0]) * ux + (velocity[1] - target_velocity[1]) * uy
    ax, ay = acceleration if target_acceleration is None else \
        (acceleration[0] - target_acceleration[0], acceleration[1] - target_acceleration[1])
    ahead = distance - ramp_distance(max(relative_v, 0.0), ax * ux + ay * uy, lim.jerk)
    speed = min(lim.speed, stopping_speed(ahead, BRAKE_FRACTION * lim.accel, lim.jerk), POSITION_GAIN * max(ahead, 0.0))
    return limit((ux * speed + target_velocity[0], uy * speed + target_velocity[1]), lim.speed)


def accelerate(velocity: Vec, acceleration: Vec, desired_velocity: Vec, feed_forward: Vec, lim: Limits,
               dt: float) -> tuple[Vec, Vec]:
    """Steps 2 and 3 (module docstring): the new velocity and acceleration after ``dt``."""
    (vx, vy), (ax, ay), (fx, fy) = velocity, acceleration, feed_forward
    dx, dy = ax - fx, ay - fy
    k = math.hypot(dx, dy) / (2.0 * lim.jerk)
    px, py = vx + dx * k, vy + dy * k  # v_pred
    a_des = limit((fx + VELOCITY_GAIN * (desired_velocity[0] - px), fy + VELOCITY_GAIN * (desired_velocity[1] - py)),
                  lim.accel)
    budget = lim.jerk * dt
    step = limit((a_des[0] - ax, a_des[1] - ay), budget)
    nx, ny = ax + step[0], ay + step[1]
    speed = math.hypot(vx, vy)
    if speed > 1e-9:
        ux, uy = vx / speed, vy / speed
        a_along = ax * ux + ay * uy
        ahead = speed + max(a_along, 0.0) * dt  # the speed this step reaches
        cap = math.sqrt(2.0 * SPEED_JERK_FRACTION * lim.jerk * max(lim.speed - ahead, 0.0))
        if nx * ux + ny * uy > cap:
            ddx, ddy = a_des[0] - ax, a_des[1] - ay
            d_u = ddx * ux + ddy * uy
            d_along = max(min(d_u, cap - a_along), -budget)
            perp = limit((ddx - d_u * ux, ddy - d_u * uy), math.sqrt(max(budget**2 - d_along**2, 0.0)))
            nx, ny = ax + d_along * ux + perp[0], ay + d_along * uy + perp[1]
    nx, ny = limit((nx, ny), lim.accel)
    wx, wy = limit((vx + nx * dt, vy + ny * dt), lim.speed)
    return (wx, wy), ((wx - vx) / dt, (wy - vy) / dt)


class JerkLimited:
    """A state ``(p, v, a)`` tracking a target within :class:`Limits` (module docstring), on one
    axis or two (arrays of that length)."""

    def __init__(self, position: np.ndarray, velocity: np.ndarray | None = None) -> None:
        self.p = np.array(position, dtype=float)
        self.v = np.zeros_like(self.p) if velocity is None else np.array(velocity, dtype=float)
        self.a = np.zeros_like(self.p)
        if self.p.shape not in ((1,), (2,)):
            raise ValueError(f"a jerk-limited state has one axis or two, got shape {self.p.shape}")

    def step(self, target: np.ndarray, target_velocity: np.ndarray, target_acceleration: np.ndarray | None,
             lim: Limits, dt: float) -> None:
        """Track ``target`` directly (no route round anything)."""
        error = np.asarray(target, dtype=float) - self.p
        v_des = approach_velocity(vec(error), norm(error), vec(self.v), vec(self.a), vec(target_velocity), lim,
                                  None if target_acceleration is None else vec(target_acceleration))
        self.follow(v_des, target_acceleration, lim, dt)

    def follow(self, desired_velocity: Vec, feed_forward: np.ndarray | None, lim: Limits, dt: float) -> None:
        """Steps 2 and 3 towards ``desired_velocity``, then move."""
        ff = (0.0, 0.0) if feed_forward is None else vec(feed_forward)
        v, a = accelerate(vec(self.v), vec(self.a), desired_velocity, ff, lim, dt)
        n = len(self.p)
        self.v, self.a = np.array(v[:n]), np.array(a[:n])
        self.p = self.p + self.v * dt


__all__ = ["BRAKE_FRACTION", "POSITION_GAIN", "SPEED_JERK_FRACTION", "VELOCITY_GAIN", "JerkLimited", "Limits",
           "Vec", "accelerate", "approach_velocity", "limit", "norm", "ramp_distance", "stopping_speed", "vec"]
