"""Fixed camera: the drone holds its start pose; the camera only pans and tilts."""

from __future__ import annotations

import numpy as np

from dronecine.planners.base import Observation, WorldWaypoint


class FixedPlanner:
    name = "fixed"
    period = 1.0

    def __init__(self) -> None:
        self.home = np.zeros(3)

    def reset(self, obs: Observation) -> None:
        self.home = obs.own.position.copy()

    def observe(self, obs: Observation) -> None:
        pass

    def plan(self, obs: Observation) -> WorldWaypoint:
        return WorldWaypoint(obs.t, self.home.copy())
