"""One filmed episode and everything it writes (``dronecine film``): one drone's, or a crew's
(``film --drones N``: each drone's outputs in ``drone_K/``, the programme beside them)."""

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


CUT_COLUMNS = ("t", "live_camera", "edit_camera", "live_viewpoint_error_deg", "edit_viewpoint_error_deg",
               "live_drone_in_view", "edit_drone_in_view", "live_framed", "edit_framed")
# and per camera K: camera_K_viewpoint_error_deg, camera_K_eligible (its subject framed, no drone in view)


def film_crew(motion: Motion | Take, cfg: EpisodeConfig, drones: int, out_dir: str | Path,
              instant: float | None = None, video: bool = True, video_size: tuple[int, int] = (640, 360),
              progress: Callable[[float], None] | None = None) -> dict:
    """Fly ``motion`` with a crew of ``drones`` and write, into ``out_dir``: each drone's film
    outputs in ``drone_K/`` (its camera's ``footage.mp4``, not its overview), ``cut.csv`` (every
    frame's live and edit camera with their figures), ``crew_topview.png``, ``program.mp4``,
    ``edit.mp4``, ``multiview.mp4``, ``metrics.json`` and ``report.html``; returns the crew's
    figures (spec v4 section 10)."""
    from dronecine.episode import run_crew

    recs = run_crew(motion, cfg, drones, progress)
    return write_crew_outputs(recs, motion, cfg, out_dir, instant, video, video_size)


def write_crew_outputs(recs: list[Recording], motion: Motion | Take, cfg: EpisodeConfig, out_dir: str | Path,
                       instant: float | None = None, video: bool = True, video_size: tuple[int, int] = (640, 360),
                       extras: list[dict] | None = None, source: str | None = None) -> dict:
    """A crew's outputs (see :func:`film_crew`) from its drones' recordings, every one measured at
    the same frames against ``motion``; ``extras[k]`` join drone k's summary."""
    import csv

    from dronecine.editing import crew_summary, read
    from dronecine.files import atomic_output
    from dronecine.render.crew import crew_top_view, write_crew_films
    from dronecine.render.html_report import write_crew_report

    crew = crew_summary(recs, motion)
    programme = crew.pop("programme")
    sheet, cut, edit, fms = programme["sheet"], programme["cut"], programme["edit"], programme["frame_metrics"]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    per_drone = [write_outputs(rec, motion, cfg, out / f"drone_{k}", instant, video=False,
                               extra={"drone": k, **((extras or [{}] * len(recs))[k])}, source=source)
                 for k, rec in enumerate(recs)]
    with atomic_output(out / "cut.csv") as fh:
        w = csv.writer(fh, lineterminator="\n")
        cams = range(sheet.cameras)
        w.writerow([*CUT_COLUMNS, *(f"camera_{k}_{c}" for k in cams for c in ("viewpoint_error_deg", "eligible"))])
        columns = (read(sheet.error_deg, cut), read(sheet.error_deg, edit), read(sheet.in_view, cut),
                   read(sheet.in_view, edit), read(sheet.framed, cut), read(sheet.framed, edit))
        eligible = sheet.eligible
        for i in range(len(sheet.t)):
            w.writerow([f"{sheet.t[i]:.4f}", int(cut[i]), int(edit[i]), f"{columns[0][i]:.3f}", f"{columns[1][i]:.3f}",
                        *(int(c[i]) for c in columns[2:]),
                        *(v for k in cams for v in (f"{sheet.error_deg[k, i]:.3f}", int(eligible[k, i])))])
    crew_top_view(recs, sheet, cut, edit, fms[0].subject_centroid[:, :2], out / "crew_topview.png")
    if video:
        write_crew_films(recs, sheet, cut, edit, motion, out, video_size)
    summary = {"clip": motion.name, "method": recs[0].method, **crew, "per_drone": per_drone}
    write_json({"summary": summary, "config": cfg.to_dict(), "source": source or motion.source}, out / "metrics.json")
    write_crew_report(out, summary, cfg.to_dict(), len(recs), videos=video)
    return summary
