"""Where on the viewing circle a drone of a crew may film from (spec v4 section 10): out of the
other drones' shots and theirs out of its own, and clear of them.

A camera at azimuth ``a`` on the circle of radius ``R`` round the subject's centre ``c`` looks at
``c``. Another drone at ``p`` is *in its shot* when the angle between the camera's axis
``c - x(a)`` and the ray ``p - x(a)`` is within ``half_view`` (half the lens's horizontal field
of view, and a margin); this drone is in *the other's* shot when, from ``p`` looking at ``c``, the
angle to ``x(a)`` is. For two drones on one circle both angles are ``(180 - D) / 2`` for a central
angle ``D`` between them (the inscribed-angle theorem), so with the default lens (33 degrees) and
a 10 degree margin they must stay within ``180 - 2 * 43 = 94`` degrees of each other. A candidate
nearer a drone than ``apart`` (its separation, its uncertainty and a margin) is out too.

Who gives way (:func:`yielded_to`, ``planner.crew_gives_way``): each drone to the drones whose
viewpoint is "better" than its own by their own maps (the default: the best-placed drone films
free, the others take the best viewpoints it leaves them), to "every" other (another drone in
fewer frames, every camera worse), or to the "earlier" drones of the crew (drone 0 free); the
three measured in docs/results.md ("Two cameras and a cut").

:func:`crew_view` tells the allowed candidates; :func:`within_view` makes a planner's quality map
seek the best viewpoint the others leave it: an allowed azimuth keeps its quality (>= 0), one
that is not scores minus its angular distance to the nearest allowed one, so that a drone whose
reach holds none heads for the nearest. With no other drone every azimuth is allowed, and the
map is the one of a single drone, value for value.
"""

from __future__ import annotations

import math

import numpy as np

from dronecine.records import Observation, PeerState


def crew_view(azimuths_deg: np.ndarray, center_xy: np.ndarray, radius: float, peers: tuple[PeerState, ...],
              half_view_deg: float, apart_m: float) -> np.ndarray:
    """``(len(azimuths),)`` True where a camera there keeps out of every peer's shot, every peer
    out of its own, and ``apart_m`` plus the peer's uncertainty from it."""
    a = np.radians(azimuths_deg)
    cam = center_xy[None, :] + radius * np.stack([np.cos(a), np.sin(a)], axis=1)  # (A, 2)
    ok = np.ones(len(a), dtype=bool)
    cos_view = math.cos(math.radians(half_view_deg))
    for peer in peers:
        p = np.asarray(peer.position, dtype=float)[:2]
        axis = center_xy[None, :] - cam
        ray = p[None, :] - cam
        dist = np.hypot(ray[:, 0], ray[:, 1])
        # the peer in this camera's shot: the angle between the axis and the ray within the view
        cos_in = np.einsum("ij,ij->i", axis, ray) / np.maximum(np.hypot(axis[:, 0], axis[:, 1]) * dist, 1e-9)
        # this camera in the peer's shot (the peer looking at the centre)
        p_axis = center_xy - p
        back = cam - p[None, :]
        cos_out = (back @ p_axis) / np.maximum(np.hypot(*p_axis) * dist, 1e-9)
        ok &= (cos_in < cos_view) & (cos_out < cos_view) & (dist >= apart_m + peer.tracking_error_m)
    return ok


GIVES_WAY = ("every", "earlier", "better")


def yielded_to(obs: Observation, gives_way: str = "every", quality: float = 0.0) -> tuple[PeerState, ...]:
    """The drones ``obs``'s drone keeps out of the shots of: every other ("every"), those before it
    in the crew ("earlier"), or those whose viewpoint is better than its own ``quality`` by their
    own maps, the earlier drone on a tie ("better": the best-placed drone films free)."""
    if gives_way == "every":
        return obs.peers
    if gives_way == "earlier":
        return tuple(p for p in obs.peers if p.drone < obs.drone)
    return tuple(p for p in obs.peers
                 if p.view_quality > quality or (p.view_quality == quality and p.drone < obs.drone))


def within_view(q: np.ndarray, allowed: np.ndarray, azimuths_deg: np.ndarray) -> np.ndarray:
    """``q`` where ``allowed``; elsewhere minus the angular distance (deg / 360) to the nearest
    allowed azimuth; ``q`` itself where none is allowed."""
    if allowed.all() or not allowed.any():
        return q
    gap = np.abs(azimuths_deg[:, None] - azimuths_deg[None, allowed]) % 360.0
    nearest = np.minimum(gap, 360.0 - gap).min(axis=1)
    return np.where(allowed, q, -nearest / 360.0)


__all__ = ["GIVES_WAY", "crew_view", "within_view", "yielded_to"]
