"""The planner seam: observe the subject and the drone's own estimated state, emit a waypoint.

A planner sees only what a real drone would see (:class:`~dronecine.records.Observation`): the
subject's joints as observed at the current time (no future frames) and the vehicle's
*estimated* state. It may keep state (history,
filters) between calls. The episode calls :meth:`Planner.plan` every :attr:`Planner.period`
seconds, and :meth:`Planner.observe` at the camera rate in between. Any object with these
members is a planner: ``run_episode(motion, cfg, planner=MyPlanner())`` flies it.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.interpolate import CubicSpline

from dronecine.plans import AzimuthPlan
from dronecine.records import Observation
from dronecine.skeleton import Motion, Take


class Waypoint(Protocol):
    """Where the drone should be, evaluated every simulation step against the latest observed
    subject: ``goal(t, c_xy, c_vel_xy) -> (position, velocity)`` in the estimated frame.

    ``info`` carries the planner's reasoning for the recording (azimuths, region, ...).
    """

    t0: float
    info: dict

    def goal(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class OrbitState:
    """Where a trajectory in the subject's frame is at one time: the centre it orbits (the
    subject, or where a rehearsal puts it) with its velocity and acceleration, the azimuth round it
    (rad, counter-clockwise from +x) with its rate and acceleration, the radius and the height.

    :meth:`world` is the point with its velocity and acceleration in the navigation frame, by
    differentiating ``c + r (cos θ, sin θ)`` at constant ``r``: the feed-forward the director
    tracks it with."""

    center: np.ndarray  # (2,)
    center_velocity: np.ndarray  # (2,)
    center_acceleration: np.ndarray  # (2,)
    azimuth: float  # rad
    rate: float  # rad/s
    accel: float  # rad/s^2
    radius: float  # m
    height: float  # m

    def world(self, radius: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration (3,) at ``radius`` (default the planned one)."""
        r = self.radius if radius is None else radius
        ca, sa = math.cos(self.azimuth), math.sin(self.azimuth)
        w, dw = self.rate, self.accel
        c, cv, cacc = self.center, self.center_velocity, self.center_acceleration
        p = np.array([c[0] + r * ca, c[1] + r * sa, self.height])
        v = np.array([cv[0] - r * w * sa, cv[1] + r * w * ca, 0.0])
        a = np.array([cacc[0] - r * (w * w * ca + dw * sa), cacc[1] - r * (w * w * sa - dw * ca), 0.0])
        return p, v, a


@runtime_checkable
class Trajectory(Protocol):
    """A waypoint that is a time-parameterized path in the subject's frame (issue 20): the
    director tracks :meth:`orbit` with position, velocity and acceleration feed-forward, and the
    safety guard constrains its radius (the standoff a joint demands), not the reference."""

    t0: float
    info: dict

    def goal(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def orbit(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> OrbitState: ...


ZERO2 = np.zeros(2)
ZERO2.setflags(write=False)


class OrbitGoal:
    """A trajectory's point goal (the :class:`Waypoint` view of it): :meth:`orbit`'s position and
    velocity at its planned radius."""

    def orbit(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> OrbitState:
        raise NotImplementedError

    def goal(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p, v, _ = self.orbit(t, c_xy, c_vel_xy).world()
        return p, v


@dataclass
class WorldWaypoint:
    """A world-frame point moving with ``velocity`` from ``t0`` on."""

    t0: float
    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    info: dict = field(default_factory=dict)

    def goal(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.position + self.velocity * (t - self.t0), self.velocity


@dataclass
class OffsetWaypoint:
    """A fixed world-frame offset from the subject (Follow-Me): ``c_hat + offset`` at ``height``."""

    t0: float
    offset: np.ndarray  # (2,)
    height: float
    info: dict = field(default_factory=dict)

    def goal(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (np.array([c_xy[0] + self.offset[0], c_xy[1] + self.offset[1], self.height]),
                np.array([c_vel_xy[0], c_vel_xy[1], 0.0]))

    def orbit(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> OrbitState:
        """The offset as a still point of the subject's frame (its bearing and distance)."""
        return OrbitState(np.asarray(c_xy, dtype=float)[:2], np.asarray(c_vel_xy, dtype=float)[:2], ZERO2,
                          math.atan2(self.offset[1], self.offset[0]), 0.0, 0.0, float(np.hypot(*self.offset)),
                          self.height)


@dataclass
class OrbitWaypoint(OrbitGoal):
    """A point on the circle of ``radius`` around the subject whose azimuth moves from
    ``start_deg`` to ``end_deg`` (unwrapped) over ``duration`` seconds from ``t0``, then holds:
    the drone flies around the subject, not across the circle."""

    t0: float
    start_deg: float
    end_deg: float
    duration: float
    radius: float
    height: float
    info: dict = field(default_factory=dict)

    def azimuth_deg(self, t: float) -> float:
        f = min(max((t - self.t0) / self.duration, 0.0), 1.0) if self.duration > 0 else 1.0
        return self.start_deg + f * (self.end_deg - self.start_deg)

    def orbit(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> OrbitState:
        """The ramp's azimuth and rate (no acceleration: a waypoint, not a planned trajectory)."""
        moving = self.duration > 0 and self.t0 <= t < self.t0 + self.duration
        omega = math.radians(self.end_deg - self.start_deg) / self.duration if moving else 0.0
        return OrbitState(np.asarray(c_xy, dtype=float)[:2], np.asarray(c_vel_xy, dtype=float)[:2], ZERO2,
                          math.radians(self.azimuth_deg(t)), omega, 0.0, self.radius, self.height)


def cubic_at(breaks: list[float], pieces: list[list[float]], x: float) -> tuple[float, float, float]:
    """A piecewise cubic's value and first two derivatives at ``x``: SciPy's ``PPoly`` evaluation
    (the piece whose start is the last at or before ``x``, the last piece from its end on; each
    power of ``x - start`` summed lowest first, its coefficient times the power times the
    derivative's factor), in plain floats, the three at once (``spline(x, nu)`` costs 15 us a
    call; ``tests/test_planners.py`` checks it value for value against SciPy's)."""
    i = min(max(bisect.bisect_right(breaks, x) - 1, 0), len(breaks) - 2)
    s = x - breaks[i]
    c3, c2, c1, c0 = pieces[i]  # the coefficients of s^3, s^2, s, 1
    ss = s * s
    value = 0.0 + c0 * 1.0 * 1.0
    value = value + c1 * s * 1.0
    value = value + c2 * ss * 1.0
    value = value + c3 * (ss * s) * 1.0
    rate = 0.0 + c1 * 1.0 * 1.0
    rate = rate + c2 * s * 2.0
    rate = rate + c3 * ss * 3.0
    accel = 0.0 + c2 * 1.0 * 2.0
    accel = accel + c3 * s * 6.0
    return value, rate, accel


@dataclass
class AzimuthTrajectory(OrbitGoal):
    """A planned azimuth path round the subject as observed: ``azimuth_deg`` (unwrapped) at
    ``t0 + tau`` for ``tau`` on ``taus``, as a cubic spline (continuous rate and acceleration,
    the first rate the plan's own), at ``radius`` and ``height``; held at its last azimuth, at rate
    zero, past the horizon (a planner re-plans long before)."""

    t0: float
    taus: np.ndarray
    azimuth_deg: np.ndarray
    radius: float
    height: float
    start_rate_deg: float = 0.0
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.spline = CubicSpline(self.taus, np.radians(self.azimuth_deg),
                                  bc_type=((1, math.radians(self.start_rate_deg)), (2, 0.0)))
        self.horizon = float(self.taus[-1])
        self._pieces = (self.spline.x.tolist(), self.spline.c.T.tolist())  # breakpoints; each piece's coefficients

    def azimuth_at(self, t: float) -> tuple[float, float, float]:
        """Azimuth (rad), rate and acceleration at ``t``."""
        tau = t - self.t0
        if tau >= self.horizon:
            return cubic_at(*self._pieces, self.horizon)[0], 0.0, 0.0
        return cubic_at(*self._pieces, max(tau, 0.0))

    def orbit(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> OrbitState:
        a, w, dw = self.azimuth_at(t)
        return OrbitState(np.asarray(c_xy, dtype=float)[:2], np.asarray(c_vel_xy, dtype=float)[:2], ZERO2,
                          a, w, dw, self.radius, self.height)


class Planner(Protocol):
    name: str
    period: float

    def reset(self, obs: Observation) -> None:
        """Start of the episode (the drone hovers on the circle, camera on the subject)."""

    def observe(self, obs: Observation) -> None:
        """A new subject observation (called at the camera rate, between plans)."""

    def plan(self, obs: Observation) -> Waypoint:
        """The next waypoint (called every ``period`` seconds)."""


@runtime_checkable
class Rehearsal(Protocol):
    """A planner that knows the choreography in advance: before :meth:`Planner.reset` the world
    gives it a plan made from a rehearsal (a plan file, or the plan itself), or else the
    performance itself (in simulation ``run_episode`` gives the clip: the offline limit)."""

    def rehearse(self, motion: Motion | Take | None, plan: str | AzimuthPlan | None) -> None: ...

    def prepare(self, start_azimuth_deg: float) -> None:
        """Plan for the choreography rehearsed from this start azimuth now, so that
        :meth:`Planner.reset` does not: a live world resets when filming begins, with the
        performance already playing (a couple's offline plan takes seconds)."""
        ...


class CentroidHistory:
    """Causal buffer of observed horizontal centroids, for displacements over a window.

    It keeps the last ``keep_s`` seconds (and the entry just before them, which a window reaching
    exactly that far back reads): the planners' windows reach back at most a second, and a live
    flight runs for as long as the dance goes on — a buffer of every centroid since take-off grew
    without bound (found by ``tools/soak.py``)."""

    KEEP_S = 10.0

    def __init__(self, keep_s: float = KEEP_S) -> None:
        self.keep_s = keep_s
        self.t: list[float] = []
        self.c: list[np.ndarray] = []

    def add(self, t: float, c_xy: np.ndarray) -> None:
        if self.t and t <= self.t[-1]:
            return
        self.t.append(t)
        self.c.append(np.asarray(c_xy, dtype=float)[:2].copy())
        cutoff = t - self.keep_s
        if len(self.t) > 2 and self.t[1] <= cutoff:
            k = bisect.bisect_right(self.t, cutoff) - 1  # the last entry at or before the cutoff stays
            del self.t[:k]
            del self.c[:k]

    def at(self, t: float) -> np.ndarray:
        """Latest stored centroid at or before ``t`` (the first one before the buffer starts)."""
        k = int(np.searchsorted(self.t, t + 1e-9, side="right")) - 1
        return self.c[max(k, 0)]

    def displacement(self, window: float) -> np.ndarray:
        now = self.t[-1]
        return self.c[-1] - self.at(max(now - window, self.t[0]))


__all__ = ["AzimuthTrajectory", "CentroidHistory", "Observation", "OffsetWaypoint", "OrbitGoal", "OrbitState",
           "OrbitWaypoint", "cubic_at", "Planner", "Rehearsal", "Trajectory", "Waypoint", "WorldWaypoint"]
