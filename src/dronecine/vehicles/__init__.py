"""Vehicles behind one seam (:class:`~dronecine.vehicles.base.Vehicle`): simulated now, MAVLink later."""

from __future__ import annotations

from dronecine.disturbances import DisturbanceConfig
from dronecine.errors import OptionError
from dronecine.vehicles.base import Envelope, Setpoint, SimulatedVehicle, Vehicle, VehicleState

VEHICLES: tuple[str, ...] = ("quadrotor", "point-mass")


def make_vehicle(name: str, disturbances: DisturbanceConfig, duration: float, dt: float,
                 seed: int) -> SimulatedVehicle:
    if name == "quadrotor":
        from dronecine.vehicles.rotorpy_quad import RotorPyQuadrotor

        return RotorPyQuadrotor(disturbances, duration, dt, seed)
    if name == "point-mass":
        from dronecine.vehicles.point_mass import PointMassVehicle

        return PointMassVehicle(disturbances, duration, dt, seed)
    raise OptionError(f"unknown vehicle {name!r}; known: {', '.join(VEHICLES)}")


__all__ = ["VEHICLES", "Envelope", "Setpoint", "SimulatedVehicle", "Vehicle", "VehicleState", "make_vehicle"]
