"""``dronecine rehearsal-check``: does ``rehearsed`` find its place in a performance that does not
keep the rehearsal's time?

For every clip: the plan is made from the clip (the rehearsal); the performance is the clip
time-warped four ways — played 15 % faster, 15 % slower, started 1.5 s late (the first pose held),
held still for 1.5 s half way — and flown by ``rehearsed`` with that plan, aligned online
(``planners/alignment.py``), under the chosen subject sensor profile. Reported: the alignment
error (the choreography time the planner used against the true one, at every plan while
aligned: median and 95th percentile), the fraction of plans aligned, and the viewpoint error,
beside the unwarped performance flown the same way and flown without alignment (the offline
limit's own flight).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from dronecine.compose import build_planner
from dronecine.config import EpisodeConfig
from dronecine.episode import run_episode
from dronecine.metrics import frame_metrics, summarize
from dronecine.planners.offline import plan_offline
from dronecine.records import Recording
from dronecine.report import console
from dronecine.skeleton import Motion

RATE_HZ = 60.0
HOLD_S = 1.5
OWN_PLAN = "own plan, no alignment"  # the clip flown with its own plan, clock known


def _warps(duration: float) -> dict[str, tuple[float, Callable[[float], float]]]:
    """name -> (performance duration, performance time -> choreography time)."""
    half = duration / 2
    return {
        "as rehearsed": (duration, lambda t: t),
        "tempo +15 %": (duration / 1.15, lambda t: 1.15 * t),
        "tempo -15 %": (duration / 0.85, lambda t: 0.85 * t),
        "late start 1.5 s": (duration + HOLD_S, lambda t: max(t - HOLD_S, 0.0)),
        "pause 1.5 s": (duration + HOLD_S, lambda t: t if t < half else max(half, t - HOLD_S)),
    }


def warped(motion: Motion, duration: float, warp: Callable[[float], float], name: str) -> Motion:
    t = np.arange(0.0, duration, 1.0 / RATE_HZ)
    tau = np.clip([warp(x) for x in t], 0.0, motion.duration)
    idx = [motion.frame_at(x) for x in tau]
    return Motion(t, motion.joints[idx], RATE_HZ, name=f"{motion.name} {name}", source=motion.source)


PHASES = ("before half way", "held", "the second after half way", "the rest")


def phases(t: np.ndarray, warp: Callable[[float], float], duration: float) -> dict[str, np.ndarray]:
    """Masks of the performance frames at times ``t`` by where they are in the choreography:
    *held* where its time stands still (the pause, a late start's first pose), the others by
    their choreography time against half way (the pause's place), so that every warp is
    compared with the performance as rehearsed over the same stretch."""
    tau = np.array([warp(x) for x in t])
    held = np.isclose(np.array([warp(x + 1.0 / RATE_HZ) for x in t]), tau) & (t < duration)
    half = duration / 2
    return {"before half way": ~held & (tau < half), "held": held,
            "the second after half way": ~held & (tau >= half) & (tau < half + 1.0),
            "the rest": ~held & (tau >= half + 1.0)}


def _row(clip: str, warp_name: str, rec: Recording, perf: Motion, warp: Callable[[float], float],
         duration: float, alignment_errors: np.ndarray | None) -> dict:
    """One flown performance's row; ``alignment_errors`` None: flown without alignment."""
    fm = frame_metrics(rec, perf)
    s = summarize(rec, fm)
    err = np.array([]) if alignment_errors is None else alignment_errors
    aligned = float("nan") if alignment_errors is None else err.size / max(len(rec.plans), 1)
    return {"clip": clip, "warp": warp_name, "viewpoint_error_deg": s.viewpoint_error_deg,
            "screen_error_ratio": s.screen_error_ratio, "safety_breaches": s.safety_breaches,
            "aligned_fraction": aligned,
            "alignment_error_median_s": float(np.median(err)) if err.size else float("nan"),
            "alignment_error_p95_s": float(np.percentile(err, 95)) if err.size else float("nan"),
            "frames": int(rec.t.size),
            "phases": {k: [float(fm.viewpoint_error_deg[m].sum()), int(m.sum())]
                       for k, m in phases(rec.t, warp, duration).items()}}


def clip_rows(motion: Motion, base: EpisodeConfig) -> list[dict]:
    """One clip: its plan, flown on every warped performance and on the clip itself."""
    rows = []
    plan = plan_offline(motion, None, base.circle, base.airframe, base.quality)
    cfg = replace(base, method="rehearsed")
    for name, (duration, warp) in _warps(motion.duration).items():
        perf = warped(motion, duration, warp, name)
        rec = run_episode(perf, cfg, planner=build_planner(cfg, perf, plan=plan))
        err = np.array([abs(p.info["plan_t"] - min(warp(p.t), motion.duration))
                        for p in rec.plans if p.info.get("aligned")])
        rows.append(_row(motion.name, name, rec, perf, warp, motion.duration, err))
    rows.append(_row(motion.name, OWN_PLAN, run_episode(motion, cfg), motion, lambda x: x, motion.duration, None))
    return rows


def check(motions: Sequence[Motion], base: EpisodeConfig = EpisodeConfig(), workers: int = 1) -> dict:
    """Every clip's rows (:func:`clip_rows`), on ``workers`` processes, in clip order."""
    rows: list[dict] = []
    with console.status(f"flying the warped performances of {len(motions)} clips …") as status:
        if workers <= 1:
            for k, motion in enumerate(motions):
                status.update(f"{motion.name} ({k + 1}/{len(motions)})")
                rows.extend(clip_rows(motion, base))
        else:
            with ProcessPoolExecutor(max_workers=workers) as ex:
                futures = [ex.submit(clip_rows, m, base) for m in motions]
                for k, fut in enumerate(futures):
                    rows.extend(fut.result())
                    status.update(f"{k + 1}/{len(motions)} clips flown")
    return {"rows": rows, "summary": summary(rows), "config": base.to_dict()}


def summary(rows: list[dict]) -> dict:
    """Per warp, pooled over clips: frame-weighted viewpoint error; alignment errors pooled as
    the median / 95th percentile of the per-clip ones (weighted by frames)."""
    out = {}
    for warp in dict.fromkeys(r["warp"] for r in rows):
        rs = [r for r in rows if r["warp"] == warp]
        w = np.array([r["frames"] for r in rs], dtype=float)
        out[warp] = {
            "viewpoint_error_deg": float(np.dot([r["viewpoint_error_deg"] for r in rs], w) / w.sum()),
            "screen_error_ratio": float(np.dot([r["screen_error_ratio"] for r in rs], w) / w.sum()),
            "safety_breaches": int(sum(r["safety_breaches"] for r in rs)),
            "aligned_fraction": _nanmedian([r["aligned_fraction"] for r in rs], mean=True),
            "alignment_error_median_s": _nanmedian([r["alignment_error_median_s"] for r in rs]),
            "alignment_error_p95_s": _nanmedian([r["alignment_error_p95_s"] for r in rs]),
            # frame-weighted over the clips: NaN where the warp has no such frames
            "phase_viewpoint_error_deg": {
                k: (sum(r["phases"][k][0] for r in rs) / n if (n := sum(r["phases"][k][1] for r in rs)) else
                    float("nan")) for k in PHASES},
        }
    return out


def _nanmedian(values: list[float], mean: bool = False) -> float:
    v = np.array(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return float("nan")
    return float(v.mean() if mean else np.median(v))


def print_check(result: dict) -> None:
    from rich.table import Table

    t = Table(title=f"rehearsed on time-warped performances — {len({r['clip'] for r in result['rows']})} clips")
    for col in ("performance", "viewpoint error", "screen error", "aligned %", "alignment error median / p95 (s)",
                "breaches"):
        t.add_column(col, justify="right" if col != "performance" else "left")
    for warp, s in result["summary"].items():
        al = "—" if np.isnan(s["aligned_fraction"]) else f"{100 * s['aligned_fraction']:.0f}"
        err = "—" if np.isnan(s["alignment_error_median_s"]) else \
            f"{s['alignment_error_median_s']:.3f} / {s['alignment_error_p95_s']:.3f}"
        t.add_row(warp, f"{s['viewpoint_error_deg']:.1f}°", f"{s['screen_error_ratio']:.3f}", al, err,
                  str(s["safety_breaches"]))
    console.print(t)
    p = Table(title="viewpoint error by where in the choreography (the pause is half way)")
    p.add_column("performance")
    for name in PHASES:
        p.add_column(name, justify="right")
    for warp, s in result["summary"].items():
        p.add_row(warp, *("—" if np.isnan(v := s["phase_viewpoint_error_deg"][k]) else f"{v:.1f}°" for k in PHASES))
    console.print(p)


__all__ = ["PHASES", "check", "clip_rows", "phases", "print_check", "summary", "warped"]
