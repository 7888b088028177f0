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
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from dronecine.errors import InputError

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

    def step(self, record: dict) -> None:
        self._write({"kind": "step", **record})

    def event(self, t: float, wall: float, what: str, **extra: Any) -> None:
        self._write({"kind": "event", "t": t, "wall": wall, "what": what, **extra}, flush=True)

    def end(self, t: float, reason: str) -> None:
        self._write({"kind": "end", "t": t, "reason": reason}, flush=True)
        self.close()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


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
    with open(p, encoding="utf-8") as fh:
        lines = fh.readlines()
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as exc:
            if n == len(lines) and not line.endswith("\n"):
                break  # the last line of a flight cut short
            raise InputError(p, f"not a JSON record ({exc.msg})", line=n) from None
        if not isinstance(rec, dict) or "kind" not in rec:
            raise InputError(p, "record without a 'kind'", line=n)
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
    }
