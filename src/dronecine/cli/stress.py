"""``dronecine stress``: randomized episodes (wind, drift, dropouts, delay) with the safety
invariants checked at every step; exit 1 on any violation (its options, then what it does)."""

from __future__ import annotations

import argparse

from dronecine.cli.common import (
    configured,
    crew_option,
    load_options,
    motion_options,
    positive_int,
    seed_type,
    settings_options,
    vehicle_type,
    write_result,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    from dronecine.planners import PLANNERS
    from dronecine.vehicles import VEHICLES

    sp = sub.add_parser("stress", help="randomized episodes (wind, drift, dropouts, delay) with the safety "
                                       "invariants checked at every step; exit 1 on any violation")
    sp.add_argument("paths", nargs="*", metavar="PATH", help="motion files or folders (default: the embedded clip)")
    sp.add_argument("--episodes", type=positive_int, default=100, help="how many (default 100)")
    sp.add_argument("--vehicle", type=vehicle_type(True), default="point-mass", metavar="VEHICLE",
                    help=f"{' | '.join(VEHICLES.names)} | identified:FILE (default point-mass)")
    sp.add_argument("--seed", type=seed_type, default=0, help="seed of the whole run (default 0)")
    sp.add_argument("--method", action="append", choices=PLANNERS.names, help="repeatable (default: every method)")
    sp.add_argument("--replay", type=seed_type, metavar="EPISODE_SEED", help="run the one episode of this seed")
    sp.add_argument("--workers", type=positive_int, default=1, help="parallel worker processes (default 1)")
    sp.add_argument("--json", metavar="FILE", help="write every episode and its figures as JSON")
    sp.add_argument("--couples", action="store_true",
                    help="takes of two performers, filmed as a couple: the folders' recorded couples (scenes.json), "
                         "solo clips danced side by side, and a dancer crossing between the drone and the other")
    crew_option(sp, "fly every episode with a crew of N drones, the drones' separation by truth checked beside "
                    "the other invariants")
    sp.add_argument("--safety", action="append", default=[], metavar="NAME=V",
                    help="a safety guard setting, e.g. approach_offset_weight=0: the same as --set safety.NAME=V "
                         "(repeatable; default: the spec's)")
    settings_options(sp)
    motion_options(sp)


def run(args: argparse.Namespace) -> int:
    from dronecine.motion import default_motion_path, find_motion_files, load_motion
    from dronecine.report import print_stress, progress_bar
    from dronecine.stress import stress

    # --safety NAME=V is --set safety.NAME=V, through the same parser
    base, settings = configured(args)
    options = load_options(args)
    couples = []
    if args.couples:  # the folders' takes: the couples, and every performer as a solo clip to pair
        from dronecine.motion import find_takes, load_performance
        from dronecine.skeleton import Take

        motions = []
        for name, group in find_takes(args.paths) if args.paths else [("05_02", [default_motion_path()])]:
            take = load_performance(group, name, **options)
            if isinstance(take, Take):
                couples.append(take)
                motions += [take.performer(k) for k in range(take.performers)]
            else:
                motions.append(take)
    else:
        files = find_motion_files(args.paths) if args.paths else [default_motion_path()]
        motions = [load_motion(p, **options) for p in files]
    n = 1 if args.replay is not None else args.episodes
    with progress_bar(n, "stress episodes") as advance:
        def done(row: dict) -> None:
            advance(f"{row['clip_name']} {row['method']}" + (" VIOLATION" if row["violations"] else ""))

        result = stress(motions, args.episodes, args.vehicle, args.seed, args.workers, args.method, args.replay,
                        on_done=done, base=base, settings=settings, couples=couples, two=args.couples,
                        drones=args.drones)
    print_stress(result)
    write_result(result, args.json)
    return 1 if any(result["violations"].values()) else 0
