"""The Director: observations in, commands out. The decision-making half of the closed loop.

It holds the planner (the method), the relative subject estimate (the skeleton fused with the
camera's measurement into the drone's navigation frame), the guidance that turns waypoints into
a smooth reference within the airframe's limits, the safety guard, the camera aim (feed-forward
look-at + screen PID, paper Sec. III-C), and the filters they keep. It owns no clock and no I/O:
a world (simulated, or live over MAVLink) steps it with timestamped
:class:`~dronecine.records.Observation` s and applies the :class:`~dronecine.records.Command` s it
returns. It never sees the true state, so the same object flies a simulation and a real drone,
and a test can step it by hand.

Per step, in this order:

1. the relative estimate predicts, and at a camera frame fuses the measurement; the observed
   joints are moved into the navigation frame, and everything below uses them;
2. the subject filter takes the centroid (guidance follows the filtered subject);
3. at a camera frame, the screen PID takes the detection (a miss decays the held correction)
   and the planner observes the subject;
4. every ``planner.period`` seconds, the planner makes a new waypoint;
5. the safety guard takes the subject, the vehicle's estimate and the reference; the waypoint's
   goal, kept out of the guard's disc, goes through the reference shaper (routed around the
   subject, inward speed bounded by the stopping distance) with the yaw the camera aim asks
   for; the aim's pitch is the gimbal command.

A gap in the observations longer than :data:`GAP_S` (a live world that held the vehicle while
its skeleton stream was stale) starts the reference again from the vehicle's estimate and plans
at once, rather than chasing a reference that stood still meanwhile.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from dronecine.camera.aim import CameraAim
from dronecine.camera.silhouette import read_box
from dronecine.config import AirframeLimits, FramingConfig, RelativeSensingConfig, SafetyConfig
from dronecine.guidance import ReferenceShaper, SubjectFilter
from dronecine.planners.base import Planner, Trajectory, Waypoint, WorldWaypoint
from dronecine.records import Command, Observation, PlanRecord
from dronecine.relative import RelativeSubjectEstimator
from dronecine.safety import SafetyGuard, nearest_joint_distance, project_out, without_inward
from dronecine.separation import CrewGuard, peer_last_resort

GAP_S = 0.25  # s: observations further apart than this re-seed the reference at the vehicle's estimate


class Director:
    """Planner + relative estimate + guidance + safety guard + camera aim, stepped at a fixed
    control ``period`` (s)."""

    def __init__(self, planner: Planner, period: float, airframe: AirframeLimits = AirframeLimits(),
                 safety: SafetyConfig = SafetyConfig(), framing: FramingConfig = FramingConfig(),
                 subject_filter_hz: float = 1.0, relative: RelativeSensingConfig = RelativeSensingConfig()) -> None:
        if not period > 0:
            raise ValueError(f"the control period must be positive, got {period}")
        self.planner = planner
        self.period = period
        self.airframe = airframe
        self.safety = safety
        self.framing = framing
        self.subject_filter_hz = subject_filter_hz
        self.relative_cfg = relative
        self.aim = CameraAim(framing)
        self._started = False

    def reset(self, obs: Observation, camera_yaw: float, camera_pitch: float) -> None:
        """Start hovering: ``obs`` is the first observation, and the subject is centred with
        the camera at ``camera_yaw`` / ``camera_pitch`` (the operator framed the shot)."""
        self.relative = RelativeSubjectEstimator(self.relative_cfg)
        self.relative.t = obs.t
        obs = self.read_camera(obs)
        if obs.camera is not None:  # the framed start view places the subject relative to the drone
            self.relative.update(obs.camera, obs.own, obs.centroid, gate=False)
        # the guard's filter of the skeleton's own motion (its frame, before the fused offset), only
        # where the disc is to weigh it apart from the navigation frame's
        self.guard_skeleton = None if self.safety.approach_offset_weight == 1.0 else \
            SubjectFilter(self.safety.subject_filter_hz * 2 * math.pi, obs.centroid)
        obs = self.in_navigation_frame(obs)
        c = obs.centroid
        self.guard = SafetyGuard(self.airframe, self.safety)
        self.crew_guard = CrewGuard(self.guard, self.airframe, self.safety)  # with the other drones, when there are
        self.aim = CameraAim(self.framing)
        self.aim.frame(obs.own.position, c, camera_yaw, camera_pitch)
        self.shaper = ReferenceShaper(self.airframe, obs.own.position, obs.own.yaw)
        self.planner.reset(obs)
        self.waypoint: Waypoint = WorldWaypoint(obs.t, obs.own.position.copy())
        self.trajectory: Trajectory | None = None  # the waypoint, if a trajectory (tracked with feed-forward)
        self.subject = SubjectFilter(self.subject_filter_hz * 2 * math.pi, c)
        self.guard_subject = SubjectFilter(self.safety.subject_filter_hz * 2 * math.pi, c)
        self.next_plan = obs.t
        self._last_t = obs.t
        self._started = True

    def target(self, t: float, c_xy: np.ndarray, c_vel: np.ndarray,
               hold: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The waypoint's position, velocity and acceleration at ``t``. A trajectory is flown at
        the guard's standoff (its radius, or the routing circle's where larger), with its velocity
        and acceleration fed forward; a point goal is kept out onto the routing circle (no
        acceleration). Both go through the guard's route and barrier."""
        if self.trajectory is not None:
            s = self.trajectory.orbit(t, c_xy, c_vel)
            return s.world(self.guard.standoff(s.radius, hold))
        goal, goal_vel = self.waypoint.goal(t, c_xy, c_vel)
        return self.guard.keep_out(goal), np.asarray(goal_vel), None

    def read_camera(self, obs: Observation) -> Observation:
        """``obs`` with a mask's box (a vision detector's) read as the subject's pixel, bearing and
        range by the skeleton seen from the drone (:func:`~dronecine.camera.silhouette.read_box`),
        the skeleton placed by the offset estimated so far; any other measurement as it is."""
        cam = obs.camera
        if cam is None or cam.extent_px is None:
            return obs
        return replace(obs, camera=read_box(cam, obs.filmed + self.relative.offset, obs.own))

    def in_navigation_frame(self, obs: Observation) -> Observation:
        """``obs`` with the joints moved into the drone's navigation frame by the fused offset."""
        offset = self.relative.offset.copy()
        others = None if obs.others is None else obs.others + offset
        return Observation(obs.t, obs.joints + offset, obs.own, obs.camera, offset, obs.joints_age, others, obs.couple,
                           obs.fresh, obs.peers, obs.drone, obs.accuracy_m)

    def step(self, obs: Observation) -> Command:
        """One control step at ``obs.t`` (one ``period`` after the previous one)."""
        if not self._started:
            raise RuntimeError("Director.step before Director.reset")
        dt = self.period
        t = obs.t
        if t - self._last_t > GAP_S:  # the world paused us (a live stream stalled): start again from here
            self.shaper = ReferenceShaper(self.airframe, obs.own.position, obs.own.yaw)
            self.next_plan = t
        self._last_t = t
        self.relative.predict(t, dt)
        obs = self.read_camera(obs)
        if obs.camera is not None:
            self.relative.update(obs.camera, obs.own, obs.centroid)
        nav = self.in_navigation_frame(obs)
        joints = nav.everyone  # the guard keeps clear of every performer (the planner and the aim see the filmed)
        c = nav.centroid
        c_xy, c_vel = self.subject.update(c, dt)
        _, guard_vel = self.guard_subject.update(c, dt)
        skeleton_vel = None if self.guard_skeleton is None else self.guard_skeleton.update(obs.centroid, dt)[1]
        if obs.camera is not None:
            if obs.camera.uv is None:
                self.aim.lose(obs.camera.interval)
            else:
                self.aim.measure(obs.camera.uv, obs.camera.interval, obs.camera.intrinsics,
                                 (obs.own.yaw, obs.camera.pitch))
            self.planner.observe(nav)
        self.guard.update(joints, guard_vel, obs.own.position[:2], self.shaper.p[:2], t, skeleton_vel)
        plan = None
        if t >= self.next_plan - 1e-9:
            self.waypoint = self.planner.plan(nav)
            self.trajectory = self.waypoint if isinstance(self.waypoint, Trajectory) else None
            target, _, _ = self.target(t + self.planner.period, c_xy, c_vel, hold=False)
            plan = PlanRecord(t, target, dict(self.waypoint.info))
            self.next_plan += self.planner.period
        goal, goal_vel, goal_acc = self.target(t, c_xy, c_vel)
        self.goal, self.subject_velocity = goal, np.asarray(c_vel)  # read by a world that waits for a pose
        yaw_cmd, pitch_cmd = self.aim.command(obs.own.position, c)
        ff = self.framing.yaw_rate_ff
        yaw_rate = CameraAim.bearing_rate(self.shaper.p, self.shaper.v, c_xy, c_vel) if ff else 0.0
        guard: SafetyGuard | CrewGuard = self.guard
        if obs.peers:  # a crew: the other drones' barriers too
            self.crew_guard.update(obs.peers, obs.own.position[:2], self.shaper.p[:2], obs.accuracy_m)
            guard = self.crew_guard
        sp = self.shaper.step(goal, goal_vel, yaw_cmd, dt, guard=guard, goal_acceleration=goal_acc,
                              yaw_goal_rate=yaw_rate)
        clearance = nearest_joint_distance(sp.position[:2], joints)
        projected = 0.0
        if clearance < self.safety.safe_distance:  # the guard's last resort: out of the safe distance
            out = project_out(sp.position[:2], joints, self.safety.safe_distance)
            move = out - sp.position[:2]
            projected = float(np.hypot(*move))
            if projected > 0.0:  # the reference state stays one: no velocity or acceleration back in
                outward = move / projected
                for vel, acc in ((sp.velocity, sp.acceleration), (self.shaper.v, self.shaper.a)):
                    vel[:2] = without_inward(vel[:2], outward)
                    acc[:2] = without_inward(acc[:2], outward)
            self.shaper.p[:2] = out
            sp.position[:2] = out
            clearance = nearest_joint_distance(out, joints)
        if obs.peers:  # and out of every other drone's separation, the same way
            _, moved = peer_last_resort(sp.position[:2], sp.velocity[:2], sp.acceleration[:2], obs.peers,
                                        self.safety.drone_separation)
            if moved > 0.0:
                self.shaper.p[:2], self.shaper.v[:2], self.shaper.a[:2] = sp.position[:2], sp.velocity[:2], \
                    sp.acceleration[:2]
                projected = max(projected, moved)
                clearance = nearest_joint_distance(sp.position[:2], joints)
        return Command(t, sp, pitch_cmd, yaw_cmd, plan, subject_offset=self.relative.offset.copy(),
                       fused=self.relative.fused, setpoint_clearance=clearance,
                       guard_active=self.guard.active or bool(obs.peers and self.crew_guard.active),
                       projected_m=projected, view_quality=float(self.waypoint.info.get("view_quality", 0.0)))
