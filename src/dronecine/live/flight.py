"""One live flight: the link opened, the parts composed, the loop flown, the vehicle left safe.

:func:`run_flight` is the live side's ``run_episode``: it builds the directors through
:mod:`dronecine.compose` (the one that films, and the one that flies the approach with
``flight.approach_speed``), the :class:`~dronecine.live.world.LiveWorld` around the link and the
skeleton receiver, and runs :func:`~dronecine.live.loop.fly`. Whatever ends it — the supervisor's
table, an error, Ctrl-C or SIGTERM — the autopilot is left in a safe mode.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from dronecine.compose import build_director
from dronecine.config import EpisodeConfig, FlightConfig
from dronecine.errors import OptionError
from dronecine.live.approach import ApproachPlanner
from dronecine.live.autopilot_params import AppliedProfile
from dronecine.live.devices import SensorPose
from dronecine.live.flightlog import FlightLogWriter
from dronecine.live.loop import fly
from dronecine.live.mavlink import MavlinkAutopilot
from dronecine.live.signing import Signing
from dronecine.live.world import AutopilotFollow, LiveWorld, loop_clock
from dronecine.motion.live import SkeletonReceiver
from dronecine.planners.base import Planner
from dronecine.records import Recorder, Recording


class Interrupts:
    """Ctrl-C and SIGTERM set ``world.interrupted`` (the supervisor then ends the flight with the
    ``--at-end`` action) instead of raising in the middle of a MAVLink send; a second one raises
    as usual."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, world: LiveWorld) -> None:
        self.world = world
        self._old: dict = {}

    def __enter__(self) -> Interrupts:
        if threading.current_thread() is threading.main_thread():
            def handler(signum, frame) -> None:
                if self.world.interrupted:
                    raise KeyboardInterrupt
                self.world.interrupted = True
            for sig in self.SIGNALS:
                self._old[sig] = signal.getsignal(sig)
                signal.signal(sig, handler)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


@dataclass
class FlightResult:
    recording: Recording | None  # None when filming never began
    end_reason: str
    events: list[tuple[float, str]]
    setpoints: int
    frames: dict[str, int]
    log: Path | None


def connect(url: str, timeout: float, speed: float | None = None, signing: Signing | None = None) -> MavlinkAutopilot:
    """Open the link (MAVLink 2 signed with ``signing``) and wait for the autopilot's heartbeat and
    its first timed message."""
    ap = MavlinkAutopilot(url, speed=speed, signing=signing)
    try:
        ap.wait_heartbeat(timeout)
        if not ap.wait_for(lambda: ap.state.boot_s is not None, timeout):
            raise OptionError(f"--mavlink {url}: the autopilot sends a heartbeat but no timed messages")
    except BaseException:
        ap.close()
        raise
    return ap


def approach_config(cfg: EpisodeConfig, flight: FlightConfig) -> EpisodeConfig:
    """The approach's configuration: the flight's, its horizontal speed capped at
    ``flight.approach_speed`` (an autopilot trails its reference by about half a second: the
    speed bounds how far inside its path it cuts)."""
    return replace(cfg, airframe=replace(cfg.airframe, max_speed_xy=min(cfg.airframe.max_speed_xy,
                                                                        flight.approach_speed)))


def run_flight(autopilot: MavlinkAutopilot, skeleton_url: str, cfg: EpisodeConfig, flight: FlightConfig,
               planner: Planner, log_dir: str | Path | None = None, sensor_pose: SensorPose = SensorPose(),
               status: Callable[[dict], None] | None = None, video=None,
               subject_truth: Callable[[float], tuple[int, np.ndarray]] | None = None,
               follow: AutopilotFollow | None = None, on_filming: Callable[[], None] | None = None,
               on_listening: Callable[[tuple], None] | None = None, clip: str = "live",
               record: bool = True, skeleton_key: bytes | None = None,
               skeleton_from: tuple[str, int | None] | None = None) -> FlightResult:
    """One live flight with ``planner`` through the same :class:`~dronecine.director.Director` as
    simulation; the autopilot is left in a safe mode whatever ends it (an error included).
    ``record`` keeps the flight's Recording in memory for the result (an episode on SITL); a
    flight with a log does without it — the log is its record, and memory stays flat however
    long it flies. ``cfg.autopilot_params`` names a parameter profile written before the flight
    and restored after it (after the vehicle was left safe)."""
    rx = SkeletonReceiver(skeleton_url, clock=loop_clock(autopilot, flight), lead=flight.lead_body,
                          key=skeleton_key, source=skeleton_from)
    log = None
    try:
        if on_listening is not None:
            on_listening(rx.address)
        method = getattr(planner, "name", cfg.method)
        header = {"config": cfg.flight_dict(), "flight": asdict(flight), "method": method,
                  "autopilot": {"flavour": autopilot.flavour.name, "url": autopilot.url},
                  "skeleton": skeleton_url, "sensor_pose": asdict(sensor_pose), "clip": clip,
                  "camera": "ground truth model" if subject_truth is not None else ("video" if video else "model"),
                  "stream_auth": "hmac-sha256" if skeleton_key is not None else None,
                  "mavlink_signing": autopilot.signing is not None}
        log = FlightLogWriter(log_dir, header) if log_dir is not None else None
        period = 1.0 / flight.control_hz
        clear = cfg.safety.keep_out_radius  # the start turns clear of the other performers
        approach = build_director(approach_config(cfg, flight), ApproachPlanner(cfg.circle, clearance=clear), period)
        world = LiveWorld(autopilot, rx, cfg, flight, log, sensor_pose, subject_truth, cfg.seed, status, video,
                          on_filming, follow, approach)
        director = build_director(cfg, planner, world.period)
        recorder = Recorder() if record else None
        with Interrupts(world), AppliedProfile(autopilot, cfg.autopilot_params, world.event):
            try:
                fly(world, director, recorder)
            except BaseException as exc:
                world.abort("interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt) else str(exc))
                raise
        started = world.phase != "approach"
        rec = recorder.finish(clip, cfg, method=method) if started and recorder is not None else None
        return FlightResult(rec, world.end_reason or "", world.events, world.sent, rx.counts,
                            None if log is None else log.path)
    finally:
        if log is not None:
            log.close()
        rx.close()


__all__ = ["FlightResult", "Interrupts", "approach_config", "connect", "run_flight"]
