"""``dronecine bench``: planning-cycle time and episode simulation speed, per vehicle model.

Speed is measured here, by a command, never by a timed unit test.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from dronecine.episode import EpisodeConfig, run_episode, start_pose
from dronecine.planners import METHODS, make_planner
from dronecine.planners.base import Observation
from dronecine.report import console
from dronecine.skeleton import Motion
from dronecine.vehicles import VEHICLES
from dronecine.vehicles.base import VehicleState


def planning_cycle_times(motion: Motion, method: str, cycles: int = 200) -> np.ndarray:
    """Seconds per ``plan()`` call over ``cycles`` calls spread across the clip."""
    cfg = EpisodeConfig()
    planner = make_planner(method, cfg.envelope, cfg.circle)
    pos, yaw, _ = start_pose(motion, cfg.circle)
    own = VehicleState(0.0, pos, np.zeros(3), yaw)
    planner.reset(Observation(0.0, motion.joints[0], own))
    times = np.linspace(0.0, motion.duration, cycles)
    out = np.empty(cycles)
    for i, t in enumerate(times):
        obs = Observation(float(t), motion.joints[motion.frame_at(t)], own)
        planner.observe(obs)
        t0 = time.perf_counter()
        planner.plan(obs)
        out[i] = time.perf_counter() - t0
    return out


def run_benchmark(motion: Motion) -> dict:
    result: dict = {"clip": motion.name, "duration_s": motion.duration, "planning_cycle_ms": {}, "episode": {}}
    for method in METHODS:
        dt = planning_cycle_times(motion, method)
        result["planning_cycle_ms"][method] = {"median": float(np.median(dt) * 1e3),
                                               "p95": float(np.percentile(dt, 95) * 1e3)}
    for vehicle in VEHICLES:
        cfg = replace(EpisodeConfig(), vehicle=vehicle, method="paper")
        t0 = time.perf_counter()
        rec = run_episode(motion, cfg)
        wall = time.perf_counter() - t0
        result["episode"][vehicle] = {"wall_s": wall, "x_real_time": motion.duration / wall,
                                      "sim_steps": rec.sim_steps, "us_per_step": wall / rec.sim_steps * 1e6}
    _print(result)
    return result


def _print(result: dict) -> None:
    from rich.table import Table

    t = Table(title=f"Planning cycle — {result['clip']}")
    t.add_column("method")
    t.add_column("median (ms)", justify="right")
    t.add_column("95th pct (ms)", justify="right")
    for m, v in result["planning_cycle_ms"].items():
        t.add_row(m, f"{v['median']:.3f}", f"{v['p95']:.3f}")
    console.print(t)
    t = Table(title=f"Episode simulation — {result['clip']} ({result['duration_s']:.1f} s), method paper")
    for col in ("vehicle", "wall (s)", "x real time", "µs / step"):
        t.add_column(col, justify="right" if col != "vehicle" else "left")
    for v, r in result["episode"].items():
        t.add_row(v, f"{r['wall_s']:.2f}", f"{r['x_real_time']:.1f}", f"{r['us_per_step']:.0f}")
    console.print(t)
