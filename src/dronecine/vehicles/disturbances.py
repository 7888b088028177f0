"""Disturbances of the simulated flight (evaluation spec, section 5), all seeded.

* :class:`DrydenWind` — a mean wind plus Dryden turbulence, with RotorPy's wind interface
  (``update(t, position) -> (3,)`` world-frame wind velocity). The Dryden transfer functions
  are discretized with SciPy (bilinear transform) and driven by a seeded generator.
  (RotorPy's own ``DrydenGust`` hard-imports PyTorch and draws from NumPy's global random
  state, which rules out bit-for-bit reproducible parallel runs; see docs/method.md.) The field is
  the same everywhere (a gust is felt by every drone of a stage at once); :class:`WindField` is
  what a vehicle asks of it.
* :class:`PositionEstimateError` — what the flight controller believes minus the truth: a
  first-order Gauss-Markov bias per axis (GPS drift) plus white noise held at the GPS rate,
  and a Gauss-Markov heading error.
"""

from __future__ import annotations

import copy
import math
from typing import Protocol

import numpy as np
from scipy import signal

from dronecine.config import EstimateErrorConfig, WindConfig


def dryden_filters(airspeed: float, length_h: float, length_v: float, sigma_h: float,
                   sigma_v: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Continuous Dryden shaping filters (numerator, denominator) for the u, v, w gusts.

    ``H_u = s_u sqrt(2 L_u / (pi V)) / (1 + L_u/V s)``;
    ``H_v = s_v sqrt(L_v / (pi V)) (1 + sqrt(3) L_v/V s) / (1 + L_v/V s)^2`` (and ``w`` alike).
    """
    V = max(airspeed, 0.5)
    tu = length_h / V
    hu = (np.array([sigma_h * math.sqrt(2 * length_h / (math.pi * V))]), np.array([tu, 1.0]))

    def lateral(length: float, sigma: float) -> tuple[np.ndarray, np.ndarray]:
        tl = length / V
        k = sigma * math.sqrt(length / (math.pi * V))
        return np.array([k * math.sqrt(3) * tl, k]), np.array([tl * tl, 2 * tl, 1.0])

    return [hu, lateral(length_h, sigma_h), lateral(length_v, sigma_v)]


def dryden_series(n: int, dt: float, cfg: WindConfig, rng: np.random.Generator) -> np.ndarray:
    """``(n, 3)`` turbulence in the wind axes (along, across, up), stationary from the start."""
    out = np.zeros((n, 3))
    warm = int(10 * max(cfg.length_horizontal, cfg.length_vertical) / max(cfg.mean_speed, 0.5) / dt)
    for k, (num, den) in enumerate(dryden_filters(cfg.mean_speed, cfg.length_horizontal,
                                                  cfg.length_vertical, cfg.sigma_horizontal,
                                                  cfg.sigma_vertical)):
        b, a, _ = signal.cont2discrete((num, den), dt, method="bilinear")
        # white noise of two-sided PSD pi: with the sqrt(2L/(pi V)) gains the output variance is sigma^2
        white = rng.standard_normal(n + warm) * math.sqrt(math.pi / dt)
        out[:, k] = signal.lfilter(np.ravel(b), np.ravel(a), white)[warm:]
    return out


class WindField(Protocol):
    """The air's velocity (m/s) at time ``t`` and ``position`` (RotorPy's wind-profile interface)."""

    def update(self, t: float, position: np.ndarray) -> np.ndarray: ...


class DrydenWind:
    """Mean wind from a seeded direction plus Dryden gusts; RotorPy wind-profile interface."""

    def __init__(self, cfg: WindConfig, duration: float, dt: float, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.dt = dt
        self.direction = float(rng.uniform(-math.pi, math.pi))  # where the wind blows towards
        n = int(math.ceil(duration / dt)) + 2
        along = np.array([math.cos(self.direction), math.sin(self.direction), 0.0])
        across = np.array([-along[1], along[0], 0.0])
        gust = dryden_series(n, dt, cfg, rng) if cfg.enabled else np.zeros((n, 3))
        mean = cfg.mean_speed if cfg.enabled else 0.0
        self.series = (mean + gust[:, :1]) * along + gust[:, 1:2] * across + gust[:, 2:3] * np.array([0, 0, 1.0])

    def update(self, t: float, position: np.ndarray) -> np.ndarray:
        k = min(int(round(t / self.dt)), len(self.series) - 1)
        return self.series[k]


def gauss_markov(n: int, dt: float, sigma: float, tau: float, rng: np.random.Generator,
                 dims: int = 1) -> np.ndarray:
    """First-order Gauss-Markov process started from its stationary distribution, ``(n, dims)``."""
    phi = math.exp(-dt / tau)
    q = sigma * math.sqrt(1.0 - phi * phi)
    x = np.empty((n, dims))
    x[0] = rng.normal(0.0, sigma, dims)
    noise = rng.normal(0.0, q, (n - 1, dims))
    for j in range(dims):  # x[k] = phi x[k - 1] + noise[k - 1], each axis by plain floats (a row at a time costs 10x)
        v = float(x[0, j])
        col = [v]
        for e in noise[:, j].tolist():
            v = phi * v + e
            col.append(v)
        x[:, j] = col
    return x


FUSION_DAMPING = 0.707
FUSION_WARMUP_S = 5.0  # s drawn before t = 0 and discarded, so the filtered error starts stationary


def second_order_lowpass(natural_hz: float, dt: float, damping: float = FUSION_DAMPING,
                         prefilter_hz: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Discrete (zero-order hold) ``x'' = w^2 (y - x) - 2 z w x'``, where ``y = u`` or, with a
    pre-filter, ``y' = wp (u - y)``: ``(Ad, Bd)`` of the state ``(x, x'[, y])``."""
    w = 2.0 * math.pi * natural_hz
    if prefilter_hz is None:
        a = np.array([[0.0, 1.0], [-w * w, -2.0 * damping * w]])
        b = np.array([[0.0], [w * w]])
    else:
        wp = 2.0 * math.pi * prefilter_hz
        a = np.array([[0.0, 1.0, 0.0], [-w * w, -2.0 * damping * w, w * w], [0.0, 0.0, -wp]])
        b = np.array([[0.0], [0.0], [wp]])
    n = a.shape[0]
    ad, bd, *_ = signal.cont2discrete((a, b, np.eye(n), np.zeros((n, 1))), dt, method="zoh")
    return ad, bd


def lowpass_series(u: np.ndarray, ad: np.ndarray, bd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Run the filter over ``u (n, dims)`` from rest at ``u[0]``: the output and its rate."""
    n, dims = u.shape
    x = np.empty((n, dims))
    xdot = np.empty((n, dims))
    s = np.zeros((ad.shape[0], dims))
    s[0] = u[0]
    if ad.shape[0] > 2:
        s[2] = u[0]
    drive = bd[None, :, :] * u[:, None, :]  # bd @ u[k][None] for every k at once (each a single product)
    for k in range(n):
        x[k], xdot[k] = s[0], s[1]
        s = ad @ s + drive[k]  # (the matrix product stays NumPy's: its rounding is the series')
    return x, xdot


def lowpass_gain(ad: np.ndarray, bd: np.ndarray) -> float:
    """Standard deviation of the filter's output for unit-variance white input (per sample)."""
    from scipy.linalg import solve_discrete_lyapunov

    return math.sqrt(float(solve_discrete_lyapunov(ad, bd @ bd.T)[0, 0]))


class PositionEstimateError:
    """Pre-drawn estimate error over the episode: ``position(t)`` (3,), its rate ``velocity(t)``
    (3,), and ``heading(t)`` (rad).

    v2 (``cfg.fused``): Gauss-Markov drift seen through the estimator's second-order response at
    ``drift_hz``, plus a fast error band-limited at ``fusion_hz`` and scaled so that its standard
    deviation after the filter is ``white_sigma``. v1: white steps held at ``gps_rate``, no rate.
    """

    def __init__(self, cfg: EstimateErrorConfig, duration: float, dt: float, rng: np.random.Generator) -> None:
        self.dt = dt
        # what the estimator would report of its horizontal accuracy (1 sigma, m; an EKF's eph)
        self.accuracy_m = cfg.sigma_horizontal if cfg.enabled else 0.0
        n = int(math.ceil(duration / dt)) + 2
        # the slow drift and the fast error apart (a crew shares part of the drift: shared_with)
        self._drift_pos = np.zeros((n, 3))
        self._drift_vel = np.zeros((n, 3))
        self._fast_pos = np.zeros((n, 3))
        self._fast_vel = np.zeros((n, 3))
        self._heading = np.zeros(n)
        if cfg.enabled and cfg.fused:
            warm = int(round(FUSION_WARMUP_S / dt))
            m = n + warm
            bias = np.concatenate([gauss_markov(m, dt, cfg.sigma_horizontal, cfg.correlation_time, rng, dims=2),
                                   gauss_markov(m, dt, cfg.sigma_vertical, cfg.correlation_time, rng, dims=1)], axis=1)
            ad, bd = second_order_lowpass(cfg.fusion_hz, dt, prefilter_hz=cfg.imu_hz)
            fast = rng.standard_normal((m, 3)) * (cfg.white_sigma / lowpass_gain(ad, bd))
            pos_f, vel_f = lowpass_series(fast, ad, bd)
            pos_d, vel_d = lowpass_series(bias, *second_order_lowpass(cfg.drift_hz, dt))
            self._drift_pos, self._drift_vel = pos_d[warm:], vel_d[warm:]
            self._fast_pos, self._fast_vel = pos_f[warm:], vel_f[warm:]
        elif cfg.enabled:
            bias_h = gauss_markov(n, dt, cfg.sigma_horizontal, cfg.correlation_time, rng, dims=2)
            bias_v = gauss_markov(n, dt, cfg.sigma_vertical, cfg.correlation_time, rng, dims=1)
            hold = max(1, int(round(1.0 / (cfg.gps_rate * dt))))
            white = rng.normal(0.0, cfg.white_sigma, (n // hold + 1, 3))
            self._drift_pos = np.concatenate([bias_h, bias_v], axis=1)
            self._fast_pos = np.repeat(white, hold, axis=0)[:n]
        if cfg.enabled:
            self._heading = gauss_markov(n, dt, math.radians(cfg.sigma_heading_deg),
                                         cfg.heading_correlation_time, rng)[:, 0]
        self._combine()

    def arrays(self) -> tuple[np.ndarray, ...]:
        """Every pre-drawn series (to freeze them when the error is shared)."""
        return (self._drift_pos, self._drift_vel, self._fast_pos, self._fast_vel, self._heading, self._pos, self._vel)

    def _combine(self) -> None:
        self._pos = self._drift_pos + self._fast_pos
        self._vel = self._drift_vel + self._fast_vel

    def shared_with(self, lead: PositionEstimateError, correlation: float) -> PositionEstimateError:
        """This error with its slow drift correlated ``correlation`` with ``lead``'s (a crew's drone
        0's): ``correlation * lead's + sqrt(1 - correlation^2) * its own``, so that its size stays
        the spec's while receivers metres apart share most of it; the fast error and the heading
        stay its own."""
        out = copy.copy(self)
        own = math.sqrt(max(1.0 - correlation * correlation, 0.0))
        n = min(len(self._drift_pos), len(lead._drift_pos))
        out._drift_pos = correlation * lead._drift_pos[:n] + own * self._drift_pos[:n]
        out._drift_vel = correlation * lead._drift_vel[:n] + own * self._drift_vel[:n]
        out._fast_pos, out._fast_vel, out._heading = self._fast_pos[:n], self._fast_vel[:n], self._heading[:n]
        out._combine()
        return out

    def _k(self, t: float) -> int:
        return min(int(round(t / self.dt)), len(self._heading) - 1)

    def position(self, t: float) -> np.ndarray:
        return self._pos[self._k(t)]

    def velocity(self, t: float) -> np.ndarray:
        """Rate of the position error: the velocity estimate is the true velocity plus this."""
        return self._vel[self._k(t)]

    def heading(self, t: float) -> float:
        return float(self._heading[self._k(t)])
