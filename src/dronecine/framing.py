"""Camera adjustment (paper Sec. III-C): keep the subject at the image centre.

The camera's heading is the vehicle's yaw; its pitch is a rate-limited gimbal. Both are aimed
at the observed subject from the drone's *estimated* position (feed-forward), and a PID on the
subject's screen-space error corrects what the estimate gets wrong. Where the subject is on
screen comes from a :class:`Detector`: :class:`GeometricDetector` projects the skeleton with the
true camera pose; a vision-based detector (motion detection from a moving camera) plugs in
behind the same interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dronecine.camera import Intrinsics, look_at_angles, project
from dronecine.skeleton import centroid
from dronecine.vehicles.base import Envelope


@dataclass(frozen=True)
class FramingConfig:
    """PID on the screen error, expressed as angles (rad) so the gains do not depend on the
    image size. Output is a correction to yaw and gimbal pitch (rad)."""

    enabled: bool = True
    kp: float = 0.5
    ki: float = 2.0  # 1/s
    kd: float = 0.0  # s
    integral_limit_deg: float = 30.0


@dataclass(frozen=True)
class CameraView:
    """What a detector may look at for one camera frame."""

    t: float
    position: np.ndarray  # true camera position
    yaw: float  # true heading, rad
    pitch: float  # true gimbal pitch, rad
    intrinsics: Intrinsics
    joints: np.ndarray  # (13, 3) the subject now (for the geometric detector and renderers)
    image: np.ndarray | None = None  # the rendered frame, for vision-based detectors


class Detector(Protocol):
    name: str
    needs_image: bool  # True: the episode renders CameraView.image for it

    def locate(self, view: CameraView) -> np.ndarray | None:
        """Pixel ``(u, v)`` of the subject's centre, or None when there is no usable detection."""


class GeometricDetector:
    """The mean of the 13 projected joints, when the subject's centroid is in front and in view."""

    name = "geometric"
    needs_image = False

    def locate(self, view: CameraView) -> np.ndarray | None:
        return screen_position(view.joints, view.position, view.yaw, view.pitch, view.intrinsics)


def screen_position(joints: np.ndarray, position: np.ndarray, yaw: float, pitch: float,
                    intr: Intrinsics) -> np.ndarray | None:
    """Mean projected joint ``m_t`` in pixels; None if the centroid is behind or out of the image."""
    c_px = project(centroid(joints)[None], position, yaw, pitch, intr)[0]
    if not np.all(np.isfinite(c_px)):
        return None
    uv = project(joints, position, yaw, pitch, intr)
    if not np.all(np.isfinite(uv)):
        return None
    m = uv.mean(axis=0)
    if not (0 <= m[0] <= intr.width and 0 <= m[1] <= intr.height):
        return None
    return m


class ScreenPID:
    """PID on the angular screen error ``(atan((u - cx)/f), atan((v - cy)/f))``."""

    def __init__(self, cfg: FramingConfig) -> None:
        self.cfg = cfg
        self.integral = np.zeros(2)
        self.previous: np.ndarray | None = None
        self.correction = np.zeros(2)

    def preset(self, correction: np.ndarray) -> None:
        """Start with a given correction (held in the integrator)."""
        self.integral = np.asarray(correction, dtype=float) / max(self.cfg.ki, 1e-9)
        self.correction = np.asarray(correction, dtype=float).copy()

    def update(self, error: np.ndarray, dt: float) -> np.ndarray:
        if not self.cfg.enabled:
            return self.correction
        lim = math.radians(self.cfg.integral_limit_deg) / max(self.cfg.ki, 1e-9)
        self.integral = np.clip(self.integral + error * dt, -lim, lim)
        deriv = np.zeros(2) if self.previous is None else (error - self.previous) / dt
        self.previous = error.copy()
        self.correction = self.cfg.kp * error + self.cfg.ki * self.integral + self.cfg.kd * deriv
        return self.correction


def angular_error(uv: np.ndarray, intr: Intrinsics) -> np.ndarray:
    cx, cy = intr.center
    return np.arctan((np.asarray(uv) - np.array([cx, cy])) / intr.focal_px)


class Gimbal:
    """Pitch-only stabilized gimbal with limits and a rate limit."""

    def __init__(self, envelope: Envelope, pitch: float) -> None:
        self.lo = math.radians(envelope.gimbal_pitch_min_deg)
        self.hi = math.radians(envelope.gimbal_pitch_max_deg)
        self.rate = math.radians(envelope.gimbal_rate_deg)
        self.pitch = float(np.clip(pitch, self.lo, self.hi))

    def step(self, command: float, dt: float) -> float:
        target = float(np.clip(command, self.lo, self.hi))
        self.pitch += float(np.clip(target - self.pitch, -self.rate * dt, self.rate * dt))
        return self.pitch


class CameraAim:
    """Feed-forward look-at from the estimate, corrected by the screen PID."""

    def __init__(self, cfg: FramingConfig, intr: Intrinsics) -> None:
        self.pid = ScreenPID(cfg)
        self.intr = intr

    @staticmethod
    def feed_forward(est_position: np.ndarray, target: np.ndarray) -> tuple[float, float]:
        yaw, pitch = look_at_angles(est_position, target)
        return float(yaw), float(pitch)

    def command(self, est_position: np.ndarray, target: np.ndarray) -> tuple[float, float]:
        yaw, pitch = self.feed_forward(est_position, target)
        return yaw - float(self.pid.correction[0]), pitch - float(self.pid.correction[1])

    def measure(self, uv: np.ndarray | None, dt: float, intr: Intrinsics | None = None) -> None:
        """Feed one detection (pixel ``uv`` in ``intr``, default the camera's) to the PID."""
        if uv is None:
            return  # hold the correction (the recording counts the frame as undetected)
        self.pid.update(angular_error(uv, intr or self.intr), dt)
