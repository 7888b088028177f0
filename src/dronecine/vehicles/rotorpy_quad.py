"""Quadrotor dynamics from RotorPy: its ``Multirotor`` rigid-body model (AscTec Hummingbird
parameters, rotor aerodynamics and drag on) tracked by its ``SE3Control`` geometric
controller, which acts on the *estimated* state."""

from __future__ import annotations

import math

import numpy as np
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.vehicles.hummingbird_params import quad_params as HUMMINGBIRD
from rotorpy.vehicles.multirotor import Multirotor
from scipy.spatial.transform import Rotation

from dronecine.config import DisturbanceConfig
from dronecine.records import Setpoint, VehicleState
from dronecine.vehicles.base import SimulatedVehicle


class RotorPyQuadrotor(SimulatedVehicle):
    """RotorPy multirotor + SE(3) controller behind the :class:`~dronecine.vehicles.base.Vehicle` seam."""

    name = "quadrotor"

    def __init__(self, disturbances: DisturbanceConfig, duration: float, dt: float = 0.01,
                 seed: int = 0, params: dict | None = None) -> None:
        super().__init__(disturbances, duration, dt, seed)
        self.params = dict(HUMMINGBIRD if params is None else params)
        self.model = Multirotor(self.params, control_abstraction="cmd_motor_speeds", aero=True,
                                integrator_kwargs={"method": "RK45", "rtol": 1e-5, "atol": 1e-7})
        self.controller = SE3Control(self.params)
        # Per-axis attitude gains: the Hummingbird's roll/pitch gains on yaw ask for more yaw
        # moment than its rotors' drag torque can give for a few degrees of heading error, the
        # rotors saturate and the vehicle loses attitude control. A softer yaw loop
        # (natural frequency 7.7 rad/s, damping ~1) keeps the yaw torque within authority.
        self.controller.kp_att = np.array([self.controller.kp_att, self.controller.kp_att, self.KP_YAW])
        self.controller.kd_att = np.array([self.controller.kd_att, self.controller.kd_att, self.KD_YAW])
        self.hover_speed = math.sqrt(self.params["mass"] * 9.81 / (4 * self.params["k_eta"]))
        self.state: dict[str, np.ndarray] = {}
        self.integral = np.zeros(3)

    # Outer-loop integral action on the estimated position error, as every autopilot's position
    # controller has (RotorPy's SE3Control is PD only, so a steady wind would leave an offset).
    KP_YAW = 60.0  # 1/s^2
    KD_YAW = 15.0  # 1/s
    KI = 1.0  # 1/s
    INTEGRAL_LIMIT = 2.0  # m

    def _reset_truth(self, position: np.ndarray, yaw: float) -> None:
        self.state = {
            "x": position.copy(),
            "v": np.zeros(3),
            "q": Rotation.from_euler("z", yaw).as_quat(),
            "w": np.zeros(3),
            "wind": self.wind.update(0.0, position),
            "rotor_speeds": np.full(4, self.hover_speed),
        }
        self.integral = np.zeros(3)

    def truth(self) -> VehicleState:
        s = self.state
        return VehicleState(self.t, s["x"].copy(), s["v"].copy(), _heading(s["q"]))

    def _advance(self, setpoint: Setpoint, dt: float) -> None:
        s = self.state
        est = {
            "x": s["x"] + self.error.position(self.t),
            "v": s["v"] + self.error.velocity(self.t),
            "q": (Rotation.from_euler("z", self.error.heading(self.t)) * Rotation.from_quat(s["q"])).as_quat(),
            "w": s["w"],
        }
        self.integral = np.clip(self.integral + (setpoint.position - est["x"]) * dt,
                                -self.INTEGRAL_LIMIT, self.INTEGRAL_LIMIT)
        flat = {
            "x": setpoint.position + self.KI * self.integral,
            "x_dot": setpoint.velocity,
            "x_ddot": setpoint.acceleration,
            "x_dddot": np.zeros(3),
            "x_ddddot": np.zeros(3),
            "yaw": setpoint.yaw,
            "yaw_dot": setpoint.yaw_rate,
        }
        control = self.controller.update(self.t, est, flat)
        s["wind"] = self.wind.update(self.t, s["x"])
        self.state = self.model.step(s, control, dt)


def _heading(q: np.ndarray) -> float:
    """Yaw of the body x axis projected on the ground plane."""
    bx = Rotation.from_quat(q).apply([1.0, 0.0, 0.0])
    return math.atan2(bx[1], bx[0])
