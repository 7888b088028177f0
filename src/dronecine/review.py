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

from pathlib import Path

import numpy as np

from dronecine.cast import Cast, everyone
from dronecine.config import EpisodeConfig
from dronecine.errors import InputError
from dronecine.film import write_outputs
from dronecine.live.flightlog import FlightLog, live_figures, read_flight_log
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
