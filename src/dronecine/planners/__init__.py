"""Planners behind one seam (:class:`~dronecine.planners.base.Planner`)."""

from __future__ import annotations

from dronecine.errors import OptionError
from dronecine.planners.base import (
    Observation,
    OffsetWaypoint,
    OrbitWaypoint,
    Planner,
    Waypoint,
    WorldWaypoint,
)
from dronecine.vehicles.base import Envelope
from dronecine.viewpoint import ViewingCircle

METHODS: tuple[str, ...] = ("paper", "follow-me", "px4-follow", "fixed")


def make_planner(name: str, envelope: Envelope = Envelope(), circle: ViewingCircle = ViewingCircle(),
                 options: dict | None = None) -> Planner:
    """A fresh planner by method name; ``options`` override fields of its config dataclass."""
    options = options or {}
    if name == "paper":
        from dronecine.planners.paper import PaperPlanner, PaperPlannerConfig

        return PaperPlanner(PaperPlannerConfig(**options), envelope, circle)
    if name == "follow-me":
        from dronecine.planners.follow_me import FollowMeConfig, FollowMePlanner

        return FollowMePlanner(FollowMeConfig(**options), circle)
    if name == "px4-follow":
        from dronecine.planners.px4_follow import PX4FollowConfig, PX4FollowPlanner

        return PX4FollowPlanner(PX4FollowConfig(**options), envelope, circle)
    if name == "fixed":
        from dronecine.planners.fixed import FixedPlanner

        return FixedPlanner()
    raise OptionError(f"unknown method {name!r}; known: {', '.join(METHODS)}")


__all__ = ["METHODS", "Observation", "OffsetWaypoint", "OrbitWaypoint", "Planner", "Waypoint", "WorldWaypoint",
           "make_planner"]
