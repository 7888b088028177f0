"""Live checks on PX4 SITL, each as a user runs it: ``dronecine stream`` and ``dronecine fly`` as
separate processes against a PX4 v1.16 SITL instance (``../shared/px4``), then ``dronecine
review`` of the flight log.

``couple``: a streamed couple (``stream A B``, bodies 0 and 1) filmed by ``fly``; from the log, the
setpoint rate, the time in OFFBOARD and the clearance to each dancer by SIH's ground truth of the
vehicle (the dancers' poses are the streamed ones, which are the mocap's).

``injection``: ``--runs`` flights of a signed stream alone, and as many with a second process
injecting well-formed, newer, unsigned frames of another clip at 30 Hz, plus a replay of the
signed stream 2 s late (a third process re-sending a capture); review's viewpoint error and
clearance of each, and the drops by reason.

    python tools/live_checks.py couple [--a ../shared/data/cmu/60_01.amc --b ../shared/data/cmu/61_01.amc]
        [--duration 30] [--speed 1]
    python tools/live_checks.py injection [--clip ../shared/data/cmu/05_01.amc] [--runs 2] [--duration 20]
    python tools/live_checks.py tracking [--clip ../shared/data/cmu/05_01.amc] [--method predictive]
        [--duration 30] [--speed 1]

``tracking``: a streamed clip filmed by ``fly --method M``, once with the setpoints' acceleration
fed forward to PX4 (``--set flight.acceleration_ff=true``, type mask 0) and once without
(``false``, type mask 0b000111000000). From each log: the
commanded azimuth (the director's setpoint round the subject as it saw it) against the flown one
(SIH's ground truth of the vehicle round the streamed subject), the delay that lines them up
best and the mean gap left, the distance flown, and review's viewpoint and screen errors.
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from dronecine.live.flightlog import live_figures, read_flight_log
from dronecine.live.px4_sitl import Px4Sitl
from dronecine.motion import load_motion, load_performance
from dronecine.skeleton import Take, centroid, facing

CMU = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"
DC = [sys.executable, "-m", "dronecine"]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pose_in_front(joints0: np.ndarray) -> str:
    """A sensor pose that puts the subject 3 m in front of the take-off point, facing away from it."""
    f = facing(joints0)
    f = f / np.hypot(*f)
    c = centroid(joints0)
    return f"{3.0 * f[0] - c[0]:.4f},{3.0 * f[1] - c[1]:.4f},0,0"


def fly(sitl: Px4Sitl, port: int, log: Path, pose: str, duration: float, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([*DC, "fly", "--mavlink", sitl.api_url, "--skeleton", f"udp://127.0.0.1:{port}",
                           "--takeoff", "--duration", f"{duration:g}", "--log", str(log), "--sensor-pose", pose,
                           "--clock", "autopilot", "--speed", f"{sitl.speed:g}", "--timeout", "30", *extra],
                          capture_output=True, text=True, timeout=600)


def review(log: Path) -> dict:
    """review's summary of the flight log; {"error": ...} when it has none (filming never began)."""
    out = log / "review"
    r = subprocess.run([*DC, "review", str(log), "--out", str(out), "--no-video"], capture_output=True, text=True,
                       timeout=600)
    if r.returncode != 0:
        return {"error": r.stderr.strip()}
    return json.loads((out / "metrics.json").read_text())["summary"]


def couple(args: argparse.Namespace) -> dict:
    take = load_performance([args.a, args.b])
    assert isinstance(take, Take)
    pose = pose_in_front(take.joints[0].reshape(-1, 3)[:13])
    port = free_port()
    with tempfile.TemporaryDirectory(prefix="dronecine-couple-") as tmp, Px4Sitl(speed=args.speed) as sitl:
        log = Path(tmp) / "log"
        stream = subprocess.Popen([*DC, "stream", str(args.a), str(args.b), "--to", f"udp://127.0.0.1:{port}",
                                   "--loop"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            r = fly(sitl, port, log, pose, args.duration)
        finally:
            stream.send_signal(signal.SIGINT)
            stream.communicate(timeout=20)
        flight = read_flight_log(log)
        live = live_figures(flight)
        per = {}
        for k, name in enumerate(take.names):
            d = []
            for s in flight.steps:
                if "truth" not in s:
                    continue
                bodies = np.array(s["joints"])[None] if k == 0 else (np.array(s["others"])[k - 1:k]
                                                                      if s.get("others") else None)
                if bodies is None:
                    continue
                d.append(float(np.min(np.linalg.norm(bodies.reshape(-1, 3) - np.array(s["truth"][:3]), axis=1))))
            per[name] = {"clearance_min_m": min(d), "steps": len(d)}
        summary = review(log)
    out = {"flight": r.stdout.strip().splitlines()[-3:], "exit": r.returncode,
           "setpoint_rate_hz": live["setpoint_rate_hz"], "offboard_fraction": live["offboard_fraction"],
           "control_mode": live["control_mode"], "filming_s": live["filming_s"], "clearance_by_truth": per,
           "review": {k: summary.get(k) for k in ("viewpoint_error_deg", "screen_error_ratio", "both_framed_fraction",
                                                  "occluded_fraction", "clearance_min_m", "safety_breaches")}}
    print(json.dumps(out, indent=1))
    return out


class Replayer:
    """A relay on the signed stream's way: every datagram is forwarded to ``port`` at once (the
    capture) and sent again 2 s later (the replay)."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.capture: list[tuple[float, bytes]] = []
        self.sent = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    @property
    def tap(self) -> int:
        return self.sock.getsockname()[1]

    def run(self) -> None:
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        k = 0
        while not self.stop.is_set():
            try:
                data, _ = self.sock.recvfrom(65507)
                out.sendto(data, ("127.0.0.1", self.port))
                self.capture.append((time.monotonic(), data))
            except TimeoutError:
                pass
            while k < len(self.capture) and self.capture[k][0] + 2.0 <= time.monotonic():
                out.sendto(self.capture[k][1], ("127.0.0.1", self.port))
                self.sent += 1
                k += 1
        out.close()

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=2)
        self.sock.close()


def injection(args: argparse.Namespace) -> dict:
    from dronecine.auth import generate_key
    from dronecine.motion.normalized import write_motion
    from dronecine.skeleton import Motion

    clip = load_motion(args.clip)
    pose = pose_in_front(clip.joints[0])
    rows = []
    with tempfile.TemporaryDirectory(prefix="dronecine-injection-") as tmp:
        key = Path(tmp) / "stream.key"
        generate_key(key)
        intruder = Motion(clip.t, clip.joints[::-1] + [3.0, 0.0, 0.0], clip.fps, name="intruder")
        write_motion(intruder, Path(tmp) / "intruder.npz")
        for run in range(2 * args.runs):
            attacked = run % 2 == 1
            port = free_port()
            log = Path(tmp) / f"log{run}"
            with Px4Sitl(speed=args.speed) as sitl:
                replayer = Replayer(port) if attacked else None
                # the performer's signed stream; attacked, through the relay that captures and replays it
                to = port if replayer is None else replayer.tap
                signed = subprocess.Popen([*DC, "stream", str(args.clip), "--to", f"udp://127.0.0.1:{to}", "--loop",
                                           "--key", str(key), "--sender", "performers-sensor"],
                                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                inject = subprocess.Popen([*DC, "stream", str(Path(tmp) / "intruder.npz"), "--to",
                                           f"udp://127.0.0.1:{port}", "--loop", "--rate", "30"],
                                          stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                          text=True) if attacked else None
                try:
                    r = fly(sitl, port, log, pose, args.duration, "--skeleton-key", str(key))
                finally:
                    for p in (signed, inject):
                        if p is not None:
                            p.send_signal(signal.SIGINT)
                            p.communicate(timeout=20)
                    if replayer is not None:
                        replayer.close()
            flight = read_flight_log(log)
            summary = review(log)
            end = flight.end or {}
            rows.append({"attacked": attacked, "exit": r.returncode, "end": end.get("reason"),
                         "stream": end.get("stream"), "replayed_sent": replayer.sent if replayer else 0,
                         "viewpoint_error_deg": summary.get("viewpoint_error_deg"),
                         "clearance_min_m": summary.get("clearance_min_m"),
                         "screen_error_ratio": summary.get("screen_error_ratio"),
                         "stream_dropped": summary.get("stream_dropped"), "review_error": summary.get("error"),
                         "events": [e["what"] for e in flight.events][-6:]})
            print(json.dumps(rows[-1]), flush=True)
    return {"runs": rows}


def azimuth_lag(flight) -> dict:
    """Commanded against flown azimuth over the filming steps of a flight log (module docstring)."""
    t, cmd, flown, dist = [], [], [], []
    for s in flight.steps:
        if s.get("phase") != "film" or "truth" not in s or s.get("setpoint") is None:
            continue
        c = np.array(s["joints"])[:, :2].mean(axis=0)
        truth_c = np.array(s["subject"])[:, :2].mean(axis=0) if s.get("subject") is not None else c
        sp, tr = np.array(s["setpoint"][:2]) - c, np.array(s["truth"][:2]) - truth_c
        t.append(s["t"])
        cmd.append(np.arctan2(sp[1], sp[0]))
        flown.append(np.arctan2(tr[1], tr[0]))
        dist.append(float(np.hypot(*tr)))
    ts = np.array(t)
    cmd_deg, flown_deg = np.degrees(np.unwrap(cmd)), np.degrees(np.unwrap(flown))
    flown_deg -= 360.0 * np.round((flown_deg[0] - cmd_deg[0]) / 360.0)
    sel = ts > ts[0] + 2.0
    delays = np.round(np.arange(-0.5, 1.51, 0.02), 2)
    gaps = [float(np.mean(np.abs(flown_deg[sel] - np.interp(ts[sel] - d, ts, cmd_deg)))) for d in delays]
    k = int(np.argmin(gaps))
    return {"lag_s": float(delays[k]), "gap_at_lag_deg": gaps[k],
            "gap_deg": float(np.mean(np.abs(flown_deg[sel] - cmd_deg[sel]))),
            "commanded_swing_deg": float(np.ptp(cmd_deg[sel]) / 2), "distance_m": float(np.mean(dist)),
            "steps": int(sel.sum())}


def tracking(args: argparse.Namespace) -> dict:
    motion = load_motion(args.clip)
    pose = pose_in_front(motion.joints[0])
    rows = {}
    for name, extra in (("acceleration fed forward", ("--set", "flight.acceleration_ff=true")),
                        ("no acceleration", ("--set", "flight.acceleration_ff=false"))):
        port = free_port()
        with tempfile.TemporaryDirectory(prefix="dronecine-tracking-") as tmp, Px4Sitl(speed=args.speed) as sitl:
            log = Path(tmp) / "log"
            stream = subprocess.Popen([*DC, "stream", str(args.clip), "--to", f"udp://127.0.0.1:{port}", "--loop"],
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            try:
                r = fly(sitl, port, log, pose, args.duration, "--method", args.method, *extra)
            finally:
                stream.send_signal(signal.SIGINT)
                stream.communicate(timeout=20)
            flight = read_flight_log(log)
            live = live_figures(flight)
            summary = review(log)
            rows[name] = {"exit": r.returncode, "setpoint_rate_hz": live["setpoint_rate_hz"],
                          "offboard_fraction": live["offboard_fraction"], **azimuth_lag(flight),
                          "review": {k: summary.get(k) for k in ("viewpoint_error_deg", "screen_error_ratio",
                                                                 "clearance_min_m", "safety_breaches")}}
        print(json.dumps({name: rows[name]}, indent=1), flush=True)
    return {"clip": str(args.clip), "method": args.method, "runs": rows}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    c = sub.add_parser("couple")
    c.add_argument("--a", type=Path, default=CMU / "60_01.amc")
    c.add_argument("--b", type=Path, default=CMU / "61_01.amc")
    c.add_argument("--duration", type=float, default=30.0)
    c.add_argument("--speed", type=float, default=1.0)
    c.add_argument("--json", type=Path)
    i = sub.add_parser("injection")
    i.add_argument("--clip", type=Path, default=CMU / "05_01.amc")
    i.add_argument("--runs", type=int, default=2)
    i.add_argument("--duration", type=float, default=20.0)
    i.add_argument("--speed", type=float, default=1.0)
    i.add_argument("--json", type=Path)
    k = sub.add_parser("tracking")
    k.add_argument("--clip", type=Path, default=CMU / "05_01.amc")
    k.add_argument("--method", default="predictive")
    k.add_argument("--duration", type=float, default=30.0)
    k.add_argument("--speed", type=float, default=1.0)
    k.add_argument("--json", type=Path)
    args = ap.parse_args()
    out = {"couple": couple, "injection": injection, "tracking": tracking}[args.what](args)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
