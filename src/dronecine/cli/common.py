"""What the commands share: the parser (one-line errors, negative numbers as values), the option
types, the option groups (motion, simulation, settings) and reading the motion and the settings."""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from dronecine.errors import DronecineError, OptionError

if TYPE_CHECKING:
    from dronecine.config import EpisodeConfig

PROG = "dronecine"


# A value that starts with a minus and is a number or a comma-separated list of them (``-1,2,0,0``,
# ``-2.5e-1``) is a value, not an option. argparse's own test takes only a single plain number, so
# ``--sensor-pose -1,2,0,0`` failed with "expected one argument" (no option of dronecine's looks like
# a number, so the wider test cannot hide one).
_NUMBER = r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
NEGATIVE_VALUE = re.compile(rf"^-{_NUMBER}(?:,\s*[-+]?{_NUMBER})*$")


def vehicle_type(simulated_only: bool) -> Callable[[str], str]:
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


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors, and negative numbers (and lists of them) read as values."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_VALUE

    def error(self, message: str) -> None:  # type: ignore[override]
        # main() puts "dronecine: " before every error: name the subcommand only
        where = self.prog.removeprefix(PROG).strip()
        raise OptionError(f"{where}: {message}" if where else message)


def whole_number(minimum: int, what: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{what}, got {v}")
        return v

    return parse


positive_int = whole_number(1, "must be at least 1")
seed_type = whole_number(0, "must not be negative")


def crew_size(text: str) -> int:
    """``--drones N``: a crew of 1 to :data:`~dronecine.stage.MAX_DRONES`."""
    from dronecine.stage import MAX_DRONES

    v = positive_int(text)
    if v > MAX_DRONES:
        raise argparse.ArgumentTypeError(f"a crew has 1 to {MAX_DRONES} drones, got {v}")
    return v


def crew_option(sp: argparse.ArgumentParser, what: str) -> None:
    """``--drones N`` of a command that flies crews in simulation; ``what`` says what it does."""
    sp.add_argument("--drones", type=crew_size, default=1, metavar="N", help=f"{what} (1 to 3; default 1)")


def check_crew_vehicle(drones: int, vehicle: str) -> None:
    """A crew flies simulated vehicles (on autopilots: ``fly --mavlink URL --mavlink URL``)."""
    from dronecine.compose import vehicle_kind

    if drones > 1 and not vehicle_kind(vehicle).simulated:
        raise OptionError(f"--drones {drones}: a crew flies simulated vehicles, not --vehicle {vehicle} "
                          "(fly --mavlink URL --mavlink URL flies one on autopilots)")


def parse_number(text: str, expected: str = "a number") -> float:
    """``text`` as a float, or the argparse error "expected <expected>, got 'text'"."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None


def time_type(text: str) -> float:
    v = parse_number(text, "seconds")
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"must be a time >= 0, got {text!r}") from None
    return v


def rate_type(text: str) -> float:
    v = parse_number(text)
    if not math.isfinite(v) or v <= 0 or v > 1000:
        raise argparse.ArgumentTypeError(f"must be > 0 and at most 1000, got {text!r}")
    return v


def size_type(text: str) -> tuple[int, int]:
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


def load_options(args: argparse.Namespace) -> dict:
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


def load_one(path: str | None, args: argparse.Namespace):
    from dronecine.motion import default_motion_path, load_motion

    return load_motion(path or default_motion_path(), **load_options(args))


def load_take(paths: list[str], args: argparse.Namespace):
    """One motion file as a Motion, a file of several performers or several files named together
    (the lead first) as one Take."""
    from dronecine.motion import default_motion_path, load_performance

    return load_performance(paths or [default_motion_path()], **load_options(args))


def collect_settings(args: argparse.Namespace) -> tuple[dict, dict[str, str]]:
    """``--config`` then ``--set`` (and stress's ``--safety NAME=V``, the same as ``--set
    safety.NAME=V``): the settings, and which flag gave each (for the error lines)."""
    from dronecine.settings import collect

    sources: dict[str, str] = {}
    settings = collect(getattr(args, "config", None), getattr(args, "settings", []), sources=sources)
    for key, value in collect(None, getattr(args, "safety", []), "--safety", sources, section="safety").items():
        settings.pop(key, None)
        settings[key] = value
    return settings, sources


def configured(args: argparse.Namespace, base: EpisodeConfig | None = None,
                simulation: bool = True) -> tuple[EpisodeConfig, dict]:
    """``base`` (default: the spec's) with every ``--config``/``--set`` setting; the settings too."""
    from dronecine.config import EpisodeConfig
    from dronecine.settings import apply_settings

    settings, sources = collect_settings(args)
    cfg = apply_settings(base or EpisodeConfig(), settings, simulation=simulation,
                         extra=() if simulation else ("flight",), sources=sources)
    return cfg, settings


def episode_config(args: argparse.Namespace) -> EpisodeConfig:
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
    cfg, _ = configured(args, base)
    return cfg


def check_methods(cfg: EpisodeConfig, methods: Sequence[str], motion) -> None:
    """Every method builds with the settings (a bad planner.* setting fails before anything flies)."""
    from dronecine.compose import build_planner

    for method in methods:
        build_planner(replace(cfg, method=method), motion)


def motion_options(sp: argparse.ArgumentParser) -> None:
    from dronecine.motion import FORMATS

    sp.add_argument("--skeleton", metavar="FILE",
                    help="ASF skeleton of an AMC file (default: <subject>.asf beside it)")
    sp.add_argument("--format", choices=FORMATS.names, help="motion format (default: from the file)")
    sp.add_argument("--bvh-map", metavar="NAME|FILE.json", default="cmu",
                    help="BVH joint names: cmu (default), mixamo, or a JSON file {joint: bvh name}")


def autopilot_params_option(sp: argparse.ArgumentParser, prefix: str = "") -> None:
    from dronecine.live.autopilot_params import PROFILES as AUTOPILOT_PROFILES

    sp.add_argument("--autopilot-params", choices=tuple(AUTOPILOT_PROFILES), metavar="PROFILE",
                    help=f"{prefix}write the autopilot parameter profile PROFILE ({', '.join(AUTOPILOT_PROFILES)}) "
                         "before the flight and restore every value after it; each parameter is shown as it is "
                         "written (docs/method.md section 21)")


def sim_options(sp: argparse.ArgumentParser) -> None:
    from dronecine.camera.detectors import FEEDBACKS
    from dronecine.compose import VEHICLE_KINDS
    from dronecine.config import DISTURBANCE_CHOICES, SUBJECT_PROFILES

    sp.add_argument("--feedback", choices=FEEDBACKS.names, default="geometric",
                    help="camera adjustment from the projected skeleton (default) or from motion "
                         "detection on rendered frames")
    sp.add_argument("--seed", type=seed_type, default=0, help="random seed of wind and estimate error (default 0)")
    sp.add_argument("--vehicle", type=vehicle_type(False), default="quadrotor", metavar="VEHICLE",
                    help=f"{' | '.join(VEHICLE_KINDS.names)} | identified:FILE (default quadrotor); px4: PX4 SITL per "
                         "episode, through the live path; identified:FILE: dronecine identify's model of an "
                         "autopilot, simulated")
    sp.add_argument("--px4", metavar="DIR", help="PX4 SITL folder for --vehicle px4 (default: $DRONECINE_PX4 "
                                                 "or ../shared/px4)")
    sp.add_argument("--px4-speed", type=rate_type, default=1.0, metavar="N",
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


def write_result(result: dict, path: str | None) -> None:
    """``--json FILE``: the result written (atomically, by :func:`dronecine.output.write_json`) and
    the file named; nothing without a path."""
    if path:
        from dronecine.output import write_json

        write_json(result, path)
        print(f"wrote {path}")
