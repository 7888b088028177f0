"""The rendered camera view agrees with the pinhole model; films have the right frames and size."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dronecine.camera import project
from dronecine.camera.renderer import CameraPose, CameraRenderer, render_size, silhouette_center
from dronecine.render.video import probe, video_writer
from dronecine.skeleton import JOINT_INDEX

from .conftest import t_pose


def test_head_is_drawn_where_the_pinhole_model_puts_it():
    intr = render_size(640, 360)
    r = CameraRenderer(intr)
    j = t_pose()
    pos = np.array([3.0, 0.4, 1.6])
    c = j.mean(axis=0)
    yaw = math.atan2(c[1] - pos[1], c[0] - pos[0])
    pitch = math.atan2(c[2] - pos[2], math.hypot(c[0] - pos[0], c[1] - pos[1]))
    img, mask = r.render(j, CameraPose(pos, yaw, pitch))
    head = project(j[[JOINT_INDEX["head"]]], pos, yaw, pitch, intr)[0]
    u, v = np.round(head).astype(int)
    assert mask[v, u] == 255  # the head disc covers the head joint's pixel
    # the disc's top and its left and right edges on the head's row are one head radius away
    from dronecine.camera.renderer import HEAD_RADIUS_M

    depth = float(np.linalg.norm(j[JOINT_INDEX["head"]] - pos))
    radius_px = HEAD_RADIUS_M * intr.focal_px / depth
    top = int(np.flatnonzero(mask[:, u])[0])
    row = np.flatnonzero(mask[v])
    assert v - top == pytest.approx(radius_px, abs=2.0)
    assert u - row[0] == pytest.approx(radius_px, abs=2.0) and row[-1] - u == pytest.approx(radius_px, abs=2.0)
    # the silhouette straddles the projected centroid and the body colour is there
    sc = silhouette_center(mask)
    m = project(j, pos, yaw, pitch, intr).mean(axis=0)
    assert np.linalg.norm(sc - m) < 25
    assert img[v, u, 2] > img[v, u, 1]  # red-orange suit (BGR)


def test_horizon_where_the_model_puts_it():
    intr = render_size(640, 360)
    r = CameraRenderer(intr)
    pose = CameraPose(np.array([0.0, 0.0, 2.0]), 0.0, 0.0)  # level camera: horizon at the centre row
    img = r.ground(pose)
    sky = r.sky
    assert np.array_equal(img[170], sky[170])  # above the centre: sky
    assert not np.array_equal(img[200], sky[200])  # below: ground
    # a point on the ground 10 m ahead lands on the row the pinhole model gives
    v = project(np.array([[10.0, 0.0, 0.0]]), pose.position, 0.0, 0.0, intr)[0, 1]
    assert v == pytest.approx(180 + intr.focal_px * 2.0 / 10.0)


def test_video_frames_and_size(tmp_path):
    p = tmp_path / "v.mp4"
    with video_writer(p, 640, 360, 30) as write:
        for i in range(37):
            write(np.full((360, 640, 3), 3 * i, np.uint8))
    assert probe(p) == (37, 640, 360)  # not padded to 368
    with pytest.raises(ValueError):
        with video_writer(tmp_path / "odd.mp4", 641, 360, 30):
            pass
    assert not (tmp_path / "odd.mp4").exists()


@pytest.mark.parametrize("pitch_deg", [0.0, -5.0, -10.0])  # the haze edge in the image
def test_the_ground_begins_on_the_row_the_pinhole_model_gives(pitch_deg):
    """Down the centre column, the sky ends and the ground begins exactly on the first row past
    the one where the pinhole model projects a ground point at the haze distance (80 m straight
    ahead): a horizon one row off fails."""
    import math

    intr = render_size(640, 360)
    r = CameraRenderer(intr)
    pitch = math.radians(pitch_deg)
    pose = CameraPose(np.array([0.0, 0.0, 2.0]), 0.0, pitch)
    img = r.ground(pose)
    col = intr.width // 2
    sky = np.all(img[:, col] == r.sky[:, col], axis=1)
    first_ground = int(np.flatnonzero(~sky)[0])
    assert first_ground > 0  # the case has sky to end
    # the haze edge is a distance along the ray, s = 80 m in units of the unnormalized ray; the row
    # where a ray meets the ground 80 * |d_xy| ahead: project that ground point
    v_row = np.arange(intr.height, dtype=float)
    from dronecine.camera.pinhole import camera_axes

    axes = camera_axes(0.0, pitch)
    yn = (v_row - intr.center[1]) / intr.focal_px
    dz = yn * axes[1, 2] + axes[2, 2]
    hit = dz < -1e-6
    s = np.where(hit, -2.0 / np.where(hit, dz, -1.0), np.inf)
    expected = int(np.flatnonzero(hit & (s < 80.0))[0])
    assert first_ground == expected
    # and the same row from the pinhole projection of the point where that ray meets the ground
    dx = yn[expected] * axes[1, 0] + axes[2, 0]
    ground_point = np.array([[s[expected] * dx, 0.0, 0.0]])
    v = project(ground_point, pose.position, 0.0, pitch, intr)[0, 1]
    assert v == pytest.approx(expected, abs=1e-6)
    assert np.all(sky[:expected]) and not sky[expected]
