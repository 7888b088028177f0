"""A fast point-mass vehicle with the same interface, for parameter sweeps.

A double integrator whose acceleration is a PD law on the (estimated) tracking error plus the
reference acceleration, with linear aerodynamic drag against the wind, and a first-order yaw.
Reported tables use :class:`~dronecine.vehicles.rotorpy_quad.RotorPyQuadrotor`.
"""

from __future__ import annotations

import math

import numpy as np

from dronecine.config import DisturbanceConfig
from dronecine.geometry import wrap_pi
from dronecine.records import Setpoint, VehicleState
from dronecine.vehicles.base import SimulatedVehicle
from dronecine.vehicles.disturbances import WindField

KP = np.array([6.5, 6.5, 15.0])  # same position gains as RotorPy's SE3Control
KD = np.array([4.0, 4.0, 9.0])
KI = 1.0  # 1/s, outer-loop integral as in RotorPyQuadrotor
DRAG = 0.35  # 1/s, linear drag per unit mass against the air
YAW_TAU = 0.08  # s
MAX_TILT_ACCEL = 9.81 * math.tan(math.radians(35.0))


class PointMassVehicle(SimulatedVehicle):
    name = "point-mass"

    def __init__(self, disturbances: DisturbanceConfig, duration: float, dt: float = 0.01,
                 seed: int = 0, wind: WindField | None = None) -> None:
        super().__init__(disturbances, duration, dt, seed, wind)
        self.x = np.zeros(3)
        self.v = np.zeros(3)
        self.yaw = 0.0
        self.integral = np.zeros(3)

    def _reset_truth(self, position: np.ndarray, yaw: float) -> None:
        self.x, self.v, self.yaw = position.copy(), np.zeros(3), yaw
        self.integral = np.zeros(3)

    def truth(self) -> VehicleState:
        return VehicleState(self.t, self.x.copy(), self.v.copy(), self.yaw)

    def _advance(self, setpoint: Setpoint, dt: float) -> None:
        sp = self._setpoint_to_truth_frame(setpoint)
        self.integral = np.clip(self.integral + (sp.position - self.x) * dt, -2.0, 2.0)
        a_cmd = KP * (sp.position + KI * self.integral - self.x) + KD * (sp.velocity - self.v) + sp.acceleration
        h = np.hypot(a_cmd[0], a_cmd[1])
        if h > MAX_TILT_ACCEL:
            a_cmd[:2] *= MAX_TILT_ACCEL / h
        wind = self.wind.update(self.t, self.x)
        a = a_cmd + DRAG * (wind - self.v)
        self.v = self.v + a * dt
        self.x = self.x + self.v * dt
        self.yaw = wrap_pi(self.yaw + (1 - math.exp(-dt / YAW_TAU)) * wrap_pi(sp.yaw - self.yaw))
