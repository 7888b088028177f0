"""``dronecine identify``: fly an autopilot through steps, an orbit and yaw turns and fit its
closed loop -> a model file for --vehicle identified:FILE (its options, then what it does)."""

from __future__ import annotations

import argparse
from pathlib import Path

from dronecine.cli.common import autopilot_params_option, rate_type
from dronecine.errors import OptionError


def add_parser(sub: argparse._SubParsersAction) -> None:
    sp = sub.add_parser("identify", help="fly an autopilot through steps, an orbit and yaw turns and fit its closed "
                                         "loop -> a model file for --vehicle identified:FILE")
    sp.add_argument("--vehicle", choices=("px4",), default="px4", help="the autopilot: px4 (PX4 v1.16 SITL, SIH)")
    sp.add_argument("--out", metavar="FILE.json", required=True, help="the model file to write")
    sp.add_argument("--px4", metavar="DIR", help="the PX4 SITL build (default: $DRONECINE_PX4, else ../shared/px4)")
    sp.add_argument("--px4-speed", type=rate_type, default=1.0, metavar="N",
                    help="run SITL N times faster than real time (default 1)")
    sp.add_argument("--figure", metavar="FILE.png", help="also draw the flight against the model's replay")
    sp.add_argument("--flight", metavar="FILE.json", help="also write the flight's setpoints and response")
    autopilot_params_option(sp)


def run(args: argparse.Namespace) -> int:
    import json
    import os

    from dronecine.identify import identify_px4
    from dronecine.live.px4_sitl import px4_dir
    from dronecine.output import write_json
    from dronecine.report import print_identified, progress_fraction

    for path in (args.out, args.figure, args.flight):  # an unwritable output fails now, not after the flight
        if path is not None and not Path(path).resolve().parent.is_dir():
            raise OptionError(f"{path}: its folder does not exist")
    os.environ["DRONECINE_PX4"] = str(px4_dir(args.px4))
    with progress_fraction("identify: flying the manoeuvres") as progress:
        model, flight, _ = identify_px4(args.px4_speed, args.autopilot_params, say=lambda m: print(m, flush=True),
                                        progress=progress)
    model.save(args.out)
    print_identified(model.to_dict())
    print(f"wrote {args.out} (fly it: --vehicle identified:{args.out})")
    if args.flight:
        write_json({"flight": flight.to_dict(), "model": model.to_dict()}, args.flight)
        print(f"wrote {args.flight}")
    if args.figure:
        from dronecine.identify import replay
        from dronecine.render.figures import identified_figure

        pos, yaw = replay(model, flight)
        identified_figure(flight.t, flight.sp_position, flight.position, pos, flight.sp_yaw, flight.yaw, yaw,
                          args.figure, f"PX4 SITL, profile {json.dumps(model.source.get('profile'))}")
        print(f"wrote {args.figure}")
    return 0
