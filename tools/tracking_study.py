"""How much viewpoint error is lost between what a planner commands and what the drone flies?

Every orbiting method (`paper`, `reactive-10hz`, `predictive`) hands the director an
`OrbitWaypoint`: an azimuth that moves round the subject. (`rehearsed` flies world points round
the rehearsal's centroid; its plan's own error is the offline limit that `evaluate` prints.)
The guidance (the reference shaper, the safety guard's routing circle) and the vehicle turn it
into the flown azimuth. This study flies the clips given (seed 0, the default protocol of
`dronecine evaluate`) and scores, with the metric of spec section 4, around the true centroid:

    flown        the true drone's azimuth (the evaluation's number)
    commanded    the waypoint's azimuth at t, as if the drone were on it at once
    delayed d    the commanded azimuth d seconds late, for d = 0.1 ... 0.8 s; the best d is the
                 lag that lines the commanded track up with the flown one
    plan state   (`predictive` only) where its receding-horizon plan itself is at t: the path it
                 re-plans from every cycle, which its waypoint leads by `lead_s`

and the mean |flown - commanded| at that best lag (what lag alone does not explain).

    python tools/tracking_study.py [--data ../shared/data/cmu] [--method predictive ...]
        [--accel-scale K] [--jerk-scale K] [--workers 2]

    python tools/tracking_study.py --probe A,F [--reaction S] [--approach-offset-weight W] [--no-relative]

`--probe` flies no planner: a subject standing still (the embedded clip's first pose), no wind
or estimate error, and an orbit command that swings A degrees either way at F Hz round where
the drone starts; it prints the flown swing, the lag that best lines it up with the command and
what is left. `--reaction` sets the safety guard's `reaction_s` (its disc grows by the subject's
approach speed times it; default 0.4 s), `--approach-offset-weight` its `approach_offset_weight`
(how much of the fused offset's rate counts in that speed; default 1), `--no-relative` turns
relative sensing off.

`--accel-scale` / `--jerk-scale` give the *flying* airframe K times the spec's horizontal
acceleration / the reference's jerk bound while the planners keep planning for the spec's
airframe: how much of the loss a more agile vehicle would recover. A diagnostic for
developers, not a protocol: tables are comparable with `evaluate` only at scale 1.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from dronecine.compose import make_planner
from dronecine.config import DISTURBANCE_CHOICES, AirframeLimits, EpisodeConfig, SafetyConfig
from dronecine.episode import run_episode
from dronecine.metrics import frame_metrics
from dronecine.motion import default_motion_path, find_motion_files, load_motion
from dronecine.planners import OrbitWaypoint, Planner
from dronecine.planners.base import Observation, Waypoint
from dronecine.planners.predictive import PredictivePlanner
from dronecine.skeleton import Motion
from dronecine.viewpoint import viewpoint_error

DELAYS_S = np.round(np.arange(0.0, 0.81, 0.1), 2)
ORBITING = ("paper", "reactive-10hz", "predictive")  # the methods whose waypoints are orbits


class CommandLog:
    """A planner that passes everything through to ``inner`` and keeps its orbit waypoints."""

    def __init__(self, inner: Planner) -> None:
        self.inner = inner
        self.name = inner.name
        self.period = inner.period
        self.waypoints: list[OrbitWaypoint] = []
        self.states: list[tuple[float, float]] = []  # (t, where the plan starts: theta0_deg)

    def reset(self, obs: Observation) -> None:
        self.inner.reset(obs)

    def observe(self, obs: Observation) -> None:
        self.inner.observe(obs)

    def plan(self, obs: Observation) -> Waypoint:
        wp = self.inner.plan(obs)
        if isinstance(wp, OrbitWaypoint):
            self.waypoints.append(wp)
            if "theta0_deg" in wp.info:
                self.states.append((obs.t, float(wp.info["theta0_deg"])))
        return wp

    def commanded_deg(self, t: np.ndarray) -> np.ndarray:
        """The azimuth of the waypoint in force at each ``t`` (NaN before the first)."""
        out = np.full(t.size, np.nan)
        starts = np.array([w.t0 for w in self.waypoints])
        for i, k in enumerate(np.searchsorted(starts, t, side="right") - 1):
            if k >= 0:
                out[i] = self.waypoints[k].azimuth_deg(float(t[i]))
        return out


def _unwrap_deg(a: np.ndarray) -> np.ndarray:
    return np.degrees(np.unwrap(np.radians(a)))


def _interp_deg(t: np.ndarray, ts: np.ndarray, a: np.ndarray) -> np.ndarray:
    ok = np.isfinite(a)
    return np.interp(t, ts[ok], _unwrap_deg(a[ok])) % 360.0


@dataclass(frozen=True)
class EpisodeTracking:
    """Sums over one clip's frames (divide by ``n``)."""

    n: int
    flown: float
    delayed: np.ndarray  # (len(DELAYS_S),) the commanded track's error, that late
    gap: np.ndarray  # (len(DELAYS_S),) |flown - commanded|, that late
    state: float  # the plan state's error (NaN: not predictive)


def _episode(args: tuple[str, str, float, float]) -> EpisodeTracking:
    path, method, accel_scale, jerk_scale = args
    motion = load_motion(path)
    cfg = EpisodeConfig(method=method)
    plan_airframe = cfg.airframe
    cfg = replace(cfg, airframe=replace(cfg.airframe, max_accel_xy=cfg.airframe.max_accel_xy * accel_scale,
                                        max_jerk_xy=cfg.airframe.max_jerk_xy * jerk_scale))
    inner = make_planner(method, plan_airframe, cfg.safety, cfg.circle, cfg.planner_options)
    log = CommandLog(inner)
    rec = run_episode(motion, cfg, planner=log)
    fm = frame_metrics(rec, motion)
    optimal, az = fm.maps.optimal_mask(), fm.maps.azimuths_deg
    commanded = log.commanded_deg(rec.t)
    ok = np.isfinite(commanded)
    t_ok = rec.t[ok]
    late = [_interp_deg(t_ok - d, t_ok, commanded[ok]) for d in DELAYS_S]  # the commanded track, d late
    delayed = np.array([viewpoint_error(track, optimal[ok], az).sum() for track in late])
    flown = fm.theta_deg[ok]
    gap = np.array([np.abs((flown - track + 180.0) % 360.0 - 180.0).sum() for track in late])
    state = np.nan
    if isinstance(inner, PredictivePlanner) and log.states:
        ts, a = np.array(log.states).T
        state = float(viewpoint_error(_interp_deg(rec.t[ok], ts, a), optimal[ok], az).sum())
    return EpisodeTracking(int(ok.sum()), float(fm.viewpoint_error_deg[ok].sum()), delayed, gap, state)


class SwingCommand:
    """A planner that orbits ``amplitude_deg * sin(2 pi f t)`` round the start azimuth from 1 s."""

    name = "probe"
    period = 0.1

    def __init__(self, amplitude_deg: float, frequency_hz: float, circle_radius: float, height: float) -> None:
        self.amplitude, self.frequency = amplitude_deg, frequency_hz
        self.radius, self.height = circle_radius, height
        self.a0 = self.t0 = 0.0

    def command_deg(self, t: float) -> float:
        return self.a0 + self.amplitude * math.sin(2.0 * math.pi * self.frequency * max(t - self.t0 - 1.0, 0.0))

    def reset(self, obs: Observation) -> None:
        rel = obs.own.position[:2] - obs.centroid[:2]
        self.a0, self.t0 = math.degrees(math.atan2(rel[1], rel[0])), obs.t

    def observe(self, obs: Observation) -> None:
        pass

    def plan(self, obs: Observation) -> Waypoint:
        return OrbitWaypoint(obs.t, self.command_deg(obs.t), self.command_deg(obs.t + self.period), self.period,
                             self.radius, self.height)


def probe(amplitude_deg: float, frequency_hz: float, reaction_s: float, offset_weight: float, relative: bool) -> None:
    first = load_motion(default_motion_path())
    t = np.arange(0.0, 12.0, 1.0 / first.fps)
    still = Motion(t, np.repeat(first.joints[:1], t.size, axis=0), first.fps, "still", "the first pose, held")
    cfg = EpisodeConfig(disturbances=DISTURBANCE_CHOICES["off"])
    cfg = replace(cfg, safety=replace(cfg.safety, reaction_s=reaction_s, approach_offset_weight=offset_weight),
                  relative=replace(cfg.relative, enabled=relative))
    swing = SwingCommand(amplitude_deg, frequency_hz, cfg.circle.radius, cfg.circle.height)
    rec = run_episode(still, cfg, planner=swing)
    fm = frame_metrics(rec, still)
    sel = (rec.t > 4.0) & (rec.t < 11.5)
    flown = _unwrap_deg(fm.theta_deg)
    flown = flown - 360.0 * np.round((flown[0] - swing.a0) / 360.0)
    lags = np.arange(0.0, 1.0, 0.02)
    dev = [np.mean(np.abs(flown[sel] - np.array([swing.command_deg(x - d) for x in rec.t[sel]]))) for d in lags]
    best = int(np.argmin(dev))
    print(f"command ±{amplitude_deg:g}° at {frequency_hz:g} Hz; guard reaction {reaction_s:g} s, approach offset "
          f"weight {offset_weight:g}; relative sensing "
          f"{'on' if relative else 'off'}: flown ±{np.ptp(flown[sel] - swing.a0) / 2:.1f}° at "
          f"{fm.distance_xy[sel].mean():.2f} m, best lag {lags[best]:.2f} s, then {dev[best]:.1f}° apart on average")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="../shared/data/cmu")
    ap.add_argument("--method", action="append", choices=ORBITING,
                    help="repeatable (default: all three)")
    ap.add_argument("--accel-scale", type=float, default=1.0)
    ap.add_argument("--jerk-scale", type=float, default=1.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--probe", metavar="A,F", help="a still subject and an orbit swing of A deg at F Hz")
    ap.add_argument("--reaction", type=float, default=SafetyConfig().reaction_s, help="--probe: the guard's reaction_s")
    ap.add_argument("--approach-offset-weight", type=float, default=SafetyConfig().approach_offset_weight,
                    help="--probe: the guard's approach_offset_weight")
    ap.add_argument("--no-relative", action="store_true", help="--probe: relative sensing off")
    args = ap.parse_args()
    if args.probe:
        try:
            amplitude, frequency = (float(v) for v in args.probe.split(","))
        except ValueError:
            ap.error(f"--probe: expected A,F (degrees, Hz), got {args.probe!r}")
        probe(amplitude, frequency, args.reaction, args.approach_offset_weight, not args.no_relative)
        return
    methods = args.method or list(ORBITING)
    paths = [str(p) for p in find_motion_files([Path(args.data)])]
    airframe = AirframeLimits()
    table = Table(title=f"commanded vs flown azimuth, {len(paths)} clips, seed 0; flying airframe "
                        f"{airframe.max_accel_xy * args.accel_scale:g} m/s², jerk "
                        f"{airframe.max_jerk_xy * args.jerk_scale:g} m/s³ (planned for {airframe.max_accel_xy:g}, "
                        f"{airframe.max_jerk_xy:g})")
    for col in ("method", "flown", "plan state", "commanded", "best lag", "commanded, best lag", "|flown − commanded|"):
        table.add_column(col, justify="right")
    with ProcessPoolExecutor(args.workers) as ex:
        for method in methods:
            res = list(ex.map(_episode, [(p, method, args.accel_scale, args.jerk_scale) for p in paths]))
            n = sum(r.n for r in res)
            delayed = np.sum([r.delayed for r in res], axis=0) / n
            gap = np.sum([r.gap for r in res], axis=0) / n
            best = int(np.argmin(gap))
            state = sum(r.state for r in res) / n
            table.add_row(method, f"{sum(r.flown for r in res) / n:.1f}°",
                          "—" if np.isnan(state) else f"{state:.1f}°", f"{delayed[0]:.1f}°", f"{DELAYS_S[best]:.1f} s",
                          f"{delayed[best]:.1f}°", f"{gap[best]:.1f}°")
    Console(width=120).print(table)


if __name__ == "__main__":
    main()
