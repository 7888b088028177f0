"""One episode: a take flown on a simulated stage (:mod:`dronecine.stage`) by one drone
(:func:`run_episode`) or a crew (:func:`run_crew`), and recorded.

Both build the parts they are not given from the names in the configuration, through
:func:`~dronecine.compose.compose` (the one place parts are built); everything else is passed in.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable

import numpy as np

from dronecine.camera.base import Detector
from dronecine.cast import Cast
from dronecine.compose import compose
from dronecine.config import EpisodeConfig
from dronecine.editing import Cutter, min_shot_frames
from dronecine.monitor import Monitor, StreamQuality
from dronecine.planners import Planner
from dronecine.records import Recording
from dronecine.skeleton import Motion, Take
from dronecine.stage import SimulatedDrone, SimulatedStage, check_crew, drone_seed
from dronecine.vehicles import SimulatedVehicle


def episode_seed(seed: int, clip: str) -> int:
    """The disturbance seed of one clip: derived from the evaluation seed and the clip's name, so
    that every method meets the same wind and estimate error on a clip, while different clips
    meet different ones (a single draw shared by all clips would bias a whole table)."""
    return int(np.random.SeedSequence([seed, zlib.crc32(clip.encode("utf-8"))]).generate_state(1)[0])


def _cast(motion: Motion | Take, cfg: EpisodeConfig) -> tuple[Motion, list[Motion], Motion | Take]:
    """(the lead, the other performers, what is filmed) of a take."""
    if not isinstance(motion, Take):
        return motion, [], motion
    others = [motion.performer(k) for k in range(1, motion.performers)]
    return motion.lead, others, motion if Cast.of(motion.performers, cfg.films_couple).couple else motion.lead


def run_crew(motion: Motion | Take, cfg: EpisodeConfig = EpisodeConfig(), drones: int = 1,
             progress: Callable[[float], None] | None = None) -> list[Recording]:
    """Fly one take with a crew of ``drones`` (1-3), every drone flying ``cfg.method`` with its own
    planner, vehicle and detector; each drone's recording, drone 0's first. One drone is
    :func:`run_episode`, value for value."""
    check_crew(drones)
    lead, others, filmed = _cast(motion, cfg)
    seed = episode_seed(cfg.seed, lead.name)  # the lead names the episode's seed
    crew: list[SimulatedDrone] = []
    method = cfg.method
    stream = StreamQuality(cfg)  # one skeleton stream: the monitors share its quality maps
    for k in range(drones):
        # without a plan file a rehearsed method's rehearsal is the performance itself (the couple's)
        wind = crew[0].vehicle.wind if crew else None  # the stage's wind and, in part, its GNSS error
        error = crew[0].vehicle.error if crew else None
        parts = compose(cfg, filmed, cfg.sim_dt, seed=drone_seed(seed, k), wind=wind, crew_error=error)
        assert parts.vehicle is not None
        crew.append(SimulatedDrone(parts.vehicle, parts.director, parts.detector,
                                   monitor=Monitor(cfg, stream) if drones > 1 else None))
        method = getattr(parts.planner, "name", cfg.method)
    editor = Cutter(min_shot_frames(cfg.edit.min_shot_s, cfg.camera_rate)) if drones > 1 else None
    return _fly(SimulatedStage(lead, cfg, crew, seed, others, editor), lead.name, method, progress)


def _fly(stage: SimulatedStage, clip: str, method: str, progress: Callable[[float], None] | None) -> list[Recording]:
    """The whole performance on ``stage``; every drone's recording."""
    stage.run(progress, report_every=max(1, stage.n_steps // 50))
    return stage.recordings(clip, method)


def run_episode(motion: Motion | Take, cfg: EpisodeConfig = EpisodeConfig(), planner: Planner | None = None,
                vehicle: SimulatedVehicle | None = None, detector: Detector | None = None,
                progress: Callable[[float], None] | None = None) -> Recording:
    """Fly one episode and record it.

    ``motion`` is one performer, or a :class:`~dronecine.skeleton.Take` of several: then the
    planner and the camera film the couple (spec v3 section 9), or its lead alone with
    ``cfg.subject`` "lead" or the method ``paper-lead`` (the solo protocol); the safety guard and
    the recorded clearance see every performer either way.

    ``planner``, ``vehicle`` and ``detector`` are built from ``cfg.method``, ``cfg.vehicle`` and
    ``cfg.feedback`` only where the caller gave none; a planner may be any object with the
    :class:`~dronecine.planners.base.Planner` members. ``progress`` receives the fraction done
    now and then.
    """
    lead, others, filmed = _cast(motion, cfg)
    seed = episode_seed(cfg.seed, lead.name)  # the lead names the episode's seed, the guard sees all
    # without a plan file a rehearsed method's rehearsal is the performance itself (the couple's)
    parts = compose(cfg, filmed, cfg.sim_dt, seed=seed, planner=planner, vehicle=vehicle, detector=detector)
    assert parts.vehicle is not None
    stage = SimulatedStage(lead, cfg, [SimulatedDrone(parts.vehicle, parts.director, parts.detector)], seed, others)
    return _fly(stage, lead.name, getattr(parts.planner, "name", cfg.method), progress)[0]
