"""``dronecine review``: the film outputs (metrics, figures, report, videos) of a flight log (its
options, then what it does)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    sp = sub.add_parser("review", help="the film outputs (metrics, figures, report, videos) of a flight log")
    sp.add_argument("log", metavar="LOG", help="a flight log folder or its flight.jsonl; a crew's --log folder "
                                               "(drone_0, drone_1, ...): the programme, each camera, the crew")
    sp.add_argument("--out", metavar="DIR", help="output folder (default: LOG's folder/review)")
    sp.add_argument("--no-video", action="store_true", help="skip footage.mp4 and overview.mp4")


def run(args: argparse.Namespace) -> int:
    from dronecine.report import print_summary
    from dronecine.review import crew_logs, review, review_crew

    log = Path(args.log)
    out = Path(args.out) if args.out else (log if log.is_dir() else log.parent) / "review"
    if crew_logs(log):  # fly --mavlink A --mavlink B --log DIR: a crew's programme
        from dronecine.report import print_crew_summary

        crew = review_crew(log, out, video=not args.no_video)
        print_crew_summary(crew, str(out))
        return 0
    summary = review(log, out, video=not args.no_video)
    print_summary(summary, str(out))
    if summary["truth_source"] != "ground truth":
        print("note: this log has no ground truth: every error and the clearance are the drone's own estimate")
    return 0
