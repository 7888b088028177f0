"""A crew on one stage: one drone is the episode of before, value for value; two drones fly one
take at once, and each keeps clear of the other by truth."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from dronecine.camera.detectors import GeometricDetector
from dronecine.compose import build_director
from dronecine.config import EpisodeConfig
from dronecine.episode import episode_seed, run_crew, run_episode
from dronecine.planners.base import WorldWaypoint
from dronecine.records import Observation
from dronecine.skeleton import centroid
from dronecine.stage import SimulatedDrone, SimulatedStage, drone_seed
from dronecine.start_pose import start_turn
from dronecine.vehicles.point_mass import PointMassVehicle

POINT_MASS = replace(EpisodeConfig(), vehicle="point-mass")


def test_a_crew_of_one_is_the_episode_value_for_value(embedded_motion):
    """``run_crew(drones=1)`` and ``run_episode`` fly the same loop: every recorded array equal."""
    cfg = replace(POINT_MASS, method="follow-me")
    alone = run_episode(embedded_motion, cfg)
    (crew,) = run_crew(embedded_motion, cfg, drones=1)
    for name in ("position", "position_est", "velocity", "yaw", "yaw_cmd", "pitch", "centroid", "subject_offset"):
        np.testing.assert_array_equal(getattr(crew, name), getattr(alone, name), err_msg=name)
    assert crew.clearance_min == alone.clearance_min and crew.separation_min == math.inf


class MeetAt:
    """A planner that sends every drone to one world point (the crew's worst case: one viewpoint
    wanted by all)."""

    name, period = "meet-at", 0.25

    def __init__(self, point: np.ndarray) -> None:
        self.point = point

    def reset(self, obs: Observation) -> None:
        pass

    def observe(self, obs: Observation) -> None:
        pass

    def plan(self, obs: Observation) -> WorldWaypoint:
        return WorldWaypoint(obs.t, self.point.copy())


def _meeting(motion, cfg: EpisodeConfig, crew_aware: bool = True) -> tuple[float, float, list]:
    """Two point-mass drones in the spec's wind and drift, both sent to one point 4.5 m from the
    subject's start, half-way between their start azimuths; (the nearest they came by truth, the
    nearest either came to a performer, the recordings)."""
    seed = episode_seed(cfg.seed, motion.name)
    c0 = centroid(motion.joints[0])
    drones = []
    wind = None
    for k in range(2):
        vehicle = PointMassVehicle(cfg.disturbances, motion.duration + 1.0, cfg.sim_dt, drone_seed(seed, k), wind)
        wind = vehicle.wind
        director = build_director(cfg, MeetAt(np.zeros(3)), cfg.sim_dt)
        drones.append(SimulatedDrone(vehicle, director, GeometricDetector()))
    stage = SimulatedStage(motion, cfg, drones, seed)
    stage.start()
    # half-way between where the two start, 4.5 m out
    az = [math.atan2(d.true.position[1] - c0[1], d.true.position[0] - c0[0]) for d in drones]
    mid = math.atan2(sum(math.sin(a) for a in az), sum(math.cos(a) for a in az))
    point = np.array([c0[0] + 4.5 * math.cos(mid), c0[1] + 4.5 * math.sin(mid), cfg.circle.height])
    for d in drones:
        d.director.planner.point = point
    if not crew_aware:  # each drone told nothing of the other
        stage._peers = lambda drone: ()  # type: ignore[method-assign]
    while stage.tick():
        pass
    recs = stage.recordings(motion.name, "meet-at")
    return min(r.separation_min for r in recs), min(r.clearance_min for r in recs), recs


def test_two_drones_sent_to_one_point_keep_their_separation_by_truth(embedded_motion):
    """Both drones of a crew sent to the same point: by truth, in the spec's wind and drift, they
    stay ``drone_separation`` (2 m) apart and clear of the dancer; told nothing of each other, the
    flight breaks the separation (1.28 m by truth: only their estimates' drifts kept them apart), the
    test's own check that the scenario is one."""
    cfg = POINT_MASS
    separation, clearance, recs = _meeting(embedded_motion, cfg)
    assert separation >= cfg.safety.drone_separation
    assert clearance >= cfg.safety.breach_clearance
    assert all(r.finite for r in recs)
    blind, _, _ = _meeting(embedded_motion, cfg, crew_aware=False)
    assert blind < cfg.safety.drone_separation


def test_a_crew_starts_round_the_circle_and_films_the_take(embedded_motion):
    """Drone k of N starts k * 180 deg / N round from the start azimuth; every drone of a crew of
    two films the take (its own recording, finite, framed), clear of the dancer and of the other."""
    cfg = replace(POINT_MASS, method="paper")
    recs = run_crew(embedded_motion, cfg, drones=2)
    assert [r.drone for r in recs] == [0, 1]
    c0 = centroid(embedded_motion.joints[0])
    az = [math.atan2(r.position[0, 1] - c0[1], r.position[0, 0] - c0[0]) for r in recs]
    turn = math.remainder(az[1] - az[0], 2 * math.pi)
    assert turn == pytest.approx(start_turn(1, 2), abs=math.radians(1.5))
    for r in recs:
        assert r.finite and r.separation_min >= cfg.safety.drone_separation
        assert r.clearance_min >= cfg.safety.breach_clearance
        assert np.all(np.isfinite(r.position))


def test_a_crew_of_four_is_refused(embedded_motion):
    from dronecine.errors import OptionError

    with pytest.raises(OptionError, match="1 to 3 drones"):
        run_crew(embedded_motion, POINT_MASS, drones=4)
