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

KP = (6.5, 6.5, 15.0)  # same position gains as RotorPy's SE3Control
KD = (4.0, 4.0, 9.0)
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
        # per axis, on plain floats (three-element arrays cost ten times the arithmetic); the
        # setpoint in the true frame is the estimated one less the estimate's error
        e, ev = self.error.position(self.t).tolist(), self.error.velocity(self.t).tolist()
        x, v, integral = self.x.tolist(), self.v.tolist(), self.integral.tolist()
        wind = self.wind.update(self.t, self.x).tolist()
        a_cmd = []
        for i, (p_sp, v_sp, a_sp) in enumerate(zip(setpoint.position.tolist(), setpoint.velocity.tolist(),
                                                   setpoint.acceleration.tolist(), strict=True)):
            p_sp, v_sp = p_sp - e[i], v_sp - ev[i]
            integral[i] = min(max(integral[i] + (p_sp - x[i]) * dt, -2.0), 2.0)
            a_cmd.append(KP[i] * (p_sp + KI * integral[i] - x[i]) + KD[i] * (v_sp - v[i]) + a_sp)
        h = float(np.hypot(a_cmd[0], a_cmd[1]))
        if h > MAX_TILT_ACCEL:
            a_cmd[0], a_cmd[1] = a_cmd[0] * (MAX_TILT_ACCEL / h), a_cmd[1] * (MAX_TILT_ACCEL / h)
        for i in range(3):
            v[i] = v[i] + (a_cmd[i] + DRAG * (wind[i] - v[i])) * dt
            x[i] = x[i] + v[i] * dt
        self.integral, self.v, self.x = np.array(integral), np.array(v), np.array(x)
        yaw_sp = setpoint.yaw - self.error.heading(self.t)
        self.yaw = wrap_pi(self.yaw + (1 - math.exp(-dt / YAW_TAU)) * wrap_pi(yaw_sp - self.yaw))
