"""``dronecine sitl``: run PX4 SITL (SIH physics) in the foreground for dronecine fly, until Ctrl-C
(its options, then what it does)."""

from __future__ import annotations

import argparse

from dronecine.cli.common import parse_number, rate_type
from dronecine.errors import DronecineError


def add_parser(sub: argparse._SubParsersAction) -> None:
    sp = sub.add_parser("sitl", help="run PX4 SITL (SIH physics) in the foreground for dronecine fly, until Ctrl-C")
    sp.add_argument("--px4", metavar="DIR", help="the PX4 SITL build (default: $DRONECINE_PX4, else ../shared/px4)")
    sp.add_argument("--instance", type=int, metavar="N", help="instance number 0..99 (default: a free one from 10)")
    sp.add_argument("--speed", type=rate_type, default=1.0, help="simulation speed factor (default 1: real time)")
    sp.add_argument("--east", type=east_type, default=0.0, metavar="M",
                    help="switch it on M metres east of SIH's default home (negative: west), "
                         "so that a crew's autopilots start apart (default 0)")


def east_type(text: str) -> float:
    v = parse_number(text, "metres")
    if not -1000.0 <= v <= 1000.0:
        raise argparse.ArgumentTypeError(f"must be within 1000 m of the home, got {text!r}")
    return v


def run(args: argparse.Namespace) -> int:
    import signal
    import time

    from dronecine.live.px4_sitl import Px4Sitl, home_east_of

    home = home_east_of(args.east) if args.east else None
    sitl = Px4Sitl(args.px4, speed=args.speed, instance=args.instance, home=home)
    stop = {"now": False}
    # Ctrl-C and SIGTERM set a flag the loop reads, so that neither can land between starting PX4
    # and the code that stops it (a KeyboardInterrupt can be raised anywhere)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.update(now=True))
    with sitl:
        pid = sitl.proc.pid if sitl.proc else "?"
        where = f", {args.east:g} m east of SIH's home" if args.east else ""
        print(f"PX4 SITL instance {sitl.instance} (SIH, speed {args.speed:g}{where}) is running, pid {pid}")
        print(f"  fly it:          dronecine fly --mavlink {sitl.api_url} --skeleton udp://127.0.0.1:9870 --takeoff"
              + (f" --clock autopilot --speed {args.speed:g}" if args.speed != 1.0 else ""))
        print(f"  ground station:  {sitl.gcs_url}")
        print("Ctrl-C stops it.", flush=True)
        while sitl.running and not stop["now"]:
            time.sleep(0.2)
        if not sitl.running and not stop["now"]:
            raise DronecineError(f"PX4 SITL instance {sitl.instance} stopped by itself: {sitl.log_tail()}")
    print("PX4 SITL stopped")
    return 0
