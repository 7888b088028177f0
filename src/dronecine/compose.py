"""The one place a configuration and a take become parts: planner, vehicle, detector, Director.

Every entry point — the simulated episode, the live flight, an episode on PX4 SITL, ``bench``,
``sweep``, ``stress`` and the command line — builds its parts here, so a setting means the same
thing everywhere and a part's wiring (the rehearsal a planner needs, the checks a take must
pass) is written once. Parts a caller passes in are used as they are; names in the
configuration build only the ones left out (RotorPy's ``Environment`` takes its vehicle,
controller and wind the same way).

Vehicles: the simulated ones of :data:`~dronecine.vehicles.VEHICLES`, ``identified:FILE`` (an
autopilot's identified closed loop, simulated), and ``px4``, a PX4 SITL instance per episode
flown through the live path (:mod:`dronecine.sitl_episode`). :data:`VEHICLE_KINDS` lists the named ones with what
each supports, for the command line's choices and checks; :func:`vehicle_kind` any of them.
"""

from __future__ import annotations

from dataclasses import dataclass

from dronecine.camera.base import Detector
from dronecine.camera.detectors import FEEDBACKS
from dronecine.cast import Cast
from dronecine.config import AirframeLimits, EpisodeConfig, SafetyConfig, ViewingCircle
from dronecine.director import Director
from dronecine.errors import InputError, OptionError
from dronecine.planners import PLANNERS, Planner
from dronecine.planners.base import Rehearsal
from dronecine.plans import AzimuthPlan
from dronecine.registry import Registry
from dronecine.skeleton import Motion, Take
from dronecine.vehicles import IDENTIFIED, VEHICLES, SimulatedVehicle, vehicle_factory
from dronecine.vehicles.disturbances import PositionEstimateError, WindField

MIN_DURATION_S = 1.0  # a take shorter than this cannot be filmed (the planners' windows need it)


@dataclass(frozen=True)
class VehicleKind:
    """A ``--vehicle`` choice: simulated in-process, or an autopilot flown through the live path."""

    name: str
    simulated: bool
    feedbacks: tuple[str, ...]  # the camera feedbacks it can close the loop with
    help: str


VEHICLE_KINDS: Registry[VehicleKind] = Registry("vehicle", {
    **{name: VehicleKind(name, True, FEEDBACKS.names, "simulated") for name in VEHICLES},
    "px4": VehicleKind("px4", False, ("geometric",), "PX4 v1.16 SITL (SIH) per episode, through the live path"),
})


def vehicle_kind(name: str) -> VehicleKind:
    """The kind of ``--vehicle name``: one of :data:`VEHICLE_KINDS`, or ``identified:FILE`` (its file read
    and checked now: a one-line error names what is wrong with it)."""
    if name.startswith(IDENTIFIED):
        vehicle_factory(name)
        return VehicleKind(name, True, FEEDBACKS.names, "an identified autopilot closed loop, simulated")
    return VEHICLE_KINDS[name]


def check_take(motion: Motion | Take) -> None:
    """A take every entry point can fly (a one-line error otherwise)."""
    if motion.duration < MIN_DURATION_S:
        raise InputError(motion.source or motion.name,
                         f"clip lasts {motion.duration:.2f} s; at least {MIN_DURATION_S:g} s is needed")


def check_vehicle(cfg: EpisodeConfig) -> VehicleKind:
    """The configuration's vehicle, and that it can fly the configuration's feedback."""
    kind = vehicle_kind(cfg.vehicle)
    if cfg.feedback not in kind.feedbacks:
        raise OptionError(f"--vehicle {kind.name} films with {' or '.join(kind.feedbacks)} feedback only "
                          f"(got --feedback {cfg.feedback}; SITL renders no camera)")
    return kind


def build_planner(cfg: EpisodeConfig, motion: Motion | Take | None = None, live: bool = False,
                  plan: AzimuthPlan | None = None) -> Planner:
    """The method ``cfg.method`` with ``cfg.planner_options`` (``--set planner.*``), ready to fly.

    A rehearsed method is given its rehearsal: ``plan`` (a rehearsal's plan in memory), the plan
    file ``cfg.plan``, or in simulation without either the take itself (the offline limit). Live
    there is no take to plan from, so a plan is required."""
    planner = PLANNERS[cfg.method](cfg.planner_options, cfg.airframe, cfg.safety, cfg.circle)
    rehearsal = plan if plan is not None else cfg.plan
    if isinstance(planner, Rehearsal):
        if live and rehearsal is None:
            raise OptionError("--method rehearsed needs --plan PLAN.json live (plan-offline of the rehearsal)")
        if live or motion is not None or rehearsal is not None:  # else the caller rehearses it later
            planner.rehearse(None if live else motion, rehearsal)
    return planner  # a plan given to another method is not its business (evaluate flies several at once)


def make_planner(name: str, airframe: AirframeLimits = AirframeLimits(), safety: SafetyConfig = SafetyConfig(),
                 circle: ViewingCircle = ViewingCircle(), options: dict | None = None) -> Planner:
    """A fresh planner by method name, with those settings and the spec's others (a shorthand of
    :func:`build_planner`)."""
    cfg = EpisodeConfig(method=name, airframe=airframe, safety=safety, circle=circle, planner_options=options or {})
    return build_planner(cfg)


def build_vehicle(cfg: EpisodeConfig, duration: float, seed: int, wind: WindField | None = None,
                  crew_error: PositionEstimateError | None = None) -> SimulatedVehicle:
    """The simulated vehicle ``cfg.vehicle`` with the configuration's disturbances (flying in
    ``wind``, a stage's field, where given; else in its own, drawn from ``seed``); with
    ``crew_error`` (a crew's drone 0's estimate error) its drift shares
    ``estimate.crew_correlation`` of that one's."""
    if not check_vehicle(cfg).simulated:
        raise OptionError(f"--vehicle {cfg.vehicle} is not simulated in-process (it flies through the live path)")
    vehicle = vehicle_factory(cfg.vehicle)(cfg.disturbances, duration, cfg.sim_dt, seed, wind=wind)
    if crew_error is not None:
        vehicle.error = vehicle.error.shared_with(crew_error, cfg.disturbances.estimate.crew_correlation)
    return vehicle


def build_detector(cfg: EpisodeConfig, motion: Motion | Take | None = None) -> Detector:
    """The camera feedback ``cfg.feedback``, for the subject filmed: a take filmed as a couple
    gives the vision detector the union of its performers' masks."""
    performers = motion.performers if isinstance(motion, Take) else 1
    return FEEDBACKS[cfg.feedback](Cast.of(performers, cfg.films_couple).bodies)


def build_director(cfg: EpisodeConfig, planner: Planner, period: float) -> Director:
    """``planner`` with the configuration's guidance, safety guard, relative estimate and camera
    aim, stepped every ``period`` seconds (the simulation's step, or the live control tick)."""
    return Director(planner, period, cfg.airframe, cfg.safety, cfg.framing, cfg.subject_filter_hz, cfg.relative)


@dataclass
class Parts:
    """What one episode or flight is made of."""

    planner: Planner
    director: Director
    vehicle: SimulatedVehicle | None  # None: an autopilot flies it (the live world owns the link)
    detector: Detector


def compose(cfg: EpisodeConfig, motion: Motion | Take | None, period: float, *, seed: int = 0, live: bool = False,
            planner: Planner | None = None, vehicle: SimulatedVehicle | None = None,
            detector: Detector | None = None, wind: WindField | None = None,
            crew_error: PositionEstimateError | None = None) -> Parts:
    """Every part of an episode (``live=False``: a simulated vehicle too, in ``wind`` where given)
    or a live flight, from ``cfg`` and the take ``motion``; the parts given are used as they are."""
    if motion is not None:
        check_take(motion)
    kind = check_vehicle(cfg) if not live else None
    if planner is None:
        planner = build_planner(cfg, motion, live)
    elif isinstance(planner, Rehearsal) and not live and motion is not None:
        planner.rehearse(motion, cfg.plan)  # a rehearsed planner passed in still needs its rehearsal
    if vehicle is None and kind is not None and kind.simulated:
        assert motion is not None, "a simulated episode needs its take"
        vehicle = build_vehicle(cfg, motion.duration, seed, wind, crew_error)
    if detector is None:
        detector = build_detector(cfg, motion)
    return Parts(planner, build_director(cfg, planner, period), vehicle, detector)


__all__ = ["MIN_DURATION_S", "VEHICLE_KINDS", "Parts", "VehicleKind", "build_detector", "build_director",
           "build_planner", "build_vehicle", "check_take", "check_vehicle", "compose", "make_planner", "vehicle_kind"]
