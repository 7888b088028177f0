"""``dronecine sweep``: the method's settings over a grid, every combination x clip x seed.

``--grid "period=0.25,0.5,1 alpha=0.3,0.6,0.9"`` names fields of the method's own config
dataclass (``planners/*.py``); a name ``safety.FIELD`` is a field of the safety guard's
:class:`~dronecine.config.SafetyConfig` instead (``safety.route_clearance=1.1,1.3``).
Every episode's summary is cached on disk under a hash of its full configuration and of the
clip's data (``OUT/cache/<hash>.json``), so an interrupted sweep resumes where it stopped and a
repeated one costs nothing. Each setting is pooled over clips and seeds
(every frame weighs the same); the table marks the settings on the Pareto fronts of viewpoint
error against the reference jerk (the method's own smoothness) and against the screen error.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Callable, Sequence
from dataclasses import fields as dataclass_fields
from dataclasses import replace
from pathlib import Path

import numpy as np

from dronecine.config import EpisodeConfig, SafetyConfig
from dronecine.errors import OptionError
from dronecine.evaluate import run_episodes
from dronecine.metrics import pool
from dronecine.output import write_json
from dronecine.planners import PLANNERS
from dronecine.records import DetectionSummary, Summary
from dronecine.skeleton import Motion

SAFETY_PREFIX = "safety."  # a grid name with this prefix is a SafetyConfig field


def parse_grid(text: str) -> dict[str, list[float]]:
    """``"a=1,2 b=0.5"`` -> ``{"a": [1.0, 2.0], "b": [0.5]}`` (a one-line error otherwise)."""
    grid: dict[str, list[float]] = {}
    for item in text.split():
        name, sep, values = item.partition("=")
        if not sep or not name.removeprefix(SAFETY_PREFIX).isidentifier() or not values:
            raise OptionError(f"--grid: expected NAME=V1,V2,... items, got {item!r}")
        try:
            grid[name] = [float(v) for v in values.split(",")]
        except ValueError:
            raise OptionError(f"--grid: {name}: values must be numbers, got {values!r}") from None
    if not grid:
        raise OptionError("--grid: nothing to sweep")
    return grid


def parse_seeds(text: str) -> list[int]:
    """``"0-2"`` or ``"0,3,7"``."""
    try:
        if "-" in text:
            lo, hi = (int(v) for v in text.split("-", 1))
            seeds = list(range(lo, hi + 1))
        else:
            seeds = [int(v) for v in text.split(",")]
    except ValueError:
        raise OptionError(f"--seeds: expected A-B or A,B,C, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise OptionError(f"--seeds: expected non-negative seeds, got {text!r}")
    return seeds


def settings(grid: dict[str, list[float]]) -> list[dict[str, float]]:
    names = list(grid)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(grid[n] for n in names))]


def episode_config(base: EpisodeConfig, method: str, seed: int, combo: dict[str, float]) -> EpisodeConfig:
    """``base`` with the method, the seed and one setting: ``safety.*`` names into the safety
    guard's config, the rest into the method's options."""
    safety = {k.removeprefix(SAFETY_PREFIX): v for k, v in combo.items() if k.startswith(SAFETY_PREFIX)}
    options = {k: v for k, v in combo.items() if not k.startswith(SAFETY_PREFIX)}
    return replace(base, method=method, seed=seed, planner_options=options, safety=replace(base.safety, **safety))


def check_options(methods: Sequence[str], combos: Sequence[dict], base: EpisodeConfig) -> None:
    """Every setting builds a planner of every method (unknown or bad options fail first)."""
    fields = {f.name for f in dataclass_fields(SafetyConfig)}
    for name in (combos[0] if combos else {}):  # every setting names the same grid
        if name.startswith(SAFETY_PREFIX) and name.removeprefix(SAFETY_PREFIX) not in fields:
            raise OptionError(f"--grid: {name} is not a safety setting (known: {', '.join(sorted(fields))})")
    for method in methods:
        for combo in combos:
            try:
                cfg = episode_config(base, method, 0, combo)
            except ValueError as exc:  # a safety setting out of its range
                raise OptionError(f"--grid: {exc}") from None
            try:
                PLANNERS[method](cfg.planner_options, cfg.airframe, cfg.safety, cfg.circle)
            except (TypeError, ValueError) as exc:
                raise OptionError(f"--grid: method {method} does not take {cfg.planner_options} ({exc})") from None


def clip_digest(motion: Motion) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(motion.t).tobytes())
    h.update(np.ascontiguousarray(motion.joints).tobytes())
    return h.hexdigest()[:16]


def cache_key(cfg: EpisodeConfig, digest: str) -> str:
    text = json.dumps({"config": cfg.to_dict(), "clip": digest}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _summary_from(d: dict) -> Summary:
    det = d.pop("detection", None)
    if det is not None:
        det = DetectionSummary(**{**det, "center_errors_px": np.asarray(det["center_errors_px"]),
                                  "ious": np.asarray(det["ious"])})
    return Summary(**d, detection=det)


def _summary_to(s: Summary) -> dict:
    d = s.to_dict(with_clips=True)
    for key in ("no_mask_fraction", "held_by_colour_fraction", "mask_iou_mean", "mask_center_error_median_px"):
        d.pop(key, None)
    if s.detection is not None:
        det = s.detection
        d["detection"] = {
            "no_mask_fraction": det.no_mask_fraction, "held_by_colour_fraction": det.held_by_colour_fraction,
            "mask_iou_mean": det.mask_iou_mean, "mask_center_error_median_px": det.mask_center_error_median_px,
            "center_errors_px": det.center_errors_px.tolist(), "ious": det.ious.tolist()}
    return d


def pareto(points: np.ndarray) -> np.ndarray:
    """``(n, 2)`` points to minimize both: True where no other point is at least as good in both
    and better in one."""
    keep = np.ones(len(points), bool)
    for i, p in enumerate(points):
        others = np.delete(points, i, axis=0)
        if np.any(np.all(others <= p, axis=1) & np.any(others < p, axis=1)):
            keep[i] = False
    return keep


def sweep(motions: Sequence[Motion], methods: Sequence[str], grid: dict[str, list[float]], seeds: Sequence[int],
          out: str | Path, base: EpisodeConfig = EpisodeConfig(), workers: int = 1, scheduler: str | None = None,
          on_done: Callable[[bool], None] | None = None) -> dict:
    """Run (or read from the cache) every episode; the JSON-ready result (also written to OUT)."""
    combos = settings(grid)
    check_options(methods, combos, base)
    cache = Path(out) / "cache"
    cache.mkdir(parents=True, exist_ok=True)
    digests = [clip_digest(m) for m in motions]
    cells = [(method, combo, seed, k) for method in methods for combo in combos for seed in seeds
             for k in range(len(motions))]
    configs = [episode_config(base, method, seed, combo) for method, combo, seed, _ in cells]
    keys = [cache_key(cfg, digests[k]) for cfg, (_, _, _, k) in zip(configs, cells, strict=True)]
    summaries: list[Summary | None] = [None] * len(cells)
    todo = []
    for i, key in enumerate(keys):
        path = cache / f"{key}.json"
        if path.exists():
            summaries[i] = _summary_from(json.loads(path.read_text()))
            if on_done:
                on_done(True)
        else:
            todo.append(i)

    def finished(j: int, summary: Summary) -> None:
        i = todo[j]
        summaries[i] = summary
        write_json(_summary_to(summary), cache / f"{keys[i]}.json")  # atomic: an interrupted run leaves no half file
        if on_done:
            on_done(False)

    run_episodes([(motions[cells[i][3]], configs[i]) for i in todo], workers, scheduler, finished)
    rows = []
    for method in methods:
        for combo in combos:
            group = [s for s, (m, c, _, _) in zip(summaries, cells, strict=True) if m == method and c == combo]
            p = pool([s for s in group if s is not None])
            rows.append({"method": method, "settings": combo, **p.to_dict(with_clips=True)})
    for a, b in (("viewpoint_error_deg", "reference_jerk_sq"), ("viewpoint_error_deg", "screen_error_ratio")):
        front = pareto(np.array([[r[a], r[b]] for r in rows]))
        for r, f in zip(rows, front, strict=True):
            r[f"pareto_{b}"] = bool(f)
    result = {"grid": grid, "methods": list(methods), "seeds": list(seeds), "clips": [m.name for m in motions],
              "episodes": len(cells), "cached": len(cells) - len(todo), "rows": rows,
              "config": base.to_dict()}
    write_json(result, Path(out) / "sweep.json")
    return result
