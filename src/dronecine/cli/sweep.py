"""``dronecine sweep``: the method's settings over a grid x clips x seeds, cached; table and Pareto
plot (its options, then what it does)."""

from __future__ import annotations

import argparse
from pathlib import Path

from dronecine.cli.common import (
    configured,
    crew_option,
    load_options,
    motion_options,
    positive_int,
    settings_options,
    vehicle_type,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    from dronecine.camera.detectors import FEEDBACKS
    from dronecine.planners import PLANNERS
    from dronecine.vehicles import VEHICLES

    sp = sub.add_parser("sweep",
                        help="the method's settings over a grid x clips x seeds, cached; table and Pareto plot")
    sp.add_argument("paths", nargs="+", metavar="PATH", help="motion files or folders of them")
    sp.add_argument("--grid", required=True, metavar='"NAME=V1,V2 ..."',
                    help='fields of the method\'s config, e.g. "period=0.25,0.5,1 alpha=0.3,0.6,0.9"')
    sp.add_argument("--method", action="append", choices=PLANNERS.names, help="repeatable (default paper)")
    sp.add_argument("--seeds", default="0", metavar="A-B|A,B", help="seeds (default 0)")
    sp.add_argument("--out", metavar="DIR", default="out/sweep", help="results and cache (default out/sweep)")
    sp.add_argument("--workers", type=positive_int, default=1, help="parallel worker processes (default 1)")
    sp.add_argument("--scheduler", metavar="local[:N]|tcp://HOST:PORT", help="run the episodes on Dask")
    sp.add_argument("--vehicle", type=vehicle_type(True), default="quadrotor", metavar="VEHICLE",
                    help=f"{' | '.join(VEHICLES.names)} | identified:FILE (default quadrotor)")
    sp.add_argument("--feedback", choices=FEEDBACKS.names, default="geometric",
                    help="camera adjustment from geometry or from vision on rendered frames (default geometric)")
    crew_option(sp, "every cell a crew of N drones: the cut's and the edit's figures")
    settings_options(sp)
    motion_options(sp)


def run(args: argparse.Namespace) -> int:
    from dronecine.config import EpisodeConfig
    from dronecine.motion import find_motion_files, load_motion
    from dronecine.render.figures import pareto_plot
    from dronecine.report import print_sweep, progress_bar
    from dronecine.stage import check_crew
    from dronecine.sweep import parse_grid, parse_seeds, settings, sweep

    check_crew(args.drones)
    grid = parse_grid(args.grid)
    seeds = parse_seeds(args.seeds)
    methods = list(dict.fromkeys(args.method or ["paper"]))
    if args.scheduler is not None and args.drones > 1:
        from dronecine.errors import OptionError

        raise OptionError("--drones: a crew's sweep runs on worker processes (--workers), not on --scheduler")
    if args.scheduler is not None:
        from dronecine.cluster import parse_scheduler

        parse_scheduler(args.scheduler)
    motions = [load_motion(p, **load_options(args)) for p in find_motion_files(args.paths)]
    total = len(methods) * len(settings(grid)) * len(seeds) * len(motions)
    base, _ = configured(args, EpisodeConfig(vehicle=args.vehicle, feedback=args.feedback))
    with progress_bar(total, "sweep episodes") as advance:
        result = sweep(motions, methods, grid, seeds, args.out, base, args.workers, args.scheduler,
                       on_done=lambda cached: advance("cached" if cached else "flown"), drones=args.drones)
    if args.drones > 1:
        from dronecine.report import print_crew_sweep

        print_crew_sweep(result)
        print(f"wrote {args.out}/sweep.json ({result['cached']} of {result['episodes']} crews from the cache)")
        return 0
    pareto_plot(result, Path(args.out) / "pareto.png")
    print_sweep(result)
    print(f"wrote {args.out}/sweep.json, {args.out}/pareto.png ({result['cached']} of {result['episodes']} "
          f"episodes from the cache)")
    return 0
