"""``dronecine convert``: write a motion (or a take of several) as the normalized 13-joint CSV or
NPZ (its options, then what it does)."""

from __future__ import annotations

import argparse
from pathlib import Path

from dronecine.cli.common import load_take, motion_options
from dronecine.errors import OptionError


def add_parser(sub: argparse._SubParsersAction) -> None:
    sp = sub.add_parser("convert", help="write a motion (or a take of several) as the normalized 13-joint CSV or NPZ")
    sp.add_argument("motion", nargs="+", metavar="MOTION",
                    help="several files (or one that holds several performers) are one take, the lead first: "
                         "written with a performer column (CSV) or axis (NPZ)")
    sp.add_argument("out", metavar="OUT", help="OUT.csv or OUT.npz")
    motion_options(sp)


def run(args: argparse.Namespace) -> int:
    from dronecine.motion.normalized import write_motion

    if Path(args.out).suffix.lower() not in (".csv", ".npz"):
        raise OptionError(f"OUT must end in .csv or .npz, got {args.out!r}")
    from dronecine.skeleton import Take

    motion = load_take(args.motion, args)
    write_motion(motion, args.out)
    if isinstance(motion, Take):
        print(f"wrote {args.out}: {len(motion.t)} frames, {motion.duration:.2f} s at {motion.fps:g} Hz, "
              f"{motion.performers} performers ({', '.join(motion.names)}) x 13 joints")
    else:
        print(f"wrote {args.out}: {motion.n_frames} frames, {motion.duration:.2f} s at {motion.fps:g} Hz, 13 joints")
    return 0
