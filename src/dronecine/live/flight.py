"""One live flight: the link opened, the parts composed, the loop flown, the vehicle left safe.

:func:`run_flight` is the live side's ``run_episode``: it builds the directors through
:mod:`dronecine.compose` (the one that films, and the one that flies the approach with
``flight.approach_speed``), the :class:`~dronecine.live.world.LiveWorld` around the link and the
skeleton receiver it is given, and runs :func:`~dronecine.live.loop.fly`. Whatever ends it — the
supervisor's table, an error, Ctrl-C or SIGTERM — the autopilot is left in a safe mode.

:func:`run_crew_flight` flies several autopilots at once from the one receiver: one
:func:`run_flight` per drone, each in a thread of its own, on one :class:`~dronecine.live.crew.CrewBoard`
(:mod:`dronecine.live.crew`).
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from dronecine.compose import build_director
from dronecine.config import EpisodeConfig, FlightConfig
from dronecine.editing import Cutter, min_shot_frames
from dronecine.errors import OptionError
from dronecine.live.approach import ApproachPlanner
from dronecine.live.autopilot_params import AppliedProfile
from dronecine.live.crew import CrewBoard, CrewMember, edit_from_monitors, origin_offsets, tell_from_links
from dronecine.live.devices import SensorPose
from dronecine.live.flightlog import FlightLogWriter, ProgrammeLog
from dronecine.live.loop import fly
from dronecine.live.mavlink import MavlinkAutopilot
from dronecine.live.mavlink_connection import MavlinkConnection
from dronecine.live.signing import Signing
from dronecine.live.world import AutopilotFollow, LiveWorld, loop_clock
from dronecine.motion.live import SkeletonReceiver
from dronecine.planners.base import Planner
from dronecine.records import Recorder, Recording
from dronecine.stage import check_crew


class Interrupts:
    """Ctrl-C and SIGTERM set ``target.interrupted`` (a world's, or a crew board's for every drone:
    the supervisor then ends the flight with the ``--at-end`` action) instead of raising in the
    middle of a MAVLink send; a second one raises as usual."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, target: LiveWorld | CrewBoard) -> None:
        self.world = target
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


def connect_crew(urls: Sequence[str], timeout: float, speed: float | None = None,
                 signing: Signing | None = None) -> list[MavlinkAutopilot]:
    """One autopilot per URL (drone k: ``urls[k]``); a URL given n times is one link carrying n
    autopilots, taken in ascending system id. Each is heard, timed and has sent its GPS origin
    (the crew's positions are related by them); on any failure every link opened is closed."""
    if len(urls) == 1:
        return [connect(urls[0], timeout, speed, signing)]
    links: dict[str, MavlinkConnection] = {}
    aps: list[MavlinkAutopilot] = []
    try:
        for url in dict.fromkeys(urls):
            link = links[url] = MavlinkConnection(url, signing=signing)
            wanted = list(urls).count(url)
            deadline = time.monotonic() + timeout
            while len(heard := link.autopilots()) < wanted:
                if time.monotonic() > deadline:
                    raise OptionError(f"--mavlink {url} is given {wanted} times, but {len(heard)} autopilot(s) "
                                      f"{'(system id ' + ', '.join(map(str, heard)) + ') ' if heard else ''}"
                                      f"sent a HEARTBEAT within {timeout:g} s" + link.signing_trouble())
                time.sleep(0.05)
        used: dict[str, int] = {}
        for url in urls:
            sid = links[url].autopilots()[used.get(url, 0)]
            used[url] = used.get(url, 0) + 1
            ap = MavlinkAutopilot.on(links[url], sid, speed)
            aps.append(ap)
            ap.wait_heartbeat(timeout)
            if not ap.wait_for(lambda ap=ap: ap.state.boot_s is not None, timeout):
                raise OptionError(f"--mavlink {url} (system id {sid}): a heartbeat but no timed messages")
            if not ap.wait_origin(max(int(timeout), 1)):
                raise OptionError(f"--mavlink {url} (system id {sid}): no GPS origin (GPS_GLOBAL_ORIGIN); a crew's "
                                  "drones are placed against each other by their origins")
    except BaseException:
        for link in links.values():
            link.close()
        raise
    return aps


def close_crew(autopilots: Sequence[MavlinkAutopilot]) -> None:
    """Close every link of ``autopilots`` (once each)."""
    for link in {id(ap.link): ap.link for ap in autopilots}.values():
        link.close()


def approach_config(cfg: EpisodeConfig, flight: FlightConfig) -> EpisodeConfig:
    """The approach's configuration: the flight's, its horizontal speed capped at
    ``flight.approach_speed`` (an autopilot trails its reference by about half a second: the
    speed bounds how far inside its path it cuts)."""
    return replace(cfg, airframe=replace(cfg.airframe, max_speed_xy=min(cfg.airframe.max_speed_xy,
                                                                        flight.approach_speed)))


def open_receiver(url: str, autopilot: MavlinkAutopilot, flight: FlightConfig, key: bytes | None = None,
                  source: tuple[str, int | None] | None = None) -> SkeletonReceiver:
    """The skeleton receiver of a flight (or a crew's), on the loop's clock: the wall clock, or
    ``autopilot``'s (a crew's drone 0's) with ``flight.clock`` autopilot."""
    return SkeletonReceiver(url, clock=loop_clock(autopilot, flight), lead=flight.lead_body, key=key, source=source)


def run_flight(autopilot: MavlinkAutopilot, receiver: SkeletonReceiver, cfg: EpisodeConfig, flight: FlightConfig,
               planner: Planner, log_dir: str | Path | None = None, sensor_pose: SensorPose = SensorPose(),
               status: Callable[[dict], None] | None = None, video=None,
               subject_truth: Callable[[float], tuple[int, np.ndarray]] | None = None,
               follow: AutopilotFollow | None = None, on_filming: Callable[[], None] | None = None,
               clip: str = "live", record: bool = True, crew: CrewMember | None = None) -> FlightResult:
    """One live flight with ``planner`` through the same :class:`~dronecine.director.Director` as
    simulation, from ``receiver`` (the caller's: it may feed a crew); the autopilot is left in a
    safe mode whatever ends it (an error included). ``record`` keeps the flight's Recording in
    memory for the result (an episode on SITL); a flight with a log does without it — the log is
    its record, and memory stays flat however long it flies. ``cfg.autopilot_params`` names a
    parameter profile written before the flight and restored after it (after the vehicle was left
    safe). ``crew``: this drone's place in a crew (its start turned round the circle, the others
    kept clear of)."""
    log = None
    try:
        method = getattr(planner, "name", cfg.method)
        header = {"config": cfg.flight_dict(), "flight": asdict(flight), "method": method,
                  "autopilot": {"flavour": autopilot.flavour.name, "url": autopilot.url,
                                "system_id": autopilot.system_id},
                  "skeleton": receiver.url, "sensor_pose": asdict(sensor_pose), "clip": clip,
                  "camera": "ground truth model" if subject_truth is not None else ("video" if video else "model"),
                  "stream_auth": "hmac-sha256" if receiver.auth is not None else None,
                  "mavlink_signing": autopilot.signing is not None}
        if crew is not None:
            header["crew"] = {"drone": crew.drone, "drones": crew.board.size, "origin_offset_m": crew.offset.tolist()}
        log = FlightLogWriter(log_dir, header) if log_dir is not None else None
        period = 1.0 / flight.control_hz
        clear = cfg.safety.keep_out_radius  # the start turns clear of the other performers
        turn = 0.0 if crew is None else crew.turn
        approach = build_director(approach_config(cfg, flight),
                                  ApproachPlanner(cfg.circle, clearance=clear, turn=turn), period)
        world = LiveWorld(autopilot, receiver, cfg, flight, log, sensor_pose, subject_truth, cfg.seed, status, video,
                          on_filming, follow, approach, crew)
        director = build_director(cfg, planner, world.period)
        recorder = Recorder() if record else None
        with Interrupts(world), AppliedProfile(autopilot, cfg.autopilot_params, world.event):
            try:
                fly(world, director, recorder)
            except BaseException as exc:
                world.abort("interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt) else str(exc))
                raise
        started = world.phase != "approach"
        rec = recorder.finish(clip, cfg, method=method, drone=0 if crew is None else crew.drone) \
            if started and recorder is not None else None
        return FlightResult(rec, world.end_reason or "", world.events, world.sent, receiver.counts,
                            None if log is None else log.path)
    finally:
        if log is not None:
            log.close()


def run_crew_flight(autopilots: Sequence[MavlinkAutopilot], receiver: SkeletonReceiver, cfg: EpisodeConfig,
                    flight: FlightConfig, planners: Sequence[Planner], log_dir: str | Path | None = None,
                    sensor_pose: SensorPose = SensorPose(), status: Callable[[dict], None] | None = None,
                    subject_truths: Sequence[Callable[[float], tuple[int, np.ndarray]] | None] | None = None,
                    on_filming: Callable[[], None] | None = None, clip: str = "live",
                    record: bool = True) -> list[FlightResult | BaseException]:
    """Several autopilots (drone k: ``autopilots[k]`` flying ``planners[k]``) over the one
    ``receiver``, each in a thread of its own with its own supervisor and fail-safes; drone k's log
    in ``log_dir/drone_K``. Each drone's result, or what ended it (an abort: the others flew on,
    keeping clear of it). ``sensor_pose`` is in drone 0's local frame; the drones' frames are
    related by their GPS origins (:func:`~dronecine.live.crew.origin_offsets`)."""
    check_crew(len(autopilots))
    if len(planners) != len(autopilots):
        raise ValueError("one planner per drone")
    board = CrewBoard(origin_offsets(autopilots), cfg.airframe, flight.peer_hold_after_s, receiver.clock)
    results: list[FlightResult | BaseException] = [RuntimeError("not flown")] * len(autopilots)
    filming = threading.Event()

    def first_to_film() -> None:  # the crew films together: the stream's start is told once
        if not filming.is_set():
            filming.set()
            if on_filming is not None:
                on_filming()

    def one(k: int) -> None:
        def tell(s: dict) -> None:
            if status is not None:
                status({**s, "drone": k, **({"event": f"drone {k}: {s['event']}"} if "event" in s else {})})
        try:
            results[k] = run_flight(autopilots[k], receiver, cfg, flight, planners[k],
                                    None if log_dir is None else Path(log_dir) / f"drone_{k}", sensor_pose, tell,
                                    subject_truth=None if subject_truths is None else subject_truths[k],
                                    on_filming=first_to_film, clip=clip, record=record, crew=board.member(k))
        except BaseException as exc:  # this drone is out (left holding); the others fly on
            results[k] = exc
        board.out(k)

    threads = [threading.Thread(target=one, args=(k,), name=f"drone-{k}", daemon=True)
               for k in range(len(autopilots))]
    ended = threading.Event()
    told = (board, autopilots, 1.0 / flight.control_hz, flight.heartbeat_timeout_s, ended.is_set)
    teller = threading.Thread(target=tell_from_links, name="crew-board", daemon=True, args=told)
    frame_s = flight.camera_every / flight.control_hz  # the crew's editor cuts at the camera's frames
    programme = ProgrammeLog(log_dir, len(autopilots), cfg.edit.min_shot_s, 1.0 / frame_s) \
        if log_dir is not None else None
    cutter = Cutter(min_shot_frames(cfg.edit.min_shot_s, 1.0 / frame_s))
    told_cut = None if programme is None else programme.write
    editor = threading.Thread(target=edit_from_monitors, name="crew-editor", daemon=True,
                              args=(board, cutter, frame_s, ended.is_set, told_cut, status))
    with Interrupts(board):
        teller.start()
        editor.start()
        try:
            for t in threads:
                t.start()
            for t in threads:
                while t.is_alive():
                    t.join(timeout=0.1)  # the main thread stays free for Ctrl-C
        finally:
            ended.set()
            teller.join()
            editor.join()
            if programme is not None:
                programme.close()
    return results


__all__ = ["FlightResult", "Interrupts", "approach_config", "close_crew", "connect", "connect_crew",
           "open_receiver", "run_crew_flight", "run_flight"]
