"""``dronecine evaluate``: clips x methods -> Table I (screen and viewpoint errors) (its options, then what it does)."""

from __future__ import annotations

import argparse
from dataclasses import replace

from dronecine.cli.common import (
    check_crew_vehicle,
    check_methods,
    crew_option,
    episode_config,
    load_options,
    motion_options,
    positive_int,
    sim_options,
    vehicle_type,
    write_result,
)
from dronecine.errors import OptionError


def add_parser(sub: argparse._SubParsersAction) -> None:
    from dronecine.planners import DEFAULT_METHODS, PLANNERS

    sp = sub.add_parser("evaluate", help="clips x methods -> Table I (screen and viewpoint errors)")
    sp.add_argument("paths", nargs="+", metavar="PATH", help="motion files or folders of them")
    sp.add_argument("--method", action="append", choices=PLANNERS.names,
                    help=f"repeatable (default: {', '.join(DEFAULT_METHODS)})")
    sp.add_argument("--json", metavar="FILE", help="write the full result as JSON")
    sp.add_argument("--plane", metavar="FILE.png", help="draw every method on the viewpoint-error / jerk plane")
    sp.add_argument("--compare", type=vehicle_type(False), metavar="VEHICLE",
                    help="also fly the same clips, methods and seed on VEHICLE and print both tables with the "
                         "differences per metric (e.g. --vehicle px4 --compare quadrotor: SITL against the simulation)")
    crew_option(sp, "also fly every take with a crew of N drones and an editor, and print the crew's table "
                    "beside the single drone's (spec v4 section 10; JSON: crew)")
    sp.add_argument("--workers", type=positive_int, default=1, help="parallel worker processes (default 1)")
    sp.add_argument("--scheduler", metavar="local[:N]|tcp://HOST:PORT",
                    help="run the episodes on Dask: a local cluster of N processes (default 2) or an existing "
                         "scheduler (needs pip install 'dronecine[dask]')")
    motion_options(sp)
    sim_options(sp)


def run(args: argparse.Namespace) -> int:
    from dronecine.evaluate import couple_methods, couples_of, evaluate_motions
    from dronecine.motion import find_takes, load_performance
    from dronecine.planners import DEFAULT_METHODS
    from dronecine.report import print_couples, print_table, progress_bar
    methods = list(dict.fromkeys(args.method or DEFAULT_METHODS))
    if args.drones > 1 and (args.compare is not None or args.feedback == "vision" or args.scheduler is not None):
        raise OptionError("--drones: a crew is flown in simulation with geometric feedback on worker processes "
                          "(not with --compare, --feedback vision or --scheduler)")
    if args.scheduler is not None:
        from dronecine.cluster import parse_scheduler

        parse_scheduler(args.scheduler)  # a bad address fails before any file is read
    takes = find_takes(args.paths)  # a folder's scenes.json groups the files of one take (spec v3 section 9)
    base = episode_config(args)
    check_crew_vehicle(args.drones, base.vehicle)
    options = load_options(args)
    runs = [base] + ([replace(base, feedback="vision")] if args.feedback == "vision" else [])
    # every take parsed once, bad input fails first; a take of several is one row: its lead filmed,
    # the guard and the clearance seeing everyone
    motions = [load_performance(files, name, **options) for name, files in takes]
    check_methods(base, methods, motions[0] if motions else None)
    if args.compare is not None:
        if args.compare == base.vehicle:
            raise OptionError(f"--compare {args.compare}: the same vehicle as --vehicle")
        if args.feedback == "vision":
            raise OptionError("--compare flies geometric feedback (--vehicle px4 has no rendered camera)")
        from dronecine.compose import vehicle_kind

        # an autopilot's parameter profile is not the simulation's business
        profile = None if vehicle_kind(args.compare).simulated else base.autopilot_params
        runs.append(replace(base, vehicle=args.compare, autopilot_params=profile))
    results = []
    episodes = len(motions) * len(methods) + len(couples_of(motions)) * len(couple_methods(methods))
    with progress_bar(episodes * len(runs), "episodes") as advance:
        for cfg in runs:
            def done(row: dict, feedback: str = cfg.feedback, vehicle: str = cfg.vehicle) -> None:
                advance(f"{row['clip']}{' couple' if row.get('couple') else ''} {row['method']} ({vehicle}, "
                        f"{feedback})")

            results.append(evaluate_motions(motions, methods, cfg, workers=args.workers, on_done=done,
                                            scheduler=args.scheduler))
    result = results[0]
    if args.drones > 1:
        from dronecine.evaluate import evaluate_crews

        with progress_bar(episodes, f"crews of {args.drones}") as advance:
            def crew_done(row: dict) -> None:
                advance(f"{row['take']} {row['method']} ({args.drones} drones)")

            result["crew"] = evaluate_crews(motions, methods, args.drones, base, args.workers, crew_done)
    if args.compare is not None:
        from dronecine.evaluate import compare_results

        result["compare"] = compare_results(result, results[1])
        results = results[:1]
    if len(results) > 1:
        # Table I with vision feedback next to the geometric rows
        result["methods_vision"] = results[1]["methods"]
        result["clips_vision"] = results[1]["clips"]
        if "couples" in results[1]:
            result["couples_vision"] = results[1]["couples"]
    print_table(result)
    if "couples" in result:
        print_couples(result)
    if "crew" in result:
        from dronecine.report import print_crew

        print_crew(result)
    if "compare" in result:
        from dronecine.report import print_comparison

        print_comparison(result)
    if "cluster" in result:
        c = result["cluster"]
        lost = f", {len(c['workers_lost'])} lost and replaced (their tasks rerun): {' '.join(c['workers_lost'])}" \
            if c["workers_lost"] else ""
        print(f"Dask: {c['tasks']} episodes on {c['workers']} workers{lost}")
    if args.plane:
        from dronecine.render.figures import methods_plane

        methods_plane(result, args.plane)
        print(f"wrote {args.plane}")
    write_result(result, args.json)
    return 0
