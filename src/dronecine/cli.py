"""Command-line interface: argument parsing and error reporting only.

Every command is a thin layer over the Python API; every :class:`DronecineError` (bad input, bad
option) becomes one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from dronecine import __version__
from dronecine.errors import DronecineError, OptionError

if TYPE_CHECKING:
    from dronecine.config import EpisodeConfig

EXIT_USAGE = 2
PROG = "dronecine"


# A value that starts with a minus and is a number or a comma-separated list of them (``-1,2,0,0``,
# ``-2.5e-1``) is a value, not an option. argparse's own test takes only a single plain number, so
# ``--sensor-pose -1,2,0,0`` failed with "expected one argument" (no option of dronecine's looks like
# a number, so the wider test cannot hide one).
_NUMBER = r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
NEGATIVE_VALUE = re.compile(rf"^-{_NUMBER}(?:,\s*[-+]?{_NUMBER})*$")


def _vehicle(simulated_only: bool) -> Callable[[str], str]:
    """An argparse type: a ``--vehicle`` name (``identified:FILE`` included, its file checked now)."""
    def check(name: str) -> str:
        from dronecine.compose import vehicle_kind

        try:
            kind = vehicle_kind(name)
        except DronecineError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        if simulated_only and not kind.simulated:
            raise argparse.ArgumentTypeError(f"{name} is not simulated in-process (evaluate --vehicle {name} flies it)")
        return name
    return check


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors, and negative numbers (and lists of them) read as values."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_VALUE

    def error(self, message: str) -> None:  # type: ignore[override]
        # main() puts "dronecine: " before every error: name the subcommand only
        where = self.prog.removeprefix(PROG).strip()
        raise OptionError(f"{where}: {message}" if where else message)


def _whole_number(minimum: int, what: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{what}, got {v}")
        return v

    return parse


_positive_int = _whole_number(1, "must be at least 1")
_seed = _whole_number(0, "must not be negative")


def _time(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"must be a time >= 0, got {text!r}") from None
    return v


def _rate(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0 or v > 1000:
        raise argparse.ArgumentTypeError(f"must be > 0 and at most 1000, got {text!r}")
    return v


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if w < 16 or h < 16 or w % 2 or h % 2 or w > 7680 or h > 4320:
        raise argparse.ArgumentTypeError(f"width and height must be even, 16 to 7680 x 4320, got {text!r}")
    return w, h


def settings_options(sp: argparse.ArgumentParser, what: str = "") -> None:
    """``--set`` and ``--config``: every setting, one way (dronecine.settings)."""
    sp.add_argument("--set", dest="settings", action="append", default=[], metavar="SECTION.NAME=VALUE",
                    help="any setting, e.g. safety.safe_distance=3 or planner.period=0.25 (repeatable; sections: "
                         f"{', '.join(SETTING_SECTIONS)}{what}; docs/method.md lists every name)")
    sp.add_argument("--config", metavar="FILE.toml", help="settings from a TOML file of [section] tables (the same "
                                                          "names; --set overrides it)")


SETTING_SECTIONS: tuple[str, ...] = ("safety", "airframe", "planner", "framing", "circle", "...")


def build_parser() -> argparse.ArgumentParser:
    from dronecine.camera.detectors import FEEDBACKS
    from dronecine.compose import FLOWN
    from dronecine.config import CLOCKS, DISTURBANCE_CHOICES, SAFE_ACTIONS, SUBJECT_PROFILES
    from dronecine.live.autopilot_params import PROFILES as AUTOPILOT_PROFILES
    from dronecine.motion import FORMATS
    from dronecine.planners import DEFAULT_METHODS, PLANNERS
    from dronecine.vehicles import VEHICLES

    p = _Parser(prog=PROG, description="A drone that films people (mocap -> viewpoint -> plan -> fly -> frame).")
    p.add_argument("--version", action="version", version=f"dronecine {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def motion_options(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--skeleton", metavar="FILE",
                        help="ASF skeleton of an AMC file (default: <subject>.asf beside it)")
        sp.add_argument("--format", choices=FORMATS.names, help="motion format (default: from the file)")
        sp.add_argument("--bvh-map", metavar="NAME|FILE.json", default="cmu",
                        help="BVH joint names: cmu (default), mixamo, or a JSON file {joint: bvh name}")

    def autopilot_params_option(sp: argparse.ArgumentParser, prefix: str = "") -> None:
        sp.add_argument("--autopilot-params", choices=tuple(AUTOPILOT_PROFILES), metavar="PROFILE",
                        help=f"{prefix}write the autopilot parameter profile PROFILE ({', '.join(AUTOPILOT_PROFILES)}) "
                             "before the flight and restore every value after it; each parameter is shown as it is "
                             "written (docs/method.md section 21)")

    def sim_options(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--feedback", choices=FEEDBACKS.names, default="geometric",
                        help="camera adjustment from the projected skeleton (default) or from motion "
                             "detection on rendered frames")
        sp.add_argument("--seed", type=_seed, default=0, help="random seed of wind and estimate error (default 0)")
        sp.add_argument("--vehicle", type=_vehicle(False), default="quadrotor", metavar="VEHICLE",
                        help=f"{' | '.join(FLOWN.names)} | identified:FILE (default quadrotor); px4: PX4 SITL per "
                             "episode, through the live path; identified:FILE: dronecine identify's model of an "
                             "autopilot, simulated")
        sp.add_argument("--px4", metavar="DIR", help="PX4 SITL folder for --vehicle px4 (default: $DRONECINE_PX4 "
                                                     "or ../shared/px4)")
        sp.add_argument("--px4-speed", type=_rate, default=1.0, metavar="N",
                        help="--vehicle px4: run SITL N times faster than real time (default 1)")
        autopilot_params_option(sp, "--vehicle px4: ")
        sp.add_argument("--plan", metavar="PLAN.json",
                        help="method rehearsed: fly this plan (dronecine plan-offline); default: plan from the clip")
        sp.add_argument("--profile", choices=tuple(SUBJECT_PROFILES), default="truth",
                        help="how the planner sees the skeleton: truth (default) or kinect (30 Hz, 0.1 s late, "
                             "1.5 cm noise, 5 %% dropped)")
        sp.add_argument("--disturbances", choices=tuple(DISTURBANCE_CHOICES), default="on",
                        help="simulated vehicles: wind and navigation-estimate error on (default, the spec's), "
                             "off, no-wind or no-estimate (ablations; tables are comparable only with 'on')")
        settings_options(sp)

    c = sub.add_parser("convert", help="write a motion (or a take of several) as the normalized 13-joint CSV or NPZ")
    c.add_argument("motion", nargs="+", metavar="MOTION",
                   help="several files (or one that holds several performers) are one take, the lead first: "
                        "written with a performer column (CSV) or axis (NPZ)")
    c.add_argument("out", metavar="OUT", help="OUT.csv or OUT.npz")
    motion_options(c)

    e = sub.add_parser("evaluate", help="clips x methods -> Table I (screen and viewpoint errors)")
    e.add_argument("paths", nargs="+", metavar="PATH", help="motion files or folders of them")
    e.add_argument("--method", action="append", choices=PLANNERS.names,
                   help=f"repeatable (default: {', '.join(DEFAULT_METHODS)})")
    e.add_argument("--json", metavar="FILE", help="write the full result as JSON")
    e.add_argument("--plane", metavar="FILE.png", help="draw every method on the viewpoint-error / jerk plane")
    e.add_argument("--compare", type=_vehicle(False), metavar="VEHICLE",
                   help="also fly the same clips, methods and seed on VEHICLE and print both tables with the "
                        "differences per metric (e.g. --vehicle px4 --compare quadrotor: SITL against the simulation)")
    e.add_argument("--workers", type=_positive_int, default=1, help="parallel worker processes (default 1)")
    e.add_argument("--scheduler", metavar="local[:N]|tcp://HOST:PORT",
                   help="run the episodes on Dask: a local cluster of N processes (default 2) or an existing "
                        "scheduler (needs pip install 'dronecine[dask]')")
    motion_options(e)
    sim_options(e)

    f = sub.add_parser("film", help="fly one episode and write metrics, trajectory and figures")
    f.add_argument("motion", nargs="*", metavar="MOTION",
                   help="default: the embedded CMU 05_02 clip; several files are one take, the lead first, "
                        "filmed as a couple (evaluation spec section 9)")
    f.add_argument("--method", choices=PLANNERS.names, default="paper", help="default paper")
    f.add_argument("--out", metavar="DIR", default="out/film", help="output folder (default out/film)")
    f.add_argument("--instant", type=_time, help="time (s) of the Fig. 5 quality curves (default: mid-clip)")
    f.add_argument("--no-video", action="store_true", help="skip footage.mp4 and overview.mp4")
    f.add_argument("--video-size", type=_size, default=(640, 360), metavar="WxH",
                   help="size of the rendered camera view (default 640x360)")
    motion_options(f)
    sim_options(f)

    i = sub.add_parser("info", help="what a motion file holds: frames, rate, body size, segment lengths, repairs")
    i.add_argument("motion", metavar="MOTION")
    i.add_argument("--compare", metavar="MOTION2", help="per-joint distance to another motion of the same take")
    motion_options(i)

    w = sub.add_parser("sweep", help="the method's settings over a grid x clips x seeds, cached; table and Pareto plot")
    w.add_argument("paths", nargs="+", metavar="PATH", help="motion files or folders of them")
    w.add_argument("--grid", required=True, metavar='"NAME=V1,V2 ..."',
                   help='fields of the method\'s config, e.g. "period=0.25,0.5,1 alpha=0.3,0.6,0.9"')
    w.add_argument("--method", action="append", choices=PLANNERS.names, help="repeatable (default paper)")
    w.add_argument("--seeds", default="0", metavar="A-B|A,B", help="seeds (default 0)")
    w.add_argument("--out", metavar="DIR", default="out/sweep", help="results and cache (default out/sweep)")
    w.add_argument("--workers", type=_positive_int, default=1, help="parallel worker processes (default 1)")
    w.add_argument("--scheduler", metavar="local[:N]|tcp://HOST:PORT", help="run the episodes on Dask")
    w.add_argument("--vehicle", type=_vehicle(True), default="quadrotor", metavar="VEHICLE",
                   help=f"{' | '.join(VEHICLES.names)} | identified:FILE (default quadrotor)")
    w.add_argument("--feedback", choices=FEEDBACKS.names, default="geometric",
                   help="camera adjustment from geometry or from vision on rendered frames (default geometric)")
    settings_options(w)
    motion_options(w)

    st = sub.add_parser("stream", help="replay a motion file as a live skeleton stream (JSON lines or OSC over UDP)")
    st.add_argument("motion", nargs="+", metavar="MOTION",
                    help="several files are one take, sent as bodies 0, 1, ... (the lead first; spec section 8 v3)")
    st.add_argument("--to", required=True, metavar="udp://HOST:PORT|osc://HOST:PORT",
                    help="udp:// sends JSON lines, osc:// OSC messages (evaluation spec section 8)")
    st.add_argument("--rate", type=_rate, default=30.0, metavar="HZ", help="frames per second (default 30)")
    st.add_argument("--speed", type=_rate, default=1.0, metavar="X", help="play the clip X times as fast (default 1)")
    st.add_argument("--loop", action="store_true",
                    help="play the clip again and again as one performance: each repeat carries on from where the "
                         "last one ended (position and facing), the pose blended over 0.5 s, so the performer "
                         "never jumps back to where the clip began")
    st.add_argument("--stop-after", type=_time, metavar="S", help="stop after S seconds")
    st.add_argument("--key", metavar="FILE", help="sign every datagram with this key (dronecine keygen)")
    st.add_argument("--sender", metavar="ID", help="the sender id in signed datagrams (default: this host's name)")
    st.add_argument("--profile", choices=tuple(SUBJECT_PROFILES), default="truth",
                    help="kinect: 30 Hz, 0.1 s late, 1.5 cm noise, 5 %% of the frames not sent")
    motion_options(st)

    s = sub.add_parser("stress", help="randomized episodes (wind, drift, dropouts, delay) with the safety "
                                      "invariants checked at every step; exit 1 on any violation")
    s.add_argument("paths", nargs="*", metavar="PATH", help="motion files or folders (default: the embedded clip)")
    s.add_argument("--episodes", type=_positive_int, default=100, help="how many (default 100)")
    s.add_argument("--vehicle", type=_vehicle(True), default="point-mass", metavar="VEHICLE",
                   help=f"{' | '.join(VEHICLES.names)} | identified:FILE (default point-mass)")
    s.add_argument("--seed", type=_seed, default=0, help="seed of the whole run (default 0)")
    s.add_argument("--method", action="append", choices=PLANNERS.names, help="repeatable (default: every method)")
    s.add_argument("--replay", type=_seed, metavar="EPISODE_SEED", help="run the one episode of this seed")
    s.add_argument("--workers", type=_positive_int, default=1, help="parallel worker processes (default 1)")
    s.add_argument("--json", metavar="FILE", help="write every episode and its figures as JSON")
    s.add_argument("--couples", action="store_true",
                   help="takes of two performers, filmed as a couple: the folders' recorded couples (scenes.json), "
                        "solo clips danced side by side, and a dancer crossing between the drone and the other")
    s.add_argument("--safety", action="append", default=[], metavar="NAME=V",
                   help="a safety guard setting, e.g. approach_offset_weight=0: the same as --set safety.NAME=V "
                        "(repeatable; default: the spec's)")
    settings_options(s)
    motion_options(s)

    fl = sub.add_parser("fly", help="fly a real (or SITL) drone over MAVLink from a live skeleton stream")
    fl.add_argument("--mavlink", required=True, metavar="URL",
                    help="pymavlink URL: udpin:127.0.0.1:14540, udpout:HOST:PORT, tcp:HOST:PORT, /dev/ttyACM0,57600")
    fl.add_argument("--skeleton", dest="skeleton_url", required=True, metavar="udp://HOST:PORT|osc://HOST:PORT",
                    help="where to listen for the skeleton stream (evaluation spec section 8)")
    fl.add_argument("--method", choices=[m for m in PLANNERS.names], default="paper", help="default paper")
    fl.add_argument("--plan", metavar="PLAN.json",
                    help="method rehearsed: the rehearsal's plan (dronecine plan-offline); the performance is aligned "
                         "against it, predictive flies while the alignment is lost")
    fl.add_argument("--takeoff", action="store_true", help="arm and take off first (else the vehicle must be flying)")
    fl.add_argument("--duration", type=_time, metavar="S", help="film S seconds, then --at-end (default: until Ctrl-C)")
    fl.add_argument("--log", metavar="DIR", help="write the flight log DIR/flight.jsonl (for dronecine review)")
    fl.add_argument("--sensor-pose", default="0,0,0,0", metavar="X,Y,Z,YAW",
                    help="the skeleton sensor's pose in the drone's local frame (m, m, m, deg; default 0,0,0,0)")
    fl.add_argument("--sensor-latency", type=_time, default=0.0, metavar="S",
                    help="the skeleton sensor's own latency, pose to datagram, as calibrated (s; default 0)")
    fl.add_argument("--geofence", type=_rate, metavar="RADIUS", help="horizontal radius (m) around where filming began")
    fl.add_argument("--max-alt", type=_rate, metavar="M", help="ceiling (m above the local origin)")
    fl.add_argument("--on-lost", choices=SAFE_ACTIONS, default="hold",
                    help="5 s after the stream went stale: hold (default), land or rtl")
    fl.add_argument("--lost-timeout", type=_rate, default=1.0, metavar="S",
                    help="the stream is stale after S s without a good frame (default 1)")
    fl.add_argument("--at-end", choices=SAFE_ACTIONS,
                    help="after --duration: hold, land or rtl (default: land after --takeoff, else hold)")
    fl.add_argument("--clock", choices=CLOCKS, default="wall",
                    help="step on the wall clock (default) or the autopilot's (SITL faster than real time)")
    fl.add_argument("--speed", type=_rate, default=1.0, metavar="N",
                    help="with --clock autopilot: how much faster than real time it runs (default 1)")
    fl.add_argument("--timeout", type=_rate, default=10.0, metavar="S",
                    help="wait S s for the autopilot's heartbeat and the first skeleton frame (default 10)")
    fl.add_argument("--video", metavar="SOURCE",
                    help="camera frames for the vision detector (a file, RTSP/UDP URL or device OpenCV opens)")
    fl.add_argument("--seed", type=_seed, default=0, help="seed of the modelled camera's noise (default 0)")
    fl.add_argument("--skeleton-key", metavar="FILE",
                    help="accept only skeleton frames signed with this key (dronecine keygen; stream --key); "
                         "the rest is dropped and counted: unsigned, bad signature, replayed")
    fl.add_argument("--skeleton-from", metavar="HOST[:PORT]",
                    help="accept skeleton datagrams from this sender only (no security on its own: it catches a "
                         "second sender by mistake)")
    fl.add_argument("--insecure-stream", action="store_true",
                    help="listen for an unsigned skeleton stream on a non-loopback address (anyone on that network "
                         "could steer the drone)")
    fl.add_argument("--mavlink-key", metavar="FILE",
                    help="MAVLink 2 signing with this key: ours signed, the autopilot's checked, unsigned refused; "
                         "the key's timestamp is kept in FILE.timestamp")
    autopilot_params_option(fl)
    settings_options(fl, ", flight (the live loop's own: approach_speed, warmup_s, ...)")

    idf = sub.add_parser("identify", help="fly an autopilot through steps, an orbit and yaw turns and fit its closed "
                                          "loop -> a model file for --vehicle identified:FILE")
    idf.add_argument("--vehicle", choices=("px4",), default="px4", help="the autopilot: px4 (PX4 v1.16 SITL, SIH)")
    idf.add_argument("--out", metavar="FILE.json", required=True, help="the model file to write")
    idf.add_argument("--px4", metavar="DIR", help="the PX4 SITL build (default: $DRONECINE_PX4, else ../shared/px4)")
    idf.add_argument("--px4-speed", type=_rate, default=1.0, metavar="N",
                     help="run SITL N times faster than real time (default 1)")
    idf.add_argument("--figure", metavar="FILE.png", help="also draw the flight against the model's replay")
    idf.add_argument("--flight", metavar="FILE.json", help="also write the flight's setpoints and response")
    autopilot_params_option(idf)

    kg = sub.add_parser("keygen", help="write a new shared key file (readable by its owner only) for signed "
                                       "skeleton streams and MAVLink 2 signing")
    kg.add_argument("file", metavar="FILE", help="the key file to create (never overwritten)")

    rv = sub.add_parser("review", help="the film outputs (metrics, figures, report, videos) of a flight log")
    rv.add_argument("log", metavar="LOG", help="a flight log folder or its flight.jsonl")
    rv.add_argument("--out", metavar="DIR", help="output folder (default: LOG's folder/review)")
    rv.add_argument("--no-video", action="store_true", help="skip footage.mp4 and overview.mp4")

    po = sub.add_parser("plan-offline", help="the best camera path for a known choreography -> PLAN.json")
    po.add_argument("motion", metavar="MOTION")
    po.add_argument("-o", "--out", metavar="PLAN.json", required=True, help="the plan file to write")
    po.add_argument("--figure", metavar="FILE.png", help="also draw the plan over the quality map")
    po.add_argument("--method", action="append", choices=PLANNERS.names,
                    help="with --figure: also fly these methods on the clip and draw their camera azimuth (repeatable)")
    settings_options(po)
    motion_options(po)

    rc = sub.add_parser("rehearsal-check", help="rehearsed on time-warped performances: alignment and viewpoint error")
    rc.add_argument("paths", nargs="+", metavar="PATH", help="motion files or folders of them")
    rc.add_argument("--json", metavar="FILE", help="write the result as JSON")
    rc.add_argument("--seed", type=_seed, default=0, help="random seed of wind and estimate error (default 0)")
    rc.add_argument("--profile", choices=tuple(SUBJECT_PROFILES), default="kinect",
                    help="how the planner sees the skeleton (default kinect)")
    rc.add_argument("--workers", type=_positive_int, default=1,
                    help="parallel worker processes, one clip each (default 1)")
    settings_options(rc)
    motion_options(rc)

    si = sub.add_parser("sitl", help="run PX4 SITL (SIH physics) in the foreground for dronecine fly, until Ctrl-C")
    si.add_argument("--px4", metavar="DIR", help="the PX4 SITL build (default: $DRONECINE_PX4, else ../shared/px4)")
    si.add_argument("--instance", type=int, metavar="N", help="instance number 0..99 (default: a free one from 10)")
    si.add_argument("--speed", type=_rate, default=1.0, help="simulation speed factor (default 1: real time)")

    b = sub.add_parser("bench", help="measure planning-cycle time and simulation speed per vehicle")
    b.add_argument("motion", nargs="?", metavar="MOTION", help="default: the embedded clip")
    b.add_argument("--json", metavar="FILE", help="write the measurements as JSON")
    b.add_argument("--figure", metavar="FILE.png", help="also draw the fast-vs-RotorPy agreement on the clip")
    b.add_argument("--live", type=_rate, metavar="SECONDS",
                   help="also fly SECONDS of the clip on PX4 SITL in real time and measure the stream-to-setpoint "
                        "latency (needs --px4 DIR, DRONECINE_PX4 or ../shared/px4)")
    b.add_argument("--px4", metavar="DIR", help="the PX4 SITL build for --live")
    motion_options(b)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        commands = {"convert": _convert, "evaluate": _evaluate, "film": _film, "bench": _bench, "info": _info,
                    "plan-offline": _plan_offline, "rehearsal-check": _rehearsal_check, "sitl": _sitl,
                    "identify": _identify,
                    "stress": _stress, "sweep": _sweep, "stream": _stream, "fly": _fly, "review": _review,
                    "keygen": _keygen}
        return commands[args.command](args)
    except DronecineError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


def _load_options(args: argparse.Namespace) -> dict:
    from dronecine.motion.bvh import NAME_MAPS

    bvh_map = args.bvh_map
    if bvh_map not in NAME_MAPS:
        import json

        try:
            bvh_map = json.loads(Path(bvh_map).read_text())
        except (OSError, ValueError) as exc:
            raise OptionError(f"--bvh-map: {args.bvh_map!r} is neither a known map ({', '.join(NAME_MAPS)}) "
                              f"nor a readable JSON file ({type(exc).__name__})") from None
        from dronecine.skeleton import JOINT_NAMES

        if not isinstance(bvh_map, dict) or set(bvh_map) != set(JOINT_NAMES):
            raise OptionError(f"--bvh-map: {args.bvh_map} must map exactly the 13 joints {', '.join(JOINT_NAMES)}")
    return {"fmt": args.format, "skeleton": args.skeleton, "bvh_map": bvh_map}


def _load(path: str | None, args: argparse.Namespace):
    from dronecine.motion import default_motion_path, load_motion

    return load_motion(path or default_motion_path(), **_load_options(args))


def _load_take(paths: list[str], args: argparse.Namespace):
    """One motion file as a Motion, a file of several performers or several files named together
    (the lead first) as one Take."""
    from dronecine.motion import default_motion_path, load_performance

    return load_performance(paths or [default_motion_path()], **_load_options(args))


def _settings(args: argparse.Namespace) -> tuple[dict, dict[str, str]]:
    """``--config`` then ``--set`` (and stress's ``--safety NAME=V``, the same as ``--set
    safety.NAME=V``): the settings, and which flag gave each (for the error lines)."""
    from dronecine.settings import collect

    sources: dict[str, str] = {}
    settings = collect(getattr(args, "config", None), getattr(args, "settings", []), sources=sources)
    for key, value in collect(None, getattr(args, "safety", []), "--safety", sources, section="safety").items():
        settings.pop(key, None)
        settings[key] = value
    return settings, sources


def _configured(args: argparse.Namespace, base: EpisodeConfig | None = None,
                simulation: bool = True) -> tuple[EpisodeConfig, dict]:
    """``base`` (default: the spec's) with every ``--config``/``--set`` setting; the settings too."""
    from dronecine.config import EpisodeConfig
    from dronecine.settings import apply_settings

    settings, sources = _settings(args)
    cfg = apply_settings(base or EpisodeConfig(), settings, simulation=simulation,
                         extra=() if simulation else ("flight",), sources=sources)
    return cfg, settings


def _episode_config(args: argparse.Namespace) -> EpisodeConfig:
    from dronecine.compose import vehicle_kind
    from dronecine.config import DISTURBANCE_CHOICES, SUBJECT_PROFILES, EpisodeConfig

    kind = vehicle_kind(args.vehicle)
    if not kind.simulated:
        import os

        from dronecine.live.px4_sitl import px4_dir

        os.environ["DRONECINE_PX4"] = str(px4_dir(args.px4))  # found once, and the workers inherit it
        if args.feedback not in kind.feedbacks:
            raise OptionError(f"--vehicle {kind.name} films with geometric feedback only (SITL renders no camera)")
        if args.disturbances != "on":
            raise OptionError(f"--disturbances is for simulated vehicles ({kind.help} has its own)")
    elif args.autopilot_params is not None:
        raise OptionError(f"--autopilot-params is for an autopilot (--vehicle px4), not --vehicle {kind.name}")
    if args.plan is not None:
        from dronecine.plans import read_plan

        methods = args.method if isinstance(args.method, list) else [args.method]
        if "rehearsed" not in (methods or []):
            raise OptionError("--plan is for --method rehearsed")
        read_plan(args.plan)  # a bad file is one line now, not after the other episodes
    base = EpisodeConfig(seed=args.seed, vehicle=args.vehicle, subject_sensor=SUBJECT_PROFILES[args.profile],
                         px4_speed=args.px4_speed, plan=args.plan, disturbances=DISTURBANCE_CHOICES[args.disturbances],
                         autopilot_params=args.autopilot_params)
    cfg, _ = _configured(args, base)
    return cfg


def _check_methods(cfg: EpisodeConfig, methods: Sequence[str], motion) -> None:
    """Every method builds with the settings (a bad planner.* setting fails before anything flies)."""
    from dronecine.compose import build_planner

    for method in methods:
        build_planner(replace(cfg, method=method), motion)


def _convert(args: argparse.Namespace) -> int:
    from dronecine.motion.normalized import write_motion

    if Path(args.out).suffix.lower() not in (".csv", ".npz"):
        raise OptionError(f"OUT must end in .csv or .npz, got {args.out!r}")
    from dronecine.skeleton import Take

    motion = _load_take(args.motion, args)
    write_motion(motion, args.out)
    if isinstance(motion, Take):
        print(f"wrote {args.out}: {len(motion.t)} frames, {motion.duration:.2f} s at {motion.fps:g} Hz, "
              f"{motion.performers} performers ({', '.join(motion.names)}) x 13 joints")
    else:
        print(f"wrote {args.out}: {motion.n_frames} frames, {motion.duration:.2f} s at {motion.fps:g} Hz, 13 joints")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from dronecine.evaluate import couple_methods, couples_of, evaluate_motions
    from dronecine.motion import find_takes, load_performance
    from dronecine.output import write_json
    from dronecine.planners import DEFAULT_METHODS
    from dronecine.report import print_couples, print_table, progress_bar

    methods = list(dict.fromkeys(args.method or DEFAULT_METHODS))
    if args.scheduler is not None:
        from dronecine.cluster import parse_scheduler

        parse_scheduler(args.scheduler)  # a bad address fails before any file is read
    takes = find_takes(args.paths)  # a folder's scenes.json groups the files of one take (spec v3 section 9)
    base = _episode_config(args)
    options = _load_options(args)
    runs = [base] + ([replace(base, feedback="vision")] if args.feedback == "vision" else [])
    # every take parsed once, bad input fails first; a take of several is one row: its lead filmed,
    # the guard and the clearance seeing everyone
    motions = [load_performance(files, name, **options) for name, files in takes]
    _check_methods(base, methods, motions[0] if motions else None)
    if args.compare is not None:
        if args.compare == base.vehicle:
            raise OptionError(f"--compare {args.compare}: the same vehicle as --vehicle")
        if args.feedback == "vision":
            raise OptionError("--compare flies geometric feedback (--vehicle px4 has no rendered camera)")
        from dronecine.compose import vehicle_kind

        # an autopilot's parameter profile is not the simulation's business
        profile = None if vehicle_kind(args.compare).simulated else base.autopilot_params
        runs.append(replace(base, vehicle=args.compare, autopilot_params=profile))
    results = []
    episodes = len(motions) * len(methods) + len(couples_of(motions)) * len(couple_methods(methods))
    with progress_bar(episodes * len(runs), "episodes") as advance:
        for cfg in runs:
            def done(row: dict, feedback: str = cfg.feedback, vehicle: str = cfg.vehicle) -> None:
                advance(f"{row['clip']}{' couple' if row.get('couple') else ''} {row['method']} ({vehicle}, "
                        f"{feedback})")

            results.append(evaluate_motions(motions, methods, cfg, workers=args.workers, on_done=done,
                                            scheduler=args.scheduler))
    result = results[0]
    if args.compare is not None:
        from dronecine.evaluate import compare_results

        result["compare"] = compare_results(result, results[1])
        results = results[:1]
    if len(results) > 1:
        # Table I with vision feedback next to the geometric rows
        result["methods_vision"] = results[1]["methods"]
        result["clips_vision"] = results[1]["clips"]
        if "couples" in results[1]:
            result["couples_vision"] = results[1]["couples"]
    print_table(result)
    if "couples" in result:
        print_couples(result)
    if "compare" in result:
        from dronecine.report import print_comparison

        print_comparison(result)
    if "cluster" in result:
        c = result["cluster"]
        lost = f", {len(c['workers_lost'])} lost and replaced (their tasks rerun): {' '.join(c['workers_lost'])}" \
            if c["workers_lost"] else ""
        print(f"Dask: {c['tasks']} episodes on {c['workers']} workers{lost}")
    if args.plane:
        from dronecine.render.figures import methods_plane

        methods_plane(result, args.plane)
        print(f"wrote {args.plane}")
    if args.json:
        write_json(result, args.json)
        print(f"wrote {args.json}")
    return 0


def _film(args: argparse.Namespace) -> int:
    from dronecine.film import film

    cfg = replace(_episode_config(args), method=args.method, feedback=args.feedback, render_size=args.video_size)
    motion = _load_take(args.motion, args)
    _check_methods(cfg, [args.method], motion)
    from dronecine.report import progress_fraction

    with progress_fraction(f"flying {motion.name} ({args.method})") as update:
        summary = film(motion, cfg, args.out, instant=args.instant, video=not args.no_video,
                       video_size=args.video_size, progress=update)
    from dronecine.report import print_summary

    print_summary(summary, args.out)
    return 0


def _stream(args: argparse.Namespace) -> int:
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
    motion = _load_take(args.motion, args)
    profile = SUBJECT_PROFILES[args.profile] if args.profile != "truth" else None
    bodies = f", {motion.performers} bodies" if isinstance(motion, Take) else ""
    err_console.print(f"streaming {motion.name} ({motion.duration:.1f} s{bodies}) to {args.to} at "
                      f"{profile.rate_hz if profile and profile.rate_hz else args.rate:g} Hz" +
                      (", looping" if args.loop else "") + " — Ctrl-C stops")
    r = stream(motion, args.to, args.rate, args.speed, args.loop, args.stop_after, profile, signer=signer)
    print(f"sent {r.sent} frames in {r.seconds:.1f} s" + (f", {r.skipped} dropped by the profile" if r.skipped else "")
          + (f", {r.loops} loops" if r.loops else "") + (", stopped by Ctrl-C" if r.interrupted else ""), flush=True)
    return 0


def _fly(args: argparse.Namespace) -> int:
    import ipaddress

    from dronecine.auth import read_key
    from dronecine.compose import build_planner
    from dronecine.config import EpisodeConfig, FlightConfig
    from dronecine.live.devices import SensorPose
    from dronecine.live.flight import connect, run_flight
    from dronecine.live.mavlink import Signing
    from dronecine.motion.live import parse_url
    from dronecine.report import flight_status, print_flight
    from dronecine.settings import set_fields, with_source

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
    flags = {"duration_s": "--duration", "lost_timeout_s": "--lost-timeout", "geofence_m": "--geofence",
             "max_alt_m": "--max-alt", "first_frame_timeout_s": "--timeout", "sensor_latency_s": "--sensor-latency"}
    try:
        flight = FlightConfig(duration_s=args.duration, takeoff=args.takeoff,
                              at_end=args.at_end or ("land" if args.takeoff else "hold"),
                              lost_timeout_s=args.lost_timeout, on_lost=args.on_lost, geofence_m=args.geofence,
                              max_alt_m=args.max_alt, clock=args.clock, first_frame_timeout_s=args.timeout,
                              sensor_latency_s=args.sensor_latency)
    except ValueError as exc:  # the setting's own range: the flag that gave it goes first
        name = str(exc).partition(" ")[0].removeprefix("flight.")
        raise OptionError(f"{flags.get(name, 'fly')}: {exc}") from None
    if args.plan is not None and args.method != "rehearsed":
        raise OptionError("--plan is for --method rehearsed")
    # every setting, for a flight: the simulation's own (wind, ...) are refused; flight.* is the live loop's
    cfg, settings = _configured(args, EpisodeConfig(method=args.method, seed=args.seed, plan=args.plan,
                                                    autopilot_params=args.autopilot_params), simulation=False)
    flight_settings = {k.partition(".")[2]: v for k, v in settings.items() if k.startswith("flight.")}
    flight = with_source(_settings(args)[1], {f"flight.{k}": v for k, v in flight_settings.items()},
                         lambda: set_fields(flight, "flight", flight_settings))
    planner = build_planner(cfg, live=True)  # the performance is aligned against a rehearsal's plan as it comes
    video = None
    if args.video:
        from dronecine.camera.video import VideoCamera

        video = VideoCamera(args.video, cfg.intrinsics.hfov_deg)
    ap = connect(args.mavlink, args.timeout, args.speed if args.clock == "autopilot" else None, signing)
    if skeleton_key is None:  # once, on start (on stdout: an error stays the one line on stderr)
        print(f"note: the skeleton stream on {args.skeleton_url} is unauthenticated: any sender that can reach it "
              "steers the drone (dronecine keygen FILE; stream --key FILE; fly --skeleton-key FILE)", flush=True)
    try:
        with flight_status() as status:
            # the flight log is the record (dronecine review): nothing kept in memory as it flies
            result = run_flight(ap, args.skeleton_url, cfg, flight, planner, args.log, pose, status, video,
                                record=False, skeleton_key=skeleton_key, skeleton_from=skeleton_from)
    finally:
        ap.close()
        if video is not None:
            video.close()
    print_flight(result)
    return 0 if result.end_reason.startswith(("filmed", "interrupted")) else 1


def _keygen(args: argparse.Namespace) -> int:
    from dronecine.auth import generate_key

    generate_key(args.file)
    print(f"wrote {args.file}: a 256-bit key, readable by its owner only; give it to stream --key and "
          f"fly --skeleton-key (or --mavlink-key)")
    return 0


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


def _review(args: argparse.Namespace) -> int:
    from dronecine.report import print_summary
    from dronecine.review import review

    log = Path(args.log)
    out = Path(args.out) if args.out else (log if log.is_dir() else log.parent) / "review"
    summary = review(log, out, video=not args.no_video)
    print_summary(summary, str(out))
    if summary["truth_source"] != "ground truth":
        print("note: this log has no ground truth: every error and the clearance are the drone's own estimate")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from dronecine.config import EpisodeConfig
    from dronecine.motion import find_motion_files, load_motion
    from dronecine.render.figures import pareto_plot
    from dronecine.report import print_sweep, progress_bar
    from dronecine.sweep import parse_grid, parse_seeds, settings, sweep

    grid = parse_grid(args.grid)
    seeds = parse_seeds(args.seeds)
    methods = list(dict.fromkeys(args.method or ["paper"]))
    if args.scheduler is not None:
        from dronecine.cluster import parse_scheduler

        parse_scheduler(args.scheduler)
    motions = [load_motion(p, **_load_options(args)) for p in find_motion_files(args.paths)]
    total = len(methods) * len(settings(grid)) * len(seeds) * len(motions)
    base, _ = _configured(args, EpisodeConfig(vehicle=args.vehicle, feedback=args.feedback))
    with progress_bar(total, "sweep episodes") as advance:
        result = sweep(motions, methods, grid, seeds, args.out, base, args.workers, args.scheduler,
                       on_done=lambda cached: advance("cached" if cached else "flown"))
    pareto_plot(result, Path(args.out) / "pareto.png")
    print_sweep(result)
    print(f"wrote {args.out}/sweep.json, {args.out}/pareto.png ({result['cached']} of {result['episodes']} "
          f"episodes from the cache)")
    return 0


def _stress(args: argparse.Namespace) -> int:
    from dronecine.motion import default_motion_path, find_motion_files, load_motion
    from dronecine.output import write_json
    from dronecine.report import print_stress, progress_bar
    from dronecine.stress import stress

    # --safety NAME=V is --set safety.NAME=V, through the same parser
    base, settings = _configured(args)
    options = _load_options(args)
    couples = []
    if args.couples:  # the folders' takes: the couples, and every performer as a solo clip to pair
        from dronecine.motion import find_takes, load_performance
        from dronecine.skeleton import Take

        motions = []
        for name, group in find_takes(args.paths) if args.paths else [("05_02", [default_motion_path()])]:
            take = load_performance(group, name, **options)
            if isinstance(take, Take):
                couples.append(take)
                motions += [take.performer(k) for k in range(take.performers)]
            else:
                motions.append(take)
    else:
        files = find_motion_files(args.paths) if args.paths else [default_motion_path()]
        motions = [load_motion(p, **options) for p in files]
    n = 1 if args.replay is not None else args.episodes
    with progress_bar(n, "stress episodes") as advance:
        def done(row: dict) -> None:
            advance(f"{row['clip_name']} {row['method']}" + (" VIOLATION" if row["violations"] else ""))

        result = stress(motions, args.episodes, args.vehicle, args.seed, args.workers, args.method, args.replay,
                        on_done=done, base=base, settings=settings, couples=couples, two=args.couples)
    print_stress(result)
    if args.json:
        write_json(result, args.json)
        print(f"wrote {args.json}")
    return 1 if any(result["violations"].values()) else 0


def _info(args: argparse.Namespace) -> int:
    from dronecine.report import print_motion_info

    motion = _load(args.motion, args)
    other = None
    if args.compare:
        from dronecine.motion import load_motion

        other = load_motion(args.compare, bvh_map=_load_options(args)["bvh_map"])
    print_motion_info(motion, other)
    return 0


def _plan_offline(args: argparse.Namespace) -> int:
    import time

    from dronecine.planners.offline import plan_offline

    cfg, _ = _configured(args)
    motion = _load(args.motion, args)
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


def _rehearsal_check(args: argparse.Namespace) -> int:
    from dronecine.config import SUBJECT_PROFILES, EpisodeConfig
    from dronecine.motion import find_motion_files, load_motion
    from dronecine.output import write_json
    from dronecine.rehearsal_check import check, print_check

    base, _ = _configured(args, EpisodeConfig(seed=args.seed, subject_sensor=SUBJECT_PROFILES[args.profile]))
    options = _load_options(args)
    motions = [load_motion(f, **options) for f in find_motion_files(args.paths)]
    result = check(motions, base, args.workers)
    print_check(result)
    if args.json:
        write_json(result, args.json)
        print(f"wrote {args.json}")
    return 0


def _sitl(args: argparse.Namespace) -> int:
    import signal
    import time

    from dronecine.live.px4_sitl import Px4Sitl

    sitl = Px4Sitl(args.px4, speed=args.speed, instance=args.instance)
    stop = {"now": False}
    # Ctrl-C and SIGTERM set a flag the loop reads, so that neither can land between starting PX4
    # and the code that stops it (a KeyboardInterrupt can be raised anywhere)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.update(now=True))
    with sitl:
        pid = sitl.proc.pid if sitl.proc else "?"
        print(f"PX4 SITL instance {sitl.instance} (SIH, speed {args.speed:g}) is running, pid {pid}")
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


def _identify(args: argparse.Namespace) -> int:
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


def _bench(args: argparse.Namespace) -> int:
    from dronecine.bench import run_benchmark
    from dronecine.output import write_json

    motion = _load(args.motion, args)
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
    if args.json:
        write_json(result, args.json)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
