"""The Director: observations in, commands out. The decision-making half of the closed loop.

It holds the planner (the method), the guidance that turns waypoints into a smooth reference
within the airframe's limits, the keep-out around the subject, the camera aim (feed-forward
look-at + screen PID, paper Sec. III-C), and the filters they keep. It owns no clock and no
I/O: a world (simulated, or live over MAVLink) steps it with timestamped
:class:`~dronecine.records.Observation` s and applies the :class:`~dronecine.records.Command` s it
returns. It never sees the true state, so the same object flies a simulation and a real drone,
and a test can step it by hand.

Per step, in this order:

1. the subject filter takes the observed centroid (guidance follows the filtered subject);
2. at a camera frame, the screen PID takes the measurement and the planner observes the subject;
3. every ``planner.period`` seconds, the planner makes a new waypoint;
4. the waypoint's goal, kept out of the safe disc, goes through the reference shaper with the
   yaw the camera aim asks for; the aim's pitch is the gimbal command.
"""

from __future__ import annotations

import math

import numpy as np

from dronecine.camera.aim import CameraAim
from dronecine.config import AirframeLimits, FramingConfig, SafetyConfig
from dronecine.guidance import ReferenceShaper, SubjectFilter, keep_out
from dronecine.planners.base import Planner, Waypoint, WorldWaypoint
from dronecine.records import Command, Observation, PlanRecord


class Director:
    """Planner + guidance + keep-out + camera aim, stepped at a fixed control ``period`` (s)."""

    def __init__(self, planner: Planner, period: float, airframe: AirframeLimits = AirframeLimits(),
                 safety: SafetyConfig = SafetyConfig(), framing: FramingConfig = FramingConfig(),
                 subject_filter_hz: float = 1.0) -> None:
        if not period > 0:
            raise ValueError(f"the control period must be positive, got {period}")
        self.planner = planner
        self.period = period
        self.airframe = airframe
        self.safety = safety
        self.framing = framing
        self.subject_filter_hz = subject_filter_hz
        self.aim = CameraAim(framing)
        self._started = False

    def reset(self, obs: Observation, camera_yaw: float, camera_pitch: float) -> None:
        """Start hovering: ``obs`` is the first observation, and the subject is centred with
        the camera at ``camera_yaw`` / ``camera_pitch`` (the operator framed the shot)."""
        c = obs.centroid
        self.aim = CameraAim(self.framing)
        self.aim.frame(obs.own.position, c, camera_yaw, camera_pitch)
        self.shaper = ReferenceShaper(self.airframe, self.safety.safe_distance, obs.own.position, obs.own.yaw)
        self.planner.reset(obs)
        self.waypoint: Waypoint = WorldWaypoint(obs.t, obs.own.position.copy())
        self.subject = SubjectFilter(self.subject_filter_hz * 2 * math.pi, c)
        self.next_plan = obs.t
        self._started = True

    def step(self, obs: Observation) -> Command:
        """One control step at ``obs.t`` (one ``period`` after the previous one)."""
        if not self._started:
            raise RuntimeError("Director.step before Director.reset")
        dt = self.period
        t = obs.t
        c = obs.centroid
        safe = self.safety.safe_distance
        c_xy, c_vel = self.subject.update(c, dt)
        if obs.camera is not None:
            self.aim.measure(obs.camera.uv, obs.camera.interval, obs.camera.intrinsics)
            self.planner.observe(obs)
        plan = None
        if t >= self.next_plan - 1e-9:
            self.waypoint = self.planner.plan(obs)
            target, _ = self.waypoint.goal(t + self.planner.period, c_xy, c_vel)
            plan = PlanRecord(t, keep_out(target, c[:2], safe), dict(self.waypoint.info))
            self.next_plan += self.planner.period
        goal, goal_vel = self.waypoint.goal(t, c_xy, c_vel)
        goal = keep_out(goal, c[:2], safe)
        yaw_cmd, pitch_cmd = self.aim.command(obs.own.position, c)
        sp = self.shaper.step(goal, np.asarray(goal_vel), yaw_cmd, dt, keep_out_center=c[:2])
        return Command(t, sp, pitch_cmd, yaw_cmd, plan)
