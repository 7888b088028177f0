"""How much viewpoint error is lost between what a planner plans and what the drone flies?

Per orbiting method, over the clips given (seed 0, the default protocol of `dronecine evaluate`),
`dronecine.tracking.plan_lag` compares, round the true centroid at the camera frames:

    flown        the true drone's azimuth (the evaluation's number)
    plan state   the azimuth the latest plan gives for t itself (a trajectory's path at t, without
                 the lead a planner adds for the vehicle; a waypoint's ramp)
    lag          the delay that lines the plan state up best with the flight (negative: ahead)
    |flown − plan|  their mean distance at zero delay

and prints the viewpoint error (spec section 3) of the flight and of the plan state, frame-weighted
over the clips.

    python tools/tracking_study.py [--data ../shared/data/cmu] [--method predictive ...] [--workers 2]

    python tools/tracking_study.py --probe A,F [--reaction S] [--approach-offset-weight W] [--no-relative]

`--probe` flies no planner: a subject standing still (the embedded clip's first pose), no wind
or estimate error, and an orbit trajectory that swings A degrees either way at F Hz round where
the drone starts (`dronecine.tracking.probe`); it prints the flown swing, the lag that best lines
it up with the command and what is left. `--reaction` sets the safety guard's `reaction_s`,
`--approach-offset-weight` its `approach_offset_weight`, `--no-relative` turns relative sensing off.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

from rich.console import Console
from rich.table import Table

from dronecine.config import EpisodeConfig, SafetyConfig
from dronecine.motion import default_motion_path, find_motion_files, load_motion
from dronecine.tracking import plan_lag, probe

ORBITING = ("paper", "reactive-10hz", "predictive", "rehearsed")  # the methods whose plans are orbits


def _episode(args: tuple[str, str]) -> dict[str, float]:
    path, method = args
    return plan_lag(load_motion(path), method)


def run_probe(amplitude_deg: float, frequency_hz: float, reaction_s: float, offset_weight: float,
              relative: bool) -> None:
    """``dronecine.tracking.probe`` with the guard's and the sensing's settings given."""
    cfg = EpisodeConfig()
    cfg = replace(cfg, safety=replace(cfg.safety, reaction_s=reaction_s, approach_offset_weight=offset_weight),
                  relative=replace(cfg.relative, enabled=relative))
    r = probe(load_motion(default_motion_path()), amplitude_deg, frequency_hz, cfg)
    print(f"command ±{amplitude_deg:g}° at {frequency_hz:g} Hz; guard reaction {reaction_s:g} s, approach offset "
          f"weight {offset_weight:g}; relative sensing {'on' if relative else 'off'}: flown ±{r['swing_deg']:.1f}° at "
          f"{r['distance_m']:.2f} m, best lag {r['late_s']:.2f} s, then {r['residual_deg']:.1f}° apart on average")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="../shared/data/cmu")
    ap.add_argument("--method", action="append", choices=ORBITING, help="repeatable (default: all)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--probe", metavar="A,F", help="a still subject and an orbit swing of A deg at F Hz")
    ap.add_argument("--reaction", type=float, default=SafetyConfig().reaction_s, help="--probe: the guard's reaction_s")
    ap.add_argument("--approach-offset-weight", type=float, default=SafetyConfig().approach_offset_weight,
                    help="--probe: the guard's approach_offset_weight")
    ap.add_argument("--no-relative", action="store_true", help="--probe: relative sensing off")
    args = ap.parse_args()
    if args.probe:
        try:
            amplitude, frequency = (float(v) for v in args.probe.split(","))
        except ValueError:
            ap.error(f"--probe: expected A,F (degrees, Hz), got {args.probe!r}")
        run_probe(amplitude, frequency, args.reaction, args.approach_offset_weight, not args.no_relative)
        return
    methods = args.method or list(ORBITING)
    paths = [str(p) for p in find_motion_files([Path(args.data)])]
    table = Table(title=f"planned against flown azimuth, {len(paths)} clips, seed 0")
    for col in ("method", "flown", "plan state", "lag (frame-weighted)", "|flown − plan|"):
        table.add_column(col, justify="right")
    with ProcessPoolExecutor(args.workers) as ex:
        for method in methods:
            res = list(ex.map(_episode, [(p, method) for p in paths]))
            n = float(sum(r["frames"] for r in res))

            def mean(key: str, rows: list[dict[str, float]] = res, total: float = n) -> float:
                return sum(r[key] * r["frames"] for r in rows) / total

            table.add_row(method, f"{mean('flown_error_deg'):.1f}°", f"{mean('plan_error_deg'):.1f}°",
                          f"{mean('lag_s'):.2f} s", f"{mean('gap_deg'):.1f}°")
    Console(width=120).print(table)


if __name__ == "__main__":
    main()
