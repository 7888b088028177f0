"""``dronecine rehearsal-check``: rehearsed on time-warped performances: alignment and viewpoint
error (its options, then what it does)."""

from __future__ import annotations

import argparse

from dronecine.cli.common import (
    configured,
    load_options,
    motion_options,
    positive_int,
    seed_type,
    settings_options,
    write_result,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    from dronecine.config import SUBJECT_PROFILES

    sp = sub.add_parser("rehearsal-check", help="rehearsed on time-warped performances: alignment and viewpoint error")
    sp.add_argument("paths", nargs="+", metavar="PATH", help="motion files or folders of them")
    sp.add_argument("--json", metavar="FILE", help="write the result as JSON")
    sp.add_argument("--seed", type=seed_type, default=0, help="random seed of wind and estimate error (default 0)")
    sp.add_argument("--profile", choices=tuple(SUBJECT_PROFILES), default="kinect",
                    help="how the planner sees the skeleton (default kinect)")
    sp.add_argument("--workers", type=positive_int, default=1,
                    help="parallel worker processes, one clip each (default 1)")
    settings_options(sp)
    motion_options(sp)


def run(args: argparse.Namespace) -> int:
    from dronecine.config import SUBJECT_PROFILES, EpisodeConfig
    from dronecine.motion import find_motion_files, load_motion
    from dronecine.rehearsal_check import check, print_check

    base, _ = configured(args, EpisodeConfig(seed=args.seed, subject_sensor=SUBJECT_PROFILES[args.profile]))
    options = load_options(args)
    motions = [load_motion(f, **options) for f in find_motion_files(args.paths)]
    result = check(motions, base, args.workers)
    print_check(result)
    write_result(result, args.json)
    return 0
