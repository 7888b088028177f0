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
from collections.abc import Sequence

import numpy as np

G = 9.81


Floats = Sequence[float]  # a short vector as plain floats (a tuple or a list)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion ``[i, j, k, w]`` (normalized first, as SciPy does)."""
    x, y, z, w = (q / math.sqrt(float(q @ q))).tolist()  # floats: NumPy scalars' arithmetic costs 3x
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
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
        self._rotor_rows = [tuple(map(float, r)) for r in self.rotors]
        self._dirs = tuple(map(float, self.rotor_dir))
        self._drag = tuple(map(float, self.drag))
        self._I = tuple(tuple(map(float, row)) for row in self.inertia)
        self._Iinv = tuple(tuple(map(float, row)) for row in self.inv_inertia)

    def _wrench(self, w: Floats, speeds: Floats, vb: Floats) -> tuple[tuple, tuple]:
        # scalar arithmetic: for 3-vectors and 4 rotors NumPy's per-call overhead is most of the cost
        w0, w1, w2 = w
        b0, b1, b2 = vb
        kd, kz, kh, keta, km, kflap = self.k_d, self.k_z, self.k_h, self.k_eta, self.k_m, self.k_flap
        fx = fy = fz = mx = my = mz = 0.0
        for (rx, ry, rz), d, sp in zip(self._rotor_rows, self._dirs, speeds, strict=True):
            lx = b0 + w1 * rz - w2 * ry  # the rotor's airspeed: body airspeed + w x r
            ly = b1 + w2 * rx - w0 * rz
            lz = b2 + w0 * ry - w1 * rx
            Fx = -sp * kd * lx  # rotor drag
            Fy = -sp * kd * ly
            Fz = keta * sp * sp + kh * (lx * lx + ly * ly) - sp * kz * lz  # thrust, lift, induced drag
            fx += Fx
            fy += Fy
            fz += Fz
            mx += ry * Fz - rz * Fy - kflap * sp * ly  # r x F, and blade flapping -k_flap w (l x e3)
            my += rz * Fx - rx * Fz + kflap * sp * lx
            mz += rx * Fy - ry * Fx + d * km * sp * sp
        nb = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        cx, cy, cz = self._drag
        return (fx - nb * cx * b0, fy - nb * cy * b1, fz - nb * cz * b2), (mx, my, mz)

    def derivative(self, v: np.ndarray, q: np.ndarray, w: np.ndarray, wind: np.ndarray,
                   speeds: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(v_dot, q_dot, w_dot)`` (the position's derivative is ``v``)."""
        vd, qd, wd = self._derivative(tuple(map(float, v)), tuple(map(float, q)), tuple(map(float, w)),
                                      tuple(map(float, wind)), tuple(map(float, speeds)))
        return np.array(vd), np.array(qd), np.array(wd)

    def _derivative(self, v: Floats, q: Floats, w: Floats, wind: Floats, speeds: Floats) -> tuple[tuple, tuple, tuple]:
        n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        x, y, z, s = q[0] / n, q[1] / n, q[2] / n, q[3] / n  # the rotation of the normalized quaternion
        r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * s), 2 * (x * z + y * s)
        r10, r11, r12 = 2 * (x * y + z * s), 1 - 2 * (x * x + z * z), 2 * (y * z - x * s)
        r20, r21, r22 = 2 * (x * z - y * s), 2 * (y * z + x * s), 1 - 2 * (x * x + y * y)
        d0, d1, d2 = v[0] - wind[0], v[1] - wind[1], v[2] - wind[2]
        vb = (r00 * d0 + r10 * d1 + r20 * d2, r01 * d0 + r11 * d1 + r21 * d2, r02 * d0 + r12 * d1 + r22 * d2)
        (f0, f1, f2), (m0, m1, m2) = self._wrench(w, speeds, vb)
        mass = self.mass
        vdot = ((r00 * f0 + r01 * f1 + r02 * f2) / mass, (r10 * f0 + r11 * f1 + r12 * f2) / mass,
                (r20 * f0 + r21 * f1 + r22 * f2) / mass - G)
        (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = self._I
        w0, w1, w2 = w
        h0, h1, h2 = i00 * w0 + i01 * w1 + i02 * w2, i10 * w0 + i11 * w1 + i12 * w2, i20 * w0 + i21 * w1 + i22 * w2
        t0, t1, t2 = m0 - (w1 * h2 - w2 * h1), m1 - (w2 * h0 - w0 * h2), m2 - (w0 * h1 - w1 * h0)
        (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = self._Iinv
        wdot = (j00 * t0 + j01 * t1 + j02 * t2, j10 * t0 + j11 * t1 + j12 * t2, j20 * t0 + j21 * t1 + j22 * t2)
        q0, q1, q2, q3 = q
        qdot = (0.5 * (q3 * w0 - q2 * w1 + q1 * w2), 0.5 * (q2 * w0 + q3 * w1 - q0 * w2),
                0.5 * (-q1 * w0 + q0 * w1 + q3 * w2), 0.5 * (-q0 * w0 - q1 * w1 - q2 * w2))
        return vdot, qdot, wdot

    def step(self, state: dict, cmd_speeds: np.ndarray, dt: float) -> dict:
        """One RK4 step of ``dt`` with the motor speeds commanded (clipped, held) over it."""
        lo, hi = self.speed_min, self.speed_max
        cmd = tuple(min(max(float(c), lo), hi) for c in cmd_speeds)
        s0 = tuple(map(float, state["rotor_speeds"]))

        def speeds(t: float) -> list:
            e = math.exp(-t / self.tau_m)
            return [c + (a - c) * e for c, a in zip(cmd, s0, strict=True)]

        def add(a: Floats, b: Floats, k: float) -> list:  # (lists: a comprehension's is the cheapest)
            return [ai + k * bi for ai, bi in zip(a, b, strict=True)]

        h = dt
        x, v, q, w = (tuple(map(float, state[k])) for k in ("x", "v", "q", "w"))
        wind = tuple(map(float, state["wind"]))
        mid, end = speeds(0.5 * h), speeds(h)
        k1v, k1q, k1w = self._derivative(v, q, w, wind, s0)
        v2, q2, w2 = add(v, k1v, 0.5 * h), add(q, k1q, 0.5 * h), add(w, k1w, 0.5 * h)
        k2v, k2q, k2w = self._derivative(v2, q2, w2, wind, mid)
        v3, q3, w3 = add(v, k2v, 0.5 * h), add(q, k2q, 0.5 * h), add(w, k2w, 0.5 * h)
        k3v, k3q, k3w = self._derivative(v3, q3, w3, wind, mid)
        v4, q4, w4 = add(v, k3v, h), add(q, k3q, h), add(w, k3w, h)
        k4v, k4q, k4w = self._derivative(v4, q4, w4, wind, end)

        def rk(y: Floats, a: Floats, b: Floats, c: Floats, d: Floats) -> np.ndarray:
            return np.array([yi + h / 6.0 * (ai + 2 * bi + 2 * ci + di) for yi, ai, bi, ci, di in zip(y, a, b, c, d,
                                                                                                     strict=True)])

        q_new = rk(q, k1q, k2q, k3q, k4q)
        return {
            "x": rk(x, v, v2, v3, v4),
            "v": rk(v, k1v, k2v, k3v, k4v),
            "q": q_new / math.sqrt(float(q_new @ q_new)),
            "w": rk(w, k1w, k2w, k3w, k4w),
            "wind": state["wind"],
            "rotor_speeds": np.clip(np.array(end), lo, hi),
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
        # the same as tuples, for scalar arithmetic
        self._kp_pos = tuple(np.broadcast_to(self.kp_pos, 3).tolist())
        self._kd_pos = tuple(np.broadcast_to(self.kd_pos, 3).tolist())
        self._kp_att = tuple(np.broadcast_to(self.kp_att, 3).tolist())
        self._kd_att = tuple(np.broadcast_to(self.kd_att, 3).tolist())
        self._I = tuple(tuple(row) for row in self.inertia.tolist())
        self._TM_to_f = tuple(tuple(row) for row in self.TM_to_f.tolist())


def se3_motor_speeds(g: SE3Gains, x: np.ndarray, v: np.ndarray, q: np.ndarray, w: np.ndarray,
                     x_des: np.ndarray, v_des: np.ndarray, a_des: np.ndarray, yaw: float, yaw_dot: float) -> np.ndarray:
    """``SE3Control.update(...)["cmd_motor_speeds"]`` for the given (estimated) state (scalar
    arithmetic; ``tests/test_fast_quad.py`` checks it against RotorPy's on random states)."""
    kp, kd, m = g._kp_pos, g._kd_pos, g.mass
    F = [m * (-kp[i] * (float(x[i]) - float(x_des[i])) - kd[i] * (float(v[i]) - float(v_des[i])) + float(a_des[i]))
         for i in range(3)]
    F[2] += m * G
    R = quat_to_matrix(q)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    u1 = F[0] * r02 + F[1] * r12 + F[2] * r22
    nF = math.sqrt(F[0] * F[0] + F[1] * F[1] + F[2] * F[2])
    b3 = (F[0] / nF, F[1] / nF, F[2] / nF)
    c1 = (math.cos(yaw), math.sin(yaw), 0.0)
    b2 = (b3[1] * c1[2] - b3[2] * c1[1], b3[2] * c1[0] - b3[0] * c1[2], b3[0] * c1[1] - b3[1] * c1[0])
    n2 = math.sqrt(b2[0] * b2[0] + b2[1] * b2[1] + b2[2] * b2[2])
    b2 = (b2[0] / n2, b2[1] / n2, b2[2] / n2)
    b1 = (b2[1] * b3[2] - b2[2] * b3[1], b2[2] * b3[0] - b2[0] * b3[2], b2[0] * b3[1] - b2[1] * b3[0])
    D = ((b1[0], b2[0], b3[0]), (b1[1], b2[1], b3[1]), (b1[2], b2[2], b3[2]))  # R_des, columns b1 b2 b3
    Rm = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))

    def dt_r(i: int, j: int) -> float:  # (R_des^T R)[i, j]
        return D[0][i] * Rm[0][j] + D[1][i] * Rm[1][j] + D[2][i] * Rm[2][j]

    # S = 0.5 (R_des^T R - R^T R_des); att_err = vee(S) = (-S[1,2], S[0,2], -S[0,1])
    e0 = -0.5 * (dt_r(1, 2) - dt_r(2, 1))
    e1 = 0.5 * (dt_r(0, 2) - dt_r(2, 0))
    e2 = -0.5 * (dt_r(0, 1) - dt_r(1, 0))
    w0, w1, w2 = float(w[0]), float(w[1]), float(w[2])
    kpa, kda = g._kp_att, g._kd_att
    a0 = -kpa[0] * e0 - kda[0] * w0
    a1 = -kpa[1] * e1 - kda[1] * w1
    a2 = -kpa[2] * e2 - kda[2] * (w2 - yaw_dot)
    (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = g._I
    h0, h1, h2 = i00 * w0 + i01 * w1 + i02 * w2, i10 * w0 + i11 * w1 + i12 * w2, i20 * w0 + i21 * w1 + i22 * w2
    u2 = (i00 * a0 + i01 * a1 + i02 * a2 + (w1 * h2 - w2 * h1),
          i10 * a0 + i11 * a1 + i12 * a2 + (w2 * h0 - w0 * h2),
          i20 * a0 + i21 * a1 + i22 * a2 + (w0 * h1 - w1 * h0))
    TM = (u1, u2[0], u2[1], u2[2])
    out = np.empty(4)
    for k, row in enumerate(g._TM_to_f):
        f = (row[0] * TM[0] + row[1] * TM[1] + row[2] * TM[2] + row[3] * TM[3]) / g.k_eta
        out[k] = math.copysign(math.sqrt(abs(f)), f) if f != 0 else 0.0
    return out
