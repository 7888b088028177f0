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


EARTH_RADIUS_M = 6_371_000.0  # the sphere PX4's local projection uses


def geodetic_to_ned(lat_deg: float, lon_deg: float, origin: tuple[float, float]) -> tuple[float, float]:
    """North and east (m) of a point from a reference ``origin`` (lat, lon in degrees): the
    azimuthal equidistant projection on a sphere, which is how PX4 maps its global position
    into the local frame (so HIL_STATE_QUATERNION's truth lands in LOCAL_POSITION_NED's frame)."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    lat0, lon0 = math.radians(origin[0]), math.radians(origin[1])
    cos_dlon = math.cos(lon - lon0)
    arg = min(max(math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * cos_dlon, -1.0), 1.0)
    c = math.acos(arg)
    k = c / math.sin(c) if abs(c) > 0 else 1.0
    north = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * cos_dlon) * EARTH_RADIUS_M
    east = k * math.cos(lat) * math.sin(lon - lon0) * EARTH_RADIUS_M
    return north, east


def ned_to_geodetic(north: float, east: float, origin: tuple[float, float]) -> tuple[float, float]:
    """The inverse of :func:`geodetic_to_ned`: (lat, lon) in degrees."""
    lat0, lon0 = math.radians(origin[0]), math.radians(origin[1])
    x, y = north / EARTH_RADIUS_M, east / EARTH_RADIUS_M
    c = math.hypot(x, y)
    if c == 0:
        return origin
    sin_c, cos_c = math.sin(c), math.cos(c)
    lat = math.asin(cos_c * math.sin(lat0) + x * sin_c * math.cos(lat0) / c)
    lon = lon0 + math.atan2(y * sin_c, c * math.cos(lat0) * cos_c - x * math.sin(lat0) * sin_c)
    return math.degrees(lat), math.degrees(lon)


def quaternion_yaw(q: tuple[float, float, float, float]) -> float:
    """Heading (rad, about the down axis, from north) of a NED attitude quaternion ``(w, x, y, z)``."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
