"""Pinhole camera (evaluation spec, section 2): pose from yaw and pitch, projection (the
intrinsics are :class:`dronecine.config.Intrinsics`).

Conventions. World: right-handed, Z up. A camera with yaw ``psi`` (about +Z, 0 = looking
along +X) and pitch ``theta`` (positive up) looks along
``f = (cos theta cos psi, cos theta sin psi, sin theta)``; its image x axis points right,
``r = (sin psi, -cos psi, 0)``, its image y axis points down, ``d = -(up)`` with
``up = (-sin theta cos psi, -sin theta sin psi, cos theta)``. Pixel ``(u, v)`` has its origin
at the top-left corner; the principal point is the image centre. No distortion.
"""

from __future__ import annotations

import math

import numpy as np

from dronecine.config import Intrinsics


def camera_axes(yaw: np.ndarray | float, pitch: np.ndarray | float) -> np.ndarray:
    """World-to-camera rotation rows ``[right, down, forward]``, shape ``(..., 3, 3)``."""
    if isinstance(yaw, float | int) and isinstance(pitch, float | int):  # one pose: the same values, by math
        cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
        return np.array([[sy + 0.0, -cy + 0.0, 0.0], [sp * cy, sp * sy, -cp + 0.0], [cp * cy, cp * sy, sp + 0.0]])
    yaw = np.asarray(yaw, dtype=float)
    pitch = np.asarray(pitch, dtype=float)
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    zero = np.zeros_like(cy * cp)
    right = np.stack([sy + zero, -cy + zero, zero], axis=-1)
    down = np.stack([sp * cy, sp * sy, -cp + zero], axis=-1)
    forward = np.stack([cp * cy, cp * sy, sp + zero], axis=-1)
    return np.stack([right, down, forward], axis=-2)


def look_at_angles(position: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Yaw and pitch (radians) of a camera at ``position`` looking at ``target`` (``(..., 3)``)."""
    d = np.asarray(target, dtype=float) - np.asarray(position, dtype=float)
    yaw = np.arctan2(d[..., 1], d[..., 0])
    pitch = np.arctan2(d[..., 2], np.hypot(d[..., 0], d[..., 1]))
    return yaw, pitch


def to_camera(points: np.ndarray, position: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """World points ``(..., N, 3)`` into camera coordinates (x right, y down, z forward).

    ``position`` is ``(..., 3)`` and ``axes`` ``(..., 3, 3)`` from :func:`camera_axes`.
    """
    rel = np.asarray(points) - np.asarray(position)[..., None, :]
    return np.einsum("...ij,...nj->...ni", axes, rel)


def normalized_coords(cam: np.ndarray) -> np.ndarray:
    """Camera coordinates ``(..., 3)`` to normalized image coordinates ``(x/z, y/z)``.

    Points at or behind the camera plane give NaN.
    """
    z = cam[..., 2:3]
    front = z > 1e-9
    return np.where(front, cam[..., :2] / np.where(front, z, 1.0), np.nan)  # never a division by 0


def project(points: np.ndarray, position: np.ndarray, yaw: np.ndarray | float,
            pitch: np.ndarray | float, intr: Intrinsics) -> np.ndarray:
    """Pixel coordinates ``(..., N, 2)`` of world points; NaN where behind the camera."""
    cam = to_camera(points, position, camera_axes(yaw, pitch))
    xy = normalized_coords(cam)
    cx, cy = intr.center
    return xy * intr.focal_px + np.array([cx, cy])


def in_image(uv: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """``(...)``: pixel ``uv (..., 2)`` inside the image, edges included (NaN, behind the camera: not)."""
    return np.isfinite(uv).all(axis=-1) & (uv[..., 0] >= 0) & (uv[..., 0] <= intr.width) \
        & (uv[..., 1] >= 0) & (uv[..., 1] <= intr.height)


def pixel_ray(uv: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Unit ray (camera frame: x right, y down, z forward) through pixel ``uv``."""
    cx, cy = intr.center
    ray = np.array([(uv[0] - cx) / intr.focal_px, (uv[1] - cy) / intr.focal_px, 1.0])
    return ray / np.linalg.norm(ray)
