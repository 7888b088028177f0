"""The crew's guard (dronecine.separation) against hand-computed geometry: one performer, a
single joint at the origin (reach 0, still), so the performers' disc is safe_distance + margin =
2.0 m; one peer drone still, so its disc is drone_separation + its tracking error + margin."""

from __future__ import annotations

import numpy as np
import pytest

from dronecine.config import AirframeLimits, SafetyConfig
from dronecine.records import PeerState
from dronecine.safety import SafetyGuard, barrier_speed
from dronecine.separation import CrewGuard, peer_last_resort

AIRFRAME = AirframeLimits()
SAFETY = SafetyConfig()


def crew_guard(vehicle_xy, peers: tuple[PeerState, ...]) -> CrewGuard:
    guard = SafetyGuard(AIRFRAME, SAFETY)
    joint = np.zeros((1, 3))
    vehicle_xy = np.asarray(vehicle_xy, dtype=float)
    guard.update(joint, np.zeros(3), vehicle_xy, vehicle_xy)  # the vehicle on its reference: no lag
    crew = CrewGuard(guard, AIRFRAME, SAFETY)
    crew.update(peers, vehicle_xy, vehicle_xy)
    return crew


def peer(xy, tracking=0.0) -> PeerState:
    return PeerState(1, np.array([*xy, 2.0]), np.zeros(3), tracking)


def test_without_peers_it_is_the_performers_guard():
    crew = crew_guard([5.0, 0.0], ())
    v = np.array([-3.0, 1.0])
    np.testing.assert_array_equal(crew.constrain(np.array([5.0, 0.0]), v),
                                  crew.guard.constrain(np.array([5.0, 0.0]), v))


def test_the_speed_towards_a_peer_is_its_stopping_speed():
    """A drone at (20, 0) heading at 4 m/s to a still peer at (14, 0), 0.3 m uncertain: the disc
    is 2.0 + 0.3 + 0.5 = 2.8 m, the gap 3.2 m; the speed towards it is cut to the barrier's."""
    crew = crew_guard([20.0, 0.0], (peer([14.0, 0.0], 0.3),))
    v = crew.constrain(np.array([20.0, 0.0]), np.array([-4.0, 0.0]))
    assert v[0] == pytest.approx(barrier_speed(6.0 - 2.8, AIRFRAME))
    assert -4.0 < v[0] < 0.0 and crew.active


def test_a_peer_never_pushes_a_drone_into_the_performers():
    """The drone at (3, 0), 1 m outside the performers' 2.0 m disc, with a peer 1 m behind it at
    (4, 0): the peer's disc (2.5 m) pushes it out towards the performer at the exit speed, but the
    performers' bound has the last word: no faster inwards than its stop to the disc allows."""
    crew = crew_guard([3.0, 0.0], (peer([4.0, 0.0]),))
    v = crew.constrain(np.array([3.0, 0.0]), np.zeros(2))
    assert -v[0] == pytest.approx(-barrier_speed(1.0, AIRFRAME))  # inwards no faster than that stop
    assert -v[0] < barrier_speed(1.0 - 2.5, AIRFRAME)  # slower than the peer's push alone


def test_the_last_resort_moves_a_setpoint_out_of_a_peers_separation():
    """A setpoint 1.2 m from a peer 0.3 m uncertain goes out to 2.3 m, its velocity towards the
    peer taken away; the tangential part stays."""
    p, v, a = np.array([1.2, 0.0]), np.array([-1.0, 0.5]), np.array([-2.0, 0.0])
    _, moved = peer_last_resort(p, v, a, (peer([0.0, 0.0], 0.3),), SAFETY.drone_separation)
    np.testing.assert_allclose(p, [2.3, 0.0])
    assert moved == pytest.approx(1.1)
    np.testing.assert_allclose(v, [0.0, 0.5])
    np.testing.assert_allclose(a, [0.0, 0.0])
