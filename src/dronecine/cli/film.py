"""``dronecine film``: fly one episode and write metrics, trajectory and figures (its options, then what it does)."""

from __future__ import annotations

import argparse
from dataclasses import replace

from dronecine.cli.common import (
    check_crew_vehicle,
    check_methods,
    crew_option,
    episode_config,
    load_take,
    motion_options,
    sim_options,
    size_type,
    time_type,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    from dronecine.planners import PLANNERS

    sp = sub.add_parser("film", help="fly one episode and write metrics, trajectory and figures")
    sp.add_argument("motion", nargs="*", metavar="MOTION",
                    help="default: the embedded CMU 05_02 clip; several files are one take, the lead first, "
                         "filmed as a couple (evaluation spec section 9)")
    sp.add_argument("--method", choices=PLANNERS.names, default="paper", help="default paper")
    sp.add_argument("--out", metavar="DIR", default="out/film", help="output folder (default out/film)")
    sp.add_argument("--instant", type=time_type, help="time (s) of the Fig. 5 quality curves (default: mid-clip)")
    crew_option(sp, "film with a crew of N drones and an editor: each drone's outputs in drone_K/, the live cut "
                    "(program.mp4), the offline edit (edit.mp4), multiview.mp4 and cut.csv")
    sp.add_argument("--no-video", action="store_true", help="skip footage.mp4 and overview.mp4")
    sp.add_argument("--video-size", type=size_type, default=(640, 360), metavar="WxH",
                    help="size of the rendered camera view (default 640x360)")
    motion_options(sp)
    sim_options(sp)


def run(args: argparse.Namespace) -> int:
    from dronecine.film import film, film_crew

    cfg = replace(episode_config(args), method=args.method, feedback=args.feedback, render_size=args.video_size)
    check_crew_vehicle(args.drones, cfg.vehicle)
    motion = load_take(args.motion, args)
    check_methods(cfg, [args.method], motion)
    from dronecine.report import progress_fraction

    if args.drones > 1:
        with progress_fraction(f"flying {motion.name} ({args.method}, {args.drones} drones)") as update:
            crew = film_crew(motion, cfg, args.drones, args.out, instant=args.instant, video=not args.no_video,
                             video_size=args.video_size, progress=update)
        from dronecine.report import print_crew_summary

        print_crew_summary(crew, args.out)
        return 0

    with progress_fraction(f"flying {motion.name} ({args.method})") as update:
        summary = film(motion, cfg, args.out, instant=args.instant, video=not args.no_video,
                       video_size=args.video_size, progress=update)
    from dronecine.report import print_summary

    print_summary(summary, args.out)
    return 0
