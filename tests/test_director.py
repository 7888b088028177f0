"""The Director stepped by hand, and a planner written here flown through ``run_episode``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dronecine.config import (
    AirframeLimits,
    DisturbanceConfig,
    EpisodeConfig,
    EstimateErrorConfig,
    FramingConfig,
    Intrinsics,
    SafetyConfig,
    WindConfig,
)
from dronecine.director import Director
from dronecine.episode import run_episode
from dronecine.planners.base import WorldWaypoint
from dronecine.records import CameraMeasurement, Observation, VehicleState

from .conftest import t_pose, walking_motion

DT = 1.0 / 120.0
INTR = Intrinsics()
CALM = DisturbanceConfig(WindConfig(enabled=False), EstimateErrorConfig(enabled=False))


class GoTo:
    """A planner written outside the package: fly to a fixed point, and count the calls."""

    name = "go-to"

    def __init__(self, point, period: float = 0.25) -> None:
        self.point = np.asarray(point, dtype=float)
        self.period = period
        self.resets = self.observed = self.plans = 0

    def reset(self, obs: Observation) -> None:
        self.resets += 1

    def observe(self, obs: Observation) -> None:
        self.observed += 1

    def plan(self, obs: Observation) -> WorldWaypoint:
        self.plans += 1
        return WorldWaypoint(obs.t, self.point.copy(), info={"plan": self.plans})


def _obs(t, joints, pos, camera=None, yaw=math.pi):
    return Observation(t, joints, VehicleState(t, np.asarray(pos, float), np.zeros(3), yaw), camera)


def _look_at(pos, target):
    d = np.asarray(target) - np.asarray(pos)
    return math.atan2(d[1], d[0]), math.atan2(d[2], math.hypot(d[0], d[1]))


def _director(planner, **kw):
    return Director(planner, DT, AirframeLimits(), SafetyConfig(1.5), FramingConfig(), **kw)


def test_director_needs_a_reset_first():
    with pytest.raises(RuntimeError, match="reset"):
        _director(GoTo([0, 0, 2])).step(_obs(0.0, t_pose(), [2.5, 0, 2.2]))


def test_the_aim_turns_towards_where_the_subject_appears():
    joints = t_pose()  # faces +x, centroid at the origin
    c = joints.mean(axis=0)
    pos = np.array([2.5, 0.0, 2.2])
    yaw0, pitch0 = _look_at(pos, c)
    d = _director(GoTo(pos))
    d.reset(_obs(0.0, joints, pos, yaw=yaw0), yaw0, pitch0)
    cmd = d.step(_obs(0.0, joints, pos, yaw=yaw0))
    # framed at the start: the aim is the look-at from the estimate, no correction
    assert cmd.aim_yaw == pytest.approx(yaw0, abs=1e-12)
    assert cmd.gimbal_pitch == pytest.approx(pitch0, abs=1e-12)
    # the subject appears 5 deg right of and 3 deg below the centre: turn right (yaw decreases,
    # Z up) and tilt down, by the PID's first output kp e + ki e dt
    err = np.radians([5.0, 3.0])
    uv = np.array(INTR.center) + INTR.focal_px * np.tan(err)
    interval = 4 * DT
    cmd = d.step(_obs(DT, joints, pos, CameraMeasurement(DT, uv, INTR, interval, pitch=pitch0), yaw=yaw0))
    f = FramingConfig()
    expected = f.kp * err + f.ki * err * interval
    assert cmd.aim_yaw == pytest.approx(yaw0 - expected[0], abs=1e-12)
    assert cmd.gimbal_pitch == pytest.approx(pitch0 - expected[1], abs=1e-12)
    assert cmd.aim_yaw < yaw0 and cmd.gimbal_pitch < pitch0
    # a missed detection decays the held correction (time constant lost_decay_s), so the aim
    # returns to the subject's estimated position
    cmd2 = d.step(_obs(2 * DT, joints, pos, CameraMeasurement(2 * DT, None, INTR, interval), yaw=yaw0))
    decay = math.exp(-interval / f.lost_decay_s)
    assert cmd2.aim_yaw == pytest.approx(yaw0 - expected[0] * decay, abs=1e-12)
    for k in range(3, 400):  # 13 s of misses: back to the feed-forward
        cmd2 = d.step(_obs(k * DT, joints, pos, CameraMeasurement(k * DT, None, INTR, interval), yaw=yaw0))
    assert cmd2.aim_yaw == pytest.approx(yaw0, abs=1e-4)


def test_the_pid_corrects_the_aim_not_the_cameras_lag_behind_it():
    """The camera still 10 deg left of where the aim asked (an autopilot's yaw response lags),
    and the subject exactly where the aim points: the frame shows it 10 deg right of centre. The
    aim's error is none, so no correction winds up ("aim"); the camera's own error would have
    turned the aim 10 deg further right at once ("camera", the behaviour before issue 21). The
    default is the aim's."""
    joints = t_pose()
    c = joints.mean(axis=0)
    pos = np.array([2.5, 0.0, 2.2])
    yaw0, pitch0 = _look_at(pos, c)
    lag = math.radians(10.0)
    for error, turned in ((None, 0.0), ("aim", 0.0), ("camera", None)):  # None: the default, the aim's
        framing = FramingConfig() if error is None else FramingConfig(error=error)
        d = Director(GoTo(pos), DT, AirframeLimits(), SafetyConfig(1.5), framing)
        d.reset(_obs(0.0, joints, pos, yaw=yaw0), yaw0, pitch0)
        d.step(_obs(0.0, joints, pos, yaw=yaw0))  # the aim asks for yaw0
        # the camera is at yaw0 + lag (left: Z up), so the subject is lag right of the centre
        uv = np.array(INTR.center) + INTR.focal_px * np.tan(np.array([lag, 0.0]))
        camera = CameraMeasurement(DT, uv, INTR, 4 * DT, pitch=pitch0)
        cmd = d.step(_obs(DT, joints, pos, camera, yaw=yaw0 + lag))
        if turned is None:
            expected = framing.kp * lag + framing.ki * lag * 4 * DT
            assert cmd.aim_yaw == pytest.approx(yaw0 - expected, abs=1e-9)
        else:
            assert cmd.aim_yaw == pytest.approx(yaw0, abs=1e-9)


def test_the_heading_reference_moves_at_the_bearings_rate():
    """A subject walking 1 m/s across, 3 m in front of a still drone: the bearing turns at
    1/3 rad/s, and that is the heading reference's rate, fed forward (else it trails by the
    shaper's time constant)."""
    from dronecine.camera.aim import CameraAim
    from dronecine.guidance import YAW_GAIN, ReferenceShaper

    rate = CameraAim.bearing_rate(np.zeros(3), np.zeros(3), np.array([3.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    assert rate == pytest.approx(1.0 / 3.0, rel=1e-12)
    # a goal heading turning at 0.3 rad/s: with the rate fed forward the reference keeps up
    for ff, lag in ((True, 0.0), (False, 0.3 / YAW_GAIN)):
        shaper = ReferenceShaper(AirframeLimits(), np.zeros(3), 0.0)
        for k in range(240):  # 2 s at 120 Hz
            sp = shaper.step(np.zeros(3), np.zeros(3), 0.3 * k * DT, DT, yaw_goal_rate=0.3 if ff else 0.0)
        assert 0.3 * 239 * DT - sp.yaw == pytest.approx(lag, abs=4e-3)


def test_plans_on_the_planners_period_and_observes_at_camera_frames():
    joints = t_pose()
    pos = np.array([2.5, 0.0, 2.2])
    planner = GoTo([4.0, 3.0, 2.2], period=0.25)
    d = _director(planner)
    d.reset(_obs(0.0, joints, pos), *_look_at(pos, joints.mean(axis=0)))
    plans, cameras = [], 0
    for i in range(120):  # 1 s at 120 Hz, a camera frame every 4 steps
        t = i * DT
        cam = CameraMeasurement(t, None, INTR, 4 * DT) if i % 4 == 0 else None
        cameras += cam is not None
        cmd = d.step(_obs(t, joints, pos, cam))
        if cmd.plan is not None:
            plans.append(cmd.plan)
    assert planner.resets == 1
    assert [p.t for p in plans] == pytest.approx([0.0, 0.25, 0.5, 0.75])
    assert planner.plans == 4 and planner.observed == cameras == 30
    assert [p.info["plan"] for p in plans] == [1, 2, 3, 4]
    np.testing.assert_allclose(plans[0].target, [4.0, 3.0, 2.2])


def _fly_through_the_subject(check_acceleration: bool) -> None:
    joints = t_pose()
    c = joints.mean(axis=0)
    pos = np.array([2.5, 0.0, 2.2])
    d = _director(GoTo([c[0] - 2.5, c[1], 2.2]))  # straight through the subject to the far side
    d.reset(_obs(0.0, joints, pos), *_look_at(pos, c))
    env = AirframeLimits()
    prev = None
    for i in range(600):  # 5 s: the estimate follows the setpoint exactly (a perfect vehicle)
        cmd = d.step(_obs(i * DT, joints, pos))
        sp = cmd.setpoint
        assert math.hypot(*(sp.position[:2] - c[:2])) >= 1.5 - 1e-9
        assert math.hypot(*sp.velocity[:2]) <= env.max_speed_xy + 1e-9
        if prev is not None and check_acceleration:
            assert math.hypot(*(sp.velocity[:2] - prev[:2])) / DT <= env.max_accel_xy + 1e-6
        prev = sp.velocity.copy()
        pos = sp.position.copy()
    assert np.all(np.isfinite(pos))


def test_a_waypoint_through_the_subject_never_becomes_a_setpoint_inside_the_safe_distance():
    _fly_through_the_subject(check_acceleration=False)


def test_the_keep_out_respects_the_acceleration_limit():
    """v1's keep-out zeroed the reference's inward velocity in one step; the guard brakes."""
    _fly_through_the_subject(check_acceleration=True)


def test_a_planner_written_outside_the_package_flies_through_run_episode():
    m = walking_motion(duration=6.0, speed=0.0)  # a subject standing still at the origin
    target = [0.0, -4.0, 2.5]  # a quarter round the subject, outside the guard's routing circle
    planner = GoTo(target, period=0.5)
    rec = run_episode(m, EpisodeConfig(vehicle="point-mass", disturbances=CALM), planner=planner)
    assert rec.method == "go-to"
    assert planner.resets == 1 and planner.plans == len(rec.plans) == 12  # t = 0, 0.5, ..., 5.5
    assert planner.observed == len(rec.t) == 180  # every 30 Hz camera frame
    assert [p.info["plan"] for p in rec.plans] == list(range(1, 13))
    # no wind, no estimate error: the true drone gets there, and keeps the subject framed
    assert np.linalg.norm(rec.position - target, axis=1).min() < 0.05
    assert rec.detected.all()


def test_a_stationary_goal_is_reached_and_held():
    """v1's shaper overshot a stationary goal by 1.2 m and circled it (its braking curve ignored
    the jerk limit); the jerk-aware shaper stops on it."""
    m = walking_motion(duration=6.0, speed=0.0)
    target = np.array([0.0, -4.0, 2.5])
    rec = run_episode(m, EpisodeConfig(vehicle="point-mass", disturbances=CALM), planner=GoTo(target))
    late = rec.t >= 4.0
    assert np.linalg.norm(rec.position[late] - target, axis=1).max() < 0.1


def test_the_guard_is_told_the_vehicle_and_its_reference_each_as_what_it_is():
    """A still T-pose at the origin, the reference held 4 m out on +x, the vehicle's estimate
    drifting 0.5 m nearer: the disc grows by that tracking error (1.5 + 0.75 reach + 0.5 + 0.5 m
    margin); a vehicle behind its reference adds nothing."""
    from dronecine.config import SafetyConfig
    from dronecine.planners.fixed import FixedPlanner  # its reference stays where the drone started

    joints = t_pose()
    safety = SafetyConfig(safe_distance=1.5, margin=0.5)
    for own_x, expected in ((3.5, 3.25), (4.5, 2.75)):
        director = Director(FixedPlanner(), 1.0 / 120.0, safety=safety)
        start = VehicleState(0.0, np.array([4.0, 0.0, 2.2]), np.zeros(3), math.pi)
        director.reset(Observation(0.0, joints, start), math.pi, 0.0)
        own = VehicleState(1 / 120, np.array([own_x, 0.0, 2.2]), np.zeros(3), math.pi)
        director.step(Observation(1 / 120, joints, own))
        assert director.guard.radius == pytest.approx(expected, abs=1e-3), own_x



class RunAt:
    """A planner whose waypoint runs straight at the subject at the origin: a point beyond her,
    moving at ``speed`` towards -x (its velocity is fed forward)."""

    name, period = "run-at", 0.25

    def __init__(self, speed: float) -> None:
        self.speed = speed

    def reset(self, obs: Observation) -> None:
        pass

    def observe(self, obs: Observation) -> None:
        pass

    def plan(self, obs: Observation) -> WorldWaypoint:
        return WorldWaypoint(obs.t, np.array([-3.0, 0.0, 2.2]), np.array([-self.speed, 0.0, 0.0]))


def test_the_last_resort_takes_the_inward_velocity_with_the_position():
    """A point-mass drone 1.9 m from a standing T-pose, already flying at her at 2.5 m/s, its
    waypoint's feed-forward running into her: the last resort moves the setpoint out of the safe
    distance, and the velocity and acceleration fed forward lose their inward part with it. By
    truth the drone keeps the breach clearance (1 m; before issue 32, with the position alone
    projected, it came to 0.91 m)."""
    from dronecine.safety import nearest_joint_distance
    from dronecine.vehicles.point_mass import PointMassVehicle

    joints = t_pose()
    director = _director(RunAt(3.0))
    vehicle = PointMassVehicle(CALM, 4.0, DT)
    vehicle.reset(np.array([1.9, 0.0, 2.2]), math.pi)
    director.reset(_obs(0.0, joints, vehicle.estimate().position), math.pi, 0.0)
    director.shaper.v[:] = vehicle.v[:] = (-2.5, 0.0, 0.0)
    clearance, projected = [], 0.0
    for k in range(1, int(3.0 / DT)):
        est = vehicle.estimate()
        cmd = director.step(Observation(k * DT, joints, est))
        if cmd.projected_m > 0:
            projected = max(projected, cmd.projected_m)
            outward = cmd.setpoint.position[:2] / np.linalg.norm(cmd.setpoint.position[:2])
            assert cmd.setpoint.velocity[:2] @ outward >= -1e-12
            assert cmd.setpoint.acceleration[:2] @ outward >= -1e-12
        vehicle.step(cmd.setpoint, DT)
        clearance.append(nearest_joint_distance(vehicle.truth().position[:2], joints))
    assert projected > 0  # the last resort acted
    assert min(clearance) >= SafetyConfig().breach_clearance
