"""The flight log of a live flight: JSON lines, written as the flight goes.

One object per line, each with a ``kind``:

* ``header`` (first line): format ``version``, the ``config`` (EpisodeConfig.to_dict()), the
  flight settings, the autopilot (``flavour``, URL), the clock (``wall`` or ``autopilot``), the
  sensor pose and the camera source;
* ``step`` (one per control tick): ``t`` (the loop's clock, s from the start of filming; negative
  during the approach), ``wall`` (monotonic wall clock), ``phase`` (``approach``, ``film``,
  ``hold``), the observation (``joints`` as the director saw them in the local frame, ``frame_t``,
  ``frame_received`` (the loop's clock) and ``frame_received_wall`` of the newest skeleton frame
  and its ``age`` (s, the loop's clock), ``own`` = the autopilot's estimate
  ``[x, y, z, vx, vy, vz, yaw]``, ``camera`` = ``{uv, pitch, bearing, range, extent_px, interval}``
  or null), the command (``setpoint`` ``[x, y, z, vx, vy, vz, ax, ay, az, yaw, yaw_rate]`` as the
  director made it, ``sent`` = what went to the autopilot after the geofence ``[x, y, z, vx, vy,
  vz, yaw]`` or null, ``sent_wall``, ``gimbal_pitch``, ``aim_yaw``, ``fused``, ``offset``,
  ``clearance``, ``guard``, ``projected``, ``plan``), the autopilot's ``mode``, and where the
  world knows it the ``truth`` (``[x, y, z, vx, vy, vz, yaw]``, SITL's HIL_STATE_QUATERNION),
  the true ``subject`` joints and the gimbal's ``pitch``;
* ``event``: ``t``, ``wall``, ``what`` (one line a person reads: "stream stale: holding");
* ``end`` (last line): ``t``, ``reason``.

World frame throughout (Z up, x north, y west), metres, radians.

A crew's flight (``fly --mavlink A --mavlink B --log DIR``) logs each drone in ``DIR/drone_K`` and
its live editor's programme in ``DIR/programme.jsonl`` (:class:`ProgrammeLog`): a ``header`` (the
``drones``, ``min_shot_s``, ``camera_rate``), then one ``cut`` per camera frame: ``wall`` (the
monotonic clock the drones' logs keep), ``t`` (the newest monitor's filming time), ``live`` (the live camera)
and ``cameras`` (each camera's monitor ``[error_deg, framed, drone_in_view]``, null when silent).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from dronecine.config import Intrinsics
from dronecine.errors import InputError
from dronecine.records import CameraMeasurement, Command, PlanRecord, Setpoint, VehicleState

VERSION = 1


def _r(a: Any, nd: int = 4) -> Any:
    """JSON-ready, rounded: arrays and floats to ``nd`` decimals, non-finite as null."""
    if a is None:
        return None
    if isinstance(a, np.ndarray):
        return [_r(v, nd) for v in a.tolist()]
    if isinstance(a, list | tuple):
        return [_r(v, nd) for v in a]
    if isinstance(a, bool | int | str):
        return a
    if isinstance(a, float | np.floating):
        return round(float(a), nd) if math.isfinite(a) else None
    if isinstance(a, dict):
        return {k: _r(v, nd) for k, v in a.items()}
    return a


def _state(v: VehicleState) -> list:
    return [*v.position.tolist(), *v.velocity.tolist(), v.yaw]


def _read_state(t: float, v: list) -> VehicleState:
    return VehicleState(t, np.array(v[:3], dtype=float), np.array(v[3:6], dtype=float), float(v[6]))


def _nan(x: float | None) -> float:
    return float("nan") if x is None else float(x)


@dataclass
class Sent:
    """What went to the autopilot after the geofence (world frame, Z up)."""

    position: np.ndarray
    velocity: np.ndarray
    yaw: float
    yaw_rate: float = 0.0

    def to_json(self) -> list:
        return [*self.position.tolist(), *self.velocity.tolist(), self.yaw, self.yaw_rate]

    @classmethod
    def from_json(cls, v: list) -> Sent:
        return cls(np.array(v[0:3], dtype=float), np.array(v[3:6], dtype=float), float(v[6]),
                   float(v[7]) if len(v) > 7 else 0.0)


@dataclass
class StepRecord:
    """One control tick of a live flight, as the log holds it (the ``step`` record above): the
    writer (:meth:`to_json`) and the reader (:meth:`from_json`) side by side, so a field is named
    in one place. ``review`` and the status line read these fields by name."""

    t: float  # the loop's clock, s from the start of filming (negative during the approach)
    wall: float  # monotonic wall clock
    phase: str  # approach | film | hold
    mode: str  # the autopilot's mode the tick acted under
    joints: np.ndarray  # (13, 3) as the director saw them, local frame
    frame_t: float  # the sender's stamp of the newest skeleton frame
    frame_received: float  # its arrival, on the loop's clock
    frame_received_wall: float  # its arrival, on the wall clock
    own: VehicleState  # the autopilot's estimate
    age: float  # s since the frame arrived (the tick's one clock reading)
    sent: Sent | None  # None: nothing sent this tick
    sent_wall: float
    pitch: float  # the gimbal's pitch (rad)
    truth: VehicleState | None = None  # SITL's ground truth
    subject: np.ndarray | None = None  # the true joints, where the world knows them
    camera: CameraMeasurement | None = None
    command: Command | None = None  # the director's, None in a hold
    others: np.ndarray | None = None  # (M, 13, 3) the other bodies as the guard kept them (spec v3)
    body_ids: tuple[int, ...] = ()  # their ids

    def to_json(self) -> dict:
        rec: dict = {"t": self.t, "wall": self.wall, "phase": self.phase, "mode": self.mode, "joints": self.joints,
                     "frame_t": self.frame_t, "frame_received": self.frame_received,
                     "frame_received_wall": self.frame_received_wall, "own": _state(self.own), "age": self.age,
                     "sent": None if self.sent is None else self.sent.to_json(), "sent_wall": self.sent_wall,
                     "pitch": self.pitch}
        if self.truth is not None:
            rec["truth"] = _state(self.truth)
        if self.subject is not None:
            rec["subject"] = self.subject
        if self.others is not None:
            rec["others"] = self.others
            rec["body_ids"] = list(self.body_ids)
        cam = self.camera
        rec["camera"] = None if cam is None else {
            "uv": cam.uv, "pitch": cam.pitch, "bearing": cam.bearing, "range": cam.range,
            "extent_px": cam.extent_px, "interval": cam.interval, "intrinsics": asdict(cam.intrinsics)}
        cmd = self.command
        if cmd is None:
            rec["setpoint"] = None
        else:
            s = cmd.setpoint
            rec.update(setpoint=[*s.position.tolist(), *s.velocity.tolist(), *s.acceleration.tolist(), s.yaw,
                                 s.yaw_rate],
                       gimbal_pitch=cmd.gimbal_pitch, aim_yaw=cmd.aim_yaw, fused=cmd.fused,
                       offset=cmd.subject_offset, clearance=cmd.setpoint_clearance, guard=cmd.guard_active,
                       projected=cmd.projected_m, plan=None if cmd.plan is None else cmd.plan.to_dict())
        return rec

    @classmethod
    def from_json(cls, d: dict) -> StepRecord:
        t = float(d["t"])
        cam = d.get("camera")
        camera = None
        if cam is not None:
            def arr(x: list | None) -> np.ndarray | None:
                return None if x is None else np.array(x, dtype=float)

            camera = CameraMeasurement(t, arr(cam["uv"]), Intrinsics(**cam["intrinsics"]), float(cam["interval"]),
                                       float(cam["pitch"]), arr(cam.get("bearing")), cam.get("range"),
                                       cam.get("extent_px"))
        command = None
        sp = d.get("setpoint")
        if sp is not None:
            plan = None
            if d.get("plan") is not None:
                p = dict(d["plan"])
                plan = PlanRecord(float(p.pop("t")), np.array(p.pop("target"), dtype=float), p)
            command = Command(t, Setpoint(np.array(sp[0:3], dtype=float), np.array(sp[3:6], dtype=float),
                                          np.array(sp[6:9], dtype=float), float(sp[9]), float(sp[10])),
                              float(d["gimbal_pitch"]), float(d["aim_yaw"]), plan,
                              np.array(d.get("offset") or [0.0, 0.0, 0.0], dtype=float), bool(d.get("fused")),
                              _nan(d.get("clearance")), bool(d.get("guard")), float(d.get("projected") or 0.0))
        return cls(t=t, wall=float(d["wall"]), phase=str(d["phase"]), mode=str(d.get("mode", "?")),
                   joints=np.array(d["joints"], dtype=float), frame_t=float(d.get("frame_t") or 0.0),
                   frame_received=float(d.get("frame_received") or 0.0),
                   frame_received_wall=float(d.get("frame_received_wall") or 0.0),
                   own=_read_state(t, d["own"]), age=float(d.get("age") or 0.0),
                   sent=None if not d.get("sent") else Sent.from_json(d["sent"]),
                   sent_wall=float(d.get("sent_wall") or 0.0), pitch=float(d.get("pitch") or 0.0),
                   truth=None if d.get("truth") is None else _read_state(t, d["truth"]),
                   subject=None if d.get("subject") is None else np.array(d["subject"], dtype=float),
                   camera=camera, command=command,
                   others=None if d.get("others") is None else np.array(d["others"], dtype=float),
                   body_ids=tuple(int(i) for i in d.get("body_ids") or ()))


class FlightLogWriter:
    """Appends records to ``DIR/flight.jsonl``; flushed every ``flush_every`` lines and at events."""

    def __init__(self, folder: str | Path, header: dict, flush_every: int = 25) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / "flight.jsonl"
        self._fh: IO[str] | None = open(self.path, "w", encoding="utf-8")
        self._n = 0
        self.flush_every = flush_every
        self._write({"kind": "header", "version": VERSION, **header}, flush=True, exact=True)  # settings unrounded

    def _write(self, record: dict, flush: bool = False, exact: bool = False) -> None:
        if self._fh is None:
            return
        self._fh.write(json.dumps(record if exact else _r(record), separators=(",", ":")) + "\n")
        self._n += 1
        if flush or self._n % self.flush_every == 0:
            self._fh.flush()

    def step(self, record: StepRecord) -> None:
        self._write({"kind": "step", **record.to_json()})

    def event(self, t: float, wall: float, what: str, **extra: Any) -> None:
        self._write({"kind": "event", "t": t, "wall": wall, "what": what, **extra}, flush=True)

    def end(self, t: float, reason: str, stream: dict | None = None) -> None:
        """The flight's end: why, and the skeleton stream's counts (accepted, dropped by reason)."""
        self._write({"kind": "end", "t": t, "reason": reason, **({"stream": stream} if stream else {})}, flush=True)
        self.close()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


class ProgrammeLog:
    """A crew's programme as its live editor cut it: ``DIR/programme.jsonl`` (the module docstring)."""

    NAME = "programme.jsonl"

    def __init__(self, folder: str | Path, drones: int, min_shot_s: float, camera_rate: float) -> None:
        Path(folder).mkdir(parents=True, exist_ok=True)
        self.path = Path(folder) / self.NAME
        self._fh: IO[str] | None = open(self.path, "w", encoding="utf-8")
        self.write({"kind": "header", "version": VERSION, "drones": drones, "min_shot_s": min_shot_s,
                    "camera_rate": camera_rate})

    def write(self, record: dict) -> None:
        if self._fh is not None:
            self._fh.write(json.dumps(_r(record, 6), separators=(",", ":")) + "\n")
            self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _records(p: Path) -> Iterator[tuple[int, dict]]:
    """The JSON-lines records of ``p`` with their line numbers, each an object with a ``kind``
    (blank lines skipped; a last line cut short by the end of a flight ends it)."""
    with open(p, encoding="utf-8") as fh:
        lines = fh.readlines()
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as exc:
            if n == len(lines) and not line.endswith("\n"):
                return  # the last line of a flight cut short
            raise InputError(p, f"not a JSON record ({exc.msg})", line=n) from None
        if not isinstance(rec, dict) or "kind" not in rec:
            raise InputError(p, "record without a 'kind'", line=n)
        yield n, rec


def read_programme(folder: str | Path) -> tuple[np.ndarray, np.ndarray] | None:
    """A crew's programme log in ``folder``: each cut's ``wall`` time and ``live`` camera, in order;
    None where the flight has none (one drone, or a log from before the live editor)."""
    p = Path(folder) / ProgrammeLog.NAME
    if not p.is_file():
        return None
    wall, live = [], []
    for n, rec in _records(p):
        if n == 1:
            if rec["kind"] != "header":
                raise InputError(p, "the first record is not the programme's header", line=n)
            continue
        if rec["kind"] != "cut" or "wall" not in rec or "live" not in rec:
            raise InputError(p, "not a cut record (kind 'cut' with 'wall' and 'live')", line=n)
        wall.append(float(rec["wall"]))
        live.append(int(rec["live"]))
    return np.array(wall), np.array(live, dtype=int)


@dataclass
class FlightLog:
    path: Path
    header: dict
    steps: list[dict] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    end: dict | None = None  # None: the log stops without its end record (the flight was cut short)

    @property
    def film_steps(self) -> list[dict]:
        """The filming steps with a director's command: what a review judges."""
        return [s for s in self.steps if s["phase"] == "film" and s.get("setpoint") is not None]

    def film_records(self) -> list[StepRecord]:
        """:attr:`film_steps` as typed records."""
        return [StepRecord.from_json(s) for s in self.film_steps]

    @property
    def has_truth(self) -> bool:
        """Every filming step has ground truth (SITL), so metrics need not fall back to the estimate."""
        return all("truth" in s for s in self.film_steps)


def read_flight_log(path: str | Path) -> FlightLog:
    """Parse a flight log (a ``flight.jsonl`` file, or the folder holding one)."""
    p = Path(path)
    if p.is_dir():
        p = p / "flight.jsonl"
    if not p.is_file():
        raise InputError(p, "no such flight log")
    log: FlightLog | None = None
    for n, rec in _records(p):
        kind = rec["kind"]
        if log is None:
            if kind != "header":
                raise InputError(p, "the first record is not the flight log's header", line=n)
            if rec.get("version") != VERSION:
                raise InputError(p, f"flight log version {rec.get('version')!r}, expected {VERSION}", line=n)
            log = FlightLog(p, rec)
        elif kind == "step":
            for key in ("t", "wall", "phase", "joints", "own", "setpoint"):
                if key not in rec:
                    raise InputError(p, f"step record without {key!r}", line=n)
            log.steps.append(rec)
        elif kind == "event":
            log.events.append(rec)
        elif kind == "end":
            log.end = rec
        else:
            raise InputError(p, f"unknown record kind {kind!r}", line=n)
    if log is None:
        raise InputError(p, "empty flight log")
    return log


def live_figures(log: FlightLog) -> dict:
    """What only a live flight has: the setpoint rate (median), the fraction of the filming time
    in the control mode filming began in, the stream-to-setpoint latency (a skeleton datagram's
    arrival to the first setpoint sent after it), where the truth came from, and the events."""
    film = log.film_steps
    filming = [s for s in log.steps if s["phase"] in ("film", "hold")]
    sent_t = np.array([s["t"] for s in filming if s.get("sent")], dtype=float)
    rate = float(1.0 / np.median(np.diff(sent_t))) if len(sent_t) > 2 else 0.0
    mode0 = film[0]["mode"]
    offboard = float(np.mean([s["mode"] == mode0 for s in filming])) if filming else 0.0
    latencies = []
    last_frame: float | None = None
    for s in filming:
        if not s.get("sent"):
            continue
        if s["frame_t"] != last_frame:
            last_frame = s["frame_t"]
            latencies.append(1000.0 * (float(s["sent_wall"]) - float(s["frame_received_wall"])))
    lat = np.array(latencies)
    return {
        "setpoint_rate_hz": rate,
        "offboard_fraction": offboard,
        "control_mode": mode0,
        "truth_source": "ground truth" if log.has_truth else "estimate",
        "stream_to_setpoint_latency_ms": None if not lat.size else {
            "median": float(np.median(lat)), "p95": float(np.percentile(lat, 95)), "samples": int(lat.size)},
        "filming_s": float(film[-1]["t"] - film[0]["t"]),
        "hold_s": float(sum(1 for s in filming if s["phase"] == "hold") / max(rate, 1e-9)) if rate else 0.0,
        "events": [{"t": e["t"], "what": e["what"]} for e in log.events],
        "end_reason": None if log.end is None else log.end.get("reason"),
        "stream_dropped": stream_dropped(None if log.end is None else log.end.get("stream")),
    }


def stream_dropped(counts: dict | None) -> dict | None:
    """The skeleton frames dropped, by reason, with ``unauthenticated`` (unsigned and bad
    signature together) and ``replayed``; None when the log does not say (an older log)."""
    if counts is None:
        return None
    dropped = {k: int(v) for k, v in counts.items() if k != "accepted"}
    return {**dropped, "unauthenticated": dropped.get("unsigned", 0) + dropped.get("bad signature", 0),
            "replayed": dropped.get("replayed", 0)}
