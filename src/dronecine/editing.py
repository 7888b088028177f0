"""A crew's programme (spec v4 section 10): the live cut, the offline edit, and the crew's metrics.

Every camera of a crew is measured per frame as one drone is (:func:`~dronecine.metrics.frame_metrics`);
a camera is *eligible* at a frame when its subject is framed and no other drone is in its view
(:func:`drones_in_view`: another drone's true position projects inside the image, at any range).

**The cut** (:class:`Cutter`, causal): the programme starts on the eligible camera with the least
viewpoint error; at each frame it stays on its camera unless the shot has lasted ``min_shot``
frames or the camera is no longer eligible; it may then cut, only to an eligible camera, the one
with the least viewpoint error now, and only if that is less than the live camera's (a camera that
is no longer eligible is left for any eligible one). It reads each camera's figures at the frame
itself, never after it. **The programme** is that rule run in flight on what the editor knows:
the cameras' monitors (:mod:`dronecine.monitor`: each drone's error, framing and drones in view by
its own estimates), as :class:`~dronecine.stage.SimulatedStage` and a live crew's editor run it
(:attr:`~dronecine.records.Recording.programme`); it is measured by truth. The same rule told the
truth (:func:`live_cut` on the true sheet) is the *oracle cut*: what a live editor who knew every
camera's true error would have cut.

**The edit** (:func:`offline_edit`): the same rules with the whole recording known. Dynamic
programming over (camera, the shot's length so far, capped at ``min_shot``) minimises the summed
viewpoint error, a frame on an ineligible camera costing :data:`INELIGIBLE_DEG` more (it is kept only
where no camera is eligible); a cut needs the shot to have lasted ``min_shot`` frames or its camera
to be ineligible at the frame of the cut, and goes to an eligible camera. The last shot may end
short: the take ends it. It bounds what a live cut could have done with that footage.

The best camera at every frame (what the footage holds) is the least of the cameras' errors.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dronecine.camera.pinhole import in_image, project
from dronecine.config import Intrinsics
from dronecine.metrics import FrameMetrics, frame_metrics
from dronecine.monitor import MonitorReading
from dronecine.records import Recording
from dronecine.skeleton import Motion, Take

INELIGIBLE_DEG = 1000.0  # the edit's cost of one frame on a camera that may not be cut to
CREW_BREACH_M = 1.0  # spec v4 section 10: two drones nearer than this by truth


@dataclass(frozen=True)
class CameraSheet:
    """Every camera's per-frame figures, ``(cameras, frames)``."""

    t: np.ndarray  # (N,)
    error_deg: np.ndarray  # viewpoint error
    framed: np.ndarray  # the subject framed (spec section 4; a couple's: every performer)
    in_view: np.ndarray  # another drone of the crew inside the image
    occluded: np.ndarray  # share of the performers' joints hidden (v3)
    both_framed: np.ndarray  # every performer framed (v3)
    screen_error: np.ndarray

    @property
    def eligible(self) -> np.ndarray:
        return self.framed & ~self.in_view

    @property
    def cameras(self) -> int:
        return int(self.error_deg.shape[0])


def drones_in_view(recs: list[Recording], intr: Intrinsics) -> np.ndarray:
    """``(cameras, frames)``: another drone's true position inside camera k's image (in front of it)."""
    n = len(recs)
    out = np.zeros((n, len(recs[0].t)), dtype=bool)
    for k, rec in enumerate(recs):
        for j in range(n):
            if j == k:
                continue
            uv = project(recs[j].position[:, None, :], rec.position, rec.yaw, rec.pitch, intr)[:, 0]
            out[k] |= in_image(uv, intr)
    return out


def camera_sheet(recs: list[Recording], motion: Motion | Take) -> tuple[CameraSheet, list[FrameMetrics]]:
    """Every camera of a crew measured against the true ``motion``, and each one's frame metrics."""
    t = recs[0].t
    for rec in recs[1:]:
        if rec.t.shape != t.shape or not np.array_equal(rec.t, t):
            raise ValueError("a crew's cameras are measured at the same frames")
    fms = [frame_metrics(rec, motion) for rec in recs]
    sheet = CameraSheet(t, np.stack([f.viewpoint_error_deg for f in fms]), np.stack([f.framed for f in fms]),
                        drones_in_view(recs, recs[0].config.intrinsics), np.stack([f.occluded for f in fms]),
                        np.stack([f.both_framed for f in fms]), np.stack([f.screen_error_ratio for f in fms]))
    return sheet, fms


def min_shot_frames(min_shot_s: float, camera_rate: float) -> int:
    """The shortest shot in frames (at least one)."""
    return max(1, math.ceil(min_shot_s * camera_rate - 1e-9))


class Cutter:
    """The live editor's rule, one frame at a time (causal): told every camera's viewpoint error
    and whether it is eligible at a frame, it names the live camera; see the module docstring.
    :func:`live_cut` runs it over a recorded sheet, a live crew over what its drones know."""

    def __init__(self, min_shot: int) -> None:
        self.min_shot = min_shot
        self.camera = -1  # the live camera (-1 before the first frame)
        self.run = 0  # frames of the present shot so far

    @staticmethod
    def _best(err: np.ndarray, ok: np.ndarray, exclude: int) -> int | None:
        masked = np.where(ok, err, np.inf)
        if exclude >= 0:
            masked[exclude] = np.inf
        c = int(np.argmin(masked))
        return c if np.isfinite(masked[c]) else None

    def cut(self, readings: Sequence[MonitorReading | None]) -> int:
        """The live camera from each camera's monitor now (None: a camera that told nothing, not
        eligible). A camera that told nothing has no picture either: where the rule would stay on
        one because no camera is eligible, the programme goes to the told camera with the least
        error (a shot with another drone in view, or the subject lost, rather than none)."""
        err = np.array([math.inf if r is None else r.error_deg for r in readings])
        ok = np.array([r is not None and r.eligible for r in readings])
        camera = self.step(err, ok)
        told = [k for k, r in enumerate(readings) if r is not None]
        if readings[camera] is None and told:
            self.camera, self.run = min(told, key=lambda k: err[k]), 1
        return self.camera

    def step(self, err: np.ndarray, ok: np.ndarray) -> int:
        """The live camera at this frame, from each camera's error ``(cameras,)`` and eligibility."""
        if self.camera < 0:
            first = self._best(err, ok, -1)
            self.camera = 0 if first is None else first
        cam = self.camera
        if self.run >= self.min_shot or not ok[cam]:
            other = self._best(err, ok, cam)
            if other is not None and (not ok[cam] or err[other] < err[cam]):
                self.camera, self.run = other, 0
        self.run += 1
        return self.camera


def live_cut(sheet: CameraSheet, min_shot: int) -> np.ndarray:
    """The live camera at every frame (``(N,)`` camera index), causal: :class:`Cutter` frame by frame."""
    err, ok = sheet.error_deg, sheet.eligible
    cutter = Cutter(min_shot)
    return np.array([cutter.step(err[:, i], ok[:, i]) for i in range(err.shape[1])], dtype=int)


def offline_edit(sheet: CameraSheet, min_shot: int) -> np.ndarray:
    """The edit's camera at every frame (``(N,)``), by dynamic programming; see the module docstring."""
    err, ok = sheet.error_deg, sheet.eligible
    k, n = err.shape
    if n == 0:
        return np.zeros(0, dtype=int)
    L = min_shot
    cost = err + np.where(ok, 0.0, INELIGIBLE_DEG)  # (k, n)
    # best[c, r]: least cost of a programme up to this frame that is on camera c, its shot r+1
    # frames long so far (r = L-1: L or more)
    best = np.full((k, L), np.inf)
    best[:, 0] = cost[:, 0]
    back = np.zeros((n, k, L), dtype=np.int64)  # the previous state, encoded c * L + r
    cams = np.arange(k)
    for i in range(1, n):
        new = np.full((k, L), np.inf)
        # stay: the shot grows (capped at L)
        new[:, 1:] = best[:, :-1] + cost[:, i:i + 1]
        back[i, :, 1:] = cams[:, None] * L + np.arange(L - 1)[None, :]
        stay_long = best[:, L - 1] + cost[:, i]
        if L > 1:
            take = stay_long < new[:, L - 1]
            new[take, L - 1] = stay_long[take]
            back[i, take, L - 1] = cams[take] * L + (L - 1)
        else:
            new[:, 0] = stay_long
            back[i, :, 0] = cams * L
        # cut: from a shot that has lasted L frames, or whose camera is ineligible now
        may = best.copy()
        may[:, :L - 1] = np.where(~ok[:, i:i + 1], best[:, :L - 1], np.inf)
        for c in range(k):
            if not ok[c, i]:
                continue  # never a cut to an ineligible camera
            src = may.copy()
            src[c] = np.inf  # a cut is to another camera
            j = int(np.argmin(src))
            if np.isfinite(src.flat[j]) and src.flat[j] + cost[c, i] < new[c, 0]:
                new[c, 0] = src.flat[j] + cost[c, i]
                back[i, c, 0] = j
        best = new
    state = int(np.argmin(best))
    out = np.zeros(n, dtype=int)
    for i in range(n - 1, -1, -1):
        out[i] = state // L
        state = int(back[i].flat[state]) if i > 0 else state
    return out


def shots(programme: np.ndarray, t: np.ndarray) -> list[tuple[int, float, float]]:
    """The programme's shots: (camera, start time, length in seconds), the last frame's interval
    counted as the others'."""
    if len(programme) == 0:
        return []
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    edges = np.flatnonzero(np.diff(programme)) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [len(programme)]])
    return [(int(programme[s]), float(t[s]), float(t[e - 1] - t[s] + dt)) for s, e in zip(starts, ends, strict=True)]


def read(values: np.ndarray, programme: np.ndarray) -> np.ndarray:
    """The programme's figure at every frame: ``values[camera, frame]`` of its camera."""
    return values[programme, np.arange(len(programme))]


def crew_summary(recs: list[Recording], motion: Motion | Take, min_shot_s: float | None = None) -> dict:
    """A crew's take (spec v4 section 10): the cut, the edit, the best camera at every frame, each
    camera's own error, the shots, the other drones in view, the separation and the breaches; for a
    take of several performers the occlusion and both-framed of the edit and the cut. The cut and
    the edit at every frame under ``"programme"`` (not pooled). ``shot_min_s`` is of the shots a
    cut ended (the last one the take ends, however short)."""
    cfg = recs[0].config
    sheet, fms = camera_sheet(recs, motion)
    L = min_shot_frames(cfg.edit.min_shot_s if min_shot_s is None else min_shot_s, cfg.camera_rate)
    oracle, edit = live_cut(sheet, L), offline_edit(sheet, L)
    flown = recs[0].programme
    cut = oracle if flown is None else np.asarray(flown, dtype=int)
    if len(cut) != len(sheet.t):
        raise ValueError(f"a crew's programme has {len(cut)} frames, its cameras {len(sheet.t)}")
    cut_shots = shots(cut, sheet.t)
    lengths = np.array([s[2] for s in cut_shots])
    cut_away = lengths[:-1] if len(lengths) > 1 else lengths  # the last shot is ended by the take, not a cut
    separation = min(r.separation_min for r in recs)
    out = {
        "drones": len(recs), "frames": int(len(sheet.t)),
        "cut_viewpoint_error_deg": float(read(sheet.error_deg, cut).mean()),
        "oracle_cut_viewpoint_error_deg": float(read(sheet.error_deg, oracle).mean()),
        "edit_viewpoint_error_deg": float(read(sheet.error_deg, edit).mean()),
        "best_camera_viewpoint_error_deg": float(sheet.error_deg.min(axis=0).mean()),
        "camera_viewpoint_error_deg": [float(e.mean()) for e in sheet.error_deg],
        "separation_min_m": float(separation),
        "crew_breaches": int(separation < CREW_BREACH_M),
        "drone_in_view_program_fraction": float(read(sheet.in_view, cut).mean()),
        "drone_in_view_edit_fraction": float(read(sheet.in_view, edit).mean()),
        "drone_in_view_fraction": float(sheet.in_view.mean()),
        "shots": len(cut_shots), "shot_mean_s": float(lengths.mean()), "shot_min_s": float(cut_away.min()),
        "edit_shots": len(shots(edit, sheet.t)),
        "safety_breaches": int(sum(r.clearance_min < cfg.safety.breach_clearance for r in recs)),
        "clearance_min_m": float(min(r.clearance_min for r in recs)),
        "cut_screen_error_ratio": float(read(sheet.screen_error, cut).mean()),
        "cut_framed_fraction": float(read(sheet.framed, cut).mean()),
    }
    if isinstance(motion, Take) and motion.performers > 1:
        out.update(occluded_fraction=float(read(sheet.occluded, edit).mean()),
                   both_framed_fraction=float(read(sheet.both_framed, edit).mean()),
                   cut_occluded_fraction=float(read(sheet.occluded, cut).mean()),
                   cut_both_framed_fraction=float(read(sheet.both_framed, cut).mean()))
    out["programme"] = {"t": sheet.t, "cut": cut, "edit": edit, "oracle": oracle, "sheet": sheet, "frame_metrics": fms}
    return out


POOLED_MIN = ("separation_min_m", "clearance_min_m", "shot_min_s")
POOLED_SUM = ("crew_breaches", "safety_breaches", "shots", "edit_shots")


def pool_crew(takes: list[dict]) -> dict:
    """Takes pooled so that every frame weighs the same (means frame-weighted, minima the least,
    counts summed; the shots' mean length over all shots)."""
    w = np.array([t["frames"] for t in takes], dtype=float)
    out: dict = {"takes": len(takes), "frames": int(w.sum())}
    for key, value in takes[0].items():
        if key in ("drones", "frames") or key in POOLED_MIN or key in POOLED_SUM or key == "shot_mean_s":
            continue
        if isinstance(value, list) and all(isinstance(v, float) for v in value):
            out[key] = [float(np.dot([t[key][i] for t in takes], w) / w.sum()) for i in range(len(value))]
        elif isinstance(value, float) and not isinstance(value, bool):
            out[key] = float(np.dot([t[key] for t in takes], w) / w.sum())
    for key in POOLED_MIN:
        out[key] = float(min(t[key] for t in takes))
    for key in POOLED_SUM:
        out[key] = int(sum(t[key] for t in takes))
    total = sum(t["shots"] for t in takes)
    out["shot_mean_s"] = float(sum(t["shot_mean_s"] * t["shots"] for t in takes) / total) if total else 0.0
    out["drones"] = takes[0]["drones"]
    return out


__all__ = ["CREW_BREACH_M", "INELIGIBLE_DEG", "CameraSheet", "Cutter", "camera_sheet", "crew_summary", "drones_in_view",
           "live_cut", "min_shot_frames", "offline_edit", "pool_crew", "read", "shots"]
