"""Where `predictive` loses: fly it with parts of its expected error replaced by the truth.

`predictive` plans on E[e_k(θ)] = P_k · e_moving,k(θ) + (1 − P_k) · e_still,k(θ) over its horizon
(src/dronecine/planners/predictive.py). This script flies the 15 CMU clips (seed 0, the default
protocol) with each of the three parts taken either from the planner's causal model or from the
clip's own future (the metric's maps at t + τ_k, which no causal planner has):

    P  the probability that the metric's rule calls the subject moving at t + τ_k
    M  the moving error (against the velocity-perpendicular optimum at t + τ_k)
    S  the still error (against the projection-area optimum at t + τ_k)

    python tools/predictive_oracle.py [--data ../shared/data/cmu] [--workers 2]

prints one row per combination. The planner, the director, the vehicle and the disturbances are
the ones `dronecine evaluate --method predictive` flies; only the cost the planner sees changes.
A diagnostic for developers, not a method: it reads the future.
"""

from __future__ import annotations

import argparse
import itertools
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from dronecine.config import EpisodeConfig
from dronecine.episode import run_episode
from dronecine.geometry import delta180
from dronecine.metrics import frame_metrics
from dronecine.motion import load_motion
from dronecine.planners.predictive import PredictivePlanner
from dronecine.records import Observation
from dronecine.skeleton import Motion
from dronecine.viewpoint import QualityMaps, quality_maps

RATE = 30.0  # Hz, the metric's frames


def _error_against_maxima(q: np.ndarray, azimuths: np.ndarray, grid: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], grid.size))
    for i in range(q.shape[0]):
        best = azimuths[q[i] >= q[i].max() - 1e-9]
        out[i] = delta180(grid[:, None], best[None, :]).min(axis=1)
    return out


class OraclePredictive(PredictivePlanner):
    """`predictive` whose expected error takes the parts named in ``truth`` from the future."""

    def __init__(self, motion: Motion, truth: frozenset[str]) -> None:
        super().__init__()
        self.truth = truth
        self.frames = np.arange(0.0, motion.duration + self.cfg.horizon_s + 1.0, 1.0 / RATE)
        self.maps: QualityMaps = quality_maps(np.minimum(self.frames, motion.duration), motion.t, motion.joints,
                                              self.circle, self.quality)

    def expected_parts(self, obs: Observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p, e_moving, e_still = super().expected_parts(obs)  # the model's (and its state, as flown)
        k = np.minimum(np.round((obs.t + self.taus) * RATE).astype(int), self.frames.size - 1)
        az = self.maps.azimuths_deg
        if "P" in self.truth:
            p = self.maps.moving[k].astype(float)
        if "M" in self.truth:
            e_moving = _error_against_maxima(self.maps.q_v[k], az, self.grid)
        if "S" in self.truth:
            e_still = _error_against_maxima(self.maps.q_p[k], az, self.grid)
        return p, e_moving, e_still


def _episode(args: tuple[str, frozenset[str]]) -> tuple[float, int]:
    path, truth = args
    motion = load_motion(path)
    rec = run_episode(motion, EpisodeConfig(method="predictive"), planner=OraclePredictive(motion, truth))
    err = frame_metrics(rec, motion).viewpoint_error_deg
    return float(err.sum()), int(err.size)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="../shared/data/cmu")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    paths = sorted(str(p) for p in Path(args.data).glob("*.amc"))
    combos = [frozenset(c) for n in range(4) for c in itertools.combinations("PMS", n)]
    print("from the future   viewpoint error (15 clips pooled)")
    with ProcessPoolExecutor(args.workers) as ex:
        for truth in combos:
            res = list(ex.map(_episode, [(p, truth) for p in paths]))
            name = "+".join(sorted(truth)) or "nothing (predictive)"
            print(f"{name:<17} {sum(r[0] for r in res) / sum(r[1] for r in res):6.2f} deg", flush=True)


if __name__ == "__main__":
    main()
