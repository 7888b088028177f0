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

from dronecine.camera.detectors import Detector
from dronecine.config import EpisodeConfig
from dronecine.episode import run_episode
from dronecine.metrics import frame_metrics, pool, summarize
from dronecine.motion import load_motion
from dronecine.records import Summary
from dronecine.skeleton import Motion

PAPER_TABLE_I: dict[str, dict[str, float]] = {
    "proposed (paper)": {"screen_error_ratio": 0.182, "viewpoint_error_deg": 23.6},
    "Follow-Me (paper)": {"screen_error_ratio": 0.186, "viewpoint_error_deg": 49.3},
}


def evaluate_motion(motion: Motion, cfg: EpisodeConfig, detector: Detector | None = None) -> Summary:
    """One episode's summary (spec section 4)."""
    rec = run_episode(motion, cfg, detector=detector)
    return summarize(rec, frame_metrics(rec, motion))


def _job(args: tuple[Motion, EpisodeConfig]) -> Summary:
    motion, cfg = args
    return evaluate_motion(motion, cfg)


def _task(motion: Motion, cfg: EpisodeConfig) -> Summary:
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


def evaluate_motions(motions: Sequence[Motion], methods: Sequence[str], base: EpisodeConfig = EpisodeConfig(),
                     workers: int = 1, on_done: Callable[[dict], None] | None = None,
                     scheduler: str | None = None) -> dict:
    """:func:`evaluate` for motions already loaded; ``scheduler`` (``local[:N]`` or
    ``tcp://HOST:PORT``) runs the episodes on a Dask cluster instead of ``workers`` processes."""
    jobs = [(motion, replace(base, method=m)) for motion in motions for m in methods]
    rows: list[dict] = []
    summaries: list[Summary] = []

    def done(job: tuple[Motion, EpisodeConfig], summary: Summary) -> None:
        motion, cfg = job
        summaries.append(summary)
        rows.append({"clip": motion.name, "source": motion.source, "method": cfg.method, **summary.to_dict()})
        if on_done:
            on_done(rows[-1])

    cluster_report = None
    if scheduler is not None:
        from dronecine.cluster import dask_client, run_tasks

        order = {id(m): i for i, m in enumerate(motions)}
        ready: dict[int, Summary] = {}

        def arrived(k: int, summary: Summary) -> None:  # report in job order, as a serial run would
            ready[k] = summary
            while len(rows) in ready:
                done(jobs[len(rows)], ready.pop(len(rows)))

        with dask_client(scheduler) as client:
            _, cluster_report = run_tasks(client, _task, motions, [(order[id(m)], c) for m, c in jobs], arrived)
    elif workers <= 1:
        for job in jobs:
            done(job, _job(job))
    else:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for job, res in zip(jobs, ex.map(_job, jobs), strict=True):
                done(job, res)
    by_method = {m: pool([s for s, r in zip(summaries, rows, strict=True) if r["method"] == m]).to_dict(with_clips=True)
                 for m in methods}
    config = base.to_dict()
    config.pop("method")
    result = {"methods": by_method, "clips": rows, "config": config, "paper_table_i": PAPER_TABLE_I}
    if cluster_report is not None:
        result["cluster"] = cluster_report
    return result
