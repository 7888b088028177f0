"""RotorPy's quadrotor, fast: the same model, a different integrator and no per-step objects.

RotorPy's ``Multirotor.step`` integrates its state derivative with SciPy's adaptive ``solve_ivp``
(11-27 derivative evaluations per 1/120 s step under wind: the 5 ms motor lag makes the system
stiff) and builds SciPy ``Rotation`` objects in every evaluation. Here:

* :class:`RotorPyModel` re-expresses ``Multirotor._s_dot_fn`` and ``compute_body_wrench`` (rigid
  body, thrust and yaw moments, aerodynamic drag, rotor drag, blade flapping, translational lift;
  no ground contact, no motor noise — as dronecine configures RotorPy) on flat arrays, with the
  parameters read from the same parameter dictionary;
* the motor lag ``w' = (w_cmd - w) / tau`` is solved exactly over the step (the command is held,
  as RotorPy holds it), so the rotor speeds are known in closed form at any instant of the step;
* the rigid body is integrated by one classical fourth-order Runge-Kutta step per 1/120 s with the
  rotor speeds of each stage from that closed form — the stiffness is gone;
* :func:`se3_motor_speeds` re-expresses ``SE3Control.update`` (the motor speeds only).

``tests/test_fast_quad.py`` checks the derivative and the controller against RotorPy's own
functions on random states (so the model stays RotorPy's even when RotorPy changes) and the
integration against RotorPy's ``solve_ivp`` on a recorded clip. ``--vehicle quadrotor-rotorpy``
keeps RotorPy's own integration selectable.
"""

from __future__ import annotations

import math

import numpy as np

G = 9.81


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion ``[i, j, k, w]`` (normalized first, as SciPy does)."""
    x, y, z, w = q / math.sqrt(float(q @ q))
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for 3-vectors (``np.cross`` costs tens of microseconds in its axis handling)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise ``a x b``; ``a`` and ``b`` are ``(n, 3)`` or ``(3,)`` (broadcast over rows)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def quat_dot(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """RotorPy's ``quat_dot``: ``0.5 G(q)^T w`` for ``[i, j, k, w]`` quaternions."""
    q0, q1, q2, q3 = q
    wx, wy, wz = w
    return 0.5 * np.array([
        q3 * wx - q2 * wy + q1 * wz,
        q2 * wx + q3 * wy - q0 * wz,
        -q1 * wx + q0 * wy + q3 * wz,
        -q0 * wx - q1 * wy - q2 * wz,
    ])


class RotorPyModel:
    """``Multirotor``'s state derivative with ``aero=True`` and no ground, from its parameters."""

    def __init__(self, params: dict) -> None:
        self.mass = float(params["mass"])
        self.inertia = np.array([[params["Ixx"], params["Ixy"], params["Ixz"]],
                                 [params["Ixy"], params["Iyy"], params["Iyz"]],
                                 [params["Ixz"], params["Iyz"], params["Izz"]]], dtype=float)
        self.inv_inertia = np.linalg.inv(self.inertia)
        self.drag = np.array([params.get("c_Dx", 0.0), params.get("c_Dy", 0.0), params.get("c_Dz", 0.0)], dtype=float)
        self.rotors = np.array([params["rotor_pos"][k] for k in params["rotor_pos"]], dtype=float)  # (4, 3)
        self.rotor_dir = np.asarray(params["rotor_directions"], dtype=float)
        self.k_eta = float(params["k_eta"])
        self.k_m = float(params["k_m"])
        self.k_d = float(params.get("k_d", 0.0))
        self.k_z = float(params.get("k_z", 0.0))
        self.k_h = float(params.get("k_h", 0.0))
        self.k_flap = float(params.get("k_flap", 0.0))
        self.tau_m = float(params["tau_m"])
        self.speed_min = float(params["rotor_speed_min"])
        self.speed_max = float(params["rotor_speed_max"])
        self.weight = np.array([0.0, 0.0, -self.mass * G])

    def wrench(self, w: np.ndarray, speeds: np.ndarray, airspeed_body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """RotorPy's ``compute_body_wrench``: body-frame force and moment."""
        local = airspeed_body[None, :] + cross_rows(w, self.rotors)  # (4, 3): each rotor's airspeed
        thrust = self.k_eta * speeds**2 + self.k_h * (local[:, 0] ** 2 + local[:, 1] ** 2)
        forces = np.zeros((4, 3))
        forces[:, 0] = -speeds * self.k_d * local[:, 0]  # rotor drag
        forces[:, 1] = -speeds * self.k_d * local[:, 1]
        forces[:, 2] = thrust - speeds * self.k_z * local[:, 2]
        drag = -math.sqrt(float(airspeed_body @ airspeed_body)) * self.drag * airspeed_body
        moment = cross_rows(self.rotors, forces).sum(axis=0)
        flap = -self.k_flap * speeds  # blade flapping: -k_flap w_i (local_i x e3)
        moment[0] += float(flap @ local[:, 1])
        moment[1] -= float(flap @ local[:, 0])
        moment[2] += float(self.rotor_dir @ (self.k_m * speeds**2))
        return forces.sum(axis=0) + drag, moment

    def derivative(self, v: np.ndarray, q: np.ndarray, w: np.ndarray, wind: np.ndarray,
                   speeds: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(v_dot, q_dot, w_dot)`` (the position's derivative is ``v``)."""
        R = quat_to_matrix(q)
        force_b, moment_b = self.wrench(w, speeds, R.T @ (v - wind))
        v_dot = (self.weight + R @ force_b) / self.mass
        w_dot = self.inv_inertia @ (moment_b - cross(w, self.inertia @ w))
        return v_dot, quat_dot(q, w), w_dot

    def step(self, state: dict, cmd_speeds: np.ndarray, dt: float) -> dict:
        """One RK4 step of ``dt`` with the motor speeds commanded (clipped, held) over it."""
        cmd = np.clip(cmd_speeds, self.speed_min, self.speed_max)
        s0 = state["rotor_speeds"]
        x, v, q, w, wind = state["x"], state["v"], state["q"], state["w"], state["wind"]

        def speeds(t: float) -> np.ndarray:
            return cmd + (s0 - cmd) * math.exp(-t / self.tau_m)

        h = dt
        k1v, k1q, k1w = self.derivative(v, q, w, wind, speeds(0.0))
        k1x = v
        v2, q2, w2 = v + 0.5 * h * k1v, q + 0.5 * h * k1q, w + 0.5 * h * k1w
        k2v, k2q, k2w = self.derivative(v2, q2, w2, wind, speeds(0.5 * h))
        k2x = v2
        v3, q3, w3 = v + 0.5 * h * k2v, q + 0.5 * h * k2q, w + 0.5 * h * k2w
        k3v, k3q, k3w = self.derivative(v3, q3, w3, wind, speeds(0.5 * h))
        k3x = v3
        v4, q4, w4 = v + h * k3v, q + h * k3q, w + h * k3w
        k4v, k4q, k4w = self.derivative(v4, q4, w4, wind, speeds(h))
        k4x = v4
        q_new = q + h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
        return {
            "x": x + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x),
            "v": v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v),
            "q": q_new / math.sqrt(float(q_new @ q_new)),
            "w": w + h / 6.0 * (k1w + 2 * k2w + 2 * k3w + k4w),
            "wind": wind,
            "rotor_speeds": np.clip(speeds(h), self.speed_min, self.speed_max),
        }


class SE3Gains:
    """``SE3Control``'s gains and mixer, read from a configured controller."""

    def __init__(self, controller) -> None:  # a rotorpy SE3Control
        self.mass = float(controller.mass)
        self.inertia = np.asarray(controller.inertia, dtype=float)
        self.kp_pos = np.asarray(controller.kp_pos, dtype=float)
        self.kd_pos = np.asarray(controller.kd_pos, dtype=float)
        self.kp_att = np.asarray(controller.kp_att, dtype=float)
        self.kd_att = np.asarray(controller.kd_att, dtype=float)
        self.TM_to_f = np.asarray(controller.TM_to_f, dtype=float)
        self.k_eta = float(controller.k_eta)


def se3_motor_speeds(g: SE3Gains, x: np.ndarray, v: np.ndarray, q: np.ndarray, w: np.ndarray,
                     x_des: np.ndarray, v_des: np.ndarray, a_des: np.ndarray, yaw: float, yaw_dot: float) -> np.ndarray:
    """``SE3Control.update(...)["cmd_motor_speeds"]`` for the given (estimated) state."""
    F_des = g.mass * (-g.kp_pos * (x - x_des) - g.kd_pos * (v - v_des) + a_des + np.array([0.0, 0.0, G]))
    R = quat_to_matrix(q)
    u1 = float(F_des @ R[:, 2])
    b3 = F_des / math.sqrt(float(F_des @ F_des))
    c1 = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    b2 = cross(b3, c1)
    b2 = b2 / math.sqrt(float(b2 @ b2))
    b1 = cross(b2, b3)
    R_des = np.stack([b1, b2, b3]).T
    S = 0.5 * (R_des.T @ R - R.T @ R_des)
    att_err = np.array([-S[1, 2], S[0, 2], -S[0, 1]])
    w_err = w - np.array([0.0, 0.0, yaw_dot])
    u2 = g.inertia @ (-g.kp_att * att_err - g.kd_att * w_err) + cross(w, g.inertia @ w)
    thrusts = g.TM_to_f @ np.array([u1, u2[0], u2[1], u2[2]])
    speeds = thrusts / g.k_eta
    return np.sign(speeds) * np.sqrt(np.abs(speeds))
