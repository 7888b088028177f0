"""A mask's box read with the skeleton (camera.silhouette), against the renderer's own masks.

The cause of issue 32's vision regression: the director took the box's centre for the centroid's
pixel and its height for an upright body's, so a dancer with raised arms, crouching or leaning
read metres off in range and the PID centred the box, not the body. Here the box of a rendered
mask is read back: the range within 3 % and the subject's pixel within 5 px (2 px in median) of
the projected joints' mean, for every frame of the embedded CMU clip, where the upright rule is off by more.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dronecine.camera.pinhole import look_at_angles, project
from dronecine.camera.renderer import CameraPose, CameraRenderer, render_size, silhouette_center
from dronecine.camera.silhouette import predicted_box, read_box
from dronecine.records import CameraMeasurement, VehicleState
from dronecine.skeleton import JOINT_INDEX

from .conftest import t_pose

INTR = render_size(640, 360)
RENDERER = CameraRenderer(INTR)


def _box_measurement(joints: np.ndarray, pos: np.ndarray, yaw: float, pitch: float) -> CameraMeasurement:
    """What the vision detector hands the director for a perfect mask: its box's centre and height."""
    _, mask = RENDERER.render(joints, CameraPose(pos, yaw, pitch))
    rows = np.flatnonzero(mask.any(axis=1))
    return CameraMeasurement(0.0, silhouette_center(mask), INTR, 1 / 30, pitch, extent_px=float(rows[-1] - rows[0] + 1))


def _upright_range(cam: CameraMeasurement, joints: np.ndarray) -> float:
    """The rule before issue 32: an upright body's height (head over the lower foot, + 0.17 m)."""
    feet = min(joints[JOINT_INDEX["foot_left"], 2], joints[JOINT_INDEX["foot_right"], 2])
    return INTR.focal_px * (joints[JOINT_INDEX["head"], 2] - feet + 0.17) / cam.extent_px


def test_the_predicted_box_is_the_rendered_masks_box():
    joints = t_pose()
    pos = np.array([3.5, 1.0, 2.2])
    yaw, pitch = (float(a) for a in look_at_angles(pos, joints.mean(axis=0)))
    _, mask = RENDERER.render(joints, CameraPose(pos, yaw, pitch))
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    box = predicted_box(joints, pos, yaw, pitch, INTR)
    assert box == pytest.approx([cols[0], rows[0], cols[-1] + 1, rows[-1] + 1], abs=3.0)
    assert predicted_box(joints, np.array([0.0, 0.0, 1.0]), 0.0, 0.0, INTR) is None  # inside the body


def test_a_dancers_box_reads_as_her_range_and_her_centre(embedded_motion):
    """Every 10th frame of the CMU clip, seen from 3.5 m at the drone's height, from two sides."""
    errors_range, errors_px, upright, box_px = [], [], [], []
    for k in range(0, len(embedded_motion.t), 10):
        joints = embedded_motion.joints[k]
        c = joints.mean(axis=0)
        for side in (0.0, 2.0):
            pos = c + 3.5 * np.array([math.cos(side), math.sin(side), 0.0])
            pos[2] = 2.2
            yaw, pitch = (float(a) for a in look_at_angles(pos, c))
            cam = _box_measurement(joints, pos, yaw, pitch)
            read = read_box(cam, joints, VehicleState(0.0, pos, np.zeros(3), yaw))
            true_range = float(np.linalg.norm(c - pos))
            assert read.range is not None and read.bearing is not None
            errors_range.append(abs(read.range / true_range - 1))
            mean_px = project(joints, pos, yaw, pitch, INTR).mean(axis=0)
            errors_px.append(float(np.linalg.norm(read.uv - mean_px)))
            upright.append(abs(_upright_range(cam, joints) / true_range - 1))
            box_px.append(float(np.linalg.norm(cam.uv - mean_px)))
    assert max(errors_range) < 0.03 and max(errors_px) < 5.0 and np.median(errors_px) < 2.0
    # what it replaced, on the same frames: the upright rule's range, the box's own centre
    assert max(upright) > 0.08 and np.median(box_px) > 3 * np.median(errors_px)


def test_the_range_does_not_depend_on_the_offsets_error_along_the_ray():
    """The skeleton placed 0.5 m too near or too far along the line of sight (the offset still
    being estimated) reads the same range to 1 %: the predicted height scales it back."""
    joints = t_pose()
    c = joints.mean(axis=0)
    pos = np.array([4.0, 0.0, 2.2])
    yaw, pitch = (float(a) for a in look_at_angles(pos, c))
    cam = _box_measurement(joints, pos, yaw, pitch)
    ray = (c - pos) / np.linalg.norm(c - pos)
    ranges = [read_box(cam, joints + dist * ray, VehicleState(0.0, pos, np.zeros(3), yaw)).range
              for dist in (-0.5, 0.0, 0.5)]
    assert max(ranges) / min(ranges) - 1 < 0.01
    assert ranges[1] == pytest.approx(np.linalg.norm(c - pos), rel=0.03)


def test_a_mask_cut_at_the_images_edge_gives_no_range_but_its_place():
    """Seen from 1.6 m the body overflows the image's top and bottom: no range from its height; cut at
    the bottom only, its top edge places it (the subject's pixel within 3 px)."""
    joints = t_pose()
    c = joints.mean(axis=0)
    pos = np.array([1.6, 0.0, 1.2])
    yaw, pitch = (float(a) for a in look_at_angles(pos, c))
    cam = _box_measurement(joints, pos, yaw, pitch)
    assert cam.extent_px >= INTR.height - 1
    read = read_box(cam, joints, VehicleState(0.0, pos, np.zeros(3), yaw))
    assert read.range is None and read.extent_px is None
    pitch_up = pitch + math.radians(12)  # the camera tilted up: the feet leave the image, the head stays
    cam = _box_measurement(joints, pos, yaw, pitch_up)
    read = read_box(cam, joints, VehicleState(0.0, pos, np.zeros(3), yaw))
    assert read.range is None
    mean_px = project(joints, pos, yaw, pitch_up, INTR).mean(axis=0)
    assert np.linalg.norm(read.uv - mean_px) < 3.0


def test_a_geometric_measurement_is_not_read():
    cam = CameraMeasurement(0.0, np.array([320.0, 180.0]), INTR, 1 / 30, 0.0, np.array([0.0, 0.0, 1.0]), 4.0)
    assert read_box(cam, t_pose(), VehicleState(0.0, np.array([4.0, 0, 2]), np.zeros(3), math.pi)) is cam
