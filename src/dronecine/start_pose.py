"""Where an episode starts: the drone on the viewing circle in front of the subject, the camera on
it (spec section 5), turned clear of a take's other performers; and the azimuth a start pose has
round what the episode films (the start of an offline plan)."""

from __future__ import annotations

import math

import numpy as np

from dronecine.camera.aim import CameraAim
from dronecine.config import ViewingCircle
from dronecine.guidance import circle_point, facing_azimuth
from dronecine.safety import clear_azimuth
from dronecine.skeleton import Motion, Take, centroid


def start_pose(motion: Motion, circle: ViewingCircle, others: np.ndarray | None = None,
               clearance: float = 0.0, couple: bool = False, turn: float = 0.0, drones: np.ndarray | None = None,
               separation: float = 0.0) -> tuple[np.ndarray, float, float]:
    """Spec section 5: on the circle in front of the subject (azimuth = facing at t = 0), at
    height H, camera on ``c_0``. Returns (position, yaw, pitch).

    With ``others`` (the take's other performers at t = 0, ``(M, 13, 3)``) the azimuth turns from
    the facing by the smallest angle (1 degree steps, either way) that puts every joint of theirs
    at least ``clearance`` away horizontally. A deviation from the spec, which places the drone in
    front of the subject alone: in a couple that is where the partner stands (0.77-0.96 m from
    it in the five shared salsa takes), a breach before anything has flown. With ``couple`` the
    circle is centred on the couple centroid and the camera looks at it (section 9), and the turn
    clears every performer, the lead too (round the couple centroid the lead is nearer than R);
    the azimuth still starts from the lead's facing. ``turn`` (rad) is added to the facing before
    the clearing turn: drone k of a crew of N starts ``k * pi / N`` round (spec v4 section 10),
    and the turn keeps it ``separation`` from the start positions of ``drones`` (the crew's drones
    before it: the partner's clearance may turn two drones onto one point)."""
    lead = motion.joints[0]
    theirs = None if others is None or not len(others) else np.asarray(others, dtype=float).reshape(-1, 3)
    c0 = centroid(lead) if theirs is None or not couple else centroid(np.concatenate([lead, theirs]))
    # round the couple centroid the lead is no longer 2.5 m away either: clear of everyone then
    keep_clear = theirs if theirs is None or not couple else np.concatenate([lead, theirs])
    azimuth = clear_azimuth(c0, facing_azimuth(lead) + turn, circle, keep_clear, clearance, drones, separation)
    pos = circle_point(c0, azimuth, circle)
    yaw, pitch = CameraAim.feed_forward(pos, c0)
    return pos, yaw, pitch


def start_turn(drone: int, drones: int) -> float:
    """How far (rad) round the circle from the start azimuth drone ``drone`` of ``drones`` starts:
    ``drone * pi / drones`` (spec v4 section 10)."""
    return drone * math.pi / drones


def start_azimuth_deg(position: np.ndarray, motion: Motion | Take, couple: bool = False) -> float:
    """The azimuth (deg) of ``position`` round what an episode of ``motion`` films at t = 0: the
    couple's centroid with ``couple`` (a take), else the lead's (the start of an offline plan)."""
    lead = motion.lead if isinstance(motion, Take) else motion
    c0 = (motion.centroid() if couple and isinstance(motion, Take) else centroid(lead.joints))[0]
    return math.degrees(math.atan2(position[1] - c0[1], position[0] - c0[0]))


__all__ = ["start_azimuth_deg", "start_pose", "start_turn"]
