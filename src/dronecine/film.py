"""One filmed episode and everything it writes (``dronecine film``)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from dronecine.config import EpisodeConfig
from dronecine.metrics import frame_metrics, summarize
from dronecine.output import write_json, write_trajectory_csv
from dronecine.records import Recording
from dronecine.render import figures
from dronecine.sitl_episode import run_clip
from dronecine.skeleton import Motion, Take


def film(motion: Motion | Take, cfg: EpisodeConfig, out_dir: str | Path, instant: float | None = None,
         video: bool = True, video_size: tuple[int, int] = (640, 360),
         progress: Callable[[float], None] | None = None) -> dict:
    """Fly, measure and write metrics.json, trajectory.csv, the five figures, report.html (and
    footage.mp4 and overview.mp4 unless ``video`` is False) into ``out_dir``; returns the summary."""
    rec = run_clip(motion, cfg, progress=progress)
    return write_outputs(rec, motion, cfg, out_dir, instant, video, video_size)


def write_outputs(rec: Recording, motion: Motion | Take, cfg: EpisodeConfig, out_dir: str | Path,
                  instant: float | None = None, video: bool = True, video_size: tuple[int, int] = (640, 360),
                  extra: dict | None = None, source: str | None = None) -> dict:
    """The film outputs of a recording against ``motion`` (the subject it filmed: a take's
    metrics are the couple's unless ``cfg.subject`` is "lead"); ``extra`` keys join the summary.
    Returns the summary."""
    fm = frame_metrics(rec, motion)
    summary = {"clip": motion.name, "method": rec.method, "feedback": cfg.feedback, **summarize(rec, fm).to_dict(),
               **(extra or {})}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    k = int(np.argmin(np.abs(rec.t - (rec.t[-1] / 2 if instant is None else instant))))
    figures.top_view(rec, fm, out / "topview.png")
    figures.quality_curves(fm, k, out / "quality_curves.png")
    figures.quality_map(rec, fm, out / "quality_map.png")
    figures.error_distributions(fm, out / "error_distributions.png", label=f"{motion.name} — {cfg.method}")
    figures.safety(rec, fm, out / "safety.png")
    write_trajectory_csv(rec, fm, out / "trajectory.csv")
    if video:
        from dronecine.render.footage import write_films

        write_films(rec, fm, motion, out, video_size)
    write_json({"summary": summary, "config": cfg.to_dict(), "source": source or motion.source,
                "motion_notes": list(motion.notes) if isinstance(motion, Motion) else [],
                **({"performers": list(motion.names)} if isinstance(motion, Take) else {}),
                "plans": [p.to_dict() for p in rec.plans]}, out / "metrics.json")
    from dronecine.render.html_report import write_report

    write_report(out, summary, cfg.to_dict(), videos=video)
    return summary
