"""What the drone's camera sees, drawn with OpenCV from the true camera pose (spec section 2).

* Ground (z = 0): a seeded, feature-rich texture (tiles, blobs and fine noise), mapped by
  casting each pixel's ray onto the plane (``cv2.remap``); rays that do not hit the ground in
  front of the camera see the sky, so the horizon falls where the pinhole model puts it.
* Subject: limbs as shaded, anti-aliased capsules and the head as a disc, drawn far to near so
  that nearer parts occlude farther ones; the same drawing into a mask gives the ground-truth
  silhouette.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from dronecine.camera.pinhole import camera_axes, normalized_coords, to_camera
from dronecine.config import Intrinsics
from dronecine.skeleton import JOINT_INDEX, SEGMENT_INDEX

TEXTURE_PX = 2048
TEXTURE_M = 40.0  # the texture covers 40 m x 40 m and repeats beyond
LIMB_RADIUS_M = np.array([0.06, 0.13, 0.08, 0.08, 0.05, 0.05, 0.045, 0.045, 0.09, 0.09, 0.065, 0.065])
HEAD_RADIUS_M = 0.11
SKIN = np.array([70, 110, 220], float)  # BGR: a red-orange suit, easy to tell from the ground
# the suits of a take's performers, the lead's first (BGR): distinct hues, so who hides whom can be
# seen in the footage; further performers get hues of their own (:func:`suit`)
SUITS = (SKIN, np.array([200, 120, 40], float), np.array([60, 170, 60], float), np.array([180, 60, 170], float))
# what marks the filmed centre (a couple's or a group's) in the figures and the top view: olive, no suit's hue
CENTRE_MARK_BGR = (0, 140, 150)


def suit(k: int) -> np.ndarray:
    """Performer ``k``'s suit (BGR, float): :data:`SUITS`, then a hue each by the golden angle."""
    if k < len(SUITS):
        return SUITS[k]
    hsv = np.array([[[int(round(k * 68.75)) % 180, 200, 210]]], dtype=np.uint8)  # 137.5 deg a step, in half degrees
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0].astype(float)


def ground_texture(seed: int = 7) -> np.ndarray:
    """A grey-green ground with paving tiles, blotches and fine grain (uint8 BGR)."""
    rng = np.random.default_rng(seed)
    n = TEXTURE_PX
    base = np.empty((n, n, 3), np.float32)
    base[:] = (95, 120, 105)
    tile = n // 40  # one tile per metre
    yy, xx = np.mgrid[0:n, 0:n]
    checker = (((yy // tile) + (xx // tile)) % 2).astype(np.float32)
    base += checker[..., None] * np.float32(18)
    blobs = cv2.GaussianBlur(rng.normal(0, 1, (n // 8, n // 8)).astype(np.float32), (0, 0), 2)
    blobs = cv2.resize(blobs, (n, n), interpolation=cv2.INTER_CUBIC)
    base += blobs[..., None] * np.float32(40)
    grain = rng.normal(0, 14, (n, n)).astype(np.float32)
    base += grain[..., None]
    lines = (xx % tile < 2) | (yy % tile < 2)
    base[lines] *= 0.6
    return np.clip(base, 0, 255).astype(np.uint8)


@dataclass
class CameraPose:
    position: np.ndarray
    yaw: float
    pitch: float


def _remap_rows(level: np.ndarray, mx: np.ndarray, my: np.ndarray,
                where: np.ndarray) -> tuple[int, int, np.ndarray] | None:
    """``level`` sampled at ``(mx, my)`` over the rows ``r0:r1`` that hold any of ``where``
    (the texture wraps), or None when no row does."""
    rows = np.flatnonzero(where.any(axis=1))
    if not rows.size:
        return None
    r0, r1 = int(rows[0]), int(rows[-1]) + 1
    return r0, r1, cv2.remap(level, mx[r0:r1], my[r0:r1], interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)


class CameraRenderer:
    """Renders frames of ``intr`` size; reuse one instance for a whole clip."""

    def __init__(self, intr: Intrinsics, seed: int = 7) -> None:
        self.intr = intr
        texture = ground_texture(seed)
        # mip levels: the far ground samples a pre-filtered texture instead of aliasing the grain
        self.levels = [texture] + [cv2.GaussianBlur(texture, (0, 0), sigma) for sigma in (2.0, 5.0)]
        self.level_edges_m = (12.0, 25.0)  # beyond the subject: a level switch must not cross it
        h, w = intr.height, intr.width
        v, u = np.mgrid[0:h, 0:w].astype(np.float32)
        cx, cy = intr.center
        self.xn = (u - np.float32(cx)) / np.float32(intr.focal_px)  # normalized image coordinates
        self.yn = (v - np.float32(cy)) / np.float32(intr.focal_px)
        sky_v = np.linspace(0, 1, h, dtype=np.float32)[:, None, None]
        self.sky = (np.array([235, 200, 150], np.float32) * (1 - sky_v) + np.array([250, 235, 215], np.float32) * sky_v)
        self.sky = np.ascontiguousarray(np.broadcast_to(self.sky, (h, w, 3)).astype(np.uint8))

    def ground(self, pose: CameraPose) -> np.ndarray:
        """Sky and textured ground for one pose (float32 throughout; ``remap`` wraps the texture)."""
        axes = camera_axes(pose.yaw, pose.pitch).astype(np.float32)  # rows: right, down, forward
        xn, yn = self.xn, self.yn
        # world direction of each pixel's ray: xn * right + yn * down + forward
        dx = xn * axes[0, 0] + yn * axes[1, 0] + axes[2, 0]
        dy = xn * axes[0, 1] + yn * axes[1, 1] + axes[2, 1]
        dz = xn * axes[0, 2] + yn * axes[1, 2] + axes[2, 2]
        hit = dz < np.float32(-1e-6)
        s = np.float32(-pose.position[2]) / np.where(hit, dz, np.float32(-1.0))
        s[~hit] = np.float32(1e9)
        scale = np.float32(TEXTURE_PX / TEXTURE_M)
        mx = (np.float32(pose.position[0]) + s * dx) * scale
        my = (np.float32(pose.position[1]) + s * dy) * scale
        mx[~hit] = 0
        my[~hit] = 0
        # the sharp level only over the rows with near ground (the far rows get a blurred level
        # over it anyway); rows without any are left blank, all of them far or sky
        img = np.zeros(mx.shape + (3,), np.uint8)
        near = _remap_rows(self.levels[0], mx, my, hit & (s <= self.level_edges_m[0]))
        if near is not None:
            img[near[0]:near[1]] = near[2]
        for level, edge in zip(self.levels[1:], self.level_edges_m, strict=True):
            far = (s > edge) & hit
            span = _remap_rows(level, mx, my, far)
            if span is not None:
                r0, r1, sub = span
                cv2.copyTo(sub, far[r0:r1].view(np.uint8), img[r0:r1])
        out = self.sky.copy()
        ground_mask = (s < np.float32(80.0)).view(np.uint8)  # beyond 80 m: haze (sky colour)
        cv2.copyTo(img, ground_mask, out)
        return out

    def project(self, points: np.ndarray, pose: CameraPose) -> tuple[np.ndarray, np.ndarray]:
        """Pixels ``(N, 2)`` (NaN behind the camera) and depths ``(N,)`` of world points."""
        cam = to_camera(points, pose.position, camera_axes(pose.yaw, pose.pitch))
        uv = normalized_coords(cam) * self.intr.focal_px + np.array(self.intr.center)
        return uv, cam[:, 2]

    def render(self, joints: np.ndarray, pose: CameraPose) -> tuple[np.ndarray, np.ndarray]:
        """``(image BGR uint8, silhouette mask uint8 0/255)``."""
        img = np.ascontiguousarray(self.ground(pose))
        mask = np.zeros(img.shape[:2], np.uint8)
        self.draw_subject(img, mask, joints, pose)
        return img, mask

    def draw_subject(self, img: np.ndarray, mask: np.ndarray, joints: np.ndarray, pose: CameraPose) -> None:
        """Draw one performer's 13 joints, or a take's ``13 K`` (performer by performer, each in its
        suit of :func:`suit`), farthest part first so that a nearer body hides what is behind it;
        ``mask`` is the union of every performer's silhouette."""
        uv, z = self.project(joints, pose)
        f = self.intr.focal_px
        items = []
        n = len(JOINT_INDEX)
        for body in range(len(joints) // n):
            o = body * n
            for k, (a, b) in enumerate(SEGMENT_INDEX):
                if z[o + a] > 0.05 and z[o + b] > 0.05:
                    items.append(((z[o + a] + z[o + b]) / 2, "limb", k, o + a, o + b, body))
            head = o + JOINT_INDEX["head"]
            if z[head] > 0.05:
                items.append((z[head], "head", -1, head, head, body))
        shift = 4  # sub-pixel precision for anti-aliased drawing
        scale = 1 << shift
        for depth, kind, k, a, b, body in sorted(items, key=lambda x: -x[0]):
            shade = float(np.clip(1.25 - 0.12 * depth, 0.55, 1.1))
            color = tuple(float(c) for c in np.clip(suit(body) * shade, 0, 255))
            if kind == "limb":
                r = max(1, int(round(LIMB_RADIUS_M[k] * f / depth)))
                p0 = tuple(int(round(c * scale)) for c in uv[a])
                p1 = tuple(int(round(c * scale)) for c in uv[b])
                if not _drawable(uv[a]) or not _drawable(uv[b]):
                    continue
                cv2.line(img, p0, p1, color, 2 * r, cv2.LINE_AA, shift)
                cv2.line(mask, p0, p1, 255, 2 * r, cv2.LINE_8, shift)
                # a darker rim line gives the capsules some shape
                cv2.line(img, p0, p1, tuple(0.8 * c for c in color), max(1, r // 2), cv2.LINE_AA, shift)
            else:
                r = max(2, int(round(HEAD_RADIUS_M * f / depth)))
                if not _drawable(uv[a]):
                    continue
                c = tuple(int(round(v * scale)) for v in uv[a])
                cv2.circle(img, c, r * scale, color, -1, cv2.LINE_AA, shift)
                cv2.circle(mask, c, r * scale, 255, -1, cv2.LINE_8, shift)


def _drawable(p: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(p)) and np.all(np.abs(p) < 1e5))


def silhouette_center(mask: np.ndarray) -> np.ndarray | None:
    """Centre of a binary mask's bounding box (None for an empty mask).

    The box centre, not the area centroid: for a person it sits at the hips, where the mean of
    the 13 joints (the metric's subject position) is, while the area centroid rides up on the
    torso.
    """
    ys, xs = np.nonzero(mask)
    if xs.size == 0:
        return None
    return np.array([(xs.min() + xs.max() + 1) / 2.0, (ys.min() + ys.max() + 1) / 2.0])


def render_size(width: int, height: int, hfov_deg: float = 66.0) -> Intrinsics:
    """Intrinsics of a render of another size with the same field of view."""
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise ValueError(f"render size must be even and at least 16 x 16, got {width} x {height}")
    return Intrinsics(width=width, height=height, hfov_deg=hfov_deg)


__all__ = ["CENTRE_MARK_BGR", "SUITS", "CameraPose", "CameraRenderer", "ground_texture", "render_size",
           "silhouette_center", "suit"]
