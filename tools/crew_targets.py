"""The crew's figures of several ``dronecine evaluate --drones N`` runs (seeds), against one drone
of the same method in the same runs, as issue 30's target table reads them.

    python tools/crew_targets.py out/crew2_seed0.json out/crew2_seed1.json out/crew2_seed2.json

Pools the runs frame-weighted (each run's single-drone row and crew row), prints per method and
crew size the cut, the edit and the best camera with their ratios to one drone, each camera, the
least separation, the share of programme and camera frames with another drone in view, and the
breaches; for the couples the edit's occlusion and both-framed and the couple error's ratio.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def pooled(rows: list[tuple[dict, int]], key: str) -> float:
    w = sum(n for _, n in rows)
    return sum(r[key] * n for r, n in rows) / w


def table(results: list[dict], part: str | None) -> list[str]:
    lines = []
    drones = {r["crew"]["drones"] for r in results}
    first = results[0]["crew"] if part is None else results[0]["crew"].get(part, {})
    for method in first.get("methods", {}):
        crews, singles = [], []
        for r in results:
            crew = r["crew"] if part is None else r["crew"][part]
            single = r["methods"] if part is None else r[part]["methods"]
            c, s = crew["methods"][method], single[method]
            crews.append((c, c["frames"]))
            singles.append((s, s["frames"]))
        one = pooled(singles, "viewpoint_error_deg")
        cut, edit = pooled(crews, "cut_viewpoint_error_deg"), pooled(crews, "edit_viewpoint_error_deg")
        best = pooled(crews, "best_camera_viewpoint_error_deg")
        cams = [sum(c["camera_viewpoint_error_deg"][k] * n for c, n in crews) / sum(n for _, n in crews)
                for k in range(len(crews[0][0]["camera_viewpoint_error_deg"]))]
        line = (f"{part or 'solo'} {method}, {'/'.join(map(str, sorted(drones)))} drones, {len(results)} runs: "
                f"one drone {one:.1f} deg; cut {cut:.1f} ({cut / one:.2f}x), edit {edit:.1f} ({edit / one:.2f}x), "
                f"best camera {best:.1f} ({best / one:.2f}x); each camera {' / '.join(f'{e:.1f}' for e in cams)}; "
                f"separation min {min(c['separation_min_m'] for c, _ in crews):.2f} m; another drone in the "
                f"programme {100 * pooled(crews, 'drone_in_view_program_fraction'):.2f} %, in any camera "
                f"{100 * pooled(crews, 'drone_in_view_fraction'):.2f} %; crew breaches "
                f"{sum(c['crew_breaches'] for c, _ in crews)}, safety breaches "
                f"{sum(c['safety_breaches'] for c, _ in crews)}; shots {sum(c['shots'] for c, _ in crews)}, "
                f"shortest ended by a cut {min(c['shot_min_s'] for c, _ in crews):.2f} s")
        if part == "couples":
            line += (f"; edit occluded {100 * pooled(crews, 'occluded_fraction'):.1f} %, both framed "
                     f"{100 * pooled(crews, 'both_framed_fraction'):.1f} %")
        lines.append(line)
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="+", type=Path)
    args = ap.parse_args()
    results = [json.loads(p.read_text()) for p in args.results]
    missing = [str(p) for p, r in zip(args.results, results, strict=True) if "crew" not in r]
    if missing:
        raise SystemExit(f"crew_targets: no crew in {', '.join(missing)} (evaluate --drones N)")
    for part in (None, "couples"):
        for line in table(results, part):
            print(line)


if __name__ == "__main__":
    main()
