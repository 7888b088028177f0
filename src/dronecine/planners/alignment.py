"""Where in the choreography the dancer is: online time alignment against a rehearsal.

The rehearsal is a sequence of poses on a time grid (``tau_k``, ``k = 0..N-1``); the
performance arrives frame by frame. A forward filter (a hidden Markov model over the rehearsal
time) keeps the probability of each ``tau_k`` given every frame so far:

* **motion model**: between two updates ``dt`` apart the rehearsal time advances by
  ``rate * dt`` with the tempo ``rate`` anywhere in ``[1 - tempo, 1 + tempo]`` (uniform), or
  stands still (a held pause) with probability ``pause``; a small ``jump`` probability spread
  over the whole rehearsal lets it recover after being wrong (a late start, a skipped passage);
* **observation**: the pose relative to its centroid (13 joints, rotation kept: the performance
  is filmed in the rehearsal's frame), scored ``exp(-d² / (2 sigma²))`` with ``d`` the RMS joint
  distance to the rehearsal's pose at ``tau_k``, plus the centroid's horizontal velocity (which
  tells a still hold from the step that follows).

The estimate is the posterior's mode, and the tempo the least-squares slope of the estimates
over the last ``TEMPO_WINDOW_S`` (clipped to the motion model's band, or 0 in a hold: what to
carry the estimate on to the present by, :meth:`RehearsalAligner.now`). The alignment is
*held* while the posterior mass within ``window_s`` of the mode is at least ``confidence``
and the best pose matches within ``lost_distance_m``, else *lost* (the caller falls back to
a planner that does not need it).
Cost per update: O(N · advances).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from dronecine.skeleton import centroid

UPDATE_S = 0.1  # s between fused frames; the rehearsal grid (1/30 s) resolves the tempo band per update
TEMPO_WINDOW_S = 1.0  # s of estimates the tempo is the slope of


@dataclass(frozen=True)
class AlignmentConfig:
    tempo: float = 0.25  # rates 1 +- this are equally likely
    pause: float = 0.05  # probability per update of the rehearsal time standing still
    jump: float = 1e-4  # probability per update of being anywhere
    sigma_m: float = 0.06  # pose distance scale (RMS over joints, m)
    velocity_sigma_m_s: float = 0.4  # centroid velocity difference scale
    window_s: float = 0.5  # the mass within this of the mode is the confidence
    confidence: float = 0.5
    lost_distance_m: float = 0.25  # no rehearsal pose nearer than this: lost


def pose_features(joints: np.ndarray) -> np.ndarray:
    """``(..., 13, 3)`` joints relative to their centroid."""
    j = np.asarray(joints, dtype=float)
    return j - centroid(j)[..., None, :]


class RehearsalAligner:
    """Online alignment of a performance against rehearsal poses ``poses (N, 13, 3)`` at times
    ``tau (N,)`` with centroid velocities ``velocity (N, 2)``."""

    def __init__(self, tau: np.ndarray, poses: np.ndarray, velocity: np.ndarray,
                 cfg: AlignmentConfig = AlignmentConfig()) -> None:
        self.tau = np.asarray(tau, dtype=float)
        self.features = pose_features(poses)
        self.velocity = np.asarray(velocity, dtype=float)
        self.cfg = cfg
        self.step = float(np.median(np.diff(self.tau)))
        self.log_p = np.full(self.tau.size, -math.log(self.tau.size))
        self.started = False
        self.last_t: float | None = None
        self.last_c: np.ndarray | None = None
        self.estimate = 0.0
        self.recent: deque[tuple[float, float]] = deque()  # (t, estimate) over TEMPO_WINDOW_S
        self.held = False
        self.best_distance = math.inf

    def start_at(self, tau0: float, spread_s: float = 0.3) -> None:
        """Believe the performance starts near rehearsal time ``tau0``."""
        self.log_p = -0.5 * ((self.tau - tau0) / spread_s) ** 2
        self.log_p -= np.logaddexp.reduce(self.log_p)
        self.started = True

    def update(self, t: float, joints: np.ndarray) -> float:
        """Fuse the performance frame at time ``t`` (frames closer than ``UPDATE_S`` to the
        last fused one are skipped); returns the rehearsal time estimate."""
        cfg = self.cfg
        c = centroid(joints)[:2]
        if self.last_t is not None:
            dt = t - self.last_t
            if dt < UPDATE_S - 1e-9:
                return self.estimate
            self.log_p = self._predict(dt)
            v = (c - self.last_c) / dt if self.last_c is not None else np.zeros(2)
        else:
            v = np.zeros(2)
        self.last_t, self.last_c = t, c.copy()
        f = pose_features(joints)
        d = np.sqrt(np.mean(np.sum((self.features - f[None]) ** 2, axis=2), axis=1))  # (N,) RMS joint distance
        dv = np.hypot(*(self.velocity - v[None, :]).T)
        log_like = -0.5 * (d / cfg.sigma_m) ** 2 - 0.5 * (dv / cfg.velocity_sigma_m_s) ** 2
        self.log_p = self.log_p + log_like
        self.log_p -= np.logaddexp.reduce(self.log_p)
        k = int(np.argmax(self.log_p))
        self.estimate = float(self.tau[k])
        self.recent.append((t, self.estimate))
        while self.recent[0][0] < t - TEMPO_WINDOW_S - 1e-9:
            self.recent.popleft()
        near = np.abs(self.tau - self.estimate) <= cfg.window_s
        mass = float(np.exp(np.logaddexp.reduce(self.log_p[near])))
        self.best_distance = float(d.min())
        self.held = mass >= cfg.confidence and self.best_distance <= cfg.lost_distance_m
        return self.estimate

    @property
    def tempo(self) -> float:
        """Rehearsal seconds per performance second lately (1 until there are 5 estimates)."""
        if len(self.recent) < 5:
            return 1.0
        a = np.array(self.recent)
        slope = float(np.polyfit(a[:, 0], a[:, 1], 1)[0])
        return float(np.clip(slope, 0.0, 1.0 + self.cfg.tempo))

    def now(self, t: float) -> float:
        """The rehearsal time at ``t``: the estimate of the last frame fused, carried on at the
        tempo (the frame was captured before ``t``)."""
        if self.last_t is None:
            return self.estimate
        return min(self.estimate + self.tempo * max(t - self.last_t, 0.0), float(self.tau[-1]))

    def _predict(self, dt: float) -> np.ndarray:
        cfg = self.cfg
        p = np.exp(self.log_p)
        lo, hi = (1.0 - cfg.tempo) * dt / self.step, (1.0 + cfg.tempo) * dt / self.step
        shifts = np.arange(int(math.floor(lo + 0.5)), int(math.floor(hi + 0.5)) + 1)
        # the uniform tempo band as weights on whole-cell shifts: the overlap of [s - 1/2, s + 1/2)
        # with [lo, hi] (so the grid must be finer than the update interval times the tempo band)
        w = np.clip(np.minimum(shifts + 0.5, hi) - np.maximum(shifts - 0.5, lo), 0.0, None)
        w = w / w.sum() if w.sum() > 0 else np.ones_like(w) / w.size
        out = cfg.pause * p
        for s, ws in zip(shifts, w, strict=True):
            if s == 0:
                out = out + (1.0 - cfg.pause - cfg.jump) * ws * p
            else:
                moved = np.zeros_like(p)
                moved[s:] = p[:-s]
                moved[-1] += p[-s:].sum()  # the end of the rehearsal holds its last pose
                out = out + (1.0 - cfg.pause - cfg.jump) * ws * moved
        out = out + cfg.jump / p.size
        return np.log(np.maximum(out, 1e-300))


__all__ = ["AlignmentConfig", "RehearsalAligner", "pose_features"]
