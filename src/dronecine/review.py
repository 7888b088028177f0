"""``dronecine review LOG``: a flight log judged like a simulated episode.

The log's filming steps are replayed into a :class:`~dronecine.records.Recorder` (observation,
command and — where the log has it — ground truth, step by step as the flight recorded them),
the subject it filmed becomes a :class:`~dronecine.skeleton.Motion` (the true joints when the
log has them, else the joints the drone observed), and the film outputs are written: metrics.json,
trajectory.csv, figures, report.html and the videos rendered from the logged poses.

Beside the film keys, ``metrics.json``'s summary carries what only a live flight has:

* ``setpoint_rate_hz``: median rate of the setpoints sent while filming (the flight's clock);
* ``offboard_fraction``: fraction of the filming steps in the mode filming began in (OFFBOARD,
  GUIDED, or the autopilot's own follow mode);
* ``clearance_min_m``: the true 3D distance to the nearest joint, minimum (by the estimate when
  the log has no truth);
* ``truth_source``: ``"ground truth"`` or ``"estimate"`` — when it is the estimate, every error
  and the clearance are the drone's own belief, not a safety result;
* ``stream_to_setpoint_latency_ms``: from a skeleton frame's arrival to the first setpoint sent
  after it, median and 95th percentile;
* ``events``: the flight's events with their times, and its ``end_reason``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from dronecine.cast import Cast, everyone
from dronecine.config import EpisodeConfig
from dronecine.errors import InputError
from dronecine.film import write_crew_outputs, write_outputs
from dronecine.live.flightlog import FlightLog, live_figures, read_flight_log, read_programme
from dronecine.records import GroundTruth, Observation, Recorder, Recording
from dronecine.skeleton import JOINT_NAMES, Motion, Take, centroid

MIN_FILM_STEPS = 10


def replay(log: FlightLog) -> tuple[Recording, Motion | Take, dict]:
    """The recording and the filmed subject of a flight log, and the live-only figures. A flight
    over several bodies whose truth the log holds (every performer's joints, the lead's first) is
    replayed as a take, measured as it was filmed (the couple, or the lead)."""
    try:
        cfg = EpisodeConfig.from_dict(log.header.get("config", {}))
    except (TypeError, ValueError) as exc:  # a header this version cannot fly (a value out of range)
        raise InputError(log.path, f"header: config: {exc}") from None
    film = log.film_steps
    if len(film) < MIN_FILM_STEPS:
        raise InputError(log.path, f"{len(film)} filming steps in the log; at least {MIN_FILM_STEPS} are needed "
                                   f"(did filming begin? end: {(log.end or {}).get('reason', 'none')})")
    has_truth = log.has_truth
    # how old each pose was when the director saw it: the log's time since arrival, plus the
    # sensor latency the flight was told (as LiveWorld computes it)
    latency = float(log.header.get("flight", {}).get("sensor_latency_s", 0.0))
    steps = log.film_records()
    # every performer, the lead first: the truth where the log has it (SITL), else the bodies the
    # director was given (the lead's and the others the guard kept), so the clearance is to anyone
    subject = [s.subject if s.subject is not None else everyone(s.joints, s.others) for s in steps]
    n = len(JOINT_NAMES)
    performers = min(len(j) for j in subject) // n
    anyone = subject  # each step's, for the clearance to anyone
    subject = [j[:performers * n] for j in subject]  # the bodies the whole flight knew: the take replayed
    cast = Cast.of(performers, cfg.films_couple)
    recorder = Recorder()
    for k, s in enumerate(steps):
        assert s.command is not None  # film_records holds the steps with a director's command
        obs = Observation(s.t, s.joints, s.own, s.camera, joints_age=s.age + latency)
        vehicle = s.truth if has_truth and s.truth is not None else s.own
        filmed = cast.filmed(subject[k])
        truth = GroundTruth(s.t, vehicle, s.pitch, k, centroid(filmed), anyone[k])
        recorder.record(obs, s.command, truth)
    method = str(log.header.get("method", cfg.method))
    clip = str(log.header.get("clip", "live"))
    rec = recorder.finish(clip, cfg, method=method)
    t = np.array([s.t for s in steps], dtype=float)
    fps = float(1.0 / np.median(np.diff(t)))
    motion: Motion | Take
    if performers > 1:
        joints = np.stack(subject).reshape(len(t), performers, n, 3)
        motion = Take(t - t[0], joints, tuple(clip if k == 0 else f"{clip}-body{k}" for k in range(performers)), fps,
                      clip, (str(log.path),) * performers)
    else:
        motion = Motion(t - t[0], np.stack(subject), fps=fps, name=clip, source=str(log.path))
    # the recording's times on the motion's clock (frame k at t[k] - t[0])
    rec.t = rec.t - t[0]
    return rec, motion, live_figures(log)


def review(path: str | Path, out_dir: str | Path, video: bool = True,
           video_size: tuple[int, int] = (640, 360)) -> dict:
    """Write the film outputs of the flight log at ``path`` into ``out_dir``; returns the summary."""
    log = read_flight_log(path)
    rec, motion, extra = replay(log)
    return write_outputs(rec, motion, rec.config, Path(out_dir), video=video, video_size=video_size, extra=extra,
                         source=str(log.path))


def crew_logs(path: str | Path) -> list[Path]:
    """A crew's flight logs (``fly --mavlink A --mavlink B --log DIR``: ``DIR/drone_K``), drone 0
    first; empty when ``path`` is one drone's log."""
    folder = Path(path)
    if not folder.is_dir():
        return []
    logs: list[Path] = []
    while (folder / f"drone_{len(logs)}").is_dir():
        logs.append(folder / f"drone_{len(logs)}")
    return logs


def _in_crew_frame(rec: Recording, t: np.ndarray, shift: float, offset: np.ndarray, frames: np.ndarray) -> Recording:
    """``rec`` (its times ``shift`` s after drone 0's, its positions in its own local frame) at
    drone 0's frame times ``t``, moved into the crew frame by ``offset``."""
    rt = rec.t + shift

    def at(values: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t, rt, values[:, i]) for i in range(values.shape[1])], axis=1)

    yaw = np.interp(t, rt, np.unwrap(rec.yaw))
    moved = replace(rec, t=t, position=at(rec.position) + offset, position_est=at(rec.position_est) + offset,
                    velocity=at(rec.velocity), yaw=yaw, yaw_cmd=np.interp(t, rt, np.unwrap(rec.yaw_cmd)),
                    pitch=np.interp(t, rt, rec.pitch), frame_index=frames, centroid=at(rec.centroid) + offset,
                    detected=np.interp(t, rt, rec.detected.astype(float)) > 0.5,
                    fused=np.interp(t, rt, rec.fused.astype(float)) > 0.5, subject_offset=at(rec.subject_offset))
    return moved


def review_crew(path: str | Path, out_dir: str | Path, video: bool = True,
                video_size: tuple[int, int] = (640, 360)) -> dict:
    """A crew's flight (the logs under ``path``): each drone replayed, placed in the crew frame (drone
    0's local frame: its log header's origin offset) at drone 0's camera frames (the drones' times
    related by the one wall clock they were flown on), and the crew's outputs written as
    ``film --drones`` writes them: the programme as the live editor cut it in flight
    (``programme.jsonl``; a flight without one: the cut rule on the true sheet) and the edit, each
    camera, the separation, all by the logs' ground truth."""
    logs = [read_flight_log(p) for p in crew_logs(path)]
    if len(logs) < 2:
        raise InputError(Path(path), "a crew's review needs the logs drone_0, drone_1, ... of one flight")
    replays = [replay(log) for log in logs]
    starts = [log.film_steps[0]["wall"] for log in logs]
    rec0, motion, _ = replays[0]
    t = rec0.t
    recs = []
    for k, ((rec, _, _), log) in enumerate(zip(replays, logs, strict=True)):
        crew = log.header.get("crew")
        if not crew or crew.get("drone") != k:
            raise InputError(log.path, f"header: not drone {k} of a crew's flight")
        recs.append(_in_crew_frame(rec, t, starts[k] - starts[0], np.asarray(crew["origin_offset_m"], dtype=float),
                                   rec0.frame_index))
    for k, rec in enumerate(recs):  # the separation by truth at the camera frames
        others = [r.position for j, r in enumerate(recs) if j != k]
        rec.separation_min = float(min(np.linalg.norm(rec.position - p, axis=1).min() for p in others))
    cuts = read_programme(path)  # the programme the live editor cut in flight, at drone 0's frames
    if cuts is not None and len(cuts[0]):
        frame_wall = starts[0] + (t - logs[0].film_steps[0]["t"])
        at = np.clip(np.searchsorted(cuts[0], frame_wall, side="right") - 1, 0, len(cuts[0]) - 1)
        programme = cuts[1][at]
        if programme.max() >= len(recs):
            raise InputError(Path(path) / "programme.jsonl", f"a cut to camera {programme.max()} of {len(recs)}")
        recs = [replace(rec, programme=programme) for rec in recs]
    return write_crew_outputs(recs, motion, rec0.config, out_dir, video=video, video_size=video_size,
                              extras=[extra for _, _, extra in replays], source=str(path))
