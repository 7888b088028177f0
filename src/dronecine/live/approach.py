"""The way to the start pose, as a planner the Director flies.

Before filming, the drone flies from wherever it hovers to the spec's start pose: on the viewing
circle in front of the subject (the facing at the first frame fixes the side; a dancer's facing
turns all the time), camera on the subject. :class:`ApproachPlanner` holds that point on the
circle round the subject as the Director observes it (an orbit waypoint that does not move
round: it rides with the filtered subject, its velocity fed forward, so a travelling dancer is
caught up with rather than chased). Everything else — the safety guard's routing round the
subject, the stopping-distance bound, the camera aim — is the Director's, exactly as when
filming; the live world flies it with a slower airframe (``flight.approach_speed``: an autopilot
trails its reference, and the speed bounds how far inside its path it cuts).

:func:`arrived` says when the start pose is reached: the vehicle and its setpoint within
``approach_tolerance_m`` of the pose, moving with the subject, facing it. The approach ends once
that has held for ``flight.settle_s`` (or holds again that long after it was first reached): a
simulated episode starts hovering, camera centred, and an autopilot still turning at the yaw rate
limit when it first faces the subject would swing on past it into the first second of filming
(PX4 SIH: 30 deg past, measured; docs/method.md section 21).
"""

from __future__ import annotations

import math

import numpy as np

from dronecine.config import ViewingCircle
from dronecine.geometry import wrap_pi
from dronecine.guidance import facing_azimuth
from dronecine.planners.base import OrbitWaypoint
from dronecine.records import Command, Observation
from dronecine.safety import clear_azimuth

HEADING_TOLERANCE_DEG = 10.0  # the start pose is reached facing the subject
SPEED_TOLERANCE = 1.0  # m/s: the vehicle moves with the subject within this


class ApproachPlanner:
    """Hold the point on the viewing circle in front of the subject, as it was facing at the start
    (``turn`` round from there for a crew's drone k, spec v4 section 10; turned, as a simulated
    episode's start, by the least whole degree that puts every other
    performer's joints ``clearance`` away: :func:`~dronecine.safety.clear_azimuth`)."""

    name = "approach"

    def __init__(self, circle: ViewingCircle, period: float = 0.1, clearance: float = 0.0, turn: float = 0.0) -> None:
        self.circle = circle
        self.period = period
        self.clearance = clearance
        self.turn = turn  # rad round from the facing: drone k of a crew (start_pose.start_turn)
        self.azimuth_deg = 0.0

    def reset(self, obs: Observation) -> None:
        clear_of = obs.everyone if obs.couple else obs.others  # round the couple: clear of the lead too
        self.azimuth_deg = math.degrees(clear_azimuth(obs.centroid, facing_azimuth(obs.joints) + self.turn, self.circle,
                                                      clear_of, self.clearance))

    def observe(self, obs: Observation) -> None:
        pass

    def plan(self, obs: Observation) -> OrbitWaypoint:
        return OrbitWaypoint(obs.t, self.azimuth_deg, self.azimuth_deg, 0.0, self.circle.radius, self.circle.height,
                             info={"approach_deg": self.azimuth_deg})


def arrived(obs: Observation, cmd: Command, goal: np.ndarray, subject_velocity: np.ndarray,
            tolerance_m: float) -> bool:
    """The start pose ``goal`` is reached: the vehicle's estimate and the setpoint within
    ``tolerance_m`` of it, moving with the subject, facing where the camera aims."""
    own = obs.own
    return (float(np.linalg.norm(own.position - goal)) < tolerance_m
            and float(np.linalg.norm(cmd.setpoint.position - goal)) < tolerance_m
            and float(np.hypot(*(own.velocity[:2] - subject_velocity[:2]))) < SPEED_TOLERANCE
            and abs(wrap_pi(own.yaw - cmd.aim_yaw)) < math.radians(HEADING_TOLERANCE_DEG))


__all__ = ["HEADING_TOLERANCE_DEG", "ApproachPlanner", "arrived"]
