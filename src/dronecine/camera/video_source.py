"""A real camera for a live flight: frames from anything OpenCV's VideoCapture opens (a file, an
RTSP/UDP URL, a device number), read in a thread so the control loop always gets the newest
frame, and the vision detector (:class:`~dronecine.camera.vision.MotionDetector`) on it.

The measurement carries the mask's vertical extent, from which the director derives the range
with the subject's known height (spec section 5, v2), as in simulated vision feedback.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from dronecine.camera.base import CameraView, Detector
from dronecine.config import Intrinsics
from dronecine.errors import OptionError
from dronecine.records import CameraMeasurement, VehicleState


class VideoCamera:
    """``VideoCamera("rtsp://…", hfov_deg=66)``; :meth:`measure` at camera ticks."""

    def __init__(self, source: str, hfov_deg: float, detector: Detector | None = None,
                 open_timeout: float = 5.0) -> None:
        import cv2

        from dronecine.camera.vision import MotionDetector

        self.source = source
        self.cap = cv2.VideoCapture(int(source) if source.isdigit() else source)
        if not self.cap.isOpened():
            raise OptionError(f"--video {source!r}: OpenCV cannot open it")
        ok, frame = self.cap.read()
        deadline = time.monotonic() + open_timeout
        while not ok and time.monotonic() < deadline:
            time.sleep(0.05)
            ok, frame = self.cap.read()
        if not ok or frame is None:
            self.cap.release()
            raise OptionError(f"--video {source!r}: no frame within {open_timeout:g} s")
        self.intrinsics = Intrinsics(int(frame.shape[1]), int(frame.shape[0]), hfov_deg)
        self.detector = detector or MotionDetector()
        self._frame: np.ndarray | None = frame
        self._lock = threading.Lock()
        self._running = True
        self.frames = 1
        self.ended = False
        self._thread = threading.Thread(target=self._run, name=f"video-{source}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while self._running:
            ok, frame = self.cap.read()
            if not ok:
                self.ended = True
                break
            with self._lock:
                self._frame = frame
                self.frames += 1

    def latest(self) -> np.ndarray | None:
        with self._lock:
            return None if self._frame is None else self._frame.copy()

    def measure(self, t: float, own: VehicleState, pitch: float, joints: np.ndarray,
                interval: float) -> CameraMeasurement:
        """The vision detector on the newest frame (the pose is the drone's estimate: the real
        camera's pose is not known better)."""
        image = self.latest()
        uv = None
        extent = None
        if image is not None:
            uv = self.detector.locate(CameraView(t, own.position, own.yaw, pitch, self.intrinsics, joints, image))
            mask = self.detector.mask
            if uv is not None and mask is not None:
                rows = np.flatnonzero(mask.any(axis=1))
                extent = float(rows[-1] - rows[0] + 1) if rows.size else None
        return CameraMeasurement(t, uv, self.intrinsics, interval, pitch, extent_px=extent)

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=1.0)
        self.cap.release()
