"""The live loop: a World (whatever owns time and the devices) stepping one Director.

A world hands out timestamped observations, applies the director's commands, and — where it
can — tells the ground truth to a recorder; :func:`fly` is the whole closed loop.
:class:`~dronecine.live.world.LiveWorld` is the world of a flight (skeleton stream + MAVLink
autopilot). The simulation's loop is its stage's (:mod:`dronecine.stage`), which stepped this
same loop, value for value, before it held several drones.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from dronecine.director import Director
from dronecine.records import Command, GroundTruth, Observation, Recorder


class World(Protocol):
    def start(self) -> tuple[Observation, float, float]:
        """Put the drone at its start; the first observation and the camera's yaw and pitch at
        which the subject is centred (the operator framed the shot)."""
        ...

    def observe(self) -> Observation | None:
        """The observation of the current step, or None when the episode is over."""
        ...

    def truth(self) -> GroundTruth:
        """The ground truth of the current step (for the recorder; never for the director)."""
        ...

    def apply(self, command: Command) -> None:
        """Carry out ``command`` and advance to the next step."""
        ...

    @property
    def progress(self) -> float:
        """Fraction of the episode done, in [0, 1]."""
        ...


def fly(world: World, director: Director, recorder: Recorder | None,
        progress: Callable[[float], None] | None = None, report_every: int = 50) -> None:
    """Run the closed loop until the world ends it; ``recorder`` None keeps nothing in memory (a
    live flight whose log on disk is its record)."""
    first, yaw, pitch = world.start()
    director.reset(first, yaw, pitch)
    step = 0
    while (obs := world.observe()) is not None:
        cmd = director.step(obs)
        if recorder is not None:
            recorder.record(obs, cmd, world.truth())
        world.apply(cmd)
        step += 1
        if progress is not None and step % report_every == 0:
            progress(world.progress)
    if progress is not None:
        progress(1.0)
