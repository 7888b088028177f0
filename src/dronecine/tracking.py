"""How closely the drone flies what it plans: the orbit probe and the flown-against-plan lag.

**Probe** (:func:`probe`). A still subject (the clip's first pose, held 12 s), no wind and no
estimate error, and a planner that hands the director one orbit trajectory: the azimuth
``θ0 + A sin(2π f (t - 1 s))`` round the start azimuth, at the viewing circle's radius and height,
with its exact rate and acceleration (what a planner's trajectory gives the director). Scored
from 4 s to 11.5 s round the true centroid:

* ``swing_deg``: half the flown azimuth's peak-to-peak (``A`` if flown exactly);
* ``late_s``: the delay ``d`` (0 … 1 s, 0.01 s apart) that minimises ``mean |θ_flown(t) - θ_cmd(t - d)|``;
* ``residual_deg``: that mean at the best delay (what a delay alone does not explain);
* ``distance_m``: the mean horizontal distance to the centroid.

**Lag behind the plan** (:func:`plan_lag`). A method flown on a clip (the episode's default
protocol) with its planner wrapped to keep what it handed over. Its *plan state* at ``t`` is the
azimuth the latest plan gives for ``t`` itself, without the lead a planner may add for the
vehicle: for a trajectory its path at ``t``, for a waypoint its ramp. Against the flown azimuth
round the true centroid, at the camera frames: ``lag_s`` as above (−0.5 … 1.5 s; negative: the
flight is ahead of the plan), ``gap_deg``, ``mean |θ_flown - θ_plan|`` at zero delay, and the
viewpoint error (spec section 3) of each: ``flown_error_deg`` (the evaluation's number) and
``plan_error_deg`` (the plan state's), whose difference is what the flight loses against the plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from dronecine.compose import build_planner
from dronecine.config import DISTURBANCE_CHOICES, EpisodeConfig
from dronecine.episode import run_episode
from dronecine.geometry import wrap180
from dronecine.metrics import frame_metrics
from dronecine.planners.base import ZERO2, Observation, OrbitGoal, OrbitState, Planner, Waypoint
from dronecine.skeleton import Motion, Take
from dronecine.viewpoint import viewpoint_error


@dataclass
class SwingTrajectory(OrbitGoal):
    """The probe's command as a trajectory (see the module docstring)."""

    t0: float
    a0: float  # rad
    amplitude: float  # rad
    frequency: float  # Hz
    radius: float
    height: float
    info: dict

    def azimuth(self, t: float) -> tuple[float, float, float]:
        s = max(t - self.t0 - 1.0, 0.0)
        w = 2.0 * math.pi * self.frequency
        if s <= 0.0:
            return self.a0, 0.0, 0.0
        return (self.a0 + self.amplitude * math.sin(w * s), self.amplitude * w * math.cos(w * s),
                -self.amplitude * w * w * math.sin(w * s))

    def orbit(self, t: float, c_xy: np.ndarray, c_vel_xy: np.ndarray) -> OrbitState:
        a, w, dw = self.azimuth(t)
        return OrbitState(np.asarray(c_xy, dtype=float)[:2], np.asarray(c_vel_xy, dtype=float)[:2], ZERO2, a, w, dw,
                          self.radius, self.height)


class SwingPlanner:
    """Hands the director the :class:`SwingTrajectory` once and again every period (unchanged)."""

    name = "probe"
    period = 0.1

    def __init__(self, amplitude_deg: float, frequency_hz: float, radius: float, height: float) -> None:
        self.amplitude, self.frequency = math.radians(amplitude_deg), frequency_hz
        self.radius, self.height = radius, height
        self.trajectory: SwingTrajectory | None = None

    def reset(self, obs: Observation) -> None:
        rel = obs.own.position[:2] - obs.centroid[:2]
        self.trajectory = SwingTrajectory(obs.t, math.atan2(rel[1], rel[0]), self.amplitude, self.frequency,
                                          self.radius, self.height, {})

    def observe(self, obs: Observation) -> None:
        pass

    def plan(self, obs: Observation) -> SwingTrajectory:
        assert self.trajectory is not None
        return self.trajectory


def _unwrap_deg(a: np.ndarray) -> np.ndarray:
    return np.degrees(np.unwrap(np.radians(a)))


def best_delay(t: np.ndarray, flown_deg: np.ndarray, command_deg, delays: np.ndarray) -> tuple[float, float]:
    """The delay that lines ``command_deg(t - d)`` up best with ``flown_deg`` and the mean gap there
    (over the frames where the delayed command exists: NaN before the first plan)."""
    gaps = []
    for d in delays:
        g = np.abs(wrap180(flown_deg - command_deg(t - d)))
        gaps.append(float(np.mean(g[np.isfinite(g)])) if np.isfinite(g).any() else math.inf)
    k = int(np.argmin(gaps))
    return float(delays[k]), gaps[k]


def probe(motion: Motion, amplitude_deg: float = 15.0, frequency_hz: float = 0.25,
          cfg: EpisodeConfig | None = None) -> dict[str, float]:
    """The orbit probe (module docstring) on ``motion``'s first pose; ``cfg`` (default: the
    episode's defaults) with its disturbances turned off."""
    cfg = replace(cfg or EpisodeConfig(), disturbances=DISTURBANCE_CHOICES["off"])
    t = np.arange(0.0, 12.0, 1.0 / motion.fps)
    still = Motion(t, np.repeat(motion.joints[:1], t.size, axis=0), motion.fps, "still", "the first pose, held")
    swing = SwingPlanner(amplitude_deg, frequency_hz, cfg.circle.radius, cfg.circle.height)
    rec = run_episode(still, cfg, planner=swing)
    assert swing.trajectory is not None
    traj = swing.trajectory
    fm = frame_metrics(rec, still)
    sel = (rec.t > 4.0) & (rec.t < 11.5)
    ts = rec.t[sel]
    flown = _unwrap_deg(fm.theta_deg)[sel]

    def command(times: np.ndarray) -> np.ndarray:
        return np.degrees([traj.azimuth(float(x))[0] for x in times])

    flown = flown - 360.0 * np.round((flown[0] - command(ts[:1])[0]) / 360.0)
    late, residual = best_delay(ts, flown, command, np.round(np.arange(0.0, 1.0, 0.01), 2))
    return {"amplitude_deg": amplitude_deg, "frequency_hz": frequency_hz, "swing_deg": float(np.ptp(flown) / 2.0),
            "late_s": late, "residual_deg": residual, "distance_m": float(fm.distance_xy[sel].mean())}


class PlanLog:
    """Passes everything through to ``inner`` and keeps what it hands over, with its lead."""

    def __init__(self, inner: Planner) -> None:
        self.inner = inner
        self.name = inner.name
        self.period = inner.period
        self.lead = float(getattr(getattr(inner, "cfg", None), "lead_s", 0.0))
        self.plans: list[tuple[float, Waypoint]] = []

    def reset(self, obs: Observation) -> None:
        self.inner.reset(obs)

    def observe(self, obs: Observation) -> None:
        self.inner.observe(obs)

    def plan(self, obs: Observation) -> Waypoint:
        wp = self.inner.plan(obs)
        self.plans.append((obs.t, wp))
        return wp

    def plan_state_deg(self, times: np.ndarray) -> np.ndarray:
        """The plan's azimuth (deg) for each time, from the latest plan made by then (NaN where
        it is no orbit)."""
        starts = np.array([t for t, _ in self.plans])
        out = np.full(len(times), np.nan)
        for i, t in enumerate(times):
            k = int(np.searchsorted(starts, t + 1e-9, side="right")) - 1
            if k < 0:
                continue
            orbit = getattr(self.plans[k][1], "orbit", None)
            if orbit is not None:
                out[i] = math.degrees(orbit(float(t) - self.lead, ZERO2, ZERO2).azimuth)
        return out


def plan_lag(performance: Motion | Take, method: str, cfg: EpisodeConfig | None = None) -> dict[str, float]:
    """A method's flown azimuth against its plan state (module docstring)."""
    cfg = replace(cfg or EpisodeConfig(), method=method)
    log = PlanLog(build_planner(cfg, performance))
    rec = run_episode(performance, cfg, planner=log)
    fm = frame_metrics(rec, performance)
    flown = fm.theta_deg
    ok = np.isfinite(log.plan_state_deg(rec.t))
    if not ok.any():
        raise ValueError(f"{method}: its plans are no orbits, so no plan state to compare with")
    t = rec.t[ok]

    def state(times: np.ndarray) -> np.ndarray:
        return log.plan_state_deg(times)

    lag, _ = best_delay(t, flown[ok], state, np.round(np.arange(-0.5, 1.51, 0.02), 2))
    planned = state(t)
    gap = float(np.mean(np.abs(wrap180(flown[ok] - planned))))
    optimal = fm.maps.optimal_mask()[ok]
    return {"lag_s": lag, "gap_deg": gap, "frames": int(ok.sum()),
            "flown_error_deg": float(fm.viewpoint_error_deg[ok].mean()),
            "plan_error_deg": float(viewpoint_error(planned, optimal, fm.maps.azimuths_deg).mean())}


__all__ = ["PlanLog", "SwingPlanner", "SwingTrajectory", "best_delay", "plan_lag", "probe"]
