"""Follow-Me, the paper's baseline (like DJI's tracking mode): keep the initial world-frame
offset (distance and bearing) to the subject; the camera adjustment centres it on screen."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dronecine.config import ViewingCircle, check_ranges
from dronecine.planners.base import Observation, OffsetWaypoint


@dataclass(frozen=True)
class FollowMeConfig:
    period: float = 0.1  # s

    def __post_init__(self) -> None:
        check_ranges(self, "planner", {"period": (0.01, 10.0)})


class FollowMePlanner:
    name = "follow-me"

    def __init__(self, cfg: FollowMeConfig = FollowMeConfig(), circle: ViewingCircle = ViewingCircle()) -> None:
        self.cfg = cfg
        self.period = cfg.period
        self.circle = circle
        self.offset = np.zeros(2)

    def reset(self, obs: Observation) -> None:
        self.offset = obs.own.position[:2] - obs.centroid[:2]

    def observe(self, obs: Observation) -> None:
        pass

    def plan(self, obs: Observation) -> OffsetWaypoint:
        return OffsetWaypoint(obs.t, self.offset.copy(), self.circle.height)
