"""Clips x methods -> Table I rows and JSON (evaluation spec, sections 4-7).

Every clip is parsed once, up front (bad input fails before any work starts), and travels to
the workers as arrays. Each (clip, method) episode is independent and seeded, so episodes run in
parallel worker processes when asked and the result is identical to a serial run.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from dronecine.camera.base import Detector
from dronecine.config import EpisodeConfig
from dronecine.metrics import frame_metrics, pool, summarize
from dronecine.motion import load_motion
from dronecine.records import Summary
from dronecine.sitl_episode import run_clip
from dronecine.skeleton import Motion, Take

PAPER_TABLE_I: dict[str, dict[str, float]] = {
    "proposed (paper)": {"screen_error_ratio": 0.182, "viewpoint_error_deg": 23.6},
    "Follow-Me (paper)": {"screen_error_ratio": 0.186, "viewpoint_error_deg": 49.3},
}


def evaluate_motion(motion: Motion | Take, cfg: EpisodeConfig, detector: Detector | None = None) -> Summary:
    """One episode's summary (spec section 4)."""
    rec = run_clip(motion, cfg, detector=detector)
    return summarize(rec, frame_metrics(rec, motion))


def _job(args: tuple[Motion | Take, EpisodeConfig]) -> Summary:
    motion, cfg = args
    return evaluate_motion(motion, cfg)


def _task(motion: Motion | Take, cfg: EpisodeConfig) -> Summary:
    """One episode as a Dask task (the motion is scattered to the workers once)."""
    return evaluate_motion(motion, cfg)


def evaluate_crew(motion: Motion | Take, cfg: EpisodeConfig, drones: int) -> dict:
    """One take flown by a crew of ``drones``: its crew figures (spec v4 section 10) and each
    drone's own summary (``per_drone``), without the per-frame programme."""
    from dronecine.editing import crew_summary
    from dronecine.episode import run_crew

    recs = run_crew(motion, cfg, drones)
    crew = crew_summary(recs, motion)
    fms = crew.pop("programme")["frame_metrics"]
    crew["per_drone"] = [summarize(r, f).to_dict() for r, f in zip(recs, fms, strict=True)]
    return crew


def _crew_job(args: tuple[Motion | Take, EpisodeConfig, int]) -> dict:
    return evaluate_crew(*args)


def run_crews(jobs: Sequence[tuple[Motion | Take, EpisodeConfig, int]], workers: int = 1,
              on_done: Callable[[int, dict], None] | None = None) -> list[dict]:
    """Every ``(take, config, drones)`` crew's figures, in job order, serially or on ``workers`` processes."""
    return _in_order(_crew_job, jobs, workers, on_done)


def _in_order(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int,
              on_done: Callable[[int, Any], None] | None) -> list:
    """``fn`` of every job, in job order, serially or on ``workers`` processes; ``on_done(k, result)``
    in job order too."""
    results: list = []
    if workers <= 1:
        for k, job in enumerate(jobs):
            results.append(fn(job))
            if on_done:
                on_done(k, results[-1])
        return results
    with ProcessPoolExecutor(max_workers=workers) as ex:
        for k, res in enumerate(ex.map(fn, jobs)):
            results.append(res)
            if on_done:
                on_done(k, res)
    return results


def evaluate_crews(motions: Sequence[Motion | Take], methods: Sequence[str], drones: int,
                   base: EpisodeConfig = EpisodeConfig(), workers: int = 1,
                   on_done: Callable[[dict], None] | None = None) -> dict:
    """Every take flown by a crew of ``drones`` with every method, the solo protocol (its lead
    filmed) as Table I's: ``{"drones", "methods": {M: pooled}, "takes": [...]}``; the couples'
    takes (several performers, the couple filmed) under ``"couples"`` the same way."""
    from dronecine.editing import pool_crew

    solo = replace(base, subject="lead")
    jobs = [(m, replace(solo, method=method), drones) for m in motions for method in methods]
    pairs = couples_of(motions)
    jobs += [(t, replace(base, method=method, subject="couple"), drones) for t in pairs for method in methods]
    rows: list[dict] = []

    def done(k: int, crew: dict) -> None:
        motion, cfg, _ = jobs[k]
        row = {"take": motion.name, "source": motion.source, "method": cfg.method,
               **({"couple": True} if cfg.subject == "couple" else {}), **crew}
        rows.append(row)
        if on_done:
            on_done(row)

    run_crews(jobs, workers, done)
    solo_rows = [r for r in rows if not r.get("couple")]
    pair_rows = [r for r in rows if r.get("couple")]

    def pooled(rs: list[dict]) -> dict:
        return {m: pool_crew([r for r in rs if r["method"] == m]) for m in methods if any(r["method"] == m for r in rs)}

    out = {"drones": drones, "methods": pooled(solo_rows), "takes": solo_rows}
    if pair_rows:
        out["couples"] = {"methods": pooled(pair_rows), "takes": pair_rows}
    return out


def evaluate(paths: Sequence[str | Path], methods: Sequence[str], base: EpisodeConfig = EpisodeConfig(),
             workers: int = 1, load_options: dict | None = None,
             on_done: Callable[[dict], None] | None = None) -> dict:
    """Evaluate every clip with every method; returns the JSON-ready result.

    ``load_options`` go to :func:`~dronecine.motion.load_motion` (``fmt``, ``skeleton``,
    ``bvh_map``). ``on_done`` receives each clip row as it completes.
    """
    motions = [load_motion(p, **(load_options or {})) for p in paths]
    return evaluate_motions(motions, methods, base, workers, on_done)


@dataclass
class _TakeTask:
    """One task of :func:`run_takes`: episodes of one take (``jobs``: their indices and configs)
    and its offline plans (``plans``: their indices, configs and couple flags)."""

    motion: Motion | Take
    jobs: list[tuple[int, EpisodeConfig]] = field(default_factory=list)
    plans: list[tuple[int, EpisodeConfig, bool]] = field(default_factory=list)

    @property
    def cost(self) -> float:
        """Rough work, for the order only: a couple's episodes and maps weigh more."""
        frames = len(self.motion.t)
        couple = isinstance(self.motion, Take) and self.motion.performers > 1
        return frames * (len(self.jobs) * (2.0 if couple else 1.0) + (6.0 if couple else 0.0) + len(self.plans))


def _take_work(task: _TakeTask) -> tuple[list[Summary], list[tuple[str, float, int]]]:
    """A take's episodes (their summaries), then its offline plans: in one process, where they
    share its disturbance draws and its kept true maps (the offline plan samples the frames the
    episodes were measured at)."""
    summaries = [evaluate_motion(task.motion, cfg) for _, cfg in task.jobs]
    return summaries, [_offline_plan((task.motion, cfg, couple)) for _, cfg, couple in task.plans]


def run_takes(jobs: Sequence[tuple[Motion | Take, EpisodeConfig]], offline: Sequence[tuple[Motion | Take,
              EpisodeConfig, bool]], workers: int,
              on_done: Callable[[int, Summary], None] | None = None) -> tuple[list[Summary], list]:
    """Every episode of ``jobs`` and every offline plan of ``offline`` on ``workers`` processes:
    the episodes of one take (its consecutive jobs) as one task with the take's offline plan of the
    same subject, so that its methods and its plan share the take's disturbance draws and true
    quality maps (``viewpoint.kept_quality_maps``; a couple's cost seconds); the largest tasks first
    (a couple's before a solo take's, longer takes first), so that no worker is left with a long
    one at the end. ``on_done(k, summary)`` as each take's episodes come back (in the order they
    finish); both lists are returned in the order given."""
    tasks: list[_TakeTask] = []
    for k, (motion, cfg) in enumerate(jobs):
        if not tasks or tasks[-1].motion is not motion or tasks[-1].jobs[-1][1].subject != cfg.subject:
            tasks.append(_TakeTask(motion))
        tasks[-1].jobs.append((k, cfg))
    for k, (motion, cfg, couple) in enumerate(offline):
        subject = "couple" if couple else "lead"
        home = next((t for t in tasks if t.motion is motion and t.jobs and t.jobs[0][1].subject == subject), None)
        if home is None:
            home = _TakeTask(motion)
            tasks.append(home)
        home.plans.append((k, cfg, couple))
    summaries: list[Summary | None] = [None] * len(jobs)
    plans: list = [None] * len(offline)
    with ProcessPoolExecutor(max_workers=workers) as ex:
        futures = {ex.submit(_take_work, task): task for task in sorted(tasks, key=lambda t: -t.cost)}
        for fut in as_completed(futures):
            task = futures[fut]
            done, planned = fut.result()
            for (k, _, _), plan in zip(task.plans, planned, strict=True):
                plans[k] = plan
            for (k, _), summary in zip(task.jobs, done, strict=True):
                summaries[k] = summary
                if on_done:
                    on_done(k, summary)
    assert all(s is not None for s in summaries)
    return summaries, plans  # type: ignore[return-value]


def run_episodes(jobs: Sequence[tuple[Motion | Take, EpisodeConfig]], workers: int = 1, scheduler: str | None = None,
                 on_done: Callable[[int, Summary], None] | None = None) -> tuple[list[Summary], dict | None]:
    """Every ``(motion, config)`` episode's summary, in job order: serially, on ``workers``
    processes, or on a Dask cluster (``scheduler``); ``on_done(k, summary)`` in job order too.
    The second value is the cluster's report (None off a cluster)."""
    results: list[Summary] = []
    if not jobs:  # e.g. a sweep whose every episode is cached: no cluster to start
        return results, None
    if scheduler is not None:
        from dronecine.cluster import dask_client, run_tasks

        motions: list[Motion | Take] = []
        index: dict[int, int] = {}
        for m, _ in jobs:
            if id(m) not in index:
                index[id(m)] = len(motions)
                motions.append(m)
        ready: dict[int, Summary] = {}

        def arrived(k: int, summary: Summary) -> None:  # report in job order, as a serial run would
            ready[k] = summary
            while len(results) in ready:
                results.append(ready.pop(len(results)))
                if on_done:
                    on_done(len(results) - 1, results[-1])

        with dask_client(scheduler) as client:
            _, report = run_tasks(client, _task, motions, [(index[id(m)], c) for m, c in jobs], arrived)
        return results, report
    return _in_order(_job, jobs, workers, on_done), None


def _offline_plan(args: tuple[Motion | Take, EpisodeConfig, bool]) -> tuple[str, float, int]:
    """One take's offline plan from the episode's start pose: (its name, its cost, its frames)."""
    from dronecine.planners.offline import ERROR_SAMPLE_HZ, plan_offline
    from dronecine.start_pose import start_azimuth_deg, start_pose

    take, cfg, couple = args
    m: Motion | Take = take.lead if isinstance(take, Take) and not couple else take
    lead = take.lead if isinstance(take, Take) else take
    others = take.joints[0, 1:] if isinstance(take, Take) and take.performers > 1 else None
    # where the episode starts (a take's start turns clear of the partners: episode.start_pose)
    pos, _, _ = start_pose(lead, cfg.circle, others, cfg.safety.keep_out_radius, couple)
    plan = plan_offline(m, start_azimuth_deg(pos, take, couple), cfg.circle, cfg.airframe, cfg.quality)
    return m.name, plan.cost_deg, int(m.duration * ERROR_SAMPLE_HZ) + 1


def _pooled_limit(plans: Sequence[tuple[str, float, int]]) -> dict:
    w = np.asarray([f for _, _, f in plans], dtype=float)
    errors = [c for _, c, _ in plans]
    return {"viewpoint_error_deg": float(np.dot(errors, w) / w.sum()) if w.size else float("nan"),
            "clips": {name: cost for name, cost, _ in plans}}


def offline_limit(motions: Sequence[Motion | Take], cfg: EpisodeConfig, couple: bool = False,
                  workers: int = 1) -> dict:
    """The offline limit of every clip: the viewpoint error of the best azimuth path within the
    orbit envelope when the whole clip is known (``planners/offline.py``; the path itself, no
    dynamics), from the episode's start pose, pooled over the clips' camera frames like a Table I
    row. The solo table's limit is its lead's; ``couple`` gives a take's couple limit (spec v3
    section 9), round the couple centroid. ``workers``: the takes planned on that many processes."""
    return _pooled_limit(_in_order(_offline_plan, [(m, cfg, couple) for m in motions], workers, None))


COMPARED = ("screen_error_ratio", "viewpoint_error_deg", "quality_ratio", "lost_fraction", "framed_fraction",
            "both_framed_fraction", "occluded_fraction", "jerk_sq", "reference_jerk_sq", "clearance_min_m",
            "safety_breaches", "min_distance_m", "mean_distance_m", "mean_abs_yaw_rate_deg")


def compare_results(result: dict, other: dict) -> dict:
    """``other`` (the same clips, methods and seed on another vehicle) beside ``result``: its pooled
    rows, its rows per clip, and per method and metric the difference ``result - other`` and the
    ratio ``result / other``; the couples table (``couples``) the same way where both have one."""
    def per_method(ours: dict, theirs_all: dict) -> dict:
        diff: dict = {}
        for method, row in ours.items():
            theirs = theirs_all.get(method)
            if theirs is None:
                continue
            diff[method] = {k: {"difference": row[k] - theirs[k],
                                "ratio": row[k] / theirs[k] if theirs[k] else None} for k in COMPARED if k in row}
        return diff

    out = {"vehicle": other["config"]["vehicle"], "methods": other["methods"], "clips": other["clips"],
           "per_method": per_method(result["methods"], other["methods"])}
    if "couples" in result and "couples" in other:
        out["couples"] = {"methods": other["couples"]["methods"], "takes": other["couples"]["takes"],
                          "per_method": per_method(result["couples"]["methods"], other["couples"]["methods"])}
    return out


BASELINE_OF = {"paper": "paper-lead"}  # the couples table flies each method's blind-to-the-partner twin beside it


def couple_methods(methods: Sequence[str]) -> list[str]:
    """The couples table's methods: ``methods``, with ``paper-lead`` after ``paper``."""
    out: list[str] = []
    for m in methods:
        out += [m] + ([BASELINE_OF[m]] if m in BASELINE_OF and BASELINE_OF[m] not in methods else [])
    return list(dict.fromkeys(out))


def couples_of(motions: Sequence[Motion | Take]) -> list[Take]:
    """The takes of several performers among ``motions``."""
    return [m for m in motions if isinstance(m, Take) and m.performers > 1]


def evaluate_motions(motions: Sequence[Motion | Take], methods: Sequence[str], base: EpisodeConfig = EpisodeConfig(),
                     workers: int = 1, on_done: Callable[[dict], None] | None = None,
                     scheduler: str | None = None, couples: bool = True) -> dict:
    """:func:`evaluate` for motions already loaded; ``scheduler`` (``local[:N]`` or
    ``tcp://HOST:PORT``) runs the episodes on a Dask cluster instead of ``workers`` processes.

    Two tables (spec v3 section 9). The solo Table I (``methods``, ``clips``) has one row per
    take, its lead filmed (``subject`` "lead"), the clearance to anyone. With ``couples`` and takes
    of several performers among ``motions``, the couples table (``couples``: ``methods`` pooled,
    ``takes`` per take and method, ``offline_limit``) films each couple as a couple, with
    ``paper-lead`` beside ``paper``; every episode of both runs in the same pool."""
    solo = replace(base, subject="lead")
    jobs = [(motion, replace(solo, method=m)) for motion in motions for m in methods]
    pairs = couples_of(motions) if couples else []
    pair_methods = couple_methods(methods)
    jobs += [(take, replace(base, method=m, subject="couple")) for take in pairs for m in pair_methods]
    # the offline limits of the solo table and of the couples
    offline = [(m, base, False) for m in motions] + [(p, base, True) for p in pairs]

    def row_of(k: int, summary: Summary) -> dict:
        motion, cfg = jobs[k]
        performers = motion.performers if isinstance(motion, Take) else 1
        return {"clip": motion.name, "source": motion.source, "method": cfg.method, **summary.to_dict(),
                **({"performers": performers} if performers > 1 else {})}

    def done(k: int, summary: Summary) -> None:
        if on_done:
            row = row_of(k, summary)
            on_done(row if jobs[k][1].subject == "lead" else {**row, "couple": True})

    cluster_report = None
    if workers > 1 and scheduler is None:
        summaries, plans = run_takes(jobs, offline, workers, done)
    else:
        summaries, cluster_report = run_episodes(jobs, workers, scheduler, done)
        plans = _in_order(_offline_plan, offline, 1, None)
    every = [row_of(k, s) for k, s in enumerate(summaries)]
    n_solo = len(motions) * len(methods)
    rows, pair_rows = every[:n_solo], every[n_solo:]
    solo_summaries, pair_summaries = summaries[:n_solo], summaries[n_solo:]

    def pooled(ss: list[Summary], rs: list[dict], names: Sequence[str]) -> dict:
        return {m: pool([s for s, r in zip(ss, rs, strict=True) if r["method"] == m]).to_dict(with_clips=True)
                for m in names}

    config = base.to_dict()
    config.pop("method")
    config.pop("subject")
    result = {"methods": pooled(solo_summaries, rows, methods), "clips": rows, "config": config,
              "paper_table_i": PAPER_TABLE_I, "offline_limit": _pooled_limit(plans[:len(motions)])}
    if pairs:
        result["couples"] = {"methods": pooled(pair_summaries, pair_rows, pair_methods), "takes": pair_rows,
                             "offline_limit": _pooled_limit(plans[len(motions):])}
    if cluster_report is not None:
        result["cluster"] = cluster_report
    return result
