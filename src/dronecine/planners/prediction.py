"""Predicting the subject from its causal history: where the centroid goes, and whether the
metric's still/moving rule (spec section 3) will call it moving ``tau`` seconds from now.

**Still/moving as a two-state Markov chain.** The rule's indicator ``m(t)`` (horizontal centroid
speed over the 0.5 s window at least 0.3 m/s) switches often in dance (about 1.5 times a second
in salsa). Modelled as a stationary two-state chain with moving fraction ``p`` and correlation
time ``T``, the probability of *moving* at ``t + tau`` given the state now is

    P(tau) = p + (P(0) - p) exp(-tau / T),

because the chain's autocorrelation decays as ``exp(-tau / T)``. ``P(0)`` is not a hard 0 or 1:
the speed's distance to the threshold says how firm the present state is (a logistic of
``(speed - threshold) / softness``). ``p`` and ``T`` are learnt from recordings by
:func:`fit_switching` (the defaults: the clips :data:`PRIOR_FIT_CLIPS` of ``../shared/data/cmu``,
see docs/method.md); judged on other recordings.

**The moving direction** persists: the metric's moving optimum is perpendicular to the current
window displacement, predicted constant over the horizon.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dronecine.config import QualityConfig
from dronecine.skeleton import Motion, centroid
from dronecine.viewpoint import displacement

# the recordings the defaults below were fitted on (../shared/data/cmu, one performer each): the
# solo clips of subjects 5 and 60, as that folder held them when the prior was fitted
PRIOR_FIT_CLIPS: tuple[str, ...] = (*(f"05_{k:02d}" for k in range(1, 11)), *(f"60_{k:02d}" for k in range(1, 6)))


@dataclass(frozen=True)
class SwitchingPrior:
    moving_fraction: float = 0.601  # p: fit_switching on PRIOR_FIT_CLIPS
    correlation_time_s: float = 0.676  # T: fit_switching on PRIOR_FIT_CLIPS
    softness_m_s: float = 0.08  # how sharply the present speed decides the present state


@dataclass
class MovingFraction:
    """The performance's own moving fraction, seen causally and weighed against a prior's ``p``
    as ``weight_s`` seconds of it: ``(p · weight_s + seconds moving) / (weight_s + seconds seen)``
    (a Beta prior on the fraction; ``weight_s`` 0 trusts the performance alone)."""

    prior: float
    weight_s: float
    seen_s: float = 0.0
    moving_s: float = 0.0
    last_t: float | None = None

    def update(self, t: float, moving: bool) -> float:
        """The rule's verdict at ``t`` (seconds), held since the last update."""
        dt = 0.0 if self.last_t is None else max(t - self.last_t, 0.0)
        self.last_t = t if self.last_t is None else max(t, self.last_t)
        self.seen_s += dt
        self.moving_s += dt if moving else 0.0
        return self.value

    @property
    def value(self) -> float:
        total = self.weight_s + self.seen_s
        return self.prior if total <= 0 else (self.prior * self.weight_s + self.moving_s) / total


def moving_probability(speed: float | np.ndarray, tau: np.ndarray, prior: SwitchingPrior = SwitchingPrior(),
                       threshold: float = QualityConfig().speed_threshold) -> np.ndarray:
    """``P(moving at t + tau)`` for the window speed ``speed`` (m/s), now or as predicted for
    each ``tau`` (seconds; the arrays broadcast)."""
    x = np.clip((np.asarray(speed, dtype=float) - threshold) / prior.softness_m_s, -50.0, 50.0)
    p_now = 1.0 / (1.0 + np.exp(-x))
    p = prior.moving_fraction
    return p + (p_now - p) * np.exp(-np.asarray(tau, dtype=float) / prior.correlation_time_s)


def moving_series(motion: Motion, rate_hz: float = 30.0, cfg: QualityConfig = QualityConfig()) -> np.ndarray:
    """The metric's still/moving indicator of ``motion`` sampled at ``rate_hz``."""
    times = np.arange(0.0, motion.duration, 1.0 / rate_hz)
    d = displacement(times, motion.t, motion.joints, cfg.window_s)
    return np.hypot(d[:, 0], d[:, 1]) / cfg.window_s >= cfg.speed_threshold


def fit_switching(motions: Sequence[Motion], rate_hz: float = 30.0, max_lag_s: float = 1.0,
                  cfg: QualityConfig = QualityConfig()) -> SwitchingPrior:
    """``p`` (moving fraction) and ``T`` (correlation time) of the still/moving indicator over
    ``motions``: ``T`` by least squares of ``log`` of the pooled normalized autocovariance over
    lags up to ``max_lag_s`` (where it is positive)."""
    return fit_switching_series([moving_series(m, rate_hz, cfg) for m in motions], rate_hz, max_lag_s)


def fit_switching_series(indicators: Sequence[np.ndarray], rate_hz: float, max_lag_s: float = 1.0) -> SwitchingPrior:
    """:func:`fit_switching` on still/moving indicator series sampled at ``rate_hz``."""
    series = [np.asarray(s, dtype=float) for s in indicators]
    allv = np.concatenate(series)
    p = float(allv.mean())
    var = p * (1 - p)
    lags = np.arange(1, int(max_lag_s * rate_hz) + 1)
    acf = []
    for lag in lags:
        num, n = 0.0, 0
        for s in series:
            if s.size > lag:
                num += float(np.sum((s[:-lag] - p) * (s[lag:] - p)))
                n += int(s.size - lag)
        acf.append(num / max(n, 1) / var)
    acf_a = np.array(acf)
    ok = acf_a > 0.05
    tau = lags[ok] / rate_hz
    slope = float(np.sum(tau * np.log(acf_a[ok])) / np.sum(tau * tau))  # log acf = -tau / T through 0
    return SwitchingPrior(p, -1.0 / slope if slope < 0 else math.inf)


def brier_scores(motions: Sequence[Motion], taus: Sequence[float], prior: SwitchingPrior,
                 rate_hz: float = 30.0, cfg: QualityConfig = QualityConfig()) -> dict[str, list[float]]:
    """How far ahead the prediction is right: the Brier score (mean squared error of the
    probability) of ``P(moving at t + tau)`` over ``motions``, against persistence (the present
    state held) and the base rate (``p`` always)."""
    out: dict[str, list[float]] = {"prior": [], "persistence": [], "base rate": []}
    for tau in taus:
        lag = int(round(tau * rate_hz))
        errs: dict[str, list[np.ndarray]] = {k: [] for k in out}
        for m in motions:
            times = np.arange(0.0, m.duration, 1.0 / rate_hz)
            d = displacement(times, m.t, m.joints, cfg.window_s)
            speed = np.hypot(d[:, 0], d[:, 1]) / cfg.window_s
            moving = speed >= cfg.speed_threshold
            if moving.size <= lag:
                continue
            now, later = speed[:-lag] if lag else speed, moving[lag:].astype(float)
            pred = moving_probability(now, np.full(now.size, tau), prior, cfg.speed_threshold)
            errs["prior"].append((pred - later) ** 2)
            errs["persistence"].append(((now >= cfg.speed_threshold).astype(float) - later) ** 2)
            errs["base rate"].append((prior.moving_fraction - later) ** 2)
        for k in out:
            out[k].append(float(np.mean(np.concatenate(errs[k]))))
    return out





VELOCITY_WINDOW_S = 0.2  # s, the "instantaneous" centroid velocity the window prediction extends


def predicted_window(times: np.ndarray, centroids: np.ndarray, taus: np.ndarray,
                     cfg: QualityConfig = QualityConfig()) -> np.ndarray:
    """The metric's window displacement ``c(t + tau) - c(t + tau - w)`` predicted at the last of
    ``times`` (``centroids (N, 2)`` the causal history): the part of the window already seen is
    read from the history, the rest extends the recent velocity (over ``VELOCITY_WINDOW_S``).
    Returns ``(K, 2)``."""
    t_now = float(times[-1])
    c_now = centroids[-1]

    def at(t: float) -> np.ndarray:
        k = int(np.searchsorted(times, t + 1e-9, side="right")) - 1
        return centroids[max(k, 0)]

    v = (c_now - at(t_now - VELOCITY_WINDOW_S)) / VELOCITY_WINDOW_S
    out = np.empty((len(taus), 2))
    for k, tau in enumerate(taus):
        start = t_now + tau - cfg.window_s
        c_start = at(start) if start <= t_now else c_now + v * (start - t_now)
        out[k] = c_now + v * tau - c_start
    return out


def window_moving_probability(d: np.ndarray, taus: np.ndarray, prior: SwitchingPrior = SwitchingPrior(),
                              cfg: QualityConfig = QualityConfig()) -> np.ndarray:
    """``P(moving at t + tau)`` from the predicted window displacements ``d (K, 2)``: the rule
    applied to the prediction (softly), trusted less the further ahead, towards the base rate
    with the chain's correlation time."""
    return moving_probability(np.hypot(d[:, 0], d[:, 1]) / cfg.window_s, taus, prior, cfg.speed_threshold)


def brier_window(motions: Sequence[Motion], taus: Sequence[float], prior: SwitchingPrior,
                 rate_hz: float = 30.0, cfg: QualityConfig = QualityConfig()) -> list[float]:
    """The Brier score of :func:`window_moving_probability` at each ``tau`` over ``motions``."""
    scores = []
    for tau in taus:
        lag = int(round(tau * rate_hz))
        errs = []
        for m in motions:
            times = np.arange(0.0, m.duration, 1.0 / rate_hz)
            c = np.stack([np.interp(times, m.t, x) for x in centroid(m.joints)[:, :2].T], axis=1)
            moving = moving_series(m, rate_hz, cfg)
            for i in range(int(cfg.window_s * rate_hz), len(times) - lag):
                d = predicted_window(times[: i + 1], c[: i + 1], np.array([tau]), cfg)
                p = window_moving_probability(d, np.array([tau]), prior, cfg)[0]
                errs.append((p - float(moving[i + lag])) ** 2)
        scores.append(float(np.mean(errs)))
    return scores


__all__ = ["PRIOR_FIT_CLIPS", "MovingFraction", "SwitchingPrior",
           "brier_scores", "brier_window", "fit_switching", "fit_switching_series",
           "moving_probability", "moving_series", "predicted_window", "window_moving_probability"]
