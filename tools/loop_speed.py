"""The closed loop's speed against another checkout, measured in one run (issue 31): the episode time
per 120 Hz step on the embedded clip (``paper``; point mass, quadrotor, a crew of two point masses),
and rendering plus detection on a 640 x 360 frame, each flown by this checkout and by ``--base``
(its ``src`` folder) in alternation, the best of ``--repeats``.

    git worktree add /tmp/before <commit>
    python tools/loop_speed.py --base /tmp/before/src [--repeats 5] [--json out.json]

Each figure comes from a fresh interpreter (``python -c``) with that source first on its path; an
episode is timed cold (a take's disturbance draws not yet kept, as a first method meets them) and
warm (flown again: the next method on the take).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "src"

EPISODE = """
import json, sys, time
from dataclasses import replace
from dronecine.config import EpisodeConfig
from dronecine.episode import run_crew
from dronecine.motion import default_motion_path, load_motion
try:
    from dronecine.vehicles.base import disturbance_draws
    clear = disturbance_draws.cache_clear
except ImportError:  # a checkout before the draws were kept
    def clear():
        pass
vehicle, drones = sys.argv[1], int(sys.argv[2])
m = load_motion(default_motion_path())
cfg = replace(EpisodeConfig(), method="paper", vehicle=vehicle)
run_crew(m, cfg, drones)
clear()
t0 = time.perf_counter(); recs = run_crew(m, cfg, drones); cold = time.perf_counter() - t0
t0 = time.perf_counter(); recs = run_crew(m, cfg, drones); warm = time.perf_counter() - t0
n = recs[0].sim_steps
print(json.dumps({"cold_us": cold / n * 1e6, "warm_us": warm / n * 1e6}))
"""

VISION = """
import json
from dronecine.bench import vision_stage_times
from dronecine.motion import default_motion_path, load_motion
print(json.dumps({"fps": vision_stage_times(load_motion(default_motion_path()), frames=60)["fps_render_plus_detect"]}))
"""

CASES = {"point-mass": (EPISODE, ["point-mass", "1"]), "quadrotor": (EPISODE, ["quadrotor", "1"]),
         "crew of two (point mass)": (EPISODE, ["point-mass", "2"]), "render + detect 640x360": (VISION, [])}


def measure(src: Path, code: str, args: list[str]) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the other checkout's src folder")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json")
    args = ap.parse_args()
    base = Path(args.base).resolve()
    if not (base / "dronecine").is_dir():
        print(f"loop_speed: {base} holds no dronecine package", file=sys.stderr)
        return 2
    result: dict = {"base": str(base), "repeats": args.repeats, "cases": {}}
    for name, (code, cargs) in CASES.items():
        best: dict[str, dict[str, float]] = {"base": {}, "new": {}}
        for _ in range(args.repeats):
            for side, src in (("base", base), ("new", HERE)):
                for k, v in measure(src, code, cargs).items():
                    better = max if k == "fps" else min
                    best[side][k] = better(best[side].get(k, v), v)
        ratio = {k: best["new"][k] / best["base"][k] for k in best["new"]}
        result["cases"][name] = {**best, "ratio": ratio}
        shown = "  ".join(f"{k} {best['base'][k]:.1f} -> {best['new'][k]:.1f} ({ratio[k]:.2f}x)" for k in ratio)
        print(f"{name:<26} {shown}", flush=True)
    crew = result["cases"]["crew of two (point mass)"]
    solo = result["cases"]["point-mass"]
    for side in ("base", "new"):
        result[f"crew_over_solo_{side}"] = crew[side]["cold_us"] / solo[side]["cold_us"]
    print(f"crew of two / one drone (cold): base {result['crew_over_solo_base']:.2f}x, "
          f"new {result['crew_over_solo_new']:.2f}x")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
