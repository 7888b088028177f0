"""The paper's planner (Sec. III-A and III-B of "Can We Enable the Drone to be a Filmmaker?").

Every command cycle ``T``:

1. **Viewpoint estimation.** Score the azimuths of the viewing circle around the observed
   subject with the projection-area descriptor (subject still) or the velocity-perpendicular
   descriptor (subject moving: horizontal centroid speed over ``window`` at least
   ``speed_threshold``).
2. **Action region (Eq. 1).** ``0 <= s_dec <= s_acc <= v_max T``; by default
   ``s_dec = s_acc = v_max T / 2``. From the drone's current azimuth ``theta_0`` the reachable
   arc is ``s_acc`` ahead (in the direction it is already orbiting) and ``s_dec`` behind, i.e.
   azimuths ``theta_0 - s_dec / R .. theta_0 + s_acc / R``.
3. **Local optimum.** ``D_t`` = the best azimuth inside the region, by an exact search of the
   region's azimuths (default) or by discrete gradient ascent from ``theta_0``.
4. **Smoothing (Eq. 2).** ``P_t = (1 - alpha) P_{t-1} + alpha D_t``, applied to the azimuth
   (the shortest way round), so that the waypoint stays on the circle: the drone moves around
   the subject, not across it.
5. The waypoint is ``c_hat + R (cos P, sin P)`` at height ``H`` (never nearer than the safe
   distance), with ``P`` moving from ``P_{t-1}`` to ``P_t`` at the arc speed Eq. 1 assumes
   (``s_acc / T``, so it arrives within the cycle) and ``c_hat`` the latest observed centroid:
   the drone flies around the subject and keeps its distance.
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass
from typing import Literal

import numpy as np

from dronecine.config import AirframeLimits, SafetyConfig, ViewingCircle, check_ranges
from dronecine.geometry import wrap180
from dronecine.planners.base import CentroidHistory, Observation, OrbitWaypoint
from dronecine.planners.crew_view import GIVES_WAY, crew_view, within_view, yielded_to
from dronecine.viewpoint import couple_visibility, read_map, subject_projection, velocity_perpendicular

SUBJECT_VELOCITY_WINDOW_S = 0.25  # s, for the direction the drone already orbits in
MIN_RAMP_S = 0.05  # s


Search = Literal["exhaustive", "gradient"]
SEARCHES: tuple[str, ...] = typing.get_args(Search)


@dataclass(frozen=True)
class PaperPlannerConfig:
    """Defaults (one setting for every clip; reasons in docs/method.md)."""

    period: float = 0.5  # s, command cycle T
    alpha: float = 0.6  # Eq. 2 smoothness factor
    s_dec: float | None = None  # m; None -> v_max T / 2 (the paper's simplification)
    s_acc: float | None = None  # m; None -> v_max T / 2
    search: Search = "exhaustive"  # "exhaustive" over the region's azimuths, or "gradient"
    window_s: float = 0.5  # s, displacement window of the still/moving rule
    speed_threshold: float = 0.3  # m/s, the planner's own still/moving threshold
    fold_180: bool = True  # score an azimuth by the better of itself and its opposite (paper: maps are 180-symmetric)
    # filming a couple while it moves, weigh q_v by the worst-seen performer's visible fraction (off:
    # spec v3 section 9, q_v alone; an experiment for the occlusion target, docs/method.md section 18)
    visibility_moving: bool = False
    # a crew (spec v4 section 10): no viewpoint with another drone within this angle of the
    # camera's axis, nor this drone within it of the other's (the default lens's 33 degrees half
    # field of view and a 10 degree margin; planners/crew_view.py); 0: the crew is not looked at
    crew_half_view_deg: float = 43.0
    # who gives way (planners/crew_view.py): to the "better" placed drones by their own maps, to
    # "every" other, or to the "earlier" drones of the crew
    crew_gives_way: str = "better"

    def __post_init__(self) -> None:
        check_ranges(self, "planner", {"crew_half_view_deg": (0.0, 90.0),
                                       "period": (0.02, 10.0), "alpha": (0.0, 1.0), "s_dec": (0.0, 100.0),
                                       "s_acc": (0.0, 100.0), "window_s": (1e-3, 10.0), "speed_threshold": (0.0, 10.0)})
        if self.crew_gives_way not in GIVES_WAY:
            raise ValueError(f"planner.crew_gives_way must be one of {', '.join(GIVES_WAY)}, "
                             f"got {self.crew_gives_way!r}")
        if self.search not in SEARCHES:
            raise ValueError(f"planner.search must be one of {', '.join(SEARCHES)}, got {self.search!r}")


def action_region(theta0_deg: float, orbit_sign: float, s_dec: float, s_acc: float,
                  radius: float) -> tuple[float, float]:
    """Azimuth interval ``(lo, hi)`` in degrees (``lo <= theta0 <= hi``, unwrapped) of Eq. 1.

    ``orbit_sign`` is the sign of the current angular velocity (+1 counter-clockwise); ``s_acc``
    lies ahead, ``s_dec`` behind. With ``orbit_sign == 0`` the larger arc is used both ways.
    """
    if not (0.0 <= s_dec <= s_acc):
        raise ValueError(f"Eq. 1 needs 0 <= s_dec <= s_acc, got s_dec={s_dec}, s_acc={s_acc}")
    ahead, behind = math.degrees(s_acc / radius), math.degrees(s_dec / radius)
    if orbit_sign > 0:
        return theta0_deg - behind, theta0_deg + ahead
    if orbit_sign < 0:
        return theta0_deg - ahead, theta0_deg + behind
    return theta0_deg - ahead, theta0_deg + ahead


def local_optimum(quality: np.ndarray, azimuths_deg: np.ndarray, lo: float, hi: float,
                  theta0_deg: float, search: str = "exhaustive") -> float:
    """The best azimuth (degrees, unwrapped near ``theta0``) of ``quality`` inside ``[lo, hi]``.

    ``exhaustive``: the maximum over the grid azimuths in the region (ties: nearest ``theta0``).
    ``gradient``: steepest ascent on the grid from the azimuth nearest ``theta0``, stopping at a
    local maximum or at the region's edge.
    """
    step = 360.0 / len(azimuths_deg)
    cand = np.arange(math.ceil(lo / step), math.floor(hi / step) + 1) * step
    if cand.size == 0:
        cand = np.array([round(theta0_deg / step) * step])
    idx = np.round((cand % 360.0) / step).astype(int) % len(azimuths_deg)
    q = quality[idx]
    if search == "exhaustive":
        best = np.flatnonzero(q >= q.max() - 1e-12)
        return float(cand[best[np.argmin(np.abs(cand[best] - theta0_deg))]])
    if search == "gradient":
        k = int(np.argmin(np.abs(cand - theta0_deg)))
        while True:
            left = q[k - 1] if k > 0 else -np.inf
            right = q[k + 1] if k + 1 < len(q) else -np.inf
            if max(left, right) <= q[k]:
                return float(cand[k])
            k = k - 1 if left > right else k + 1
    raise ValueError(f"unknown search {search!r}: use one of {', '.join(SEARCHES)}")


def fold_180(q: np.ndarray) -> np.ndarray:
    """``max(q(theta), q(theta + 180))`` on a full-circle grid.

    The paper notes that both descriptors are symmetric under 180 deg, and the viewpoint error
    is measured modulo 180 deg; under perspective the projection area is only roughly so, and
    folding it keeps the planner from flying half way round for the twin of a view it has.
    """
    half = len(q) // 2
    return np.maximum(q, np.roll(q, half))


def smooth_azimuth(previous_deg: float, target_deg: float, alpha: float) -> float:
    """Eq. 2 on the circle: ``P = P_prev + alpha * wrap(D - P_prev)`` (degrees)."""
    return previous_deg + alpha * float(wrap180(target_deg - previous_deg))


class PaperPlanner:
    name = "paper"

    def __init__(self, cfg: PaperPlannerConfig = PaperPlannerConfig(), airframe: AirframeLimits = AirframeLimits(),
                 circle: ViewingCircle = ViewingCircle(), safety: SafetyConfig = SafetyConfig()) -> None:
        if not 0.0 < cfg.alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {cfg.alpha}")
        self.cfg = cfg
        self.env = airframe
        self.safety = safety
        self.circle = circle
        self.period = cfg.period
        half = airframe.max_speed_xy * cfg.period / 2.0
        self.s_dec = half if cfg.s_dec is None else cfg.s_dec
        self.s_acc = half if cfg.s_acc is None else cfg.s_acc
        if not (0 <= self.s_dec <= self.s_acc <= airframe.max_speed_xy * cfg.period + 1e-9):
            raise ValueError("Eq. 1 needs 0 <= s_dec <= s_acc <= v_max T")
        self.history = CentroidHistory()
        self.previous_deg: float | None = None
        self.view_quality = 0.0  # this drone's viewpoint by its own map, at the last plan (0..1)

    def reset(self, obs: Observation) -> None:
        self.history = CentroidHistory()
        self.history.add(obs.t, obs.sensor_centroid)
        self.previous_deg = None  # P_{t-1}: none before the first plan

    def observe(self, obs: Observation) -> None:
        self.history.add(obs.t, obs.sensor_centroid)

    def _azimuth_deg(self, obs: Observation) -> float:
        """The drone's azimuth around the subject, by its own estimate."""
        d = obs.own.position[:2] - obs.centroid[:2]
        return math.degrees(math.atan2(d[1], d[0]))

    def quality(self, obs: Observation) -> tuple[np.ndarray, bool, np.ndarray]:
        """The planner's active quality map over the circle, whether moving, the displacement."""
        d = self.history.displacement(self.cfg.window_s)
        moving = float(np.hypot(*d)) / self.cfg.window_s >= self.cfg.speed_threshold
        q = velocity_perpendicular(d, self.circle) if moving else subject_projection(obs.performers, self.circle)
        if moving and self.cfg.visibility_moving and obs.performers.shape[0] > 1:
            q = q * couple_visibility(obs.performers, self.circle)
        if self.cfg.fold_180:
            q = fold_180(q)
        top = float(q.max())
        # how good this drone's viewpoint is by its map (told to the crew: the better-placed films free)
        self.view_quality = float(read_map(q[None], np.array([self._azimuth_deg(obs) % 360.0]),
                                           self.circle.azimuths_deg)[0]) / top if top > 0.0 else 0.0
        if obs.peers and self.cfg.crew_half_view_deg > 0.0:  # a crew: the viewpoints the others leave
            # at the radius flown (the routing circle may be larger than the viewing circle)
            radius = max(self.circle.radius, float(np.hypot(*(obs.own.position[:2] - obs.centroid[:2]))))
            others = yielded_to(obs, self.cfg.crew_gives_way, self.view_quality)
            allowed = crew_view(self.circle.azimuths_deg, obs.centroid[:2], radius, others,
                                self.cfg.crew_half_view_deg, self.safety.drone_keep_out)
            q = within_view(q, allowed, self.circle.azimuths_deg)
        return q, moving, d

    def plan(self, obs: Observation) -> OrbitWaypoint:
        self.history.add(obs.t, obs.sensor_centroid)
        q, moving, _ = self.quality(obs)
        theta0 = self._azimuth_deg(obs)
        subject_v = self.history.displacement(SUBJECT_VELOCITY_WINDOW_S) / SUBJECT_VELOCITY_WINDOW_S
        rel_v = obs.own.velocity[:2] - subject_v
        tangent = np.array([-math.sin(math.radians(theta0)), math.cos(math.radians(theta0))])
        orbit = float(rel_v @ tangent)
        orbit_sign = 0.0 if abs(orbit) < 0.1 else math.copysign(1.0, orbit)
        if self.previous_deg is None:
            self.previous_deg = theta0
        prev = theta0 + float(wrap180(self.previous_deg - theta0))
        lo, hi = action_region(theta0, orbit_sign, self.s_dec, self.s_acc, self.circle.radius)
        best = local_optimum(q, self.circle.azimuths_deg, lo, hi, theta0, self.cfg.search)
        chosen = smooth_azimuth(prev, best, self.cfg.alpha)
        self.previous_deg = chosen
        radius = max(self.circle.radius, self.safety.safe_distance)
        # fly the arc at the pace Eq. 1 assumes (s_acc per cycle), arriving within the cycle
        arc = abs(math.radians(chosen - prev)) * radius
        pace = self.s_acc / self.period
        duration = min(self.period, max(arc / pace, MIN_RAMP_S)) if pace > 0 else self.period
        return OrbitWaypoint(obs.t, prev, chosen, duration, radius, self.circle.height, info={
            "theta0_deg": theta0, "region_lo_deg": lo, "region_hi_deg": hi,
            "local_opt_deg": best, "waypoint_deg": chosen, "moving": moving, "view_quality": self.view_quality,
        })
