"""``dronecine sweep``: the method's settings over a grid, every combination x clip x seed.

``--grid "period=0.25,0.5,1 alpha=0.3,0.6,0.9"`` names fields of the method's own config
dataclass (``planners/*.py``); a name ``SECTION.FIELD`` is any other setting, as ``--set`` spells
it (``safety.route_clearance=1.1,1.3``, ``airframe.max_accel_xy=3,6``): one parser serves both.
Every episode's summary is cached on disk under a hash of its full configuration and of the
clip's data (``OUT/cache/<hash>.json``), so an interrupted sweep resumes where it stopped and a
repeated one costs nothing. Each setting is pooled over clips and seeds
(every frame weighs the same); the table marks the settings on the Pareto fronts of viewpoint
error against the reference jerk (the method's own smoothness) and against the screen error.

With ``--drones N`` every cell is a crew's take (spec v4 section 10), cached the same way, pooled
as the crew's figures; the fronts are then of the cut's and the edit's viewpoint error against
the share of camera frames with another drone in view.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from dronecine.compose import build_planner
from dronecine.config import EpisodeConfig
from dronecine.errors import OptionError
from dronecine.evaluate import run_episodes
from dronecine.metrics import pool
from dronecine.output import write_json
from dronecine.records import DetectionSummary, Summary
from dronecine.settings import PLANNER, apply_settings, parse_value
from dronecine.skeleton import Motion


def parse_grid(text: str) -> dict[str, list]:
    """``"period=0.25,0.5 safety.route_clearance=1.2,1.4"`` -> ``{"period": [0.25, 0.5], ...}``: the
    names and values ``--set`` takes (:mod:`dronecine.settings`), several values each; a bare name
    is a field of the method's own config (``planner.NAME``). Numbers are read as floats (the
    field's type is restored when the planner is built), so a grid's cache keys do not depend on
    how a value was spelt."""
    grid: dict[str, list] = {}
    for item in text.split():
        name, sep, values = item.partition("=")
        if not sep or not values or not all(part.isidentifier() for part in name.split(".")) or name.count(".") > 1:
            raise OptionError(f"--grid: expected NAME=V1,V2,... items (NAME a method setting or SECTION.NAME), "
                              f"got {item!r}")
        parsed = [parse_value(v) for v in values.split(",")]
        grid[name] = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in parsed]
    if not grid:
        raise OptionError("--grid: nothing to sweep")
    return grid


def setting_name(name: str) -> str:
    """A grid name as ``--set`` spells it."""
    return name if "." in name else f"{PLANNER}.{name}"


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


def settings(grid: dict[str, list]) -> list[dict]:
    names = list(grid)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(grid[n] for n in names))]


def episode_config(base: EpisodeConfig, method: str, seed: int, combo: dict) -> EpisodeConfig:
    """``base`` with the method, the seed and one setting of the grid (:func:`apply_settings`)."""
    return apply_settings(replace(base, method=method, seed=seed), {setting_name(k): v for k, v in combo.items()})


def check_options(methods: Sequence[str], combos: Sequence[dict], base: EpisodeConfig,
                  motion: Motion | None = None) -> None:
    """Every setting builds a planner of every method (unknown or bad settings fail first, in one
    line naming the setting)."""
    for method in methods:
        for combo in combos:
            try:
                build_planner(episode_config(base, method, 0, combo), motion)
            except OptionError as exc:
                raise OptionError(f"--grid: {exc}") from None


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


def _cached(cache: Path, keys: list[str], load: Callable[[dict], Any], dump: Callable[[Any], dict],
            on_done: Callable[[bool], None] | None) -> tuple[list, list[int], Callable[[int, Any], None]]:
    """Every cell's result read from ``cache`` where it is there (``load``), the cells still to run,
    and what stores the ``j``-th of those when it arrives (``dump``: atomic, so an interrupted run
    leaves no half file)."""
    results: list = [None] * len(keys)
    todo = []
    for i, key in enumerate(keys):
        path = cache / f"{key}.json"
        if path.exists():
            results[i] = load(json.loads(path.read_text()))
            if on_done:
                on_done(True)
        else:
            todo.append(i)

    def finished(j: int, result: Any) -> None:
        i = todo[j]
        results[i] = result
        write_json(dump(result), cache / f"{keys[i]}.json")
        if on_done:
            on_done(False)

    return results, todo, finished


def _crew_sweep(motions: Sequence[Motion], methods: Sequence[str], grid: dict[str, list], seeds: Sequence[int],
                out: str | Path, base: EpisodeConfig, workers: int, on_done: Callable[[bool], None] | None,
                drones: int, combos: list[dict], cells: list, configs: list[EpisodeConfig], keys: list[str]) -> dict:
    """:func:`sweep` for crews: each cell's crew figures, cached, pooled per setting."""
    from dronecine.editing import pool_crew
    from dronecine.evaluate import run_crews

    crews, todo, finished = _cached(Path(out) / "cache", keys, lambda d: d, lambda c: c, on_done)
    run_crews([(motions[cells[i][3]], configs[i], drones) for i in todo], workers, finished)
    rows = []
    for method in methods:
        for combo in combos:
            group = [c for c, (m, s, _, _) in zip(crews, cells, strict=True) if m == method and s == combo]
            rows.append({"method": method, "settings": combo, **pool_crew([c for c in group if c is not None])})
    for a in ("cut_viewpoint_error_deg", "edit_viewpoint_error_deg"):
        front = pareto(np.array([[r[a], r["drone_in_view_fraction"]] for r in rows]))
        for r, f in zip(rows, front, strict=True):
            r[f"pareto_{a}"] = bool(f)
    result = {"grid": grid, "methods": list(methods), "seeds": list(seeds), "clips": [m.name for m in motions],
              "drones": drones, "episodes": len(cells), "cached": len(cells) - len(todo), "rows": rows,
              "config": base.to_dict()}
    write_json(result, Path(out) / "sweep.json")
    return result


def pareto(points: np.ndarray) -> np.ndarray:
    """``(n, 2)`` points to minimize both: True where no other point is at least as good in both
    and better in one."""
    keep = np.ones(len(points), bool)
    for i, p in enumerate(points):
        others = np.delete(points, i, axis=0)
        if np.any(np.all(others <= p, axis=1) & np.any(others < p, axis=1)):
            keep[i] = False
    return keep


def sweep(motions: Sequence[Motion], methods: Sequence[str], grid: dict[str, list], seeds: Sequence[int],
          out: str | Path, base: EpisodeConfig = EpisodeConfig(), workers: int = 1, scheduler: str | None = None,
          on_done: Callable[[bool], None] | None = None, drones: int = 1) -> dict:
    """Run (or read from the cache) every episode (a crew's take with ``drones`` > 1); the
    JSON-ready result (also written to OUT)."""
    combos = settings(grid)
    check_options(methods, combos, base, motions[0] if motions else None)
    cache = Path(out) / "cache"
    cache.mkdir(parents=True, exist_ok=True)
    digests = [clip_digest(m) for m in motions]
    cells = [(method, combo, seed, k) for method in methods for combo in combos for seed in seeds
             for k in range(len(motions))]
    configs = [episode_config(base, method, seed, combo) for method, combo, seed, _ in cells]
    keys = [cache_key(cfg, digests[k] if drones == 1 else f"{digests[k]}-crew{drones}")
            for cfg, (_, _, _, k) in zip(configs, cells, strict=True)]
    if drones > 1:
        return _crew_sweep(motions, methods, grid, seeds, out, base, workers, on_done, drones, combos, cells, configs,
                           keys)
    summaries, todo, finished = _cached(cache, keys, _summary_from, _summary_to, on_done)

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
