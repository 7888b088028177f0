"""A bit-for-bit fingerprint of closed-loop episodes on the embedded clip: every array and number of
each recording, its metrics and a crew's figures hashed (SHA-256 of the bytes), for checking a
change that must alter no value (issue 31) in seconds rather than the minutes of a whole
``evaluate``.

    python tools/fingerprint.py                 # print one line per case
    python tools/fingerprint.py --save F.json   # keep them
    python tools/fingerprint.py --check F.json  # compare against kept ones (exit 1 on a difference)

The cases: every method of the solo table on the point mass, paper and predictive on the fast
quadrotor, the kinect profile, vision feedback, a crew of two, and a couple made of the clip and
itself mirrored and shifted.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from dataclasses import fields, is_dataclass, replace

import numpy as np

from dronecine.config import SUBJECT_PROFILES, EpisodeConfig
from dronecine.editing import crew_summary
from dronecine.episode import run_crew
from dronecine.metrics import frame_metrics, summarize
from dronecine.motion import default_motion_path, load_motion
from dronecine.skeleton import make_take

METHODS = ("paper", "follow-me", "px4-follow", "px4-follow-90", "fixed", "predictive")


def digest(value, h) -> None:
    """Feed ``value`` (arrays, numbers, dataclasses, lists, dicts) into the hash ``h``."""
    if isinstance(value, np.ndarray):
        h.update(str(value.dtype).encode() + str(value.shape).encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif is_dataclass(value) and not isinstance(value, type):
        for f in fields(value):
            if f.name != "config":
                digest(getattr(value, f.name), h)
    elif isinstance(value, dict):
        for k in sorted(value, key=str):
            h.update(str(k).encode())
            digest(value[k], h)
    elif isinstance(value, list | tuple):
        for v in value:
            digest(v, h)
    else:
        h.update(repr(value).encode())


def cases() -> dict[str, tuple]:
    base = EpisodeConfig()
    pm = replace(base, vehicle="point-mass")
    motion = load_motion(default_motion_path())
    out: dict[str, tuple] = {}
    for m in METHODS:
        out[f"point-mass/{m}"] = (motion, replace(base, method=m, vehicle="point-mass"), 1)
    for m in ("paper", "predictive"):
        out[f"quadrotor/{m}"] = (motion, replace(base, method=m), 1)
    out["kinect/paper"] = (motion, replace(pm, method="paper", subject_sensor=SUBJECT_PROFILES["kinect"]), 1)
    out["vision/paper"] = (motion, replace(pm, method="paper", feedback="vision"), 1)
    out["crew2/paper"] = (motion, replace(base, method="paper"), 2)
    partner = replace(motion, joints=motion.joints * np.array([1.0, -1.0, 1.0]) + np.array([0.0, 2.5, 0.0]),
                      name="mirror")
    out["couple/paper"] = (make_take([motion, partner], "couple"), replace(pm, method="paper"), 1)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save")
    ap.add_argument("--check")
    ap.add_argument("--only", help="cases whose name contains this")
    args = ap.parse_args()
    want: dict[str, str] = {}
    if args.check:
        try:
            with open(args.check) as f:
                want = json.load(f)
        except (OSError, ValueError) as exc:
            print(f"fingerprint: --check {args.check}: {exc}", file=sys.stderr)
            return 2
    got: dict[str, str] = {}
    for name, (motion, cfg, drones) in cases().items():
        if args.only and args.only not in name:
            continue
        h = hashlib.sha256()
        recs = run_crew(motion, cfg, drones)
        for rec in recs:
            digest(rec, h)
            digest(summarize(rec, frame_metrics(rec, motion)).to_dict(), h)  # the metrics too
        if drones > 1:
            crew = crew_summary(recs, motion)
            crew.pop("programme")
            digest(crew, h)
        got[name] = h.hexdigest()[:16]
        print(f"{name:<24} {got[name]}", flush=True)
    if args.save:
        with open(args.save, "w") as f:
            json.dump(got, f, indent=1)
    if args.check:
        bad = [k for k in got if want.get(k) != got[k]]
        print("identical" if not bad else f"DIFFER: {', '.join(bad)}")
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
