"""Angles and frames, one helper of each kind for the whole package.

* Angles: :func:`wrap_pi` (radians into ``[-pi, pi)``), :func:`wrap180` (degrees into
  ``[-180, 180)``), :func:`delta180` (angular distance folded modulo 180 deg, in ``[0, 90]``).
* Frames: the world is right-handed, Z up, metres (evaluation spec section 1).
  :func:`yup_to_zup` turns the Y-up axes of motion-capture formats (CMU ASF/AMC, BVH) into it;
  :func:`zup_to_ned` / :func:`ned_to_zup` convert to and from the North-East-Down local frame
  of MAVLink autopilots (world x = north, y = west, z = up).
"""

from __future__ import annotations

import math

import numpy as np


def wrap_pi(a: float) -> float:
    """Wrap radians into ``[-pi, pi)``."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def wrap180(a: np.ndarray | float) -> np.ndarray:
    """Wrap degrees into ``[-180, 180)``."""
    return (np.asarray(a, dtype=float) + 180.0) % 360.0 - 180.0


def delta180(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Angular distance in degrees folded modulo 180, in ``[0, 90]``."""
    d = np.abs((np.asarray(a, dtype=float) - np.asarray(b, dtype=float)) % 180.0)
    return np.minimum(d, 180.0 - d)


def azimuth_deg(position_xy: np.ndarray, center_xy: np.ndarray) -> np.ndarray:
    """Azimuth of ``position`` around ``center`` (spec section 2), degrees in ``[0, 360)``."""
    rel = np.asarray(position_xy, dtype=float)[..., :2] - np.asarray(center_xy, dtype=float)[..., :2]
    return np.degrees(np.arctan2(rel[..., 1], rel[..., 0])) % 360.0


def yup_to_zup(points: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """Y-up data axes to the Z-up world: ``(x, y, z) -> (x, -z, y) * scale`` (right-handed both)."""
    p = np.asarray(points, dtype=float)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1) * scale


def zup_to_ned(points: np.ndarray) -> np.ndarray:
    """World (x north, y west, z up) to NED: ``(x, y, z) -> (x, -y, -z)``."""
    p = np.asarray(points, dtype=float)
    return np.stack([p[..., 0], -p[..., 1], -p[..., 2]], axis=-1)


def ned_to_zup(points: np.ndarray) -> np.ndarray:
    """NED to the world frame; the inverse (and the same map) as :func:`zup_to_ned`."""
    return zup_to_ned(points)


def yaw_zup_to_ned(yaw: float) -> float:
    """A heading in the world (counter-clockwise from x) as a NED yaw (clockwise from north)."""
    return wrap_pi(-yaw)
