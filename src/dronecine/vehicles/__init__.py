"""Simulated vehicles behind one seam (:class:`~dronecine.vehicles.base.SimulatedVehicle`).

:data:`VEHICLES` maps each ``--vehicle`` name to a factory
``(disturbances, duration, dt, seed) -> SimulatedVehicle``.
"""

from __future__ import annotations

from collections.abc import Callable

from dronecine.config import DisturbanceConfig
from dronecine.registry import Registry
from dronecine.vehicles.base import SimulatedVehicle

VehicleFactory = Callable[[DisturbanceConfig, float, float, int], SimulatedVehicle]


def _quadrotor(disturbances: DisturbanceConfig, duration: float, dt: float, seed: int) -> SimulatedVehicle:
    from dronecine.vehicles.rotorpy_quad import RotorPyQuadrotor

    return RotorPyQuadrotor(disturbances, duration, dt, seed)


def _point_mass(disturbances: DisturbanceConfig, duration: float, dt: float, seed: int) -> SimulatedVehicle:
    from dronecine.vehicles.point_mass import PointMassVehicle

    return PointMassVehicle(disturbances, duration, dt, seed)


def _quadrotor_rotorpy(disturbances: DisturbanceConfig, duration: float, dt: float, seed: int) -> SimulatedVehicle:
    from dronecine.vehicles.rotorpy_quad import RotorPyQuadrotor

    return RotorPyQuadrotor(disturbances, duration, dt, seed, integrator="rotorpy")


# quadrotor: RotorPy's model and controller on a fixed-step integrator (fast); quadrotor-rotorpy:
# the same with RotorPy's own adaptive solve_ivp (the reference the fast path is checked against)
VEHICLES: Registry[VehicleFactory] = Registry("vehicle", {
    "quadrotor": _quadrotor, "quadrotor-rotorpy": _quadrotor_rotorpy, "point-mass": _point_mass,
})

__all__ = ["VEHICLES", "SimulatedVehicle", "VehicleFactory"]
