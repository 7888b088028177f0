"""The safety guard: keep the drone out of the subject's safe disc, by the best estimate of where
the subject is *relative to the drone*, and acting on the vehicle, not only on setpoints.

Every control step the guard is told the subject (its 13 joints in the drone's navigation frame,
fused from the camera, and its velocity) and the vehicle's estimated position. It keeps a disc
around the subject's centroid of radius

    rho = safe_distance + reach + tracking_margin + margin

* ``reach``: the farthest joint from the centroid (horizontally), so that a reference outside
  the disc is at least ``safe_distance`` from the *nearest joint*;
* ``tracking_margin``: how much nearer the subject the vehicle is than its reference (the
  vehicle's tracking error towards the subject), so the disc guards the vehicle, not the setpoint;
* ``margin``: a fixed allowance for the estimate's residual error;
* ``approach * reaction_s``: a subject coming at the drone grows the disc ahead of it, so the
  retreat starts before a dancer's lunge (faster in acceleration than the airframe) closes the gap.

Two rules act on the reference (:class:`~dronecine.guidance.ReferenceShaper`):

1. **Route around** (:meth:`SafetyGuard.route`): a goal whose straight path enters the routing
   circle (the disc × ``SafetyConfig.route_clearance``) is replaced, on the side of the shorter way round, by
   the tangent point on that circle, or, for a reference already near it, by the point
   ``ARC_LOOKAHEAD`` further along its arc: an orbit to the far side goes around the subject,
   never through it, and an orbit *on* the circle follows the circle rather than flying off it
   along straight tangents. The planners' goals are kept out onto the routing circle
   (:meth:`SafetyGuard.keep_out`), where the route leaves them.
2. **Stopping distance** (:meth:`SafetyGuard.constrain`): the reference's velocity *relative to
   the subject* towards the subject is at most the speed from which a jerk-limited stop ends on
   the disc, ``stopping_speed(d - rho)``; inside the disc the reference moves out. This is a
   barrier condition: the reference approaches the disc and slows to a stop on it, within the
   airframe's acceleration and jerk limits, and backs away from a subject walking into it.
   Near the routing circle the speed *round* the subject is bounded too, by the speed at which
   the airframe can still turn on it (``v² / d`` within the braking acceleration): a reference
   asked to circle faster would saturate the acceleration and break the jerk limit (found by
   ``dronecine stress``).
3. **Last resort** (:func:`project_out`): a subject can out-accelerate the airframe (a dancer's
   lunge); should the reference still come nearer than ``safe_distance`` to a joint, its
   *position* is moved out to it, and the velocity and acceleration fed forward lose their
   components inward along the same direction (:func:`without_inward`), so the reference state
   stays one. The director records how far; ``dronecine stress`` reports the largest such move.

:func:`nearest_joint_distance` measures what the stress test and the recording check.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from dronecine.config import AirframeLimits, SafetyConfig
from dronecine.geometry import wrap_pi
from dronecine.guidance import circle_point, keep_out
from dronecine.jerk_limited import BRAKE_FRACTION, Vec, stopping_speed

ARC_BAND = 1.1  # nearer the centre than this factor of the routing circle, the route follows its arc
ARC_LOOKAHEAD = math.radians(20.0)  # how far ahead along the arc the route heads (a chord of 20 deg
# stays within 1.5 % of the circle's radius, outside the disc)
ON_CIRCLE = 1e-6  # relative: a point this near the routing circle is on it (rounding must not flip the route)
EXIT_GAIN = 2.0  # 1/s: inside the disc, the reference moves out at this rate times the depth
MAX_TRACKING_MARGIN = 1.0  # m
REACH_MEMORY_S = 1.0  # s: the disc keeps the body's largest reach this long (an arm swung out comes back)
STANDOFF_RELEASE = 0.25  # m/s: a trajectory's standoff comes back in no faster than this (it goes out at once)


def nearest_joint_distance(point_xy: np.ndarray, joints: np.ndarray) -> float:
    """Horizontal distance from a point to the nearest of the joints ``(13, 3)``."""
    return float(np.hypot(joints[:, 0] - float(point_xy[0]), joints[:, 1] - float(point_xy[1])).min())


def clear_azimuth(center: np.ndarray, azimuth: float, circle, others: np.ndarray | None, clearance: float,
                  drones: np.ndarray | None = None, separation: float = 0.0) -> float:
    """The azimuth (rad) on ``circle`` round ``center`` nearest ``azimuth`` (whole degrees, either
    way, the smaller turn first) whose point is at least ``clearance`` horizontally from every joint
    of ``others`` ``(..., 3)`` and ``separation`` from every position of ``drones`` ``(D, 3)`` (a
    crew's drones already placed); ``azimuth`` itself with neither; where none is clear, the one
    farthest from them (by how far short it falls). The start pose of a take of several performers
    (the spec's is in front of the lead: where the partner stands), and of a crew's drones."""
    theirs = None if others is None or not np.size(others) else np.asarray(others, dtype=float).reshape(-1, 3)
    placed = None if drones is None or not np.size(drones) else np.asarray(drones, dtype=float).reshape(-1, 3)
    if theirs is None and placed is None:
        return azimuth
    best, best_d = azimuth, -math.inf
    for turn in sorted(range(-180, 181), key=lambda d: (abs(d), d)):
        a = azimuth + math.radians(turn)
        p = circle_point(center, a, circle)[:2]
        short = 0.0 if theirs is None else clearance - nearest_joint_distance(p, theirs)
        if placed is not None:
            short = max(short, separation - float(np.min(np.hypot(*(placed[:, :2] - p).T))))
        if short <= 0.0:
            return a
        if -short > best_d + 1e-12:
            best, best_d = a, -short
    return best  # nowhere on the circle is clear: the farthest from everyone


def project_out(point_xy: np.ndarray, joints: np.ndarray, distance: float, iterations: int = 8) -> np.ndarray:
    """The nearest point to ``point_xy`` at least ``distance`` (horizontally) from every joint,
    moving away from the nearest joint each time (the last resort of the guard)."""
    p = np.array(point_xy, dtype=float)
    for _ in range(iterations):
        d = np.hypot(joints[:, 0] - p[0], joints[:, 1] - p[1])
        k = int(np.argmin(d))
        if d[k] >= distance:
            break
        away = p - joints[k, :2]
        if float(np.hypot(*away)) < 1e-9:  # on the joint: away from the body's centre instead
            away = p - joints[:, :2].mean(axis=0)
        away = away / max(float(np.hypot(*away)), 1e-9)
        p = joints[k, :2] + away * (distance + 1e-6)
    return p


def without_inward(vector_xy: np.ndarray, outward: np.ndarray) -> np.ndarray:
    """``vector_xy`` less its component against the unit direction ``outward`` (none if it has
    none): what a move out along ``outward`` leaves of a velocity or an acceleration."""
    v = np.asarray(vector_xy, dtype=float)
    along = float(v @ outward)
    return v - along * outward if along < 0.0 else v.copy()


def tracking_margin(vehicle_xy: np.ndarray, reference_xy: np.ndarray, center: np.ndarray) -> float:
    """How much nearer ``center`` the vehicle is than its reference (m, 0 to ``MAX_TRACKING_MARGIN``)."""
    cx, cy = float(center[0]), float(center[1])
    lag = float(np.hypot(float(reference_xy[0]) - cx, float(reference_xy[1]) - cy)
                - np.hypot(float(vehicle_xy[0]) - cx, float(vehicle_xy[1]) - cy))
    return min(max(lag, 0.0), MAX_TRACKING_MARGIN)


def barrier_speed(gap: float, airframe: AirframeLimits) -> float:
    """The least radial speed (m/s, outward positive) allowed at ``gap`` m outside a disc: minus
    the speed from which a jerk-limited stop ends on it; inside it, out at ``EXIT_GAIN`` x depth."""
    if gap >= 0:
        return -stopping_speed(gap, BRAKE_FRACTION * airframe.max_accel_xy, airframe.max_jerk_xy)
    return min(EXIT_GAIN * -gap, airframe.max_speed_xy)


class SafetyGuard:
    """Keep-out disc around the subject, by the relative estimate; see the module docstring."""

    def __init__(self, airframe: AirframeLimits, safety: SafetyConfig) -> None:
        self.airframe = airframe
        self.cfg = safety
        # (t, reach), reaches decreasing: the front is the largest of the last REACH_MEMORY_S
        self.reach_memory: deque[tuple[float, float]] = deque()
        self.center = np.zeros(2)
        self.velocity = np.zeros(2)
        self.radius = safety.safe_distance
        self.active = False  # the stopping-distance bound changed the reference this step
        self.t = 0.0
        self.held: tuple[float, float] | None = None  # (t, radius): the trajectory's standoff, released slowly

    def update(self, joints: np.ndarray, subject_velocity: np.ndarray, vehicle_xy: np.ndarray,
               reference_xy: np.ndarray, t: float = 0.0, skeleton_velocity: np.ndarray | None = None) -> None:
        """The subject (navigation frame) and where the vehicle and its reference are now.

        ``subject_velocity`` is the subject's in the navigation frame: the skeleton's own motion
        plus the fused offset's rate. With ``skeleton_velocity`` (the motion alone) the disc grows
        with ``skeleton + approach_offset_weight * (subject - skeleton)``; without it, with the
        navigation frame's."""
        c = np.add.reduce(joints[:, :2], axis=0) / len(joints)  # the mean, without its dispatch
        cx, cy = c.tolist()
        now = float(np.hypot(joints[:, 0] - cx, joints[:, 1] - cy).max())
        memory = self.reach_memory  # a monotonic queue: the running maximum over the window
        while memory and memory[-1][1] <= now:
            memory.pop()
        memory.append((t, now))
        while memory[0][0] <= t - REACH_MEMORY_S:
            memory.popleft()
        reach = memory[0][1]
        tracking = tracking_margin(vehicle_xy, reference_xy, c)
        self.center = c
        self.velocity = np.asarray(subject_velocity, dtype=float)[:2]
        tx, ty = float(vehicle_xy[0]) - cx, float(vehicle_xy[1]) - cy  # towards the vehicle
        n = float(np.hypot(tx, ty))
        w = self.cfg.approach_offset_weight
        sx, sy = self.velocity.tolist()
        if skeleton_velocity is None or w == 1.0:  # exactly the navigation frame's (the tables' arithmetic)
            ax, ay = sx, sy
        else:
            ox, oy = float(skeleton_velocity[0]), float(skeleton_velocity[1])
            ax, ay = ox + w * (sx - ox), oy + w * (sy - oy)
        approach = max((ax * tx + ay * ty) / n, 0.0) if n > 1e-9 else 0.0
        self.radius = self.cfg.safe_distance + reach + tracking + self.cfg.margin + approach * self.cfg.reaction_s
        self.active = False
        self.t = t

    @property
    def routing_radius(self) -> float:
        """The routing circle's radius: the disc's times ``route_clearance``."""
        return self.radius * self.cfg.route_clearance

    def standoff(self, radius: float, hold: bool = True) -> float:
        """The radius a trajectory flies (issue 20): its own ``radius``, or the routing circle's
        where that is larger: the routing circle as a constraint on the trajectory itself rather
        than on a reference that trails it. It goes out at once and comes back in at
        ``STANDOFF_RELEASE``, so the disc's noise on a still subject does not make it breathe.
        ``hold=False`` asks without moving that memory (for the record of a plan's target)."""
        need = max(radius, self.routing_radius)
        if self.held is not None:
            t0, r0 = self.held
            need = max(need, r0 - STANDOFF_RELEASE * max(self.t - t0, 0.0))
        if hold:
            self.held = (self.t, need)
        return need

    def keep_out(self, point: np.ndarray) -> np.ndarray:
        """``point`` pushed radially out onto the routing circle (for the planners' targets)."""
        return keep_out(point, self.center, self.routing_radius)

    def route(self, position_xy: Vec | np.ndarray, goal_xy: Vec | np.ndarray) -> tuple[Vec, float]:
        """Head for ``goal`` directly if the straight path stays out of the routing circle, else for
        the tangent point on the side of the shorter way round; and the path length. (Plain floats
        inside, as every per-step rule of the guard: two-element arrays would cost ten times.)"""
        (cx, cy), r = self.center.tolist(), self.routing_radius
        px, py, gx, gy = float(position_xy[0]), float(position_xy[1]), float(goal_xy[0]), float(goal_xy[1])
        rpx, rpy, rgx, rgy = px - cx, py - cy, gx - cx, gy - cy
        direct = float(np.hypot(gx - px, gy - py))
        if not _segment_enters(rpx, rpy, rgx, rgy, r):
            return (gx, gy), direct
        d = float(np.hypot(rpx, rpy))
        az_p = math.atan2(rpy, rpx)
        az_g = math.atan2(rgy, rgx)
        turn = wrap_pi(az_g - az_p)  # the shorter way round
        side = 1.0 if turn >= 0 else -1.0
        beyond = max(float(np.hypot(rgx, rgy)) - r, 0.0)  # the goal's way out from the circle
        if d <= r * ARC_BAND:  # on, near or inside the routing circle: follow its arc
            ahead = az_p + side * min(abs(turn), ARC_LOOKAHEAD)
            head_for = (cx + r * math.cos(ahead), cy + r * math.sin(ahead))
            rest = r * abs(turn) + abs(d - r) + beyond
            return head_for, rest
        alpha = math.acos(r / d)  # tangent point azimuth offset from the drone's azimuth
        az_t = az_p + side * alpha
        tx, ty = cx + r * math.cos(az_t), cy + r * math.sin(az_t)
        arc = r * abs(wrap_pi(az_g - az_t))
        rest = float(np.hypot(tx - px, ty - py)) + arc + beyond
        return (tx, ty), rest

    def constrain(self, position_xy: Vec | np.ndarray, velocity_xy: Vec | np.ndarray) -> Vec:
        """Bound the inward speed relative to the subject by the stopping distance to the disc,
        and, near the routing circle, the speed round it by what the airframe can turn."""
        (cx, cy), (sx, sy) = self.center.tolist(), self.velocity.tolist()
        rx, ry = float(position_xy[0]) - cx, float(position_xy[1]) - cy
        d = float(np.hypot(rx, ry))
        ox, oy = (rx / d, ry / d) if d > 1e-9 else (1.0, 0.0)
        env = self.airframe
        v_min = barrier_speed(d - self.radius, env)
        vx, vy = float(velocity_xy[0]), float(velocity_xy[1])
        if d <= self.routing_radius * ARC_BAND:  # round the routing circle: no faster than
            # the airframe can turn on it (centripetal v^2 / d within the braking acceleration)
            tx, ty = -oy, ox
            v_t = (vx - sx) * tx + (vy - sy) * ty
            v_turn = math.sqrt(BRAKE_FRACTION * env.max_accel_xy * d)
            if abs(v_t) > v_turn:
                k = v_t - math.copysign(v_turn, v_t)
                vx, vy = vx - k * tx, vy - k * ty
                self.active = True
        radial = (vx - sx) * ox + (vy - sy) * oy
        if radial >= v_min:
            return vx, vy
        self.active = True
        k = v_min - radial
        vx, vy = vx + k * ox, vy + k * oy
        speed = float(np.hypot(vx, vy))
        if speed > env.max_speed_xy:  # keep the radial part, give up tangential speed
            r_part = vx * ox + vy * oy
            tvx, tvy = vx - r_part * ox, vy - r_part * oy
            r_part = max(min(r_part, env.max_speed_xy), -env.max_speed_xy)
            t_room = math.sqrt(max(env.max_speed_xy**2 - r_part**2, 0.0))
            t_norm = float(np.hypot(tvx, tvy))
            if t_norm > 1e-12:
                keep = min(t_norm, t_room)
                vx, vy = r_part * ox + tvx / t_norm * keep, r_part * oy + tvy / t_norm * keep
            else:
                vx, vy = r_part * ox + 0.0, r_part * oy + 0.0
        return vx, vy


def _segment_enters(ax: float, ay: float, bx: float, by: float, r: float) -> bool:
    """Does the segment a -> b (relative to the centre) pass within ``r`` of the centre, other
    than by starting inside and heading out?"""
    r_in = r * (1.0 - ON_CIRCLE)  # a goal *on* the circle (where keep_out puts it) is not inside it
    abx, aby = bx - ax, by - ay
    L2 = abx * abx + aby * aby
    if L2 < 1e-12:
        return float(np.hypot(ax, ay)) < r_in
    a_ab = ax * abx + ay * aby
    s = min(max(-a_ab / L2, 0.0), 1.0)
    if float(np.hypot(ax + s * abx, ay + s * aby)) >= r_in:
        return False
    # starting inside and heading straight out is not "entering"
    return not (float(np.hypot(ax, ay)) < r and a_ab >= 0 and float(np.hypot(bx, by)) >= r)
