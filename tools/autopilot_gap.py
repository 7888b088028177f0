"""Where the framing is lost on the autopilot: one method on a folder's takes, flown by variants
that each take one cause away (issue 21, docs/results.md "The same shot on the autopilot").

    python tools/autopilot_gap.py ../shared/data/cmu --model out/px4_model.json --json out/gap.json

Variants (every one flies the solo takes, ``--method`` on each, seed 0):

* ``px4-as-before``: PX4 SITL with the screen PID on the camera's measured error, no yaw-rate
  feed-forward and no settling at the start pose (``flight.settle_s`` 0): the live path as it
  was before issue 21;
* ``px4-camera-error``: the same, the start pose settled;
* ``px4-aim-error``: the PID on the aim's error (the camera's lag behind the command taken out);
* ``px4``: and the bearing's rate fed forward (the default); ``px4-no-settle``: the same without
  settling at the start pose;
* ``px4-filming``: and ``--autopilot-params filming``;
* ``quadrotor`` and ``quadrotor-25hz`` (the simulation, its camera at 30 and at the live 25 Hz,
  stepped at 100 Hz for that: 1/120 s does not divide 1/25 s);
* ``identified`` (``--model``: dronecine identify's fit of the same SITL; its camera at 25 Hz as
  the live path's) and the same with one
  part of the autopilot made ideal at a time: ``identified-no-delay``, ``identified-quad-yaw`` (its
  heading loop as fast as the simulated quadrotor's), ``identified-ideal-position``.

Each row gives the screen error with its horizontal (pan, the heading's) and vertical (tilt, the
gimbal's) parts, the viewpoint error and the nearest approach; ``--only`` picks variants.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from dronecine.config import EpisodeConfig, FlightConfig, FramingConfig
from dronecine.errors import DronecineError
from dronecine.metrics import frame_metrics, pool, summarize
from dronecine.motion import find_takes, load_performance
from dronecine.records import Summary
from dronecine.sitl_episode import run_clip, run_px4_episode
from dronecine.skeleton import Take
from dronecine.vehicles.identified import AxisLoop, ClosedLoopModel, YawLoop

Variant = tuple[EpisodeConfig, float]  # the episode's settings, and the SITL approach's flight.settle_s


def variants(model_path: str | None, tmp: Path) -> dict[str, Variant]:
    px4 = EpisodeConfig(vehicle="px4", px4_speed=3.0, subject="lead")
    camera = FramingConfig(error="camera", yaw_rate_ff=False)
    settle = FlightConfig.settle_s
    out: dict[str, Variant] = {
        "px4-as-before": (replace(px4, framing=camera), 0.0),
        "px4-camera-error": (replace(px4, framing=camera), settle),
        "px4-aim-error": (replace(px4, framing=FramingConfig(yaw_rate_ff=False)), settle),
        "px4": (px4, settle),
        "px4-no-settle": (px4, 0.0),
        "px4-filming": (replace(px4, autopilot_params="filming"), settle),
        "quadrotor": (EpisodeConfig(subject="lead"), settle),
        "quadrotor-25hz": (EpisodeConfig(subject="lead", camera_rate=25.0, sim_dt=0.01), settle),
    }
    if model_path is not None:
        m = ClosedLoopModel.load(model_path)
        ideal = {
            "identified": m,
            "identified-no-delay": replace(m, delay_s=0.0),
            # the simulated quadrotor's heading: a 7.7 rad/s loop with its rate fed forward
            "identified-quad-yaw": replace(m, yaw=YawLoop(7.7, 1.0, 0.02, m.yaw.rate_max)),
            "identified-ideal-position": replace(m, xy=AxisLoop(20.0, 40.0, 0.005, 50.0, m.xy.speed_max, 0.0)),
        }
        for name, model in ideal.items():
            path = tmp / f"{name}.json"
            model.save(path)
            out[name] = (EpisodeConfig(vehicle=f"identified:{path}", subject="lead", camera_rate=25.0, sim_dt=0.01),
                         settle)
    return out


def episode(args: tuple[str, Take, EpisodeConfig, float]) -> tuple[str, str, dict, Summary | None]:
    name, take, cfg, settle_s = args
    try:
        if cfg.vehicle == "px4":
            flight = FlightConfig(duration_s=take.duration, takeoff=True, at_end="hold", clock="autopilot",
                                  settle_s=settle_s)
            rec = run_px4_episode(take, cfg, flight=flight)
        else:
            rec = run_clip(take, cfg)
    except DronecineError as exc:  # a variant that cannot fly an episode says so in its row
        return name, take.name, {"error": str(exc)}, None
    fm = frame_metrics(rec, take)
    s = summarize(rec, fm)
    # the screen error's parts: how far right / below the centre, in the same unit (image widths)
    w = cfg.intrinsics.width
    cx, cy = cfg.intrinsics.center
    ok = np.isfinite(fm.screen_uv).all(axis=1)
    du = np.abs(fm.screen_uv[ok, 0] - cx) / w
    dv = np.abs(fm.screen_uv[ok, 1] - cy) / w
    return name, take.name, {"pan": float(du.mean()), "tilt": float(dv.mean()), "frames": int(ok.sum())}, s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder")
    ap.add_argument("--model", help="dronecine identify's model of the same SITL (the identified rows)")
    ap.add_argument("--method", default="paper")
    ap.add_argument("--only", help="comma-separated variant names")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", help="write every row and clip as JSON")
    args = ap.parse_args()
    takes = [load_performance(files, name) for name, files in find_takes([args.folder])]
    with tempfile.TemporaryDirectory() as tmp:
        chosen = variants(args.model, Path(tmp))
        if args.only:
            names = args.only.split(",")
            unknown = [n for n in names if n not in chosen]
            if unknown:
                print(f"autopilot_gap: unknown variant(s) {', '.join(unknown)}; known: {', '.join(chosen)}",
                      file=sys.stderr)
                return 2
            chosen = {n: chosen[n] for n in names}
        jobs = [(n, t, replace(c, method=args.method), settle) for n, (c, settle) in chosen.items() for t in takes]
        t0 = time.time()
        results: dict[str, list] = {n: [] for n in chosen}
        failed: dict[str, list[str]] = {}
        with ProcessPoolExecutor(args.workers) as ex:
            for k, (name, clip, parts, s) in enumerate(ex.map(episode, jobs)):
                if s is None:
                    failed.setdefault(name, []).append(f"{clip}: {parts['error']}")
                    print(f"[{k + 1}/{len(jobs)} {time.time() - t0:.0f} s] {name} {clip}: {parts['error']}",
                          file=sys.stderr, flush=True)
                    continue
                results[name].append((clip, parts, s))
                print(f"[{k + 1}/{len(jobs)} {time.time() - t0:.0f} s] {name} {clip}: screen "
                      f"{s.screen_error_ratio:.3f}, viewpoint {s.viewpoint_error_deg:.1f}°",
                      file=sys.stderr, flush=True)
    rows = {}
    print(f"{args.method} on {len(takes)} takes (solo), seed 0")
    print("| variant | screen error | pan part | tilt part | viewpoint error | mean distance (m) "
          "| clearance min (m) | breaches |")
    print("|---|---|---|---|---|---|---|---|")
    for name, got in results.items():
        if not got:
            print(f"| {name} | every episode failed: {failed[name][0]} | | | | | | |")
            continue
        pooled = pool([s for _, _, s in got])
        frames = np.array([p["frames"] for _, p, _ in got], dtype=float)
        pan = float(np.dot([p["pan"] for _, p, _ in got], frames) / frames.sum())
        tilt = float(np.dot([p["tilt"] for _, p, _ in got], frames) / frames.sum())
        d = pooled.to_dict()
        rows[name] = {**d, "pan_error": pan, "tilt_error": tilt, "failed": failed.get(name, []),
                      "clips": {c: {**s.to_dict(), **p} for c, p, s in got}}
        note = f" ({len(failed[name])} of {len(takes)} episodes failed)" if name in failed else ""
        print(f"| {name}{note} | {d['screen_error_ratio']:.3f} | {pan:.3f} | {tilt:.3f} | "
              f"{d['viewpoint_error_deg']:.1f}° | {d['mean_distance_m']:.2f} | {d['clearance_min_m']:.2f} | "
              f"{d['safety_breaches']} |")
    if args.json:
        Path(args.json).write_text(json.dumps({"method": args.method, "rows": rows}, indent=1, default=str) + "\n")
    for name, why in failed.items():
        print(f"{name}: " + "; ".join(why))
    return 0 if not failed else 1


if __name__ == "__main__":
    raise SystemExit(main())
