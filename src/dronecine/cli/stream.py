"""``dronecine stream``: replay a motion file as a live skeleton stream (JSON lines or OSC over
UDP) (its options, then what it does)."""

from __future__ import annotations

import argparse

from dronecine.cli.common import load_take, motion_options, rate_type, time_type


def add_parser(sub: argparse._SubParsersAction) -> None:
    from dronecine.config import SUBJECT_PROFILES

    sp = sub.add_parser("stream", help="replay a motion file as a live skeleton stream (JSON lines or OSC over UDP)")
    sp.add_argument("motion", nargs="+", metavar="MOTION",
                    help="several files are one take, sent as bodies 0, 1, ... (the lead first; spec section 8 v3)")
    sp.add_argument("--to", required=True, metavar="udp://HOST:PORT|osc://HOST:PORT",
                    help="udp:// sends JSON lines, osc:// OSC messages (evaluation spec section 8)")
    sp.add_argument("--rate", type=rate_type, default=30.0, metavar="HZ", help="frames per second (default 30)")
    sp.add_argument("--speed", type=rate_type, default=1.0, metavar="X",
                    help="play the clip X times as fast (default 1)")
    sp.add_argument("--loop", action="store_true",
                    help="play the clip again and again as one performance: each repeat carries on from where the "
                         "last one ended (position and facing), the pose blended over 0.5 s, so the performer "
                         "never jumps back to where the clip began")
    sp.add_argument("--stop-after", type=time_type, metavar="S", help="stop after S seconds")
    sp.add_argument("--key", metavar="FILE", help="sign every datagram with this key (dronecine keygen)")
    sp.add_argument("--sender", metavar="ID", help="the sender id in signed datagrams (default: this host's name)")
    sp.add_argument("--profile", choices=tuple(SUBJECT_PROFILES), default="truth",
                    help="kinect: 30 Hz, 0.1 s late, 1.5 cm noise, 5 %% of the frames not sent")
    motion_options(sp)


def run(args: argparse.Namespace) -> int:
    from dronecine.config import SUBJECT_PROFILES
    from dronecine.motion.live import parse_url
    from dronecine.report import err_console
    from dronecine.skeleton import Take
    from dronecine.stream import stream

    parse_url(args.to)  # a bad address fails before the file is read
    signer = None
    if args.key:
        import socket

        from dronecine.auth import read_key
        from dronecine.motion.live import Signer

        signer = Signer(read_key(args.key, "--key"), args.sender or socket.gethostname())
    motion = load_take(args.motion, args)
    profile = SUBJECT_PROFILES[args.profile] if args.profile != "truth" else None
    bodies = f", {motion.performers} bodies" if isinstance(motion, Take) else ""
    err_console.print(f"streaming {motion.name} ({motion.duration:.1f} s{bodies}) to {args.to} at "
                      f"{profile.rate_hz if profile and profile.rate_hz else args.rate:g} Hz" +
                      (", looping" if args.loop else "") + " — Ctrl-C stops")
    # Ctrl-C or SIGTERM end the stream, and what was sent is still reported: handlers of its own (in
    # the main thread), so that a Ctrl-C its parent passed on as ignored (a test runner's worker)
    # still stops it; the ones before are put back after
    import signal
    import threading

    def stop(signum, frame) -> None:
        raise KeyboardInterrupt

    main = threading.current_thread() is threading.main_thread()
    before = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)} if main else {}
    try:
        r = stream(motion, args.to, args.rate, args.speed, args.loop, args.stop_after, profile, signer=signer)
    finally:
        for sig, handler in before.items():
            signal.signal(sig, handler)
    print(f"sent {r.sent} frames in {r.seconds:.1f} s" + (f", {r.skipped} dropped by the profile" if r.skipped else "")
          + (f", {r.loops} loops" if r.loops else "") + (", stopped by Ctrl-C" if r.interrupted else ""), flush=True)
    return 0
