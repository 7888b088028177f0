"""The vehicle seam: what the planner and the episode loop may assume about a drone.

A :class:`Vehicle` takes a :class:`Setpoint` (a smooth reference in the drone's *own*, estimated
frame) and reports its estimated state, as a real flight controller over MAVLink would. A
simulated vehicle additionally knows the truth (:meth:`SimulatedVehicle.truth`), which only
the camera model and the metrics may read.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from dronecine.disturbances import DisturbanceConfig, DrydenWind, PositionEstimateError


@dataclass(frozen=True)
class Envelope:
    """What the vehicle may do (spec section 5 defaults)."""

    max_speed_xy: float = 4.0  # m/s
    max_accel_xy: float = 3.0  # m/s^2
    max_jerk_xy: float = 12.0  # m/s^3, reference smoothing (not in the spec; see docs/method.md)
    max_speed_z: float = 2.0  # m/s
    max_accel_z: float = 2.0  # m/s^2
    max_yaw_rate_deg: float = 100.0  # deg/s
    gimbal_pitch_min_deg: float = -90.0
    gimbal_pitch_max_deg: float = 30.0
    gimbal_rate_deg: float = 90.0  # deg/s
    safe_distance: float = 1.5  # m, horizontal, by the drone's own estimate


@dataclass
class VehicleState:
    t: float
    position: np.ndarray  # (3,) m
    velocity: np.ndarray  # (3,) m/s
    yaw: float  # rad

    def copy(self) -> VehicleState:
        return VehicleState(self.t, self.position.copy(), self.velocity.copy(), self.yaw)


@dataclass
class Setpoint:
    """A reference for the flight controller, in the vehicle's estimated frame."""

    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0
    yaw_rate: float = 0.0


class Vehicle(Protocol):
    """Anything that flies: a simulator here, a MAVLink drone later."""

    name: str

    def reset(self, position: np.ndarray, yaw: float) -> None: ...

    def step(self, setpoint: Setpoint, dt: float) -> None: ...

    def estimate(self) -> VehicleState: ...


class SimulatedVehicle(ABC):
    """Common part of the simulated vehicles: clock, wind, estimate error.

    Subclasses implement :meth:`_reset_truth`, :meth:`_advance` and :meth:`truth`.
    """

    name = "simulated"

    def __init__(self, disturbances: DisturbanceConfig, duration: float, dt: float, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self.dt = dt
        self.wind = DrydenWind(disturbances.wind, duration + 1.0, dt, rng)
        self.error = PositionEstimateError(disturbances.estimate, duration + 1.0, dt, rng)
        self.t = 0.0

    def reset(self, position: np.ndarray, yaw: float) -> None:
        """Hover at the true ``position`` with the true ``yaw``."""
        self.t = 0.0
        self._reset_truth(np.asarray(position, dtype=float), float(yaw))

    def estimate(self) -> VehicleState:
        true = self.truth()
        return VehicleState(true.t, true.position + self.error.position(true.t), true.velocity.copy(),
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
        return Setpoint(sp.position - e, sp.velocity, sp.acceleration,
                        sp.yaw - self.error.heading(self.t), sp.yaw_rate)


def wrap_pi(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
