"""Keeping clear of the crew's other drones (spec v4 section 10): the performers' guard, and a
barrier round each other drone.

A drone knows each other drone by what that drone says of itself (:class:`~dronecine.records.PeerState`:
its estimated position and velocity and how far it trails its setpoint). Round each it keeps a disc
of radius

    rho = drone_separation + drone_margin + the peer's tracking error + this drone's tracking margin

(``drone_margin``: ``safety.drone_margin`` for estimates of the spec's 0.7 m, scaled with the worse
accuracy the two drones' estimators report: :func:`drone_margin`)
(this drone's tracking margin: how much nearer the peer the vehicle is than its reference, as the
performers' guard counts it), and bounds the reference's velocity *relative to the peer* towards it
by the speed from which a jerk-limited stop ends on the disc, the barrier of
:meth:`~dronecine.safety.SafetyGuard.constrain`; inside the disc the reference moves out. The peer
is taken to keep its velocity (it may not brake for this drone). Routing is the performers' guard's
alone: the drones share the routing circle, and a peer on it is a moving obstacle, not a wall.

The last resort of :func:`peer_last_resort` moves a setpoint out to ``drone_separation`` plus the
peer's tracking error from each peer, as the performers' last resort does for the joints.

With no peers, :class:`CrewGuard` is the performers' guard, value for value.
"""

from __future__ import annotations

import numpy as np

from dronecine.config import AirframeLimits, SafetyConfig
from dronecine.jerk_limited import Vec, vec
from dronecine.records import PeerState
from dronecine.safety import SafetyGuard, barrier_speed, tracking_margin, without_inward


class CrewGuard:
    """The performers' ``guard`` (routing, the performers' barrier) and a barrier round each peer."""

    def __init__(self, guard: SafetyGuard, airframe: AirframeLimits, safety: SafetyConfig) -> None:
        self.guard = guard
        self.airframe = airframe
        self.cfg = safety
        self.peers: list[tuple[Vec, Vec, float]] = []  # (position xy, velocity xy, disc radius)
        self.active = False

    def update(self, peers: tuple[PeerState, ...], vehicle_xy: np.ndarray, reference_xy: np.ndarray,
               accuracy_m: float = 0.0) -> None:
        """The other drones as told now, where this vehicle and its reference are, and the accuracy
        this drone's estimator reports (with the peers': the drone margin scales with the worse)."""
        self.peers = []
        for peer in peers:
            p = np.asarray(peer.position, dtype=float)[:2]
            tracking = tracking_margin(vehicle_xy, reference_xy, p)
            rho = drone_margin(self.cfg, accuracy_m, peer.accuracy_m) + self.cfg.drone_separation \
                + peer.tracking_error_m + tracking
            self.peers.append((vec(p), vec(peer.velocity), rho))
        self.active = False

    def route(self, position_xy: Vec | np.ndarray, goal_xy: Vec | np.ndarray) -> tuple[Vec, float]:
        return self.guard.route(position_xy, goal_xy)

    def constrain(self, position_xy: Vec | np.ndarray, velocity_xy: Vec | np.ndarray) -> Vec:
        """The performers' bound, then each peer's: the inward speed relative to the peer at most
        the stopping speed to its disc (outward at ``EXIT_GAIN`` times the depth inside it); where a
        peer's bound changed it, the performers' bound once more (a person comes first: no drone
        pushes this one into the dancers). Plain floats, as the performers' guard."""
        vx, vy = self.guard.constrain(position_xy, velocity_xy)
        env = self.airframe
        pushed = False
        px, py = float(position_xy[0]), float(position_xy[1])
        for (qx, qy), (wx, wy), rho in self.peers:
            rx, ry = px - qx, py - qy
            d = float(np.hypot(rx, ry))
            ox, oy = (rx / d, ry / d) if d > 1e-9 else (1.0, 0.0)
            v_min = barrier_speed(d - rho, env)
            radial = (vx - wx) * ox + (vy - wy) * oy
            if radial < v_min:
                k = v_min - radial
                vx, vy = vx + k * ox, vy + k * oy
                self.active = pushed = True
        if pushed:
            vx, vy = self.guard.constrain(position_xy, (vx, vy))
        speed = float(np.hypot(vx, vy))
        if speed > env.max_speed_xy:
            k = env.max_speed_xy / speed
            vx, vy = vx * k, vy * k
        return vx, vy


NOMINAL_ACCURACY_M = 0.7  # m: the spec's estimate (section 5), for which safety.drone_margin is stated


def drone_margin(cfg: SafetyConfig, own_accuracy_m: float, peer_accuracy_m: float) -> float:
    """The margin kept round a peer for the error of the two drones' relative position:
    ``safety.drone_margin`` for estimates of the spec's accuracy, scaled up with the worse of the
    accuracies the two estimators report (not told: the spec's)."""
    return cfg.drone_margin * max(1.0, max(own_accuracy_m, peer_accuracy_m) / NOMINAL_ACCURACY_M)


def peer_last_resort(position_xy: np.ndarray, velocity_xy: np.ndarray, acceleration_xy: np.ndarray,
                     peers: tuple[PeerState, ...], separation: float) -> tuple[np.ndarray, float]:
    """``position_xy`` moved out to ``separation`` plus each peer's tracking error from it, the
    inward velocity and acceleration taken away with it (in place); and how far it moved (m)."""
    moved = 0.0
    for peer in peers:
        p = np.asarray(peer.position, dtype=float)[:2]
        need = separation + peer.tracking_error_m
        rel = position_xy - p
        d = float(np.hypot(*rel))
        if d >= need:
            continue
        out = rel / d if d > 1e-9 else np.array([1.0, 0.0])
        step = need - d
        position_xy[:] = p + out * need
        velocity_xy[:] = without_inward(velocity_xy, out)
        acceleration_xy[:] = without_inward(acceleration_xy, out)
        moved = max(moved, step)
    return position_xy, moved


__all__ = ["NOMINAL_ACCURACY_M", "CrewGuard", "drone_margin", "peer_last_resort"]
