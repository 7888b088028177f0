"""Before filming: the hand-over to external control and the way to the start pose.

1. :func:`take_control`: the first skeleton frame; take-off if asked (the flavour's own, and
   only with every performer at least the safe distance and margin from the take-off point); hold
   setpoints streamed for ``flight.warmup_s`` (PX4 accepts OFFBOARD only after setpoints have
   been flowing); the flavour's control mode asked for.
2. :func:`approach`: the start pose (on the viewing circle in front of the subject) flown by the
   approach's Director (:class:`~dronecine.live.approach.ApproachPlanner`), through the same
   safety guard as filming, until :func:`~dronecine.live.approach.arrived` has settled: held for
   ``flight.settle_s``, or held again that long after it was first reached.

Every tick asks the supervisor's table; before filming, anything but "go on" aborts the flight
(:class:`~dronecine.live.devices.FlightAborted`; the caller leaves the vehicle holding).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from dronecine.camera.aim import CameraAim
from dronecine.director import Director
from dronecine.live.approach import arrived
from dronecine.live.devices import FlightAborted
from dronecine.live.mavlink import hand_over
from dronecine.safety import nearest_joint_distance

if TYPE_CHECKING:
    from dronecine.live.world import LiveWorld


def go_on(world: LiveWorld, t: float = -math.inf) -> None:
    """Before filming: abort unless the supervisor's table says go on."""
    d = world.supervisor.decide(world.status(t))
    if d.verdict != "film":
        if d.stop_commanding:
            world.commanding = False
        raise FlightAborted(d.reason)


def take_control(world: LiveWorld) -> None:
    """The first frame, take-off if asked, ``warmup_s`` of hold setpoints, then external control."""
    f, ap, link = world.flight, world.ap, world.link
    world.skeleton.wait_first(f.first_frame_timeout_s, lambda: go_on(world))
    est = link.estimate()
    if f.takeoff and not (ap.state.armed and est.position[2] > 0.5):
        # the autopilot's take-off climbs straight up, and no guard flies it: nobody may stand there
        safety = world.cfg.safety
        near = nearest_joint_distance(est.position[:2], world.skeleton.read().everyone)  # anyone
        if near < safety.keep_out_radius:
            raise FlightAborted(f"a performer is {near:.2f} m from the take-off point (safety.safe_distance "
                                f"{safety.safe_distance:g} m + margin {safety.margin:g} m): not taking off")
        world.event("taking off")
        ap.takeoff(world.cfg.circle.height)
        world.event(f"took off: {ap.mode}")
    elif not ap.state.armed or est.position[2] < 0.3:
        raise FlightAborted(f"--mavlink {ap.url}: the vehicle is not flying (armed {ap.state.armed}, "
                            f"{est.position[2]:.2f} m up); pass --takeoff")
    est = link.estimate()

    def tick() -> None:
        world.sleep_until(world.clock() + world.period)
        go_on(world)

    if not hand_over(ap, f.warmup_s, lambda: link.send(est.position, np.zeros(3), est.yaw), world.clock, tick):
        link.safe("hold")
        raise FlightAborted(f"--mavlink {ap.url}: {ap.flavour.control_mode} refused (mode {ap.mode})")
    world.commanding = True
    world.commanding_since = ap.clock()
    world.event(f"{ap.flavour.control_mode}: commanding")


def approach(world: LiveWorld, director: Director) -> None:
    """Fly to the start pose with ``director`` (the guard routes round the subject) until it has
    settled — held for ``settle_s`` on end, or held now ``settle_s`` after it was first reached —
    within ``approach_timeout_s``."""
    f = world.flight
    reading = world.skeleton.read()
    est = world.link.estimate()
    yaw, pitch = CameraAim.feed_forward(est.position, world.filmed_centroid(reading))
    world.restart_clock()
    director.reset(world.observation(0.0, est), yaw, pitch)
    t_end = world.clock() + f.approach_timeout_s
    world.event("approach: flying to the start pose")
    first: float | None = None  # when the start pose was first reached
    since: float | None = None  # since when it has held
    while True:
        t = world.next_tick()
        world.skeleton.read()
        est = world.link.estimate()
        go_on(world, t)
        obs = world.observation(t, est)
        cmd = director.step(obs)
        world.carry_out(obs, cmd)
        # settled: the pose has held for settle_s, or settle_s has passed since it was first reached
        # and it holds now (a dancer on the move may never let it hold that long on end)
        if not arrived(obs, cmd, director.goal, director.subject_velocity, f.approach_tolerance_m):
            since = None
        else:
            first = t if first is None else first
            since = t if since is None else since
            if t - since >= f.settle_s - 1e-9 or t - first >= f.settle_s - 1e-9:
                return
        if world.clock() > t_end:
            raise FlightAborted(f"the start pose was not reached within {f.approach_timeout_s:g} s")


__all__ = ["approach", "go_on", "take_control"]
