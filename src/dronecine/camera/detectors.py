"""Where the subject is on screen: the detectors behind the :class:`~dronecine.camera.base.Detector`
seam, and their registry.

:class:`GeometricDetector` projects the skeleton with the true camera pose (the simulated
measurement); :class:`~dronecine.camera.vision.MotionDetector` finds the subject in rendered
frames by motion detection from a moving camera. :data:`FEEDBACKS` names them for
``--feedback``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dronecine.camera.base import CameraView, Detector
from dronecine.camera.pinhole import project
from dronecine.config import Intrinsics
from dronecine.registry import Registry
from dronecine.skeleton import centroid


class GeometricDetector:
    """The mean of the 13 projected joints, when the subject's centroid is in front and in view."""

    name = "geometric"
    needs_image = False

    def __init__(self) -> None:
        self.mask: np.ndarray | None = None
        self.held = 0

    def locate(self, view: CameraView) -> np.ndarray | None:
        return screen_position(view.joints, view.position, view.yaw, view.pitch, view.intrinsics)

    def select(self, view: CameraView, mask: np.ndarray) -> np.ndarray | None:
        return self.locate(view)  # the projected skeleton needs no selection


def screen_position(joints: np.ndarray, position: np.ndarray, yaw: float, pitch: float,
                    intr: Intrinsics) -> np.ndarray | None:
    """Mean projected joint ``m_t`` in pixels; None if the centroid is behind or out of the image."""
    both = project(np.concatenate([centroid(joints)[None], joints]), position, yaw, pitch, intr)  # one projection
    if not np.isfinite(both).all():  # the centroid or a joint behind the camera
        return None
    uv = both[1:]
    m = np.add.reduce(uv, axis=0) / len(uv)  # the mean, without its dispatch
    if not (0 <= m[0] <= intr.width and 0 <= m[1] <= intr.height):
        return None
    return m


def _vision(bodies: int = 1) -> Detector:
    from dronecine.camera.vision import MotionDetector, VisionConfig

    return MotionDetector(VisionConfig(bodies=bodies))


def _geometric(bodies: int = 1) -> Detector:
    return GeometricDetector()  # the mean projected joint of whatever it is given: a couple's all joints


# feedback name -> factory(bodies): the detector of a subject of so many performers filmed together
FEEDBACKS: Registry[Callable[[int], Detector]] = Registry("feedback", {"geometric": _geometric, "vision": _vision})
