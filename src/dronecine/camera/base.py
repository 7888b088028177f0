"""The camera's seam: what a detector looks at (:class:`CameraView`) and what it must do
(:class:`Detector`). Detectors (``detectors.py``: geometric; ``vision.py``: motion detection)
and the parts that use them (``sensor.py``, ``video.py``) import this file, never each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dronecine.config import Intrinsics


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

    def select(self, view: CameraView, mask: np.ndarray) -> np.ndarray | None:
        """The framed first view, with the operator's selection of the subject (``mask``, the
        frame's size): what :meth:`locate` returns, for a detector that learns the subject from it."""
        ...
