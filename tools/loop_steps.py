"""The largest centroid step between two frames of a looped stream (``dronecine stream --loop``),
as :mod:`dronecine.motion.looped` plays it and as a plain restart of the clip would (the loop of
before issue 32), at the stream's rate over a given number of loops.

    python tools/loop_steps.py [--rate 30] [--loops 3.5] ../shared/data/cmu
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dronecine.motion import find_takes, load_performance
from dronecine.motion.looped import LoopedMotion
from dronecine.skeleton import centroid


def largest_steps(motion, rate: float, loops: float) -> tuple[float, float]:
    """``(looped, restarted)``: the largest step of the (couple) centroid between two frames."""
    looped = LoopedMotion(motion)
    times = np.arange(0.0, loops * motion.duration, 1.0 / rate)

    def worst(joints_at) -> float:
        c = np.array([centroid(np.asarray(joints_at(t))).reshape(-1, 3).mean(axis=0) for t in times])
        return float(np.linalg.norm(np.diff(c, axis=0), axis=1).max())

    restart = LoopedMotion(motion, blend_s=0.0)  # repeat 0's frames, shown again from the start
    return worst(looped.joints), worst(lambda t: restart.joints(t % motion.duration))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="+", help="motion files or folders (a scenes.json's takes as takes)")
    ap.add_argument("--rate", type=float, default=30.0, help="frames per second sent (default 30)")
    ap.add_argument("--loops", type=float, default=3.5, help="how many times the clip plays (default 3.5: three joins)")
    args = ap.parse_args()
    print(f"{'take':<16} {'looped (m)':>11} {'restarted (m)':>14}")
    for name, files in find_takes([Path(p) for p in args.data]):
        looped, restarted = largest_steps(load_performance(files, name), args.rate, args.loops)
        print(f"{name:<16} {looped:>11.3f} {restarted:>14.3f}", flush=True)


if __name__ == "__main__":
    main()
