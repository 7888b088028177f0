"""The camera, in one place: pinhole model, renderer, detectors, gimbal and aim.

* :mod:`~dronecine.camera.pinhole` — projection (intrinsics: :class:`dronecine.config.Intrinsics`)
* :mod:`~dronecine.camera.renderer` — what the camera sees, drawn from the true pose
* :mod:`~dronecine.camera.detectors` — where the subject is on screen (geometric, vision)
* :mod:`~dronecine.camera.gimbal` — the rate-limited pitch gimbal
* :mod:`~dronecine.camera.aim` — feed-forward look-at and the screen PID (paper Sec. III-C)
"""

from dronecine.camera.pinhole import camera_axes, look_at_angles, normalized_coords, project, to_camera
from dronecine.config import Intrinsics

__all__ = ["Intrinsics", "camera_axes", "look_at_angles", "normalized_coords", "project", "to_camera"]
