"""Where the subject is on screen: the :class:`Detector` seam and its implementations.

:class:`GeometricDetector` projects the skeleton with the true camera pose (the simulated
measurement); :class:`~dronecine.camera.vision.MotionDetector` finds the subject in rendered
frames by motion detection from a moving camera. :data:`FEEDBACKS` names them for
``--feedback``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dronecine.camera.pinhole import project
from dronecine.config import Intrinsics
from dronecine.registry import Registry
from dronecine.skeleton import centroid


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
    """Locates the subject in a camera frame.

    ``mask`` is the binary mask (uint8, 0/255, the frame's size) behind the last detection, or
    None when the detector has none (geometric) or found nothing; ``held`` counts the frames it
    followed without a fresh measurement (vision: by colour alone, the subject still).
    """

    name: str
    needs_image: bool  # True: the world renders CameraView.image for it
    mask: np.ndarray | None
    held: int

    def locate(self, view: CameraView) -> np.ndarray | None:
        """Pixel ``(u, v)`` of the subject's centre, or None when there is no usable detection."""
        ...


class GeometricDetector:
    """The mean of the 13 projected joints, when the subject's centroid is in front and in view."""

    name = "geometric"
    needs_image = False

    def __init__(self) -> None:
        self.mask: np.ndarray | None = None
        self.held = 0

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


def _vision() -> Detector:
    from dronecine.camera.vision import MotionDetector

    return MotionDetector()


FEEDBACKS: Registry[Callable[[], Detector]] = Registry("feedback", {"geometric": GeometricDetector, "vision": _vision})
