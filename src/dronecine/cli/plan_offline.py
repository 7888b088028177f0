"""``dronecine plan-offline``: the best camera path for a known choreography -> PLAN.json (its
options, then what it does)."""

from __future__ import annotations

import argparse

from dronecine.cli.common import configured, load_one, motion_options, settings_options


def add_parser(sub: argparse._SubParsersAction) -> None:
    from dronecine.planners import PLANNERS

    sp = sub.add_parser("plan-offline", help="the best camera path for a known choreography -> PLAN.json")
    sp.add_argument("motion", metavar="MOTION")
    sp.add_argument("-o", "--out", metavar="PLAN.json", required=True, help="the plan file to write")
    sp.add_argument("--figure", metavar="FILE.png", help="also draw the plan over the quality map")
    sp.add_argument("--method", action="append", choices=PLANNERS.names,
                    help="with --figure: also fly these methods on the clip and draw their camera azimuth (repeatable)")
    settings_options(sp)
    motion_options(sp)


def run(args: argparse.Namespace) -> int:
    import time

    from dronecine.planners.offline import plan_offline

    cfg, _ = configured(args)
    motion = load_one(args.motion, args)
    t0 = time.perf_counter()
    plan = plan_offline(motion, None, cfg.circle, cfg.airframe, cfg.quality)  # from the spec's start pose
    wall = time.perf_counter() - t0
    plan.write(args.out)
    print(f"{motion.name}: {motion.duration:.1f} s planned in {wall:.2f} s; planned viewpoint error "
          f"{plan.cost_deg:.1f}° (the path itself, no dynamics); wrote {args.out}")
    if args.figure:
        import numpy as np

        from dronecine.render.figures import azimuth_tracks
        from dronecine.viewpoint import quality_maps

        times = np.arange(0.0, motion.duration, 1.0 / 30.0)
        maps = quality_maps(times, motion.t, motion.joints, cfg.circle, cfg.quality)
        tracks = {f"offline plan ({plan.cost_deg:.1f}°)": (plan.t, plan.azimuth_deg)}
        if args.method:
            from dataclasses import replace

            from dronecine.episode import run_episode
            from dronecine.metrics import frame_metrics

            for method in args.method:
                rec = run_episode(motion, replace(cfg, method=method))
                fm = frame_metrics(rec, motion)
                tracks[f"{method} ({fm.viewpoint_error_deg.mean():.1f}°)"] = (rec.t, fm.theta_deg)
        azimuth_tracks(maps, tracks, args.figure,
                       f"{motion.name}: camera azimuth over the active quality map (errors are modulo 180°)")
        print(f"wrote {args.figure}")
    return 0
