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
from dronecine.vehicles.disturbances import WindField
from dronecine.vehicles.fast_quad import RotorPyModel, SE3Gains, quat_to_matrix, se3_motor_speeds


class RotorPyQuadrotor(SimulatedVehicle):
    """RotorPy multirotor + SE(3) controller behind the :class:`~dronecine.vehicles.base.Vehicle` seam."""

    name = "quadrotor"

    def __init__(self, disturbances: DisturbanceConfig, duration: float, dt: float = 0.01,
                 seed: int = 0, params: dict | None = None, integrator: str = "rk4",
                 wind: WindField | None = None) -> None:
        super().__init__(disturbances, duration, dt, seed, wind)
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
        if integrator not in ("rk4", "rotorpy"):
            raise ValueError(f"integrator must be 'rk4' or 'rotorpy', got {integrator!r}")
        self.integrator = integrator
        self.fast = RotorPyModel(self.params)
        self.gains = SE3Gains(self.controller)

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
        if self.integrator == "rk4":
            self._advance_fast(setpoint, dt)
            return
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


    def _advance_fast(self, setpoint: Setpoint, dt: float) -> None:
        """The same controller and dynamics (``vehicles/fast_quad.py``), without SciPy objects."""
        s = self.state
        e_pos = self.error.position(self.t)
        x_est = s["x"] + e_pos
        v_est = s["v"] + self.error.velocity(self.t)
        h = 0.5 * self.error.heading(self.t)
        qz = np.array([0.0, 0.0, math.sin(h), math.cos(h)])
        q_est = _quat_mul(qz, s["q"])
        self.integral = np.clip(self.integral + (setpoint.position - x_est) * dt,
                                -self.INTEGRAL_LIMIT, self.INTEGRAL_LIMIT)
        cmd = se3_motor_speeds(self.gains, x_est, v_est, q_est, s["w"], setpoint.position + self.KI * self.integral,
                               setpoint.velocity, setpoint.acceleration, setpoint.yaw, setpoint.yaw_rate)
        s["wind"] = self.wind.update(self.t, s["x"])
        self.state = self.fast.step(s, cmd, dt)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of ``[i, j, k, w]`` quaternions (``a * b``: b first, then a)."""
    ax, ay, az, aw = a.tolist()  # floats: NumPy scalars' arithmetic costs 3x
    bx, by, bz, bw = b.tolist()
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def _heading(q: np.ndarray) -> float:
    """Yaw of the body x axis projected on the ground plane."""
    R = quat_to_matrix(q)
    return math.atan2(R[1, 0], R[0, 0])
