"""``dronecine stress``: randomized episodes with the safety and sanity invariants checked.

Each episode draws, from its own seed, a clip (and a window of it), a method, a disturbance
seed, a mean wind of 0-8 m/s, a drift sigma of 0-1.5 m, a detection dropout of 0-30 % and a
subject-sensor delay of 0-0.3 s, flies it, and checks, over every step of the closed loop:

* ``non-finite``: every commanded and true state is finite;
* ``envelope``: the commanded reference stays within the airframe's speed, acceleration, jerk and
  yaw-rate limits;
* ``setpoint-clearance``: no commanded position nearer than the safe distance to the subject's
  nearest joint, by the drone's relative estimate;
* ``clearance``: the true 3D distance to the nearest true joint never below the breach clearance;
* ``not-reacquired``: every stretch with the subject out of the image (by truth) ends within
  ``REACQUIRE_S``.

The table counts violations by kind with the episode seeds that reproduce them
(``dronecine stress --replay SEED``); the command exits 1 if there is any. ``--set SECTION.NAME=V``
(``--safety NAME=V`` is ``--set safety.NAME=V``) runs with other settings: a candidate default is
stress-tested before it becomes one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace

import numpy as np

from dronecine.compose import MIN_DURATION_S
from dronecine.config import (
    DisturbanceConfig,
    EpisodeConfig,
    SubjectSensorConfig,
)
from dronecine.episode import run_episode
from dronecine.metrics import frame_metrics
from dronecine.planners import PLANNERS
from dronecine.skeleton import Motion

KINDS: tuple[str, ...] = ("non-finite", "envelope", "setpoint-clearance", "clearance", "not-reacquired")
WINDOW_S = 8.0  # s of a clip per episode (the whole clip when shorter)
REACQUIRE_S = 2.0  # s: the longest the subject may stay out of the image
TOLERANCE = 1e-6


@dataclass(frozen=True)
class StressCase:
    """One randomized episode, all drawn from ``seed``."""

    seed: int
    clip: int  # index into the motions
    start_s: float
    method: str
    wind_mps: float
    drift_sigma_m: float
    dropout: float
    delay_s: float


def draw_case(seed: int, n_clips: int, durations: Sequence[float], methods: Sequence[str]) -> StressCase:
    rng = np.random.default_rng(seed)
    clip = int(rng.integers(n_clips))
    slack = max(durations[clip] - WINDOW_S, 0.0)
    return StressCase(seed=seed, clip=clip, start_s=float(rng.uniform(0.0, slack)),
                      method=str(methods[int(rng.integers(len(methods)))]), wind_mps=float(rng.uniform(0.0, 8.0)),
                      drift_sigma_m=float(rng.uniform(0.0, 1.5)), dropout=float(rng.uniform(0.0, 0.3)),
                      delay_s=float(rng.uniform(0.0, 0.3)))


def case_seeds(seed: int, episodes: int) -> list[int]:
    """The episode seeds of a stress run (each reproduces its episode alone)."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(episodes)]


def window(motion: Motion, start_s: float) -> Motion:
    if motion.duration <= WINDOW_S:
        return motion
    k0 = int(np.searchsorted(motion.t, start_s))
    k1 = int(np.searchsorted(motion.t, start_s + WINDOW_S, side="right"))
    t = motion.t[k0:k1] - motion.t[k0]
    return Motion(t=t, joints=motion.joints[k0:k1], fps=motion.fps, name=motion.name, source=motion.source)


def case_config(case: StressCase, vehicle: str, base: EpisodeConfig = EpisodeConfig()) -> EpisodeConfig:
    """``base`` (every setting, ``--set``) with the case's draws: wind, drift, dropout, delay."""
    est = base.disturbances.estimate
    scale = case.drift_sigma_m / est.sigma_horizontal
    disturbances = DisturbanceConfig(
        replace(base.disturbances.wind, mean_speed=case.wind_mps),
        replace(est, sigma_horizontal=case.drift_sigma_m, sigma_vertical=est.sigma_vertical * scale))
    return replace(base, method=case.method, vehicle=vehicle, seed=case.seed, disturbances=disturbances,
                   detection_dropout=case.dropout,
                   subject_sensor=SubjectSensorConfig(delay_s=case.delay_s))


def run_case(args: tuple[StressCase, Motion, str, EpisodeConfig]) -> dict:
    """Fly one case; its parameters, its worst figures and the invariants it broke."""
    case, motion, vehicle, base = args
    clip = window(motion, case.start_s)
    cfg = case_config(case, vehicle, base)
    rec = run_episode(clip, cfg)
    env = cfg.airframe
    p = rec.reference_peaks
    violations = []
    if not rec.finite:
        violations.append("non-finite")
    if (p.speed_xy > env.max_speed_xy + TOLERANCE or p.accel_xy > env.max_accel_xy + TOLERANCE
            or p.jerk_xy > env.max_jerk_xy * (1 + 1e-3) or p.speed_z > env.max_speed_z + TOLERANCE
            or p.yaw_rate_deg > env.max_yaw_rate_deg + TOLERANCE):
        violations.append("envelope")
    if rec.setpoint_clearance_min < cfg.safety.safe_distance - TOLERANCE:
        violations.append("setpoint-clearance")
    if rec.clearance_min < cfg.safety.breach_clearance:
        violations.append("clearance")
    fm = frame_metrics(rec, clip)
    longest = _longest_run(fm.lost) / cfg.camera_rate
    if longest > REACQUIRE_S:
        violations.append("not-reacquired")
    return {**asdict(case), "clip_name": clip.name, "vehicle": vehicle, "violations": violations,
            "clearance_min_m": rec.clearance_min, "setpoint_clearance_min_m": rec.setpoint_clearance_min,
            "longest_loss_s": longest, "projected_max_m": rec.projected_max, "peak_speed_xy": p.speed_xy,
            "peak_accel_xy": p.accel_xy,
            "peak_jerk_xy": p.jerk_xy, "lost_fraction": float(fm.lost.mean())}


def _longest_run(flags: np.ndarray) -> int:
    best = run = 0
    for f in flags:
        run = run + 1 if f else 0
        best = max(best, run)
    return best


def stress(motions: Sequence[Motion], episodes: int, vehicle: str = "point-mass", seed: int = 0,
           workers: int = 1, methods: Sequence[str] | None = None, replay: int | None = None,
           on_done: Callable[[dict], None] | None = None, base: EpisodeConfig = EpisodeConfig(),
           settings: dict | None = None) -> dict:
    """Run the stress episodes (or the one ``replay`` seed) on ``base``, every setting but the
    randomized ones (``settings``: what was changed, for the record); the JSON-ready result."""
    usable = [m for m in motions if m.duration >= MIN_DURATION_S]
    methods = list(methods or PLANNERS.names)
    seeds = [replay] if replay is not None else case_seeds(seed, episodes)
    durations = [m.duration for m in usable]
    cases = [draw_case(s, len(usable), durations, methods) for s in seeds]
    jobs = [(c, usable[c.clip], vehicle, base) for c in cases]
    results: list[dict] = []
    if workers <= 1:
        for job in jobs:
            results.append(run_case(job))
            if on_done:
                on_done(results[-1])
    else:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for res in ex.map(run_case, jobs):
                results.append(res)
                if on_done:
                    on_done(res)
    by_kind = {k: [r["seed"] for r in results if k in r["violations"]] for k in KINDS}
    return {"episodes": len(results), "vehicle": vehicle, "seed": seed, "methods": methods,
            "safety": asdict(base.safety), "settings": dict(settings or {}), "config": base.to_dict(),
            "violations": by_kind, "clearance_min_m": min((r["clearance_min_m"] for r in results), default=math.inf),
            "projected_max_m": max((r["projected_max_m"] for r in results), default=0.0),
            "projected_episodes": sum(r["projected_max_m"] > 0 for r in results),
            "cases": results}
