"""One filmed episode and everything it writes (``dronecine film``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dronecine.episode import EpisodeConfig, run_episode
from dronecine.metrics import frame_metrics, summarize
from dronecine.output import write_json, write_trajectory_csv
from dronecine.render import figures
from dronecine.skeleton import Motion

FILES = ("metrics.json", "trajectory.csv", "topview.png", "quality_curves.png", "quality_map.png",
         "error_distributions.png", "report.html")


def film(motion: Motion, cfg: EpisodeConfig, out_dir: str | Path, instant: float | None = None,
         video: bool = True, video_size: tuple[int, int] = (640, 360), progress=None) -> dict:
    """Fly, measure and write ``FILES`` (and the two films unless ``video`` is False) into
    ``out_dir``; returns the summary."""
    rec = run_episode(motion, cfg, progress=progress)
    fm = frame_metrics(rec, motion, cfg.circle, cfg.intrinsics, cfg.quality)
    summary = {"clip": motion.name, "method": cfg.method, "feedback": cfg.feedback,
               **{k: v for k, v in summarize(rec, fm).items() if not k.startswith("_")}}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    k = int(np.argmin(np.abs(rec.t - (rec.t[-1] / 2 if instant is None else instant))))
    figures.top_view(rec, fm, motion, out / "topview.png", radius=cfg.circle.radius)
    figures.quality_curves(fm, k, out / "quality_curves.png")
    figures.quality_map(rec, fm, out / "quality_map.png")
    figures.error_distributions(fm, out / "error_distributions.png", label=f"{motion.name} — {cfg.method}")
    write_trajectory_csv(rec, fm, motion, out / "trajectory.csv")
    if video:
        from dronecine.render.footage import write_films

        write_films(rec, fm, motion, out, video_size, cfg.intrinsics.hfov_deg, cfg.circle.radius)
    write_json({"summary": summary, "config": cfg.to_dict(), "source": motion.source,
                "motion_notes": list(motion.notes), "plans": rec.plans}, out / "metrics.json")
    from dronecine.render.html_report import write_report

    write_report(out, summary, cfg.to_dict(), videos=video)
    return summary
