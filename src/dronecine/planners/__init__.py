"""Planners behind one seam (:class:`~dronecine.planners.base.Planner`).

:data:`PLANNERS` maps each method name (the ``--method`` choices) to a factory
``(options, airframe, safety, circle) -> Planner``; ``options`` override fields of the
method's own config dataclass. The factories are called in one place,
:func:`dronecine.compose.build_planner` (``make_planner`` there is its shorthand).
"""

from __future__ import annotations

from collections.abc import Callable

from dronecine.config import AirframeLimits, SafetyConfig, ViewingCircle
from dronecine.errors import OptionError
from dronecine.planners.base import (
    AzimuthTrajectory,
    Observation,
    OffsetWaypoint,
    OrbitState,
    OrbitWaypoint,
    Planner,
    Trajectory,
    Waypoint,
    WorldWaypoint,
)
from dronecine.registry import Registry
from dronecine.settings import PLANNER, set_fields

PlannerFactory = Callable[[dict, AirframeLimits, SafetyConfig, ViewingCircle], Planner]


def method_config(kind: type, values: dict, method: str):
    """The method's config dataclass ``kind`` with ``values`` (``--set planner.NAME=V``), converted
    and range-checked; a one-line error names the setting and the method."""
    return set_fields(kind(), PLANNER, values, owner=f"method {method}")


def _paper(opts: dict, airframe: AirframeLimits, safety: SafetyConfig, circle: ViewingCircle,
           method: str = "paper") -> Planner:
    from dronecine.planners.paper import PaperPlanner, PaperPlannerConfig

    return PaperPlanner(method_config(PaperPlannerConfig, opts, method), airframe, circle, safety)


def _follow_me(opts: dict, airframe: AirframeLimits, safety: SafetyConfig, circle: ViewingCircle) -> Planner:
    from dronecine.planners.follow_me import FollowMeConfig, FollowMePlanner

    return FollowMePlanner(method_config(FollowMeConfig, opts, "follow-me"), circle)


def _px4_follow(opts: dict, airframe: AirframeLimits, safety: SafetyConfig, circle: ViewingCircle,
                method: str = "px4-follow") -> Planner:
    from dronecine.planners.px4_follow import PX4FollowConfig, PX4FollowPlanner

    return PX4FollowPlanner(method_config(PX4FollowConfig, opts, method), airframe, circle)


def _px4_follow_90(opts: dict, airframe: AirframeLimits, safety: SafetyConfig, circle: ViewingCircle) -> Planner:
    return _px4_follow({"follow_angle_deg": 90.0, **opts}, airframe, safety, circle, "px4-follow-90")


def _paper_no_fold(opts: dict, airframe: AirframeLimits, safety: SafetyConfig, circle: ViewingCircle) -> Planner:
    """Ablation: the paper's planner without the 180 deg fold of its quality map."""
    planner = _paper({"fold_180": False, **opts}, airframe, safety, circle, "paper-nofold")
    planner.name = "paper-nofold"
    return planner


def _paper_lead(opts: dict, airframe: AirframeLimits, safety: SafetyConfig, circle: ViewingCircle) -> Planner:
    """The couple protocol's baseline (spec v3 section 9): the paper's planner filming a take's
    lead alone, its planner and framing blind to the partners (``EpisodeConfig.films_couple``),
    its safety guard not."""
    planner = _paper(opts, airframe, safety, circle, "paper-lead")
    planner.name = "paper-lead"
    return planner


def _reactive_10hz(opts: dict, airframe: AirframeLimits, safety: SafetyConfig, circle: ViewingCircle) -> Planner:
    """The honest competitor of a predictive planner: the paper's planner re-planned at 10 Hz
    without Eq. 2's smoothing (alpha = 1), its action region scaled with the shorter cycle."""
    planner = _paper({"period": 0.1, "alpha": 1.0, **opts}, airframe, safety, circle, "reactive-10hz")
    planner.name = "reactive-10hz"
    return planner


def _predictive(opts: dict, airframe: AirframeLimits, safety: SafetyConfig, circle: ViewingCircle) -> Planner:
    from dronecine.planners.predictive import PredictiveConfig, PredictivePlanner

    return PredictivePlanner(method_config(PredictiveConfig, opts, "predictive"), airframe, circle, safety)


def _fixed(opts: dict, airframe: AirframeLimits, safety: SafetyConfig, circle: ViewingCircle) -> Planner:
    from dronecine.planners.fixed import FixedPlanner

    if opts:
        raise OptionError(f"{PLANNER}.{next(iter(opts))}: method fixed has no settings")
    return FixedPlanner()


def _rehearsed(opts: dict, airframe: AirframeLimits, safety: SafetyConfig, circle: ViewingCircle) -> Planner:
    from dronecine.planners.rehearsed import RehearsedConfig, RehearsedPlanner

    return RehearsedPlanner(method_config(RehearsedConfig, opts, "rehearsed"), airframe, circle, safety)


PLANNERS: Registry[PlannerFactory] = Registry("method", {
    "paper": _paper, "follow-me": _follow_me, "px4-follow": _px4_follow, "px4-follow-90": _px4_follow_90,
    "fixed": _fixed, "paper-lead": _paper_lead, "paper-nofold": _paper_no_fold, "reactive-10hz": _reactive_10hz,
    "predictive": _predictive, "rehearsed": _rehearsed,
})
# what `evaluate` runs when no --method is given: the paper's Table I and the v2 baselines
DEFAULT_METHODS: tuple[str, ...] = ("paper", "follow-me", "px4-follow", "px4-follow-90", "fixed")


__all__ = ["DEFAULT_METHODS", "PLANNERS", "AzimuthTrajectory", "Observation", "OffsetWaypoint", "OrbitState",
           "OrbitWaypoint", "Planner", "PlannerFactory", "Trajectory", "Waypoint", "WorldWaypoint"]
