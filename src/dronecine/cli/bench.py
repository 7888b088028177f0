"""``dronecine bench``: measure planning-cycle time and simulation speed per vehicle (its options,
then what it does)."""

from __future__ import annotations

import argparse

from dronecine.cli.common import load_one, motion_options, rate_type, write_result


def add_parser(sub: argparse._SubParsersAction) -> None:
    sp = sub.add_parser("bench", help="measure planning-cycle time and simulation speed per vehicle")
    sp.add_argument("motion", nargs="?", metavar="MOTION", help="default: the embedded clip")
    sp.add_argument("--json", metavar="FILE", help="write the measurements as JSON")
    sp.add_argument("--figure", metavar="FILE.png", help="also draw the fast-vs-RotorPy agreement on the clip")
    sp.add_argument("--loop-figure", metavar="FILE.png", help="also draw the loop's cost per part per step")
    sp.add_argument("--live", type=rate_type, metavar="SECONDS",
                    help="also fly SECONDS of the clip on PX4 SITL in real time and measure the stream-to-setpoint "
                         "latency (needs --px4 DIR, DRONECINE_PX4 or ../shared/px4)")
    sp.add_argument("--px4", metavar="DIR", help="the PX4 SITL build for --live")
    motion_options(sp)


def run(args: argparse.Namespace) -> int:
    from dronecine.bench import run_benchmark

    motion = load_one(args.motion, args)
    if args.live is not None:
        import os

        from dronecine.live.px4_sitl import px4_dir

        os.environ["DRONECINE_PX4"] = str(px4_dir(args.px4))  # checked before the long part
    result = run_benchmark(motion)
    if args.live is not None:
        from dronecine.bench import live_latency

        result["live"] = live_latency(motion, args.live)
    if args.figure:
        from dronecine.bench import agreement

        agreement(motion, args.figure)
        print(f"wrote {args.figure}")
    if args.loop_figure:
        from dronecine.render.figures import loop_cost_figure

        loop_cost_figure(result["loop"], args.loop_figure)
        print(f"wrote {args.loop_figure}")
    write_result(result, args.json)
    return 0
