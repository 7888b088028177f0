"""The offline limit (the plan itself, spec section 3's metric) of the takes of a folder when the
plan's orbit envelope is made for another radius than the viewing circle's 2.5 m: what a
rehearsed plan is worth for the radius the drone actually flies (issue 20: the routing circle,
about 3.8 m). Only the envelope's radius changes; the metric scores the same azimuths.

    python tools/limit_at_radius.py [--data ../shared/data/cmu] 2.5 3.8
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from dronecine.config import EpisodeConfig
from dronecine.evaluate import offline_limit
from dronecine.motion import find_takes, load_performance


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="../shared/data/cmu")
    ap.add_argument("radius", type=float, nargs="+", help="orbit radius (m) to plan the envelope for")
    args = ap.parse_args()
    takes = [load_performance(files, name) for name, files in find_takes([Path(args.data)])]
    for r in args.radius:
        cfg = EpisodeConfig()
        cfg = replace(cfg, circle=replace(cfg.circle, radius=r))
        print(f"radius {r:g} m: offline limit {offline_limit(takes, cfg)['viewpoint_error_deg']:.2f}°", flush=True)


if __name__ == "__main__":
    main()
