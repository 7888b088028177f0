"""Simulated vehicles: what the simulated world flies.

A vehicle takes a :class:`~dronecine.records.Setpoint` (a smooth reference in the drone's *own*,
estimated frame) and reports its estimated state, as a real flight controller over MAVLink would.
A simulated vehicle additionally knows the truth (:meth:`SimulatedVehicle.truth`), which only
the world's camera model, the recorder and the metrics may read.
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod

import numpy as np

from dronecine.config import DisturbanceConfig
from dronecine.geometry import wrap_pi
from dronecine.records import Setpoint, VehicleState
from dronecine.vehicles.disturbances import DrydenWind, PositionEstimateError, WindField


@functools.lru_cache(maxsize=8)
def disturbance_draws(disturbances: DisturbanceConfig, duration: float, dt: float,
                      seed: int) -> tuple[DrydenWind, PositionEstimateError]:
    """A vehicle's wind field and estimate error, drawn from ``seed``: the field first either way,
    so the estimate error's draws that follow it are the seed's whether or not the vehicle flies in
    a stage's shared wind. Every method flown on a take meets the same draws (the episode's seed),
    so the last few are kept rather than drawn again (their arrays are read-only: shared)."""
    rng = np.random.default_rng(seed)
    wind = DrydenWind(disturbances.wind, duration, dt, rng)
    error = PositionEstimateError(disturbances.estimate, duration, dt, rng)
    for array in (wind.series, *error.arrays()):
        array.setflags(write=False)
    return wind, error


class SimulatedVehicle(ABC):
    """Common part of the simulated vehicles: clock, wind, estimate error.

    Subclasses implement :meth:`_reset_truth`, :meth:`_advance` and :meth:`truth`.
    """

    name = "simulated"

    def __init__(self, disturbances: DisturbanceConfig, duration: float, dt: float, seed: int,
                 wind: WindField | None = None) -> None:
        self.dt = dt
        own, self.error = disturbance_draws(disturbances, duration + 1.0, dt, seed)
        self.wind: WindField = own if wind is None else wind
        self.t = 0.0

    def reset(self, position: np.ndarray, yaw: float) -> None:
        """Hover at the true ``position`` with the true ``yaw``."""
        self.t = 0.0
        self._reset_truth(np.asarray(position, dtype=float), float(yaw))

    def estimate(self, true: VehicleState | None = None) -> VehicleState:
        """What the flight controller believes; ``true`` is :meth:`truth` when the caller has it."""
        true = self.truth() if true is None else true
        return VehicleState(true.t, true.position + self.error.position(true.t),
                            true.velocity + self.error.velocity(true.t),
                            wrap_pi(true.yaw + self.error.heading(true.t)))

    def step(self, setpoint: Setpoint, dt: float) -> None:
        """Track ``setpoint`` (estimated frame) for ``dt`` seconds."""
        self._advance(setpoint, dt)
        self.t += dt

    # -- for subclasses
    @abstractmethod
    def truth(self) -> VehicleState:
        """The true state (simulation only: the camera model and the metrics read it)."""

    @abstractmethod
    def _reset_truth(self, position: np.ndarray, yaw: float) -> None:
        """Hover at ``position`` with heading ``yaw``."""

    @abstractmethod
    def _advance(self, setpoint: Setpoint, dt: float) -> None:
        """Integrate the dynamics for ``dt`` seconds towards ``setpoint`` (estimated frame)."""

    def _setpoint_to_truth_frame(self, sp: Setpoint) -> Setpoint:
        """Express a setpoint given in the estimated frame in the true frame.

        The controller acts on the estimate: tracking ``p_est = p_true + e`` to ``sp`` means
        the truth goes to ``sp - e``; its heading goes to ``yaw - heading error``.
        """
        e = self.error.position(self.t)
        return Setpoint(sp.position - e, sp.velocity - self.error.velocity(self.t), sp.acceleration,
                        sp.yaw - self.error.heading(self.t), sp.yaw_rate)
