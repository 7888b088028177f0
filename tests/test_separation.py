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
    is 2.0 + 1.5 + 0.3 = 3.8 m (separation, drone margin, uncertainty), the gap 2.2 m; the speed
    towards it is cut to the barrier's."""
    assert SAFETY.drone_separation == 2.0 and SAFETY.drone_margin == 1.5
    crew = crew_guard([20.0, 0.0], (peer([14.0, 0.0], 0.3),))
    v = crew.constrain(np.array([20.0, 0.0]), np.array([-4.0, 0.0]))
    assert v[0] == pytest.approx(barrier_speed(6.0 - 3.8, AIRFRAME))
    assert -4.0 < v[0] < 0.0 and crew.active


def test_a_peer_never_pushes_a_drone_into_the_performers():
    """The drone at (3, 0), 1 m outside the performers' 2.0 m disc, with a peer 1 m behind it at
    (4, 0): the peer's disc (3.0 m) pushes it out towards the performer at the exit speed, but the
    performers' bound has the last word: no faster inwards than its stop to the disc allows."""
    crew = crew_guard([3.0, 0.0], (peer([4.0, 0.0]),))
    v = crew.constrain(np.array([3.0, 0.0]), np.zeros(2))
    assert -v[0] == pytest.approx(-barrier_speed(1.0, AIRFRAME))  # inwards no faster than that stop
    assert -v[0] < barrier_speed(1.0 - 3.0, AIRFRAME)  # slower than the peer's push alone


def test_the_last_resort_moves_a_setpoint_out_of_a_peers_separation():
    """A setpoint 1.2 m from a peer 0.3 m uncertain goes out to 2.3 m, its velocity towards the
    peer taken away; the tangential part stays."""
    p, v, a = np.array([1.2, 0.0]), np.array([-1.0, 0.5]), np.array([-2.0, 0.0])
    _, moved = peer_last_resort(p, v, a, (peer([0.0, 0.0], 0.3),), SAFETY.drone_separation)
    np.testing.assert_allclose(p, [2.3, 0.0])
    assert moved == pytest.approx(1.1)
    np.testing.assert_allclose(v, [0.0, 0.5])
    np.testing.assert_allclose(a, [0.0, 0.0])


def test_the_crews_view_leaves_the_viewpoints_out_of_each_others_shot():
    """A peer on the circle (R = 3.8 m) at azimuth 0: by the inscribed-angle theorem a camera at
    central angle D from it sees it (180 - D) / 2 off its axis, so with a half view of 43 degrees
    the azimuths within 180 - 86 = 94 degrees of it are allowed, less those nearer than 2.5 m
    (a chord of 2.5 m is 2 asin(2.5 / 7.6) = 38.4 degrees)."""
    from dronecine.planners.crew_view import crew_view, within_view

    az = np.arange(0.0, 360.0, 1.0)
    w = crew_view(az, np.zeros(2), 3.8, (peer([3.8, 0.0]),), 43.0, 2.5)
    d = np.minimum(az, 360.0 - az)  # the central angle to the peer
    np.testing.assert_array_equal(w, (d < 94.0) & (d >= 38.4))
    assert crew_view(az, np.zeros(2), 3.8, (), 43.0, 2.5).all()  # alone: everywhere
    # a map steered clear: allowed azimuths keep their quality, the rest point to the nearest allowed
    q = within_view(np.full(360, 0.5), w, az)
    assert q[60] == 0.5 and q[0] == pytest.approx(-39.0 / 360.0) and q[180] == pytest.approx(-(180.0 - 93.0) / 360.0)


def test_who_gives_way_every_earlier_or_to_the_better_placed():
    """Drone 1 of three, its own viewpoint 0.6 by its map; drone 0 told 0.6 (a tie: the earlier
    drone films free) and drone 2 told 0.9 (better placed)."""
    from dronecine.planners.crew_view import yielded_to
    from dronecine.records import Observation, PeerState, VehicleState

    peers = (PeerState(0, np.zeros(3), np.zeros(3), 0.0, 0.6), PeerState(2, np.zeros(3), np.zeros(3), 0.0, 0.9))
    obs = Observation(0.0, np.zeros((13, 3)), VehicleState(0.0, np.zeros(3), np.zeros(3), 0.0), peers=peers, drone=1)
    assert [p.drone for p in yielded_to(obs, "every")] == [0, 2]
    assert [p.drone for p in yielded_to(obs, "earlier")] == [0]
    assert [p.drone for p in yielded_to(obs, "better", 0.6)] == [0, 2]
    assert [p.drone for p in yielded_to(obs, "better", 0.95)] == []  # the best placed gives way to no one


def test_the_drone_margin_grows_with_the_accuracy_the_estimators_report():
    """``safety.drone_margin`` (1.5 m) is for estimates of the spec's 0.7 m; with a peer reporting
    1.4 m it doubles, and the barrier's disc with it; an estimator that tells nothing counts as
    the spec's."""
    from dronecine.separation import drone_margin

    m = SAFETY.drone_margin
    assert drone_margin(SAFETY, 0.0, 0.0) == m and drone_margin(SAFETY, 0.35, 0.7) == m
    assert drone_margin(SAFETY, 0.7, 1.4) == pytest.approx(2.0 * m)
    guard = SafetyGuard(AIRFRAME, SAFETY)
    guard.update(np.zeros((1, 3)), np.zeros(3), np.array([20.0, 0.0]), np.array([20.0, 0.0]))
    crew = CrewGuard(guard, AIRFRAME, SAFETY)
    far = PeerState(1, np.array([14.0, 0.0, 2.0]), np.zeros(3), 0.0, 0.0, 1.4)
    crew.update((far,), np.array([20.0, 0.0]), np.array([20.0, 0.0]), 0.7)
    assert crew.peers[0][2] == pytest.approx(2.0 + 2.0 * m)  # separation + the doubled margin
