"""How wrong two drones of a crew are about where they are relative to each other, in the
simulation's estimate error model: what ``safety.drone_margin`` has to cover.

    python tools/crew_margin.py [--draws 1000] [--duration 9] [--sigma 0.7]

Draws ``--draws`` pairs of estimate errors (:class:`~dronecine.vehicles.disturbances.PositionEstimateError`,
the spec's section-5 model at ``--sigma`` m; drone 1's drift shared with drone 0's by
``estimate.crew_correlation``, as a simulated crew's is) over a take of ``--duration`` s, and prints
the largest horizontal error of their relative position in each take, as quantiles over the takes,
and per metre of ``--sigma`` (the margin scales with the accuracy the estimators report,
:func:`dronecine.separation.drone_margin`). No flight: the error model alone.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from dronecine.config import EstimateErrorConfig, SafetyConfig
from dronecine.vehicles.disturbances import PositionEstimateError

DT = 1.0 / 120.0


def largest_relative_errors(draws: int, duration: float, cfg: EstimateErrorConfig) -> np.ndarray:
    """``(draws,)``: the largest horizontal relative position error (m) over each take."""
    out = np.empty(draws)
    for k in range(draws):
        lead = PositionEstimateError(cfg, duration, DT, np.random.default_rng([k, 0]))
        other = PositionEstimateError(cfg, duration, DT, np.random.default_rng([k, 1]))
        other = other.shared_with(lead, cfg.crew_correlation)
        t = np.arange(0.0, duration, DT)
        rel = np.array([lead.position(x)[:2] - other.position(x)[:2] for x in t])
        out[k] = float(np.hypot(rel[:, 0], rel[:, 1]).max())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=9.0, help="s per take (stress flies 8 s windows)")
    ap.add_argument("--sigma", type=float, default=EstimateErrorConfig().sigma_horizontal)
    args = ap.parse_args()
    cfg = replace(EstimateErrorConfig(), sigma_horizontal=args.sigma)
    worst = largest_relative_errors(args.draws, args.duration, cfg)
    q = np.percentile(worst, [50, 90, 99, 99.9, 100])
    margin = SafetyConfig().drone_margin
    print(f"{args.draws} takes of {args.duration:g} s, sigma {args.sigma:g} m, crew_correlation "
          f"{cfg.crew_correlation:g}: the largest horizontal error of two drones' relative position in a take")
    print("  median {:.2f} m, p90 {:.2f}, p99 {:.2f}, p99.9 {:.2f}, max {:.2f}".format(*q))
    print(f"  per metre of sigma: p99 {q[2] / args.sigma:.2f}, max {q[4] / args.sigma:.2f}; "
          f"safety.drone_margin {margin:g} m at the spec's 0.7 m is {margin / 0.7:.2f} per metre")

if __name__ == "__main__":
    main()
