"""The fast quadrotor is RotorPy's model: its derivative and controller against RotorPy's own
functions on random states, its integration against RotorPy's ``solve_ivp`` in closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.vehicles.hummingbird_params import quad_params
from rotorpy.vehicles.multirotor import Multirotor

from dronecine.config import DisturbanceConfig, EpisodeConfig
from dronecine.episode import run_episode
from dronecine.metrics import frame_metrics, summarize
from dronecine.skeleton import Motion
from dronecine.vehicles.fast_quad import RotorPyModel, SE3Gains, quat_to_matrix, se3_motor_speeds
from dronecine.vehicles.rotorpy_quad import RotorPyQuadrotor


def _random_state(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return {"x": rng.normal(size=3), "v": rng.normal(scale=3, size=3), "q": q, "w": rng.normal(scale=2, size=3),
            "wind": rng.normal(scale=4, size=3), "rotor_speeds": rng.uniform(300, 900, 4)}


@pytest.mark.parametrize("seed", range(20))
def test_derivative_is_rotorpys(seed):
    rng = np.random.default_rng(seed)
    ref = Multirotor(quad_params, control_abstraction="cmd_motor_speeds", aero=True)
    fast = RotorPyModel(quad_params)
    s = _random_state(rng)
    s["q"] = s["q"] * rng.uniform(0.9, 1.1)  # mid-step, RotorPy's quaternion is not unit either
    cmd = rng.uniform(300, 900, 4)
    expected = ref._s_dot_fn(0.0, Multirotor._pack_state(s), cmd)
    v_dot, q_dot, w_dot = fast.derivative(s["v"], s["q"], s["w"], s["wind"], s["rotor_speeds"])
    np.testing.assert_allclose(v_dot, expected[3:6], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(q_dot, expected[6:10], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(w_dot, expected[10:13], rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose((cmd - s["rotor_speeds"]) / fast.tau_m, expected[16:], rtol=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_controller_is_rotorpys(seed):
    rng = np.random.default_rng(100 + seed)
    ctrl = SE3Control(quad_params)
    ctrl.kp_att = np.array([ctrl.kp_att, ctrl.kp_att, RotorPyQuadrotor.KP_YAW])  # as dronecine configures it
    ctrl.kd_att = np.array([ctrl.kd_att, ctrl.kd_att, RotorPyQuadrotor.KD_YAW])
    s = _random_state(rng)
    flat = {"x": rng.normal(size=3), "x_dot": rng.normal(size=3), "x_ddot": rng.normal(size=3),
            "x_dddot": np.zeros(3), "x_ddddot": np.zeros(3), "yaw": rng.uniform(-3, 3), "yaw_dot": rng.normal()}
    expected = ctrl.update(0.0, s, flat)["cmd_motor_speeds"]
    got = se3_motor_speeds(SE3Gains(ctrl), s["x"], s["v"], s["q"], s["w"], flat["x"], flat["x_dot"], flat["x_ddot"],
                           flat["yaw"], flat["yaw_dot"])
    np.testing.assert_allclose(got, expected, rtol=1e-10)


def test_quaternion_to_matrix_is_scipys():
    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    q = rng.normal(size=4) * 1.3
    np.testing.assert_allclose(quat_to_matrix(q), Rotation.from_quat(q).as_matrix(), atol=1e-12)


def test_same_setpoints_fly_the_same_as_rotorpys_integration():
    """The fixed-step path against RotorPy's adaptive solve_ivp, on the same setpoints: a 3 s
    orbit reference (1.2 m/s round a 2.5 m circle, spun up from a hover), no wind."""
    from dronecine.config import EstimateErrorConfig, WindConfig
    from dronecine.records import Setpoint
    from dronecine.vehicles import VEHICLES

    calm = DisturbanceConfig(WindConfig(enabled=False), EstimateErrorConfig(enabled=False))
    dt, steps = 1.0 / 120.0, 360
    fleet = {v: VEHICLES[v](calm, steps * dt, dt, 0) for v in ("quadrotor", "quadrotor-rotorpy")}
    for vehicle in fleet.values():
        vehicle.reset(np.array([2.5, 0.0, 2.2]), np.pi)
    d = []
    for k in range(steps):
        t = k * dt
        ramp = min(t / 1.0, 1.0)  # angular speed ramps up over the first second
        w = 1.2 / 2.5
        a = w * (t * ramp / 2.0 if t < 1.0 else t - 0.5)
        wt = w * ramp
        sp = Setpoint(np.array([2.5 * np.cos(a), 2.5 * np.sin(a), 2.2]),
                      np.array([-2.5 * wt * np.sin(a), 2.5 * wt * np.cos(a), 0.0]),
                      np.array([-2.5 * wt * wt * np.cos(a), -2.5 * wt * wt * np.sin(a), 0.0]), np.pi + a, wt)
        for vehicle in fleet.values():
            vehicle.step(sp, dt)
        d.append(np.linalg.norm(fleet["quadrotor"].truth().position - fleet["quadrotor-rotorpy"].truth().position))
    assert np.sqrt(np.mean(np.square(d))) < 0.001  # 1 mm RMS (measured 0.15 micrometres)
    assert max(d) < 0.002


def test_closed_loop_agrees_with_rotorpys_integration(embedded_motion):
    """The whole loop, no wind: the fixed-step path against RotorPy's adaptive solve_ivp. The
    commands depend on the vehicle (the safety guard's disc grows by the vehicle's lag behind its
    reference, and the start pose is inside the disc), so the paths part by centimetres during
    the exit manoeuvre; what the metrics make of them agrees."""
    from dronecine.config import EstimateErrorConfig, WindConfig

    m = embedded_motion
    n = int(3.0 * m.fps)
    clip = Motion(t=m.t[:n], joints=m.joints[:n], fps=m.fps, name="05_02")
    calm = DisturbanceConfig(WindConfig(enabled=False), EstimateErrorConfig())
    recs = {v: run_episode(clip, EpisodeConfig(vehicle=v, disturbances=calm))
            for v in ("quadrotor", "quadrotor-rotorpy")}
    d = recs["quadrotor"].position - recs["quadrotor-rotorpy"].position
    assert np.sqrt((d**2).sum(axis=1).mean()) < 0.05  # 5 cm RMS (measured 2.5 cm)
    a, b = (summarize(r, frame_metrics(r, clip)) for r in recs.values())
    assert a.viewpoint_error_deg == pytest.approx(b.viewpoint_error_deg, abs=0.1)
    assert a.screen_error_ratio == pytest.approx(b.screen_error_ratio, abs=0.002)


def test_a_motor_step_follows_rotorpys_first_order_lag():
    """The motors' response to a commanded step, over one 1/120 s step: the exact solution of
    RotorPy's ``w' = (w_cmd - w) / tau_m`` with RotorPy's ``tau_m`` (hand-computed), and RotorPy's
    own integration of the same step (the derivative alone does not see how the lag is integrated)."""
    import math

    fast = RotorPyModel(quad_params)
    ref = Multirotor(quad_params, control_abstraction="cmd_motor_speeds", aero=True)
    dt = 1.0 / 120.0
    s0 = np.full(4, 500.0)
    cmd = np.array([700.0, 650.0, 600.0, 550.0])
    state = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
             "wind": np.zeros(3), "rotor_speeds": s0.copy()}
    got = fast.step(state, cmd, dt)["rotor_speeds"]
    exact = cmd + (s0 - cmd) * math.exp(-dt / quad_params["tau_m"])
    np.testing.assert_allclose(got, exact, rtol=1e-12)
    theirs = ref.step({k: v.copy() for k, v in state.items()}, {"cmd_motor_speeds": cmd}, dt)["rotor_speeds"]
    np.testing.assert_allclose(got, theirs, rtol=1e-3)
    assert abs(got[0] - s0[0]) > 0.5 * (cmd[0] - s0[0])  # a 5 ms lag covers most of an 8 ms step
