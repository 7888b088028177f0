"""What bounds the couples table's targets, and a second computation of the couple metrics.

**Bounds** (``bounds``): for every take of several performers in the folders given (a folder's
``scenes.json``), at the camera rate (30 Hz) over the whole take, with the metric of spec v3
section 9:

    oracle occluded   a camera that always sits in the couple's optimal set (the azimuths where
                      the active map -- q_P still, q_v moving -- is at its maximum) on the
                      viewing circle (R, H), at the optimal azimuth whose view hides the fewest
                      joints: the least occlusion any method with viewpoint error 0 could have
    any-view occluded the least occlusion on the circle at each frame, whatever the viewpoint
                      error: what a method that looked only at occlusion could have
    optimal mean      the mean occlusion over the optimal set (a method at viewpoint error 0
                      that does not look at occlusion)

each also at the mean distance the drone flies (``--radius``, to see how the routing circle
changes it), split into still and moving frames. Pooled over the takes' frames.

**Check** (``check``): the couple metrics of one flown episode (a take, a method) against a
computation written from spec section 9 alone: occlusion by sampling each camera-to-joint ray
at 400 points against every other performer's bones (point-to-segment distances, no
segment-segment closed form), both-framed by projecting every joint with the pinhole written
out here, on every ``--every``-th frame. Prints how many frames agree.

    python tools/couple_study.py bounds [--data ../shared/data/cmu] [--radius 3.8]
    python tools/couple_study.py check [--take 60_01] [--method paper] [--every 10]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from dronecine.config import EpisodeConfig, ViewingCircle
from dronecine.motion import find_takes, load_performance
from dronecine.occlusion import hidden_joints
from dronecine.skeleton import JOINT_INDEX, SEGMENTS, Take, frame_index_at
from dronecine.viewpoint import quality_maps

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"


def couples(data: Path) -> list[Take]:
    out = []
    for name, files in find_takes([data]):
        take = load_performance(files, name)
        if isinstance(take, Take) and take.performers > 1:
            out.append(take)
    return out


def bounds(takes: list[Take], radii: list[float], rate: float = 30.0) -> dict:
    circle = ViewingCircle()
    th = np.radians(circle.azimuths_deg)
    rows: dict = {}
    pooled: dict = {}
    for take in takes:
        times = np.arange(0.0, take.duration + 1e-9, 1.0 / rate)
        maps = quality_maps(times, take.t, take.joints, circle)
        optimal = maps.optimal_mask()
        idx = np.asarray(frame_index_at(take.t, times))
        row: dict = {"frames": len(times), "moving_fraction": float(maps.moving.mean())}
        for r in radii:
            oracle, anyview, mean = [], [], []
            for i, k in enumerate(idx):
                bodies = take.joints[k]
                c = bodies.reshape(-1, 3).mean(axis=0)
                cams = np.stack([c[0] + r * np.cos(th), c[1] + r * np.sin(th), np.full(th.shape, circle.height)], 1)
                occ = hidden_joints(cams, bodies).mean(axis=(1, 2))
                oracle.append(occ[optimal[i]].min())
                mean.append(occ[optimal[i]].mean())
                anyview.append(occ.min())
            o, a, m = map(np.asarray, (oracle, anyview, mean))
            mv = maps.moving
            row[f"R={r:g}"] = {"oracle_occluded": float(o.mean()), "oracle_still": float(o[~mv].mean()),
                               "oracle_moving": float(o[mv].mean()) if mv.any() else None,
                               "any_view_occluded": float(a.mean()), "optimal_mean_occluded": float(m.mean())}
            for key in ("oracle_occluded", "any_view_occluded", "optimal_mean_occluded"):
                pooled.setdefault(f"R={r:g}", {}).setdefault(key, []).append((row[f"R={r:g}"][key], len(times)))
        rows[take.name] = row
        parts = [f"{k} oracle {v['oracle_occluded']:.3f} (still {v['oracle_still']:.3f}, moving "
                 f"{v['oracle_moving'] or 0:.3f}), any view {v['any_view_occluded']:.3f}, optimal mean "
                 f"{v['optimal_mean_occluded']:.3f}" for k, v in row.items() if k.startswith("R=")]
        print(f"{take.name}: " + "; ".join(parts), flush=True)
    out = {"takes": rows, "pooled": {}}
    for r, keys in pooled.items():
        out["pooled"][r] = {k: float(sum(v * n for v, n in vals) / sum(n for _, n in vals)) for k, vals in keys.items()}
        print(f"pooled {r}: " + ", ".join(f"{k} {v:.3f}" for k, v in out["pooled"][r].items()))
    return out


def spec_hidden(cam: np.ndarray, bodies: np.ndarray, radius: float = 0.12, samples: int = 400) -> np.ndarray:
    """``(K, 13)`` hidden joints, spec section 9 written out by sampling each ray."""
    bones = [(JOINT_INDEX[a], JOINT_INDEX[b]) for a, b in SEGMENTS]
    s = np.linspace(0.0, 1.0, samples)[:, None]
    out = np.zeros(bodies.shape[:2], dtype=bool)
    for k in range(len(bodies)):
        for j in range(bodies.shape[1]):
            ray = cam + s * (bodies[k, j] - cam)
            for m in range(len(bodies)):
                if m == k:
                    continue
                for a, b in bones:
                    p0, d = bodies[m, a], bodies[m, b] - bodies[m, a]
                    u = np.clip((ray - p0) @ d / max(float(d @ d), 1e-12), 0.0, 1.0)
                    if np.min(np.linalg.norm(ray - (p0 + u[:, None] * d), axis=1)) < radius:
                        out[k, j] = True
                        break
    return out


def spec_in_image(points: np.ndarray, cam: np.ndarray, yaw: float, pitch: float, cfg: EpisodeConfig) -> np.ndarray:
    """Whether each point projects inside the image: the pinhole of spec section 2 written out
    (optical axis at heading ``yaw`` and elevation ``pitch``, image x to the right, y down, focal
    length from the horizontal field of view, principal point at the centre)."""
    intr = cfg.intrinsics
    f = intr.width / 2 / math.tan(math.radians(intr.hfov_deg) / 2)
    forward = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    down = np.cross(forward, right)
    rel = points - cam
    z = rel @ forward
    u = intr.width / 2 + f * (rel @ right) / z
    v = intr.height / 2 + f * (rel @ down) / z
    return (z > 0) & (u >= 0) & (u <= intr.width) & (v >= 0) & (v <= intr.height)


def check(take: Take, method: str, every: int) -> dict:
    from dronecine.episode import run_episode
    from dronecine.metrics import frame_metrics

    cfg = EpisodeConfig(method=method)
    rec = run_episode(take, cfg)
    fm = frame_metrics(rec, take)
    frames = range(0, len(rec.t), every)
    occ_agree = framed_agree = 0
    worst = 0.0
    for i in frames:
        bodies = take.joints[rec.frame_index[i]]
        theirs = spec_hidden(rec.position[i], bodies).mean()
        worst = max(worst, abs(theirs - fm.occluded[i]))
        occ_agree += int(abs(theirs - fm.occluded[i]) < 1e-9)
        inside = spec_in_image(bodies.reshape(-1, 3), rec.position[i], float(rec.yaw[i]), float(rec.pitch[i]), cfg)
        framed_agree += int(bool(inside.all()) == bool(fm.both_framed[i]))
    n = len(frames)
    out = {"take": take.name, "method": method, "frames_checked": n, "occluded_agree": occ_agree,
           "occluded_max_difference": float(worst), "both_framed_agree": framed_agree,
           "occluded_fraction": float(fm.occluded.mean()), "both_framed_fraction": float(fm.both_framed.mean())}
    print(json.dumps(out, indent=1))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    b = sub.add_parser("bounds")
    b.add_argument("--data", type=Path, default=DATA)
    b.add_argument("--radius", type=float, action="append", help="also at this distance (m; repeatable)")
    b.add_argument("--json", type=Path)
    c = sub.add_parser("check")
    c.add_argument("--data", type=Path, default=DATA)
    c.add_argument("--take", default="60_01")
    c.add_argument("--method", default="paper")
    c.add_argument("--every", type=int, default=10)
    c.add_argument("--json", type=Path)
    args = ap.parse_args()
    takes = couples(args.data)
    if not takes:
        print(f"no takes of several performers in {args.data}", file=sys.stderr)
        return 2
    if args.what == "bounds":
        out = bounds(takes, [ViewingCircle().radius, *(args.radius or [])])
    else:
        take = next((t for t in takes if t.name == args.take), None)
        if take is None:
            print(f"no take {args.take!r} in {args.data}", file=sys.stderr)
            return 2
        out = check(take, args.method, args.every)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
