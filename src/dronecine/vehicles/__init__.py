"""Simulated vehicles behind one seam (:class:`~dronecine.vehicles.base.SimulatedVehicle`).

:data:`VEHICLES` maps each ``--vehicle`` name to a factory
``(disturbances, duration, dt, seed, wind=None) -> SimulatedVehicle`` (``wind``: a field the
vehicle flies in, shared by a stage's drones; None: its own, drawn from ``seed``); ``identified:FILE`` names a closed
loop identified on an autopilot (:mod:`dronecine.vehicles.identified`), and :func:`vehicle_factory`
gives the factory of either.
"""

from __future__ import annotations

from typing import Protocol

from dronecine.config import DisturbanceConfig
from dronecine.registry import Registry
from dronecine.vehicles.base import SimulatedVehicle
from dronecine.vehicles.disturbances import WindField


class VehicleFactory(Protocol):
    def __call__(self, disturbances: DisturbanceConfig, duration: float, dt: float, seed: int,
                 wind: WindField | None = None) -> SimulatedVehicle: ...


def _quadrotor(disturbances: DisturbanceConfig, duration: float, dt: float, seed: int,
               wind: WindField | None = None) -> SimulatedVehicle:
    from dronecine.vehicles.rotorpy_quad import RotorPyQuadrotor

    return RotorPyQuadrotor(disturbances, duration, dt, seed, wind=wind)


def _point_mass(disturbances: DisturbanceConfig, duration: float, dt: float, seed: int,
                wind: WindField | None = None) -> SimulatedVehicle:
    from dronecine.vehicles.point_mass import PointMassVehicle

    return PointMassVehicle(disturbances, duration, dt, seed, wind=wind)


def _quadrotor_rotorpy(disturbances: DisturbanceConfig, duration: float, dt: float, seed: int,
                       wind: WindField | None = None) -> SimulatedVehicle:
    from dronecine.vehicles.rotorpy_quad import RotorPyQuadrotor

    return RotorPyQuadrotor(disturbances, duration, dt, seed, integrator="rotorpy", wind=wind)


# quadrotor: RotorPy's model and controller on a fixed-step integrator (fast); quadrotor-rotorpy:
# the same with RotorPy's own adaptive solve_ivp (the reference the fast path is checked against)
VEHICLES: Registry[VehicleFactory] = Registry("vehicle", {
    "quadrotor": _quadrotor, "quadrotor-rotorpy": _quadrotor_rotorpy, "point-mass": _point_mass,
})

IDENTIFIED = "identified:"  # --vehicle identified:FILE (dronecine identify's model)


def vehicle_factory(name: str) -> VehicleFactory:
    """The factory of ``--vehicle name``: a registered one, or ``identified:FILE`` (the file is
    read here, so a missing or malformed one fails before any episode)."""
    if name.startswith(IDENTIFIED):
        from dronecine.vehicles.identified import ClosedLoopModel, IdentifiedVehicle

        model = ClosedLoopModel.load(name[len(IDENTIFIED):])

        def identified(disturbances: DisturbanceConfig, duration: float, dt: float, seed: int,
                       wind: WindField | None = None) -> SimulatedVehicle:
            return IdentifiedVehicle(model, disturbances, duration, dt, seed, wind)

        return identified
    return VEHICLES[name]


__all__ = ["IDENTIFIED", "VEHICLES", "SimulatedVehicle", "VehicleFactory", "vehicle_factory"]
