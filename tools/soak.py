"""A long live flight on PX4 SITL, measured: does the live path hold up for minutes on end?

    python tools/soak.py [--minutes 10] [--px4-speed 3] [--clip FILE] [--out DIR] [--set NAME=V ...]

Starts a PX4 v1.16 SITL instance (SIH) at ``--px4-speed``, replays ``--clip`` as a looped skeleton
stream at the same speed (``dronecine stream --loop``), and flies it with ``dronecine fly --takeoff
--clock autopilot`` for ``--minutes`` of wall-clock time, as separate processes, as a user runs
them. While it flies, the fly process's resident memory (``/proc/PID/status`` VmRSS) is sampled
every 10 s. Afterwards, from the flight log: the setpoint rate, the largest gap between two
setpoints sent while filming (wall clock), the stream-to-setpoint latency (median, p95), the true
clearance to the nearest joint and the breaches below the spec's 1 m (``dronecine review``'s
figures), and the memory's growth from the first minute to the end. Prints a table, writes
``OUT/soak.json``; exits 1 if a target is missed (memory growth <= 20 MB, no setpoint gap >= 0.5 s,
0 breaches). Every process it started is stopped by its PID.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED_CLIP = ROOT.parent / "shared" / "data" / "cmu" / "60_01.amc"


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 30.0) -> None:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=10.0, help="wall-clock minutes of flight (default 10)")
    p.add_argument("--px4-speed", type=float, default=3.0, help="SITL speed factor (default 3)")
    p.add_argument("--clip", default=None, help="motion file to stream (default: shared 60_01, else the embedded clip)")
    p.add_argument("--out", default="out/soak", help="output folder (default out/soak)")
    p.add_argument("--set", dest="settings", action="append", default=[], help="passed to dronecine fly")
    p.add_argument("--ahead", type=float, default=4.0,
                   help="the dancer starts this far north of the take-off point (m; the sensor pose is set so)")
    args = p.parse_args(argv)

    from dronecine.live.flightlog import live_figures, read_flight_log
    from dronecine.live.px4_sitl import Px4Sitl
    from dronecine.motion import default_motion_path, load_motion
    from dronecine.skeleton import centroid

    clip = args.clip or (str(SHARED_CLIP) if SHARED_CLIP.exists() else str(default_motion_path()))
    c0 = centroid(load_motion(clip).joints[0])
    pose = f"{args.ahead - c0[0]:.4f},{-c0[1]:.4f},0,0"  # the clip's first centroid --ahead m north of take-off
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log_dir = out / "flight"
    speed = args.px4_speed
    port = free_udp_port()
    py = [sys.executable, "-m", "dronecine"]
    samples: list[tuple[float, float]] = []
    with Px4Sitl(speed=speed) as sitl:
        stream = subprocess.Popen([*py, "stream", clip, "--to", f"udp://127.0.0.1:{port}", "--loop", "--speed",
                                   f"{speed:g}"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        fly_cmd = [*py, "fly", "--mavlink", sitl.api_url, "--skeleton", f"udp://127.0.0.1:{port}", "--takeoff",
                   "--clock", "autopilot", "--speed", f"{speed:g}", "--log", str(log_dir), "--timeout", "60",
                   "--duration", f"{args.minutes * 60.0 * speed:g}", "--sensor-pose", pose]
        for s in args.settings:
            fly_cmd += ["--set", s]
        fly = subprocess.Popen(fly_cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t0 = time.monotonic()
        try:
            deadline = t0 + args.minutes * 60.0 + 180.0  # take-off and the approach come first
            while fly.poll() is None and time.monotonic() < deadline:
                m = rss_mb(fly.pid)
                if m is not None:
                    samples.append((time.monotonic() - t0, m))
                    print(f"  {samples[-1][0]:6.0f} s  fly RSS {m:6.1f} MB", flush=True)
                time.sleep(10.0)
        finally:
            stop(fly)
            stop(stream)
        fly_out, fly_err = fly.communicate()
    log = read_flight_log(log_dir)
    live = live_figures(log)
    wall = np.array([s["sent_wall"] for s in log.steps if s["phase"] == "film" and s.get("sent")])
    gaps = np.diff(wall)
    filming_start = next((s["wall"] for s in log.steps if s["phase"] == "film"), None)
    after_first_minute = [m for t, m in samples if filming_start is not None and t >= 60.0]
    growth = (max(after_first_minute) - after_first_minute[0]) if after_first_minute else float("nan")
    # by truth (SIH's state) to the nearest streamed joint, every step of the flight, the approach included
    true = [s for s in log.steps if "truth" in s]
    d = np.array([float(np.min(np.linalg.norm(np.array(s["joints"]) - np.array(s["truth"][:3]), axis=1)))
                  for s in true])
    clearance = float(d.min()) if d.size else float("nan")
    breaches = int(np.sum(np.diff(np.concatenate([[0], (d < 1.0).astype(int)])) == 1))  # spells below 1 m
    lat = live["stream_to_setpoint_latency_ms"] or {}
    result = {
        "minutes": args.minutes, "px4_speed": speed, "clip": clip, "end_reason": live["end_reason"],
        "filming_s_sim": live["filming_s"], "setpoint_rate_hz": live["setpoint_rate_hz"],
        "largest_setpoint_gap_s": float(gaps.max()) if gaps.size else None,
        "gaps_over_0.5_s": int(np.sum(gaps >= 0.5)),
        "latency_ms_median": lat.get("median"), "latency_ms_p95": lat.get("p95"),
        "clearance_min_m": clearance, "breaches": breaches, "truth_source": live["truth_source"],
        "rss_mb_first": samples[0][1] if samples else None, "rss_mb_last": samples[-1][1] if samples else None,
        "rss_growth_after_first_minute_mb": growth, "rss_samples": samples,
        "fly_exit": fly.returncode, "fly_stdout_tail": fly_out.strip().splitlines()[-3:],
    }
    (out / "soak.json").write_text(json.dumps(result, indent=1))
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"soak: {args.minutes:g} min wall at PX4 speed {speed:g} ({live['filming_s']:.0f} s filmed, sim)")
    t.add_column("figure")
    t.add_column("value", justify="right")
    t.add_column("target", justify="right")
    rows = [("end", str(live["end_reason"]), ""),
            ("setpoint rate (Hz, sim)", f"{live['setpoint_rate_hz']:.1f}", ">= 20"),
            ("largest setpoint gap (s, wall)", f"{result['largest_setpoint_gap_s']:.3f}", "< 0.5"),
            ("latency median / p95 (ms)", f"{lat.get('median', float('nan')):.1f} / {lat.get('p95', float('nan')):.1f}",
             ""),
            ("clearance min by truth (m)", f"{clearance:.2f}", ">= 1.0"),
            ("breaches", str(breaches), "0"),
            ("fly RSS first / last (MB)", f"{result['rss_mb_first']:.1f} / {result['rss_mb_last']:.1f}", ""),
            ("RSS growth after the first minute (MB)", f"{growth:.1f}", "<= 20")]
    for r in rows:
        t.add_row(*r)
    Console().print(t)
    print(f"wrote {out / 'soak.json'}")
    ok = growth <= 20.0 and result["gaps_over_0.5_s"] == 0 and breaches == 0
    return 0 if ok else 1


if __name__ == "__main__":
    os.environ.setdefault("MAVLINK20", "1")
    sys.exit(main())
