"""``predictive``: a receding-horizon planner on a prediction of the subject.

Every ``period`` (0.1 s) it plans the camera azimuth over the next ``horizon_s`` seconds by the
dynamic program of ``planners/offline.py`` (azimuth × time, within the same orbit envelope),
starting from where the drone is and how fast it orbits now, on the *expected* viewpoint error
of the metric (spec section 3) under the prediction of ``planners/prediction.py``:

    E[e_k(θ)] = P_k · e_moving(θ) + (1 - P_k) · e_still(θ),

``P_k`` the probability that the rule calls the subject moving ``k`` steps ahead and ``e_moving``
the error against the optimum perpendicular to the *predicted* window displacement (the part of
the metric's 0.5 s window already seen, plus the recent velocity extended; its direction trusted
less the further ahead, a direction drawn uniformly costing 45° at every azimuth), ``e_still``
against the projection area's optimum of the present pose (held over the horizon). The path is
the trajectory it hands the director (an :class:`~dronecine.planners.base.AzimuthTrajectory`,
``lead`` early for the vehicle's own lag), tracked with feed-forward under the same safety guard
and camera aim as every method, until the next plan replaces it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from dronecine.config import AirframeLimits, QualityConfig, SafetyConfig, ViewingCircle, check_ranges
from dronecine.geometry import delta180, wrap180
from dronecine.planners.base import AzimuthTrajectory, CentroidHistory, Observation
from dronecine.planners.offline import OfflinePlanConfig, cost_to_go, dp_azimuth, speed_grid
from dronecine.planners.paper import fold_180
from dronecine.planners.prediction import (
    MovingFraction,
    SwitchingPrior,
    predicted_window,
    window_moving_probability,
)
from dronecine.viewpoint import subject_projection

SUBJECT_VELOCITY_WINDOW_S = 0.25  # s
REANCHOR_DEG = 45.0  # the plan restarts from the vehicle when its reference is this far away
UNKNOWN_DIRECTION_ERROR_DEG = 45.0  # the mean of delta180 over a uniform direction


@dataclass(frozen=True)
class PredictiveConfig:
    period: float = 0.1  # s, re-planned at 10 Hz
    horizon_s: float = 1.5  # s
    lead_s: float = 0.1  # s, the vehicle's own lag behind a trajectory it tracks (the orbit probe's, `dronecine bench`)
    envelope: OfflinePlanConfig = OfflinePlanConfig()  # the orbit envelope, as the offline plan's
    step_deg: float = 2.0  # azimuth grid (the offline plan's 1 deg costs 4x the time)
    effort: float = 0.002  # weight of (deg per step)^2
    prior: SwitchingPrior = SwitchingPrior()
    still_map_s: float = 0.5  # s, the still map's averaging time (the metric's own window)
    # > 0: the prior's moving fraction p learnt online from the performance, the fitted p weighing
    # as this many seconds of it (tried: 2 / 5 / 10 s flew no better; docs/method.md section 16)
    adapt_prior_s: float = 0.0
    # plan with recourse: the path until the waypoint is flown is shared, and beyond it the plan
    # knows whether the subject then moves or stands (it will re-plan), each continuation optimal
    # for its own case
    recourse_s: float = 0.0  # > 0: when the cases part (at least past the waypoint); 0: off

    def __post_init__(self) -> None:
        check_ranges(self, "planner", {"period": (0.02, 2.0), "horizon_s": (0.1, 10.0), "lead_s": (0.0, 5.0),
                                       "step_deg": (0.1, 45.0), "effort": (0.0, 100.0), "still_map_s": (1e-3, 10.0),
                                       "adapt_prior_s": (0.0, 1e4), "recourse_s": (0.0, 10.0)})


def mix(p: np.ndarray, e_moving: np.ndarray, e_still: np.ndarray) -> np.ndarray:
    """``P · e_moving + (1 - P) · e_still`` with ``P (K + 1,)`` the moving probability per step."""
    p = np.asarray(p, dtype=float).reshape(-1, 1)
    return p * e_moving + (1.0 - p) * e_still


class PredictivePlanner:
    name = "predictive"

    def __init__(self, cfg: PredictiveConfig = PredictiveConfig(), airframe: AirframeLimits = AirframeLimits(),
                 circle: ViewingCircle = ViewingCircle(), safety: SafetyConfig = SafetyConfig(),
                 quality: QualityConfig = QualityConfig()) -> None:
        self.cfg = cfg
        self.period = cfg.period
        self.circle = circle
        self.safety = safety
        self.quality = quality
        step = cfg.step_deg
        self.n_az = int(round(360.0 / step))
        self.dt, self.big_j = speed_grid(airframe, circle.radius, cfg.envelope, step)
        self.n_steps = max(1, int(math.ceil(cfg.horizon_s / self.dt)))
        self.taus = np.arange(self.n_steps + 1) * self.dt
        self.grid = np.arange(self.n_az) * step
        self.effort = cfg.effort * (np.arange(-self.big_j, self.big_j + 1) * step) ** 2
        self.weights = np.full(self.n_steps + 1, 1.0 / (self.n_steps + 1))
        self.history = CentroidHistory()
        self.ref: tuple[float, float] | None = None  # the reference's azimuth (deg) and rate (deg/s) now
        self.q_still: np.ndarray | None = None
        self.q_t: float | None = None
        self.fraction = MovingFraction(cfg.prior.moving_fraction, cfg.adapt_prior_s)

    def reset(self, obs: Observation) -> None:
        self.history = CentroidHistory()
        self.history.add(obs.joints_t, obs.sensor_centroid)
        self.ref = None
        self.q_still = self.q_t = None
        self.fraction = MovingFraction(self.cfg.prior.moving_fraction, self.cfg.adapt_prior_s)

    def _prior(self) -> SwitchingPrior:
        if self.cfg.adapt_prior_s <= 0:
            return self.cfg.prior
        return replace(self.cfg.prior, moving_fraction=self.fraction.value)

    def observe(self, obs: Observation) -> None:
        self.history.add(obs.joints_t, obs.sensor_centroid)

    def _still_map(self, obs: Observation) -> np.ndarray:
        """The folded projection-area map, averaged over the last ``still_map_s`` (exponentially):
        the present pose's own optimum wobbles with every breath and sway of the arms."""
        q = fold_180(subject_projection(obs.performers, self.circle))
        if self.q_still is None or self.q_t is None:
            self.q_still = q
        else:
            w = 1.0 - math.exp(-max(obs.t - self.q_t, 0.0) / self.cfg.still_map_s)
            self.q_still = self.q_still + w * (q - self.q_still)
        self.q_t = obs.t
        return self.q_still

    def expected_error(self, obs: Observation) -> tuple[np.ndarray, float]:
        """``(K + 1, A)`` expected viewpoint error over the horizon, and the moving probability now."""
        p, e_moving, e_still = self.expected_parts(obs)
        return mix(p, e_moving, e_still), float(p[0])

    def expected_parts(self, obs: Observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The parts of the expected error: ``P_k`` (K + 1,), ``e_moving`` and ``e_still``
        (each broadcasting to ``(K + 1, A)``). Advances the still map's average."""
        q = self._still_map(obs)
        best = self.circle.azimuths_deg[q >= q.max() - 1e-9]
        e_still = delta180(self.grid[:, None], best[None, :]).min(axis=1)
        times = np.asarray(self.history.t)
        # the history ends when the last pose was captured, joints_age before now
        ahead = self.taus + obs.joints_age
        d = predicted_window(times, np.asarray(self.history.c), ahead, self.quality)
        p = window_moving_probability(d, ahead, self._prior(), self.quality)
        # the moving optimum is perpendicular to the predicted window displacement; the further
        # ahead, the less its direction is known (a direction drawn uniformly costs 45 deg at
        # every azimuth)
        phi = math.degrees(math.atan2(d[0, 1], d[0, 0])) + 90.0  # the window now: the velocity's direction is noise
        known = float(p[0])
        e_moving = known * delta180(self.grid, phi)[None, :] + (1.0 - known) * UNKNOWN_DIRECTION_ERROR_DEG
        return p, e_moving, e_still[None, :]

    def _plan_with_recourse(self, obs: Observation, i0: int, j0: int) -> tuple[np.ndarray, np.ndarray, float]:
        """The shared path up to step ``kb`` (past the waypoint, at least ``recourse_s``), then the
        expected cost-to-go over the two cases the plan will know by then: moving at ``kb``
        (probability ``P_kb``) or still, each with the chain's conditional probabilities on. The
        path returned goes on past ``kb`` with the likelier case's best continuation."""
        p, e_moving, e_still = self.expected_parts(obs)
        waypoint = int(math.ceil((self.cfg.lead_s + self.period) / self.dt - 1e-9))
        kb = min(self.n_steps, max(1, waypoint, int(round(self.cfg.recourse_s / self.dt))))
        w = self.weights
        prior = self._prior()
        decay = np.exp(-(self.taus[kb:] - self.taus[kb]) / prior.correlation_time_s)
        pf = prior.moving_fraction
        cases = [(mix(pf + (1.0 - pf) * decay, e_moving, e_still), float(p[kb])),  # moving at kb
                 (mix(pf * (1.0 - decay), e_moving, e_still), 1.0 - float(p[kb]))]  # still at kb
        terminal = sum(weight * cost_to_go(case * w[kb:, None], self.big_j, self.effort, w[kb:])
                       for case, weight in cases)
        cost = mix(p[:kb + 1], e_moving, e_still) * w[:kb + 1, None]
        path, moves = dp_azimuth(cost, i0, self.big_j, self.effort, None, w[:kb + 1], j0, np.asarray(terminal))
        if kb < self.n_steps:
            likelier = max(cases, key=lambda c: c[1])[0]
            rest, rest_moves = dp_azimuth(likelier * w[kb:, None], int(path[kb]), self.big_j, self.effort, None,
                                          w[kb:], int(moves[kb]))
            path, moves = np.concatenate([path, rest[1:]]), np.concatenate([moves, rest_moves[1:]])
        return path, moves, float(p[0])

    def plan(self, obs: Observation) -> AzimuthTrajectory:
        self.history.add(obs.joints_t, obs.sensor_centroid)
        if self.cfg.adapt_prior_s > 0:  # the metric's rule on the window that ends at the last pose
            w = self.quality.window_s
            speed = float(np.hypot(*self.history.displacement(w))) / w
            self.fraction.update(self.history.t[-1], speed >= self.quality.speed_threshold)
        rel = obs.own.position[:2] - obs.centroid[:2]
        measured = math.degrees(math.atan2(rel[1], rel[0]))
        step = self.cfg.step_deg
        # plan on from the reference's own state (where the last plan put it now), not the
        # vehicle's: a plan that starts from the lagging vehicle chases its own lag and
        # oscillates. Re-anchored on the vehicle when the two part by more than REANCHOR_DEG.
        if self.ref is not None and abs(float(wrap180(self.ref[0] - measured))) <= REANCHOR_DEG:
            theta0, rate = measured + float(wrap180(self.ref[0] - measured)), self.ref[1]
        else:
            subject_v = self.history.displacement(SUBJECT_VELOCITY_WINDOW_S) / SUBJECT_VELOCITY_WINDOW_S
            r = max(float(np.hypot(*rel)), 1e-6)
            tangent = np.array([-rel[1], rel[0]]) / r
            theta0 = measured
            rate = math.degrees(float((obs.own.velocity[:2] - subject_v) @ tangent) / r)
        j0 = int(round(rate * self.dt / step))
        i0 = int(round((theta0 % 360.0) / step)) % self.n_az
        if self.cfg.recourse_s > 0:
            path, moves, p_now = self._plan_with_recourse(obs, i0, j0)
        else:
            cost, p_now = self.expected_error(obs)
            path, moves = dp_azimuth(cost * self.weights[:, None], i0, self.big_j, self.effort, None, self.weights,
                                     j0)
        az = theta0 + np.concatenate([[0.0], np.cumsum(moves[1:] * step)])
        self.ref = (float(np.interp(self.period, self.taus, az)), float(moves[1] * step / self.dt))
        radius = max(self.circle.radius, self.safety.safe_distance)
        # the plan itself is the trajectory the director tracks (with feed-forward), ``lead_s``
        # early for the vehicle's own lag behind its reference
        return AzimuthTrajectory(obs.t - self.cfg.lead_s, self.taus, az, radius, self.circle.height, rate, info={
            "theta0_deg": theta0, "waypoint_deg": float(np.interp(self.cfg.lead_s + self.period, self.taus, az)),
            "p_moving": p_now, "horizon_end_deg": float(az[-1])})


__all__ = ["PredictiveConfig", "PredictivePlanner", "mix"]
