"""``dronecine fly``: fly a real (or SITL) drone over MAVLink from a live skeleton stream (its
options, then what it does)."""

from __future__ import annotations

import argparse
from pathlib import Path

from dronecine.cli.common import (
    autopilot_params_option,
    collect_settings,
    rate_type,
    seed_type,
    settings_options,
    time_type,
)
from dronecine.errors import OptionError


def add_parser(sub: argparse._SubParsersAction) -> None:
    from dronecine.config import FlightConfig

    FLIGHT = FlightConfig()  # the defaults the help names (the flags have none of their own)
    from dronecine.config import CLOCKS, SAFE_ACTIONS
    from dronecine.planners import PLANNERS

    sp = sub.add_parser("fly", help="fly a real (or SITL) drone over MAVLink from a live skeleton stream")
    sp.add_argument("--mavlink", required=True, action="append", metavar="URL",
                    help="pymavlink URL: udpin:127.0.0.1:14540, udpout:HOST:PORT, tcp:HOST:PORT, /dev/ttyACM0,57600; "
                         "once per drone to fly a crew of up to 3 from the one stream (drone k: the k-th; a URL given "
                         "n times: the n autopilots on that link, by ascending system id)")
    sp.add_argument("--skeleton", dest="skeleton_url", required=True, metavar="udp://HOST:PORT|osc://HOST:PORT",
                    help="where to listen for the skeleton stream (evaluation spec section 8)")
    sp.add_argument("--method", choices=[m for m in PLANNERS.names], default="paper", help="default paper")
    sp.add_argument("--plan", metavar="PLAN.json",
                    help="method rehearsed: the rehearsal's plan (dronecine plan-offline); the performance is aligned "
                         "against it, predictive flies while the alignment is lost")
    sp.add_argument("--takeoff", action="store_true", help="arm and take off first (else the vehicle must be flying)")
    sp.add_argument("--duration", type=time_type, metavar="S",
                    help="film S seconds, then --at-end (default: until Ctrl-C)")
    sp.add_argument("--log", metavar="DIR", help="write the flight log DIR/flight.jsonl (for dronecine review; "
                                                  "a crew: DIR/drone_K/flight.jsonl)")
    sp.add_argument("--sensor-pose", default="0,0,0,0", metavar="X,Y,Z,YAW",
                    help="the skeleton sensor's pose in the (first) drone's local frame (m, m, m, deg; default "
                         "0,0,0,0); a crew's other drones are placed against it by their GPS origins")
    sp.add_argument("--sensor-latency", type=time_type, metavar="S",
                    help="the skeleton sensor's own latency, pose to datagram, as calibrated "
                         f"(s; default {FLIGHT.sensor_latency_s:g})")
    sp.add_argument("--geofence", type=rate_type, metavar="RADIUS",
                    help="horizontal radius (m) around where filming began")
    sp.add_argument("--max-alt", type=rate_type, metavar="M", help="ceiling (m above the local origin)")
    sp.add_argument("--on-lost", choices=SAFE_ACTIONS,
                    help=f"5 s after the stream went stale: hold, land or rtl (default {FLIGHT.on_lost})")
    sp.add_argument("--lost-timeout", type=rate_type, metavar="S",
                    help=f"the stream is stale after S s without a good frame (default {FLIGHT.lost_timeout_s:g})")
    sp.add_argument("--at-end", choices=SAFE_ACTIONS,
                    help="after --duration: hold, land or rtl (default: land after --takeoff, else hold)")
    sp.add_argument("--clock", choices=CLOCKS,
                    help=f"step on the wall clock or the autopilot's (SITL faster than real time; default "
                         f"{FLIGHT.clock})")
    sp.add_argument("--speed", type=rate_type, default=1.0, metavar="N",
                    help="with --clock autopilot: how much faster than real time it runs (default 1)")
    sp.add_argument("--timeout", type=rate_type, metavar="S",
                    help="wait S s for the autopilot's heartbeat and the first skeleton frame "
                         f"(default {FLIGHT.first_frame_timeout_s:g})")
    sp.add_argument("--video", metavar="SOURCE",
                    help="camera frames for the vision detector (a file, RTSP/UDP URL or device OpenCV opens)")
    sp.add_argument("--seed", type=seed_type, default=0, help="seed of the modelled camera's noise (default 0)")
    sp.add_argument("--skeleton-key", metavar="FILE",
                    help="accept only skeleton frames signed with this key (dronecine keygen; stream --key); "
                         "the rest is dropped and counted: unsigned, bad signature, replayed")
    sp.add_argument("--skeleton-from", metavar="HOST[:PORT]",
                    help="accept skeleton datagrams from this sender only (no security on its own: it catches a "
                         "second sender by mistake)")
    sp.add_argument("--insecure-stream", action="store_true",
                    help="listen for an unsigned skeleton stream on a non-loopback address (anyone on that network "
                         "could steer the drone)")
    sp.add_argument("--mavlink-key", metavar="FILE",
                    help="MAVLink 2 signing with this key: ours signed, the autopilot's checked, unsigned refused; "
                         "the key's timestamp is kept in FILE.timestamp")
    autopilot_params_option(sp)
    settings_options(sp, ", flight (the live loop's own: approach_speed, warmup_s, ...)")


def run(args: argparse.Namespace) -> int:
    import ipaddress

    from dronecine.auth import read_key
    from dronecine.compose import build_planner
    from dronecine.config import EpisodeConfig, FlightConfig
    from dronecine.live.devices import SensorPose
    from dronecine.live.flight import close_crew, connect_crew, open_receiver, run_crew_flight, run_flight
    from dronecine.live.signing import Signing
    from dronecine.motion.live import parse_url
    from dronecine.report import flight_status, print_flight
    from dronecine.settings import apply_settings, set_fields, with_source
    from dronecine.stage import MAX_DRONES

    _, host, _ = parse_url(args.skeleton_url, listen=True)
    skeleton_key = read_key(args.skeleton_key, "--skeleton-key") if args.skeleton_key else None
    skeleton_from = _source(args.skeleton_from) if args.skeleton_from else None
    signing = Signing(Path(args.mavlink_key), read_key(args.mavlink_key, "--mavlink-key")) if args.mavlink_key else None
    try:
        loopback = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False
    if skeleton_key is None and not loopback and not args.insecure_stream:
        raise OptionError(f"--skeleton {args.skeleton_url}: an unsigned stream on a non-loopback address lets anyone "
                          "on that network steer the drone; give --skeleton-key FILE (dronecine keygen), or "
                          "--insecure-stream")
    pose = SensorPose.parse(args.sensor_pose)
    # the flight's settings: FlightConfig's defaults, the flags given, then --config / --set flight.*
    flags = {"duration_s": ("--duration", args.duration), "takeoff": ("--takeoff", args.takeoff or None),
             "at_end": ("--at-end", args.at_end), "lost_timeout_s": ("--lost-timeout", args.lost_timeout),
             "on_lost": ("--on-lost", args.on_lost), "geofence_m": ("--geofence", args.geofence),
             "max_alt_m": ("--max-alt", args.max_alt), "clock": ("--clock", args.clock),
             "first_frame_timeout_s": ("--timeout", args.timeout),
             "sensor_latency_s": ("--sensor-latency", args.sensor_latency)}
    given = {name: value for name, (_, value) in flags.items() if value is not None}
    if args.takeoff and args.at_end is None:
        given["at_end"] = "land"  # a flight that took off lands at the end unless told otherwise
    try:
        flight = FlightConfig(**given)
    except ValueError as exc:  # the setting's own range: the flag that gave it goes first
        name = str(exc).partition(" ")[0].removeprefix("flight.")
        raise OptionError(f"{flags.get(name, ('fly', None))[0]}: {exc}") from None
    if args.plan is not None and args.method != "rehearsed":
        raise OptionError("--plan is for --method rehearsed")
    urls = args.mavlink
    if len(urls) > MAX_DRONES:
        raise OptionError(f"--mavlink given {len(urls)} times: a crew has 1 to {MAX_DRONES} drones")
    if len(urls) > 1 and args.video:
        raise OptionError("--video feeds one drone's vision detector: fly a crew without it (the modelled camera)")
    # every setting, read once: the simulation's own (wind, ...) are refused; flight.* is the live loop's
    settings, sources = collect_settings(args)
    cfg = apply_settings(EpisodeConfig(method=args.method, seed=args.seed, plan=args.plan,
                                       autopilot_params=args.autopilot_params), settings, simulation=False,
                         extra=("flight",), sources=sources)
    flight_settings = {k.partition(".")[2]: v for k, v in settings.items() if k.startswith("flight.")}
    flight = with_source(sources, {f"flight.{k}": v for k, v in flight_settings.items()},
                         lambda: set_fields(flight, "flight", flight_settings))
    # one planner per drone (a planner keeps its state); the performance is aligned against a rehearsal's plan
    planners = [build_planner(cfg, live=True) for _ in urls]
    video = None
    if args.video:
        from dronecine.camera.video_source import VideoCamera

        video = VideoCamera(args.video, cfg.intrinsics.hfov_deg)
    aps = connect_crew(urls, flight.first_frame_timeout_s, args.speed if flight.clock == "autopilot" else None,
                       signing)
    if skeleton_key is None:  # once, on start (on stdout: an error stays the one line on stderr)
        print(f"note: the skeleton stream on {args.skeleton_url} is unauthenticated: any sender that can reach it "
              "steers the drone (dronecine keygen FILE; stream --key FILE; fly --skeleton-key FILE)", flush=True)
    try:
        # one receiver for every drone, on the (first) drone's clock
        with open_receiver(args.skeleton_url, aps[0], flight, skeleton_key, skeleton_from) as rx, \
                flight_status() as status:
            # the flight log is the record (dronecine review): nothing kept in memory as it flies
            if len(aps) == 1:
                results: list = [run_flight(aps[0], rx, cfg, flight, planners[0], args.log, pose, status, video,
                                            record=False)]
            else:
                results = run_crew_flight(aps, rx, cfg, flight, planners, args.log, pose, status, record=False)
    finally:
        close_crew(aps)
        if video is not None:
            video.close()
    ok = True
    for k, result in enumerate(results):
        if len(results) > 1:
            print(f"drone {k} ({urls[k]}, system id {aps[k].system_id}):", flush=True)
        if isinstance(result, BaseException):  # a crew's drone that aborted (the others flew on)
            print(f"flight ended: {result}", flush=True)
            ok = False
            continue
        print_flight(result)
        ok = ok and result.end_reason.startswith(("filmed", "interrupted"))
    if len(results) == 1 and isinstance(results[0], BaseException):
        raise results[0]
    return 0 if ok else 1
def _source(text: str) -> tuple[str, int | None]:
    """``--skeleton-from HOST[:PORT]`` -> (address, port or None)."""
    import socket

    host, _, port = text.rpartition(":") if ":" in text else (text, "", "")
    try:
        address = socket.gethostbyname(host)
    except OSError:
        raise OptionError(f"--skeleton-from {text!r}: cannot resolve {host!r}") from None
    if port and not (port.isdigit() and 0 < int(port) < 65536):
        raise OptionError(f"--skeleton-from {text!r}: the port must be 1..65535")
    return address, int(port) if port else None
