"""``dronecine info``: what a motion file holds: frames, rate, body size, segment lengths, repairs
(its options, then what it does)."""

from __future__ import annotations

import argparse

from dronecine.cli.common import load_one, load_options, motion_options


def add_parser(sub: argparse._SubParsersAction) -> None:
    sp = sub.add_parser("info", help="what a motion file holds: frames, rate, body size, segment lengths, repairs")
    sp.add_argument("motion", metavar="MOTION")
    sp.add_argument("--compare", metavar="MOTION2", help="per-joint distance to another motion of the same take")
    motion_options(sp)


def run(args: argparse.Namespace) -> int:
    from dronecine.report import print_motion_info

    motion = load_one(args.motion, args)
    other = None
    if args.compare:
        from dronecine.motion import load_motion

        other = load_motion(args.compare, bvh_map=load_options(args)["bvh_map"])
    print_motion_info(motion, other)
    return 0
