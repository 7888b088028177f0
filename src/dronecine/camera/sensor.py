"""The modelled camera: a detector looking from the *true* camera pose, plus the relative
measurement of the subject (spec section 5, v2). One model for every world that knows the truth:
the simulation, and PX4 SITL (whose ground truth stands in for the real camera there).

Per camera frame, :meth:`ModelledCamera.measure` renders the view when the detector needs an
image, asks the detector for the subject's screen position, drops the detection with the
configured probability, and adds the relative measurement: geometric feedback's model (true
bearing and range to the centroid, with the configured noise), or, for vision, the mask's
vertical extent for the director to turn into a range.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from dronecine.camera.base import CameraView, Detector
from dronecine.camera.pinhole import camera_axes
from dronecine.config import Intrinsics, RelativeSensingConfig
from dronecine.records import CameraMeasurement, DetectionRecord, VehicleState
from dronecine.skeleton import centroid


class ModelledCamera:
    """``detector`` seen from the true pose; random draws from ``rng`` (the world's stream)."""

    def __init__(self, detector: Detector, intrinsics: Intrinsics, relative: RelativeSensingConfig,
                 rng: np.random.Generator, dropout: float = 0.0, render_size: tuple[int, int] = (640, 360)) -> None:
        self.detector = detector
        self.relative = relative
        self.rng = rng
        self.dropout = dropout
        self.renderer = None
        self.intrinsics = intrinsics
        if detector.needs_image:
            from dronecine.camera.renderer import CameraRenderer
            from dronecine.camera.renderer import render_size as sized

            self.intrinsics = sized(*render_size, intrinsics.hfov_deg)
            self.renderer = CameraRenderer(self.intrinsics)
        self._iou: list[float] = []
        self._center_error: list[float] = []

    def measure(self, t: float, true: VehicleState, pitch: float, joints: np.ndarray, interval: float,
                framed: bool = False) -> CameraMeasurement:
        """The measurement of one frame: the subject's true ``joints``, the camera at the true
        vehicle pose and gimbal ``pitch``. ``framed``: the operator's framed start view, never
        dropped, in which the operator picks the subject out for a detector that asks for it
        (``select``: a box drawn round the subject, as a tracking app's first frame asks)."""
        uv = self._detect(t, true, pitch, joints, framed)
        if not framed and self.dropout > 0 and self.rng.random() < self.dropout:
            uv = None
        base = CameraMeasurement(t, uv, self.intrinsics, interval, pitch)
        rel = self.relative
        if uv is None or not rel.enabled:
            return base
        if self.renderer is not None:  # vision: the director derives the range from the mask's height
            mask = self.detector.mask
            rows = np.flatnonzero(mask.any(axis=1)) if mask is not None else np.array([])
            return replace(base, extent_px=float(rows[-1] - rows[0] + 1) if rows.size else None)
        # geometric feedback's model: the true bearing and range to the centroid, with noise
        r = camera_axes(true.yaw, pitch) @ (centroid(joints) - true.position)
        rng_true = float(np.linalg.norm(r))
        az = math.atan2(r[0], r[2]) + math.radians(rel.bearing_sigma_deg) * self.rng.standard_normal()
        el = math.atan2(r[1], math.hypot(r[0], r[2])) + math.radians(rel.bearing_sigma_deg) * self.rng.standard_normal()
        bearing = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
        measured_range = rng_true * (1.0 + rel.range_sigma_frac * self.rng.standard_normal())
        return CameraMeasurement(t, uv, self.intrinsics, interval, pitch, bearing, measured_range)

    def _detect(self, t: float, true: VehicleState, pitch: float, joints: np.ndarray,
                framed: bool = False) -> np.ndarray | None:
        if self.renderer is None:
            return self.detector.locate(CameraView(t, true.position, true.yaw, pitch, self.intrinsics, joints))
        from dronecine.camera.renderer import CameraPose

        image, truth_mask = self.renderer.render(joints, CameraPose(true.position, true.yaw, pitch))
        view = CameraView(t, true.position, true.yaw, pitch, self.intrinsics, joints, image)
        uv = self.detector.select(view, truth_mask) if framed else self.detector.locate(view)
        self._score_mask(self.detector.mask if uv is not None else None, truth_mask, uv)
        return uv

    def _score_mask(self, mask: np.ndarray | None, truth: np.ndarray, uv: np.ndarray | None) -> None:
        """IoU and centre error (px) of a detector mask against the renderer's silhouette (NaN: none)."""
        from dronecine.camera.renderer import silhouette_center

        if mask is None or uv is None:
            self._iou.append(np.nan)
            self._center_error.append(np.nan)
            return
        a, b = mask > 0, truth > 0
        union = np.logical_or(a, b).sum()
        self._iou.append(float(np.logical_and(a, b).sum() / union) if union else np.nan)
        c = silhouette_center(truth)
        self._center_error.append(float(np.linalg.norm(np.asarray(uv) - c)) if c is not None else np.nan)

    def detection_record(self) -> DetectionRecord | None:
        if self.renderer is None:
            return None
        return DetectionRecord(np.asarray(self._iou, dtype=float), np.asarray(self._center_error, dtype=float),
                               int(self.detector.held))
