"""Clips x methods -> Table I rows and JSON (evaluation spec, sections 4-7).

Each (clip, method) episode is independent and seeded, so episodes run in parallel worker
processes when asked and the result is identical to a serial run.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

from dronecine.episode import EpisodeConfig, run_episode
from dronecine.metrics import frame_metrics, pool, summarize
from dronecine.motion import load_motion
from dronecine.skeleton import Motion

PAPER_TABLE_I: dict[str, dict[str, float]] = {
    "proposed (paper)": {"screen_error_ratio": 0.182, "viewpoint_error_deg": 23.6},
    "Follow-Me (paper)": {"screen_error_ratio": 0.186, "viewpoint_error_deg": 49.3},
}


def evaluate_motion(motion: Motion, cfg: EpisodeConfig, detector=None) -> dict:
    """One episode's summary (spec section 4)."""
    rec = run_episode(motion, cfg, detector=detector)
    fm = frame_metrics(rec, motion, cfg.circle, cfg.intrinsics, cfg.quality)
    return {"clip": motion.name, "source": motion.source, "method": cfg.method, **summarize(rec, fm)}


def _job(args: tuple[str, dict, EpisodeConfig]) -> dict:
    path, load_options, cfg = args
    motion = load_motion(path, **load_options)
    return evaluate_motion(motion, cfg)


def evaluate(paths: Sequence[str | Path], methods: Sequence[str], base: EpisodeConfig = EpisodeConfig(),
             workers: int = 1, load_options: dict | None = None,
             on_done: Callable[[dict], None] | None = None) -> dict:
    """Evaluate every clip with every method; returns the JSON-ready result.

    ``load_options`` go to :func:`~dronecine.motion.load_motion` (``fmt``, ``skeleton``,
    ``bvh_map``). Every clip is loaded once up front so that bad input fails before any work
    starts.
    """
    clips = [str(p) for p in paths]
    load_options = load_options or {}
    for p in clips:
        load_motion(p, **load_options)
    jobs = [(p, load_options, replace(base, method=m)) for p in clips for m in methods]
    results: list[dict] = []
    if workers <= 1:
        for job in jobs:
            results.append(_job(job))
            if on_done:
                on_done(results[-1])
    else:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for res in ex.map(_job, jobs):
                results.append(res)
                if on_done:
                    on_done(res)
    by_method = {m: pool([r for r in results if r["method"] == m]) for m in methods}
    for r in results:  # the per-frame lists only served the pooled medians
        for key in [k for k in r if k.startswith("_")]:
            del r[key]
    config = base.to_dict()
    config.pop("method")
    return {"methods": by_method, "clips": results, "config": config,
            "paper_table_i": PAPER_TABLE_I}
