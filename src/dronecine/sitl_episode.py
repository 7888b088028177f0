"""An episode flown by PX4 SITL through the live path (``--vehicle px4``).

Per episode: a fresh SITL instance (:class:`~dronecine.live.px4_sitl.Px4Sitl`), the clip
replayed as a live JSON-lines stream over UDP loopback into the same receiver ``dronecine fly``
uses, the same :class:`~dronecine.live.LiveWorld` and Director, then the instance stopped. The
clip's sensor frame is placed so that the spec's start pose (in front of the subject at t = 0)
is where the vehicle hovers after take-off; the stream holds the first frame until filming
begins, so every method starts from the same state. Time is the autopilot's (SITL may run
faster than real time). Metrics come from SIH's ground truth (HIL_STATE_QUATERNION).

With method ``px4-follow`` (``px4-follow-90``) the vehicle is PX4's own Follow Target flight
task: after the approach it is switched to AUTO.FOLLOW_TARGET with FLW_TGT_DST = R, FLW_TGT_HT
= H and FLW_TGT_FA = 180 deg (90 deg) and fed FOLLOW_TARGET messages at ``FOLLOW_RATE_HZ`` (a
phone's GPS rate), the subject's centroid and velocity; the director then only aims the camera.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from dronecine.camera.base import Detector
from dronecine.cast import Cast
from dronecine.compose import build_planner, check_take, check_vehicle
from dronecine.config import EpisodeConfig, FlightConfig
from dronecine.episode import run_episode
from dronecine.errors import DronecineError
from dronecine.geometry import ned_to_geodetic, zup_to_ned
from dronecine.live.devices import FlightAborted
from dronecine.live.flight import connect, open_receiver, run_flight
from dronecine.live.px4_sitl import Px4Sitl
from dronecine.live.world import LiveWorld, SensorPose
from dronecine.motion.live import encode, encode_bodies
from dronecine.planners import Planner
from dronecine.planners.base import Rehearsal
from dronecine.records import Observation, PlanRecord, Recording
from dronecine.skeleton import Motion, Take, centroid, frame_index_at
from dronecine.start_pose import start_azimuth_deg, start_pose

FOLLOW_RATE_HZ = 5.0
FOLLOW_ANGLE_DEG = {"px4-follow": 180.0, "px4-follow-90": 90.0}
STREAM_RATE_HZ = 30.0
TAKEOFF_SLACK_M = 0.1  # m beyond the take-off rule's clearance from the other performers
KEPT_UP = 0.9  # an episode's recording must hold this share of its camera frames (else it fell behind)


class EpisodeFailed(DronecineError):
    """An episode on SITL did not film what it should (it ended early, or its loop fell behind)."""


RETRIES = 1  # a failed SITL episode is flown once more on a fresh instance (SITL is not deterministic)


class Px4FollowTarget:
    """PX4's own Follow Target, fed FOLLOW_TARGET messages of the subject's centroid."""

    mode = "AUTO.FOLLOW_TARGET"

    def __init__(self, follow_angle_deg: float, rate_hz: float = FOLLOW_RATE_HZ, velocity: bool = False) -> None:
        self.angle = follow_angle_deg
        self.velocity = velocity
        self.period = 1.0 / rate_hz
        self.active = False
        self._next = 0.0
        self._last: tuple[float, np.ndarray] | None = None

    def begin(self, world: LiveWorld) -> None:
        ap = world.ap
        circle = world.cfg.circle
        for name, value in (("FLW_TGT_DST", circle.radius), ("FLW_TGT_HT", circle.height),
                            ("FLW_TGT_FA", self.angle)):
            if not ap.param_set(name, float(value)):
                raise DronecineError(f"PX4 did not confirm parameter {name}")
        reading = world.skeleton.read()
        self._send(world, 0.0, centroid(world.cast(reading).filmed(reading.everyone)))
        if not ap.set_mode(self.mode):
            raise DronecineError(f"PX4 refused {self.mode} (mode {ap.mode})")
        self.active = True
        self._next = self.period

    def step(self, world: LiveWorld, obs: Observation) -> None:
        if obs.t + 1e-9 >= self._next:
            self._send(world, obs.t, obs.sensor_centroid)
            self._next += self.period

    def _send(self, world: LiveWorld, t: float, c: np.ndarray) -> None:
        origin = world.ap.state.origin
        if origin is None:
            raise DronecineError("PX4 sent no EKF origin (GPS_GLOBAL_ORIGIN): cannot place the target")
        vel = np.zeros(3) if self._last is None or t <= self._last[0] else (c - self._last[1]) / (t - self._last[0])
        vel[2] = 0.0
        self._last = (t, c.copy())
        ned = zup_to_ned(c)
        lat, lon = ned_to_geodetic(float(ned[0]), float(ned[1]), origin[:2])
        world.ap.send_follow_target(lat, lon, origin[2], zup_to_ned(vel) if self.velocity else None)


class _ClipFeed:
    """The clip as a live stream: the first frame until ``go()``, then the clip in (autopilot)
    time, one JSON-lines datagram per 1/30 s (a take's performers as bodies 0, 1, ...)."""

    def __init__(self, motion: Motion | Take, clock: Callable[[], float], speed: float) -> None:
        self.motion = motion
        self.clock = clock
        self.speed = speed
        self.address: tuple | None = None
        self._start: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="clip-feed", daemon=True)

    def listening(self, address: tuple) -> None:
        self.address = address
        self._thread.start()

    def go(self) -> None:
        self._start = self.clock()

    def _run(self) -> None:
        import socket

        assert self.address is not None
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            due = self.clock()
            while not self._stop.is_set():
                now = self.clock()
                if now < due:
                    time.sleep(min((due - now) / self.speed, 0.01))
                    continue
                clip_t = 0.0 if self._start is None else now - self._start
                k = int(frame_index_at(self.motion.t, min(max(clip_t, 0.0), self.motion.duration)))
                joints = self.motion.joints[k]
                if isinstance(self.motion, Take):
                    for dgram in encode_bodies("udp", now, dict(enumerate(joints))):
                        sock.sendto(dgram, (self.address[0], self.address[1]))
                else:
                    sock.sendto(encode("udp", now, joints), (self.address[0], self.address[1]))
                due += 1.0 / STREAM_RATE_HZ
        finally:
            sock.close()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)


def run_px4_episode(motion: Motion | Take, cfg: EpisodeConfig, planner: Planner | None = None,
                    progress: Callable[[float], None] | None = None, log_dir: str | None = None,
                    flight: FlightConfig | None = None) -> Recording:
    """Fly ``motion`` with PX4 SITL (speed ``cfg.px4_speed``) and record it from ground truth. A
    take of several performers is streamed as bodies 0, 1, ... (the lead first), filmed as
    ``cfg`` says (the couple, or the lead alone), and its ground truth is every performer's."""
    if isinstance(motion, Take) and motion.performers == 1:
        motion = motion.lead
    check_take(motion)
    take = motion if isinstance(motion, Take) else None
    lead = take.lead if take is not None else motion
    assert isinstance(lead, Motion)
    method = cfg.method
    couple = Cast.of(1 if take is None else take.performers, cfg.films_couple).couple
    if planner is None:  # a rehearsed method rehearses what it films
        planner = build_planner(cfg, motion if couple else lead)
    follow = Px4FollowTarget(FOLLOW_ANGLE_DEG[method]) if method in FOLLOW_ANGLE_DEG else None
    speed = cfg.px4_speed
    flight = flight or FlightConfig(duration_s=motion.duration, takeoff=True, at_end="hold", clock="autopilot")
    with Px4Sitl(speed=speed) as sitl:
        ap = connect(sitl.api_url, 60.0 / min(speed, 1.0), speed)
        try:
            # the clip is placed round where the vehicle stands: read it once the estimate has settled
            # (ready to arm; LOCAL_POSITION_NED's first samples can be a metre off, and a clip placed by
            # them put a partner 1.73 m from the take-off point, which the take-off rule refuses)
            ap.wait_for(lambda: ap.estimate() is not None and ap.state.prearm_ok, 60.0)
            home = ap.estimate()
            if home is None:
                raise DronecineError(f"PX4 SITL instance {sitl.instance} sends no position estimate")
            safety = cfg.safety
            others = None if take is None else take.joints[0, 1:]
            # the take-off point is the start pose, and no performer may stand within the safe distance and
            # margin of it (live/launch.py): turned clear by a little more, since the estimate it is
            # checked with has moved a few centimetres since ``home`` (the clip would else be 2.00 m off
            # and refused, 60_02's partner)
            pos0, _, _ = start_pose(lead, cfg.circle, others, safety.keep_out_radius + TAKEOFF_SLACK_M, couple)
            pose = SensorPose(float(home.position[0] - pos0[0]), float(home.position[1] - pos0[1]), 0.0, 0.0)
            if isinstance(planner, Rehearsal):  # planned from the spec's start pose before filming begins
                planner.prepare(start_azimuth_deg(pos0, motion, couple))
            local = pose.apply(lead.joints if take is None else take.fused)  # every performer, the lead first
            feed = _ClipFeed(motion, lambda: ap.autopilot_time() or 0.0, speed)

            def truth(t: float) -> tuple[int, np.ndarray]:
                k = lead.frame_at(min(max(t, 0.0), lead.duration))
                return k, local[k]

            def status(s: dict) -> None:
                if progress is not None and "t" in s and "event" not in s and s.get("phase") == "film":
                    progress(min(max(s["t"] / motion.duration, 0.0), 1.0))

            rx = open_receiver("udp://127.0.0.1:0", ap, flight)
            try:
                feed.listening(rx.address)
                result = run_flight(ap, rx, cfg, flight, planner, log_dir, pose, status, subject_truth=truth,
                                    follow=follow, on_filming=feed.go, clip=lead.name)
            finally:
                feed.close()
                rx.close()
        finally:
            ap.close()
    if result.recording is None or not result.end_reason.startswith("filmed"):
        raise EpisodeFailed(f"{motion.name}: the PX4 SITL flight ended early: {result.end_reason}")
    expected = motion.duration * flight.control_hz / flight.camera_every
    if len(result.recording.t) < KEPT_UP * expected:  # the loop fell behind the autopilot's clock
        raise EpisodeFailed(f"{motion.name}: the live loop kept up for {len(result.recording.t)} of "
                             f"{expected:.0f} camera frames at --px4-speed {speed:g} (too fast for this machine: "
                             "run it slower)")
    if progress is not None:
        progress(1.0)
    return to_clip_frame(result.recording, pose)


def to_clip_frame(rec: Recording, pose: SensorPose) -> Recording:
    """``rec`` moved from the vehicle's local frame into the clip's (the pose is a translation),
    so that the metrics read it against the clip as it is."""
    if pose.yaw_deg != 0.0:
        raise ValueError("to_clip_frame undoes a translation only")
    d = np.array([pose.x, pose.y, pose.z])
    plans = [PlanRecord(p.t, p.target - d, p.info) for p in rec.plans]
    return replace(rec, position=rec.position - d, position_est=rec.position_est - d, centroid=rec.centroid - d,
                   plans=plans)


def run_clip(motion: Motion | Take, cfg: EpisodeConfig, progress: Callable[[float], None] | None = None,
             detector: Detector | None = None) -> Recording:
    """One episode on the configuration's vehicle, whichever kind it is (``compose.VEHICLE_KINDS``): a
    simulated one in-process (:func:`~dronecine.episode.run_episode`), or an autopilot through the
    live path (:func:`run_px4_episode`, a take's performers streamed as bodies). An SITL episode
    that fails (:class:`EpisodeFailed`, or the flight aborted before filming) is flown again once
    on a fresh instance, with a note on stderr, the failure's reason kept in the recording
    (``Recording.retried``, in the result's rows as ``retries`` and ``retry_reasons``); a second
    failure is the error."""
    if check_vehicle(cfg).simulated:
        return run_episode(motion, cfg, detector=detector, progress=progress)
    failed: list[str] = []
    for attempt in range(RETRIES + 1):
        try:
            return replace(run_px4_episode(motion, cfg, progress=progress), retried=tuple(failed))
        except (EpisodeFailed, FlightAborted) as exc:  # not bad input: what one SITL run did
            if attempt == RETRIES:
                raise
            failed.append(str(exc))
            print(f"dronecine: note: {motion.name} {cfg.method} on PX4 SITL failed ({exc}); flying it again on a "
                  "fresh instance", file=sys.stderr, flush=True)
    raise AssertionError("unreachable")
