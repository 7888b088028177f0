"""Disturbances of the simulated flight (evaluation spec, section 5), all seeded.

* :class:`DrydenWind` — a mean wind plus Dryden turbulence, with RotorPy's wind interface
  (``update(t, position) -> (3,)`` world-frame wind velocity). The Dryden transfer functions
  are discretized with SciPy (bilinear transform) and driven by a seeded generator.
  (RotorPy's own ``DrydenGust`` hard-imports PyTorch and draws from NumPy's global random
  state, which rules out bit-for-bit reproducible parallel runs; see docs/method.md.)
* :class:`PositionEstimateError` — what the flight controller believes minus the truth: a
  first-order Gauss-Markov bias per axis (GPS drift) plus white noise held at the GPS rate,
  and a Gauss-Markov heading error.
"""

from __future__ import annotations

import math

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
    for k in range(1, n):
        x[k] = phi * x[k - 1] + noise[k - 1]
    return x


class PositionEstimateError:
    """Pre-drawn estimate error over the episode: ``position(t)`` (3,) and ``heading(t)`` (rad)."""

    def __init__(self, cfg: EstimateErrorConfig, duration: float, dt: float, rng: np.random.Generator) -> None:
        self.dt = dt
        n = int(math.ceil(duration / dt)) + 2
        if not cfg.enabled:
            self._pos = np.zeros((n, 3))
            self._heading = np.zeros(n)
            return
        bias_h = gauss_markov(n, dt, cfg.sigma_horizontal, cfg.correlation_time, rng, dims=2)
        bias_v = gauss_markov(n, dt, cfg.sigma_vertical, cfg.correlation_time, rng, dims=1)
        hold = max(1, int(round(1.0 / (cfg.gps_rate * dt))))
        white = rng.normal(0.0, cfg.white_sigma, (n // hold + 1, 3))
        white = np.repeat(white, hold, axis=0)[:n]
        self._pos = np.concatenate([bias_h, bias_v], axis=1) + white
        self._heading = gauss_markov(n, dt, math.radians(cfg.sigma_heading_deg),
                                     cfg.heading_correlation_time, rng)[:, 0]

    def _k(self, t: float) -> int:
        return min(int(round(t / self.dt)), len(self._heading) - 1)

    def position(self, t: float) -> np.ndarray:
        return self._pos[self._k(t)]

    def heading(self, t: float) -> float:
        return float(self._heading[self._k(t)])
