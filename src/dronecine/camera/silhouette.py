"""What a mask-based detector's box says about the body, read with the skeleton the drone knows.

A vision detector measures the *box* of the subject's mask: its centre (the pixel it reports) and
its height (``CameraMeasurement.extent_px``). Neither is the quantity the rest of the loop needs:
the screen error is about the mean of the projected joints, the relative estimate wants the bearing
and range to the centroid. The box centre sits below the centroid's pixel for most poses (the legs
are longer than the head above the shoulders; 4-14 px median on the shared CMU clips at 640 x 360,
up to 28 px at the 95th percentile), and a dancer's raised arms, a crouch or a lean make the box
taller or shorter than an upright body's height (that rule read the range 3-8 % short in median,
up to 57 % at the 5th percentile).

The drone knows the body's shape from its skeleton, in its own navigation frame up to the offset
being estimated. So :func:`predicted_box` draws the box the skeleton would fill from the drone's
estimated camera pose, and :func:`read_box` takes the measured box as that box moved and scaled:

* the subject's pixel (mean projected joint) is the measured centre less the predicted centre's
  offset from the predicted mean joint; the centroid's bearing likewise;
* the range to the centroid is the predicted range times predicted over measured height. The
  predicted height falls as the predicted range grows, so their product, and with it the measured
  range, does not depend on the offset's error along the line of sight (to first order).

Where the measured box reaches the image's top or bottom the mask is cut there: its other edge
places the body, and its height gives no range (the relative part is dropped); with no usable
prediction at all (a joint behind the camera) the pixel is kept as measured. Geometric feedback's
measurement carries no box and is not read here.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dronecine.camera.pinhole import camera_axes, normalized_coords, pixel_ray, to_camera
from dronecine.config import Intrinsics
from dronecine.records import CameraMeasurement, VehicleState
from dronecine.skeleton import JOINT_INDEX

OUTLINE_M = 0.06  # m: how far a body's outline reaches beyond a joint (a hand, an ankle's sole)
HEAD_OUTLINE_M = 0.11  # m: beyond the head joint (the top of the head)


def _outline(n_joints: int) -> np.ndarray:
    out = np.full(n_joints, OUTLINE_M)
    out[JOINT_INDEX["head"]::len(JOINT_INDEX)] = HEAD_OUTLINE_M
    return out


def predicted_box(joints: np.ndarray, position: np.ndarray, yaw: float, pitch: float,
                  intr: Intrinsics) -> np.ndarray | None:
    """``(u0, v0, u1, v1)`` px of the box that the body of ``joints`` (13 K, 3) fills seen from
    ``position`` / ``yaw`` / ``pitch``: every joint's pixel widened by its outline at its depth.
    None when a joint is at or behind the camera."""
    cam = to_camera(joints, position, camera_axes(yaw, pitch))
    if not np.all(cam[:, 2] > 0.05):
        return None
    uv = normalized_coords(cam) * intr.focal_px + np.array(intr.center)
    r = _outline(len(joints)) * intr.focal_px / cam[:, 2]
    return np.array([(uv[:, 0] - r).min(), (uv[:, 1] - r).min(), (uv[:, 0] + r).max(), (uv[:, 1] + r).max()])


def read_box(cam: CameraMeasurement, joints: np.ndarray, own: VehicleState) -> CameraMeasurement:
    """The measurement of a box (``cam.uv`` its centre, ``cam.extent_px`` its height) as the
    subject's pixel (the mean projected joint of ``joints``, the filmed subject in the drone's
    navigation frame), and the bearing (camera frame) and range to their centroid; see the module
    docstring. ``cam`` is returned as it is without a box or a detection."""
    if cam.uv is None or cam.extent_px is None or cam.extent_px <= 0:
        return cam
    intr = cam.intrinsics
    box = predicted_box(joints, own.position, own.yaw, cam.pitch, intr)
    if box is None:
        return replace(cam, extent_px=None)
    # a mask that reaches the image's top or bottom is cut there: its other edge places it
    half = float(cam.extent_px) / 2
    top, bottom = float(cam.uv[1]) - half, float(cam.uv[1]) + half
    cut_top, cut_bottom = top <= 1.0, bottom >= intr.height - 1.0
    shift = np.array([(box[0] + box[2]) / 2 - float(cam.uv[0]), (box[1] + box[3]) / 2 - float(cam.uv[1])])
    if cut_top and not cut_bottom:
        shift[1] = box[3] - bottom
    elif cut_bottom and not cut_top:
        shift[1] = box[1] - top
    axes = camera_axes(own.yaw, cam.pitch)
    c = joints.mean(axis=0)
    points = to_camera(np.vstack([joints, c[None]]), own.position, axes)
    px = normalized_coords(points) * intr.focal_px + np.array(intr.center)
    uv_subject = px[:-1].mean(axis=0) - shift
    if cut_top or cut_bottom:  # the height of a cut mask says nothing of the range
        return replace(cam, uv=uv_subject, extent_px=None)
    rng = float(np.linalg.norm(c - own.position)) * float(box[3] - box[1]) / float(cam.extent_px)
    return replace(cam, uv=uv_subject, bearing=pixel_ray(px[-1] - shift, intr), range=rng)


__all__ = ["HEAD_OUTLINE_M", "OUTLINE_M", "predicted_box", "read_box"]
