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
  ``REACQUIRE_S``;
* ``separation`` (``--drones N``, a crew flying the case, every drone checked as one is): no two
  drones ever nearer than ``safety.drone_separation`` (2.0 m) by truth (spec v4 section 10).

With ``two`` (``dronecine stress --couples``) every episode films a take of two performers, the
couple protocol (spec v3 section 9), and the clearance invariants are to either of them. The
take is drawn from three kinds: a recorded couple (a folder's ``scenes.json``), a *pair* (a solo
clip danced beside another one, placed 1.0-2.5 m away at a random bearing and turn), or a
*crossing*: the lead's clip, and a second dancer who walks at 0.5-1.5 m/s straight across the
line from the lead to the drone's start (a 0.8-2.2 m in front of the lead), from 3 m to one side
to 3 m to the other, so that one dancer walks between the drone and the other.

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
from dronecine.episode import run_crew
from dronecine.guidance import facing_azimuth
from dronecine.metrics import frame_metrics
from dronecine.planners import PLANNERS
from dronecine.skeleton import Motion, Take, centroid, make_take

KINDS: tuple[str, ...] = ("non-finite", "envelope", "setpoint-clearance", "clearance", "not-reacquired",
                          "separation")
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
    # a second performer (``--couples``): "" none, "couple" a recorded couple (``clip`` indexes the
    # couples), "pair" clip ``partner`` placed beside, "crossing" a dancer walking across
    partner_kind: str = ""
    partner: int = -1
    partner_distance_m: float = 0.0  # pair: from the lead's centroid; crossing: the crossing point ahead
    partner_bearing_deg: float = 0.0  # pair: where round the lead; crossing: the walk's direction (+-90)
    partner_turn_deg: float = 0.0  # pair: the partner's clip turned about its own centroid
    partner_speed: float = 0.0  # crossing: m/s


PARTNER_KINDS: tuple[str, ...] = ("couple", "pair", "crossing")


def draw_case(seed: int, n_clips: int, durations: Sequence[float], methods: Sequence[str],
              couples: Sequence[float] = (), two: bool = False) -> StressCase:
    """One case from ``seed``; with ``two`` a second performer too (``couples``: the recorded
    couples' durations, drawn from as one kind of take among three when there are any)."""
    rng = np.random.default_rng(seed)
    clip = int(rng.integers(n_clips))
    slack = max(durations[clip] - WINDOW_S, 0.0)
    case = StressCase(seed=seed, clip=clip, start_s=float(rng.uniform(0.0, slack)),
                      method=str(methods[int(rng.integers(len(methods)))]), wind_mps=float(rng.uniform(0.0, 8.0)),
                      drift_sigma_m=float(rng.uniform(0.0, 1.5)), dropout=float(rng.uniform(0.0, 0.3)),
                      delay_s=float(rng.uniform(0.0, 0.3)))
    if not two:
        return case
    kinds = PARTNER_KINDS if couples else PARTNER_KINDS[1:]
    kind = str(kinds[int(rng.integers(len(kinds)))])
    if kind == "couple":
        k = int(rng.integers(len(couples)))
        return replace(case, clip=k, start_s=float(rng.uniform(0.0, max(couples[k] - WINDOW_S, 0.0))),
                       partner_kind=kind)
    if kind == "pair":
        return replace(case, partner_kind=kind, partner=int(rng.integers(n_clips)),
                       partner_distance_m=float(rng.uniform(1.0, 2.5)),
                       partner_bearing_deg=float(rng.uniform(-180.0, 180.0)),
                       partner_turn_deg=float(rng.uniform(-180.0, 180.0)))
    return replace(case, partner_kind=kind, partner_distance_m=float(rng.uniform(0.8, 2.2)),
                   partner_bearing_deg=float(rng.choice([-90.0, 90.0])), partner_speed=float(rng.uniform(0.5, 1.5)))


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


def _turned(joints: np.ndarray, about: np.ndarray, deg: float, shift: np.ndarray) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return (joints - about) @ R.T + about + shift


def case_take(case: StressCase, motions: Sequence[Motion], couples: Sequence[Take]) -> Motion | Take:
    """The case's window of its clip, with its second performer (``couples``: the recorded ones)."""
    if case.partner_kind == "couple":
        couple = couples[case.clip]
        lead = window(couple.lead, case.start_s)
        partner = window(couple.performer(1), case.start_s)
        return make_take([lead, partner], name=couple.name)
    lead = window(motions[case.clip], case.start_s)
    if not case.partner_kind:
        return lead
    c0 = centroid(lead.joints[0])
    if case.partner_kind == "pair":
        other = motions[case.partner]
        k = np.minimum(np.arange(len(lead.t)), other.n_frames - 1)  # the partner's clip from its start, held
        joints = other.joints[k]
        a = math.radians(case.partner_bearing_deg)
        spot = c0 + case.partner_distance_m * np.array([math.cos(a), math.sin(a), 0.0])
        own = centroid(joints[0])
        shift = np.array([spot[0] - own[0], spot[1] - own[1], 0.0])
        partner = Motion(lead.t, _turned(joints, np.array([own[0], own[1], 0.0]), case.partner_turn_deg, shift),
                         lead.fps, name=f"{other.name}-beside")
        return make_take([lead, partner], name=f"{lead.name}+{other.name}")
    # crossing: a still pose of the lead's clip (its first), walking across the line to the drone's start
    f = facing_azimuth(lead.joints[0])
    ahead = np.array([math.cos(f), math.sin(f), 0.0])
    side = np.array([-ahead[1], ahead[0], 0.0]) * math.copysign(1.0, case.partner_bearing_deg)
    cross = c0 + case.partner_distance_m * ahead  # where it crosses the line, at half the walk
    walk = case.partner_speed * (lead.t - lead.duration / 2)  # from one side, through the line, to the other
    walk = np.clip(walk, -3.0, 3.0)
    pose = lead.joints[0] - np.array([c0[0], c0[1], 0.0])
    joints = pose[None] + (cross * np.array([1.0, 1.0, 0.0]))[None, None, :] + walk[:, None, None] * side
    partner = Motion(lead.t, joints, lead.fps, name="crossing")
    return make_take([lead, partner], name=f"{lead.name}+crossing")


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


def run_case(args: tuple[StressCase, Motion | Take, str, EpisodeConfig, int]) -> dict:
    """Fly one case (its clip already windowed, a take with its partner) with a crew of
    ``drones``; its parameters, its worst figures over every drone and the invariants broken."""
    case, clip, vehicle, base, drones = args
    cfg = case_config(case, vehicle, base)
    recs = run_crew(clip, cfg, drones)  # one drone: run_episode, value for value
    env = cfg.airframe
    violations: list[str] = []
    worst: dict[str, float] = {"clearance_min_m": math.inf, "setpoint_clearance_min_m": math.inf,
                               "longest_loss_s": 0.0, "projected_max_m": 0.0, "peak_speed_xy": 0.0,
                               "peak_accel_xy": 0.0, "peak_jerk_xy": 0.0, "lost_fraction": 0.0}
    for rec in recs:
        p = rec.reference_peaks
        broken = []
        if not rec.finite:
            broken.append("non-finite")
        if (p.speed_xy > env.max_speed_xy + TOLERANCE or p.accel_xy > env.max_accel_xy + TOLERANCE
                or p.jerk_xy > env.max_jerk_xy * (1 + 1e-3) or p.speed_z > env.max_speed_z + TOLERANCE
                or p.yaw_rate_deg > env.max_yaw_rate_deg + TOLERANCE):
            broken.append("envelope")
        if rec.setpoint_clearance_min < cfg.safety.safe_distance - TOLERANCE:
            broken.append("setpoint-clearance")
        if rec.clearance_min < cfg.safety.breach_clearance:
            broken.append("clearance")
        fm = frame_metrics(rec, clip)
        longest = _longest_run(fm.lost) / cfg.camera_rate
        if longest > REACQUIRE_S:
            broken.append("not-reacquired")
        if rec.separation_min < cfg.safety.drone_separation:
            broken.append("separation")
        violations += [k for k in broken if k not in violations]
        for key, value, better in (("clearance_min_m", rec.clearance_min, min),
                                   ("setpoint_clearance_min_m", rec.setpoint_clearance_min, min),
                                   ("longest_loss_s", longest, max), ("projected_max_m", rec.projected_max, max),
                                   ("peak_speed_xy", p.speed_xy, max), ("peak_accel_xy", p.accel_xy, max),
                                   ("peak_jerk_xy", p.jerk_xy, max), ("lost_fraction", float(fm.lost.mean()), max)):
            worst[key] = float(better(worst[key], value))
    crew = {"drones": drones, "separation_min_m": min(r.separation_min for r in recs)} if drones > 1 else {}
    return {**asdict(case), "clip_name": clip.name, "vehicle": vehicle, "violations": violations, **worst, **crew}


def _longest_run(flags: np.ndarray) -> int:
    best = run = 0
    for f in flags:
        run = run + 1 if f else 0
        best = max(best, run)
    return best


def stress(motions: Sequence[Motion], episodes: int, vehicle: str = "point-mass", seed: int = 0,
           workers: int = 1, methods: Sequence[str] | None = None, replay: int | None = None,
           on_done: Callable[[dict], None] | None = None, base: EpisodeConfig = EpisodeConfig(),
           settings: dict | None = None, couples: Sequence[Take] = (), two: bool = False, drones: int = 1) -> dict:
    """Run the stress episodes (or the one ``replay`` seed) on ``base``, every setting but the
    randomized ones (``settings``: what was changed, for the record); the JSON-ready result.
    ``two`` flies takes of two performers (``couples``: the recorded ones, drawn among them);
    ``drones`` flies each episode with a crew of that many."""
    usable = [m for m in motions if m.duration >= MIN_DURATION_S]
    pairs = [c for c in couples if c.duration >= MIN_DURATION_S] if two else []
    methods = list(methods or PLANNERS.names)
    seeds = [replay] if replay is not None else case_seeds(seed, episodes)
    durations = [m.duration for m in usable]
    cases = [draw_case(s, len(usable), durations, methods, [c.duration for c in pairs], two) for s in seeds]
    jobs = [(c, case_take(c, usable, pairs), vehicle, base, drones) for c in cases]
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
    kinds = KINDS if drones > 1 else tuple(k for k in KINDS if k != "separation")  # one drone: no one to keep from
    by_kind = {k: [r["seed"] for r in results if k in r["violations"]] for k in kinds}
    crew = {"drones": drones, "separation_min_m": min((r["separation_min_m"] for r in results), default=math.inf)} \
        if drones > 1 else {}
    return {"episodes": len(results), "vehicle": vehicle, "seed": seed, "methods": methods, "couples": two, **crew,
            "takes": {k: sum(r["partner_kind"] == k for r in results) for k in PARTNER_KINDS} if two else None,
            "safety": asdict(base.safety), "settings": dict(settings or {}), "config": base.to_dict(),
            "violations": by_kind, "clearance_min_m": min((r["clearance_min_m"] for r in results), default=math.inf),
            "projected_max_m": max((r["projected_max_m"] for r in results), default=0.0),
            "projected_episodes": sum(r["projected_max_m"] > 0 for r in results),
            "cases": results}
