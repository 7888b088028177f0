"""Clips x methods -> Table I rows and JSON (evaluation spec, sections 4-7).

Every clip is parsed once, up front (bad input fails before any work starts), and travels to
the workers as arrays. Each (clip, method) episode is independent and seeded, so episodes run in
parallel worker processes when asked and the result is identical to a serial run.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from dronecine.camera.base import Detector
from dronecine.config import EpisodeConfig
from dronecine.metrics import frame_metrics, pool, summarize
from dronecine.motion import load_motion
from dronecine.records import Summary
from dronecine.sitl import run_clip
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


def evaluate(paths: Sequence[str | Path], methods: Sequence[str], base: EpisodeConfig = EpisodeConfig(),
             workers: int = 1, load_options: dict | None = None,
             on_done: Callable[[dict], None] | None = None) -> dict:
    """Evaluate every clip with every method; returns the JSON-ready result.

    ``load_options`` go to :func:`~dronecine.motion.load_motion` (``fmt``, ``skeleton``,
    ``bvh_map``). ``on_done`` receives each clip row as it completes.
    """
    motions = [load_motion(p, **(load_options or {})) for p in paths]
    return evaluate_motions(motions, methods, base, workers, on_done)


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
    if workers <= 1:
        for k, job in enumerate(jobs):
            results.append(_job(job))
            if on_done:
                on_done(k, results[-1])
        return results, None
    with ProcessPoolExecutor(max_workers=workers) as ex:
        for k, res in enumerate(ex.map(_job, jobs)):
            results.append(res)
            if on_done:
                on_done(k, res)
    return results, None


def offline_limit(motions: Sequence[Motion | Take], cfg: EpisodeConfig) -> dict:
    """The offline limit of every clip: the viewpoint error of the best azimuth path within the
    orbit envelope when the whole clip is known (``planners/offline.py``; the path itself, no
    dynamics), pooled over the clips' camera frames like a Table I row."""
    from dronecine.planners.offline import ERROR_SAMPLE_HZ, plan_offline

    clips, errors, frames = {}, [], []
    for take in motions:
        m = take.lead if isinstance(take, Take) else take  # the solo table films a take's lead
        plan = plan_offline(m, None, cfg.circle, cfg.airframe, cfg.quality)
        clips[m.name] = plan.cost_deg
        errors.append(plan.cost_deg)
        frames.append(int(m.duration * ERROR_SAMPLE_HZ) + 1)
    w = np.asarray(frames, dtype=float)
    return {"viewpoint_error_deg": float(np.dot(errors, w) / w.sum()) if w.size else float("nan"), "clips": clips}


def evaluate_motions(motions: Sequence[Motion | Take], methods: Sequence[str], base: EpisodeConfig = EpisodeConfig(),
                     workers: int = 1, on_done: Callable[[dict], None] | None = None,
                     scheduler: str | None = None) -> dict:
    """:func:`evaluate` for motions already loaded; ``scheduler`` (``local[:N]`` or
    ``tcp://HOST:PORT``) runs the episodes on a Dask cluster instead of ``workers`` processes."""
    jobs = [(motion, replace(base, method=m)) for motion in motions for m in methods]
    rows: list[dict] = []

    def done(k: int, summary: Summary) -> None:
        motion, cfg = jobs[k]
        source = ";".join(motion.sources) if isinstance(motion, Take) else motion.source
        performers = motion.performers if isinstance(motion, Take) else 1
        rows.append({"clip": motion.name, "source": source, "method": cfg.method, **summary.to_dict(),
                     **({"performers": performers} if performers > 1 else {})})
        if on_done:
            on_done(rows[-1])

    summaries, cluster_report = run_episodes(jobs, workers, scheduler, done)
    by_method = {m: pool([s for s, r in zip(summaries, rows, strict=True) if r["method"] == m]).to_dict(with_clips=True)
                 for m in methods}
    config = base.to_dict()
    config.pop("method")
    result = {"methods": by_method, "clips": rows, "config": config, "paper_table_i": PAPER_TABLE_I,
              "offline_limit": offline_limit(motions, base)}
    if cluster_report is not None:
        result["cluster"] = cluster_report
    return result
