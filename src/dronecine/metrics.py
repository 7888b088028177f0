"""Shot-quality metrics of evaluation spec section 4, from a recording and its motion.

All metrics use the true drone and camera pose. Per frame: viewpoint error ``e_t`` (deg),
screen-space error ratio ``r_t`` (1 and *lost* when the centroid is behind the camera or off
the image), viewpoint quality ratio ``Q_t(theta_true)``. Per episode: their means, the lost
fraction, mean squared jerk, peak horizontal speed and acceleration, minimum horizontal
distance to the subject and mean absolute yaw rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dronecine.camera.pinhole import in_image, project
from dronecine.config import Intrinsics, QualityConfig, ViewingCircle
from dronecine.occlusion import occluded_fraction
from dronecine.records import DetectionSummary, Recording, Summary
from dronecine.skeleton import Motion, Take, centroid
from dronecine.viewpoint import QualityMaps, kept_quality_maps, read_map, viewpoint_error


@dataclass(frozen=True)
class FrameMetrics:
    t: np.ndarray
    theta_deg: np.ndarray  # true azimuth of the camera around the subject
    viewpoint_error_deg: np.ndarray
    screen_error_ratio: np.ndarray
    lost: np.ndarray
    quality_ratio: np.ndarray
    screen_uv: np.ndarray  # (N, 2) mean projected joint, NaN when lost
    distance_xy: np.ndarray
    maps: QualityMaps
    framed: np.ndarray  # (N,) bool, all 13 joints inside the image (of the subject: the couple's 13 K)
    clearance: np.ndarray  # (N,) m, true 3D distance from the drone to the nearest true joint of anyone
    both_framed: np.ndarray  # (N,) bool, every joint of every performer inside the image (v3)
    occluded: np.ndarray  # (N,) share of all performers' joints hidden from the true camera (v3)
    subject_centroid: np.ndarray  # (N, 3) the centroid the metrics are about (the couple's, or the lead's)
    couple_centroid: np.ndarray  # (N, 3) the mean of every performer's centroid (a solo take: the subject's)
    performer_centroids: np.ndarray  # (N, K, 3) each performer's centroid, the lead first
    couple: bool = False  # whether the metrics are the couple's (spec v3 section 9)


def screen_error(joints: np.ndarray, position: np.ndarray, yaw: np.ndarray, pitch: np.ndarray,
                 intr: Intrinsics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(r_t, lost_t, m_t)`` for frames ``joints (N, 13, 3)`` seen from the true poses."""
    c_px = project(centroid(joints)[:, None], position, yaw, pitch, intr)[:, 0]
    uv = project(joints, position, yaw, pitch, intr).mean(axis=1)
    cx, cy = intr.center
    inside = np.isfinite(c_px).all(axis=1) & in_image(uv, intr)
    r = np.where(inside, np.hypot(uv[:, 0] - cx, uv[:, 1] - cy) / intr.width, 1.0)
    uv = np.where(inside[:, None], uv, np.nan)
    return r, ~inside, uv


def frame_metrics(rec: Recording, motion: Motion | Take, circle: ViewingCircle | None = None,
                  intr: Intrinsics | None = None, quality: QualityConfig | None = None,
                  subject: str | None = None) -> FrameMetrics:
    """Per-frame metrics of ``rec`` against the true ``motion`` it filmed; the viewing circle,
    intrinsics, still/moving rule and subject default to the recording's own configuration.

    For a take of several performers (spec v3 section 9) ``subject`` "couple" measures the couple:
    its quality maps (``q_P``, the couple centroid's motion), the azimuth round the couple
    centroid, the screen error of the centroid of all joints, and framed = every performer's
    joints in the image. "lead" measures the lead alone (the solo Table I). Either way the
    clearance is to any performer, and both-framed and occluded are of everyone."""
    circle = rec.config.circle if circle is None else circle
    intr = rec.config.intrinsics if intr is None else intr
    quality = rec.config.quality if quality is None else quality
    subject = rec.config.subject if subject is None else subject
    take = motion if isinstance(motion, Take) and motion.performers > 1 else None
    if isinstance(motion, Take) and take is None:
        motion = motion.lead
    couple = take is not None and subject == "couple"
    if take is not None:
        everyone = take.fused[rec.frame_index]  # (N, 13 K, 3)
        lead = take.lead
        joints = everyone if couple else lead.joints[rec.frame_index]
        maps = kept_quality_maps(rec.t, take.t, take.joints if couple else lead.joints, circle, quality)
    else:
        assert isinstance(motion, Motion)
        joints = everyone = motion.joints[rec.frame_index]
        maps = kept_quality_maps(rec.t, motion.t, motion.joints, circle, quality)
    c = centroid(joints)
    rel = rec.position[:, :2] - c[:, :2]
    theta = np.degrees(np.arctan2(rel[:, 1], rel[:, 0])) % 360.0
    err = viewpoint_error(theta, maps.optimal_mask(), maps.azimuths_deg)
    q = read_map(maps.active, theta, maps.azimuths_deg)
    r, lost, uv = screen_error(joints, rec.position, rec.yaw, rec.pitch, intr)
    in_frame = framed(joints, rec.position, rec.yaw, rec.pitch, intr)
    if take is not None:
        both = in_frame if couple else framed(everyone, rec.position, rec.yaw, rec.pitch, intr)
        bodies = take.joints[rec.frame_index]  # (N, K, 13, 3)
        occluded = np.array([occluded_fraction(p, b) for p, b in zip(rec.position, bodies, strict=True)])
        each = centroid(bodies)
    else:
        both, occluded = in_frame, np.zeros(len(rec.t))
        each = c[:, None, :]
    return FrameMetrics(rec.t, theta, err, r, lost, q, uv, np.hypot(rel[:, 0], rel[:, 1]), maps, in_frame,
                        np.linalg.norm(everyone - rec.position[:, None, :], axis=2).min(axis=1), both, occluded, c,
                        centroid(everyone), each, couple)


def framed(joints: np.ndarray, position: np.ndarray, yaw: np.ndarray, pitch: np.ndarray,
           intr: Intrinsics) -> np.ndarray:
    """``(N,)`` True where all 13 joints are in front of the camera and inside the image."""
    return np.asarray(in_image(project(joints, position, yaw, pitch, intr), intr).all(axis=1))


def motion_derivatives(t: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration and jerk by finite differences of the true velocity at the camera rate."""
    dt = np.diff(t)
    acc = np.diff(velocity, axis=0) / dt[:, None]
    jerk = np.diff(acc, axis=0) / dt[1:, None]
    return acc, jerk


def summarize(rec: Recording, fm: FrameMetrics) -> Summary:
    """Episode means and extremes (with the frame count, for frame-weighted pooling)."""
    acc, jerk = motion_derivatives(rec.t, rec.velocity)
    yaw_rate = np.diff(np.unwrap(rec.yaw)) / np.diff(rec.t)
    moving = fm.maps.moving
    return Summary(
        frames=int(len(rec.t)),
        screen_error_ratio=float(fm.screen_error_ratio.mean()),
        viewpoint_error_deg=float(fm.viewpoint_error_deg.mean()),
        quality_ratio=float(fm.quality_ratio.mean()),
        lost_fraction=float(fm.lost.mean()),
        jerk_sq=float((jerk**2).sum(axis=1).mean()),
        reference_jerk_sq=float(rec.reference_jerk_sq),
        peak_speed_xy=float(np.hypot(rec.velocity[:, 0], rec.velocity[:, 1]).max()),
        peak_accel_xy=float(np.hypot(acc[:, 0], acc[:, 1]).max()),
        min_distance_m=float(fm.distance_xy.min()),
        mean_distance_m=float(fm.distance_xy.mean()),
        mean_abs_yaw_rate_deg=float(np.degrees(np.abs(yaw_rate)).mean()),
        viewpoint_error_still_deg=_mean_or_none(fm.viewpoint_error_deg[~moving]),
        viewpoint_error_moving_deg=_mean_or_none(fm.viewpoint_error_deg[moving]),
        moving_fraction=float(moving.mean()),
        detected_fraction=float(rec.detected.mean()),
        clearance_min_m=float(rec.clearance_min),
        safety_breaches=int(rec.clearance_min < rec.config.safety.breach_clearance),
        framed_fraction=float(fm.framed.mean()),
        both_framed_fraction=float(fm.both_framed.mean()),
        occluded_fraction=float(fm.occluded.mean()),
        fused_fraction=float(rec.fused.mean()),
        setpoint_clearance_min_m=float(rec.setpoint_clearance_min),
        detection=_detection_summary(rec),
        retries=len(rec.retried),
        retry_reasons=rec.retried,
    )


def _detection_summary(rec: Recording) -> DetectionSummary | None:
    """Vision feedback only: the mask against the renderer's silhouette."""
    if rec.detection is None:
        return None
    iou = rec.detection.iou
    err = rec.detection.center_error_px
    ok = np.isfinite(err)
    return DetectionSummary(
        no_mask_fraction=float(1.0 - ok.mean()),
        held_by_colour_fraction=float(rec.detection.held_frames) / len(err) if len(err) else 0.0,
        mask_iou_mean=float(np.nanmean(iou)) if np.isfinite(iou).any() else None,
        mask_center_error_median_px=float(np.median(err[ok])) if ok.any() else None,
        center_errors_px=err[ok],
        ious=iou[np.isfinite(iou)],
    )


def _mean_or_none(x: np.ndarray) -> float | None:
    return float(x.mean()) if x.size else None


def _weighted(values: list[float], n: np.ndarray) -> float:
    return float(np.sum(values * n) / n.sum())


def pool(summaries: list[Summary]) -> Summary:
    """Pool episode summaries so that every evaluated frame weighs the same.

    Means are frame-weighted; extremes take the extreme; the still/moving errors are weighted
    by their own frame counts; the detector's medians are over all frames pooled.
    """
    n = np.array([s.frames for s in summaries], dtype=float)

    def mean(key: str) -> float:
        return _weighted([getattr(s, key) for s in summaries], n)

    def split(key: str, frac) -> float | None:
        w = np.array([frac(s) * s.frames if getattr(s, key) is not None else 0.0 for s in summaries])
        vals = np.array([getattr(s, key) if getattr(s, key) is not None else 0.0 for s in summaries])
        return float((w * vals).sum() / w.sum()) if w.sum() > 0 else None

    detection = None
    dets = [s.detection for s in summaries]
    if dets and all(d is not None for d in dets):
        errs = np.concatenate([d.center_errors_px for d in dets if d is not None])
        ious = np.concatenate([d.ious for d in dets if d is not None])
        detection = DetectionSummary(
            no_mask_fraction=float(np.sum([d.no_mask_fraction * s.frames for d, s in zip(dets, summaries, strict=True)
                                           if d is not None]) / n.sum()),
            held_by_colour_fraction=float(np.sum([d.held_by_colour_fraction * s.frames
                                                  for d, s in zip(dets, summaries, strict=True)
                                                  if d is not None]) / n.sum()),
            mask_iou_mean=float(ious.mean()) if ious.size else None,
            mask_center_error_median_px=float(np.median(errs)) if errs.size else None,
            center_errors_px=errs, ious=ious)
    return Summary(
        frames=int(n.sum()),
        clips=len(summaries),
        screen_error_ratio=mean("screen_error_ratio"),
        viewpoint_error_deg=mean("viewpoint_error_deg"),
        quality_ratio=mean("quality_ratio"),
        lost_fraction=mean("lost_fraction"),
        jerk_sq=mean("jerk_sq"),
        reference_jerk_sq=mean("reference_jerk_sq"),
        mean_abs_yaw_rate_deg=mean("mean_abs_yaw_rate_deg"),
        moving_fraction=mean("moving_fraction"),
        detected_fraction=mean("detected_fraction"),
        framed_fraction=mean("framed_fraction"),
        both_framed_fraction=mean("both_framed_fraction"),
        occluded_fraction=mean("occluded_fraction"),
        fused_fraction=mean("fused_fraction"),
        clearance_min_m=min(s.clearance_min_m for s in summaries),
        safety_breaches=sum(s.safety_breaches for s in summaries),
        peak_speed_xy=max(s.peak_speed_xy for s in summaries),
        peak_accel_xy=max(s.peak_accel_xy for s in summaries),
        min_distance_m=min(s.min_distance_m for s in summaries),
        mean_distance_m=mean("mean_distance_m"),
        setpoint_clearance_min_m=min(s.setpoint_clearance_min_m for s in summaries),
        viewpoint_error_still_deg=split("viewpoint_error_still_deg", lambda s: 1 - s.moving_fraction),
        viewpoint_error_moving_deg=split("viewpoint_error_moving_deg", lambda s: s.moving_fraction),
        detection=detection,
        retries=sum(s.retries for s in summaries),
    )
