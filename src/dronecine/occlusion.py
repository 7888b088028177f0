"""Who hides whom in a take of several performers (evaluation spec v3, section 9).

Every performer's body is 12 capsules of radius :data:`CAPSULE_RADIUS` on the bones of
:data:`~dronecine.skeleton.SEGMENTS` (head–spine_shoulder, spine_shoulder–spine_base, the
shoulders, upper and lower arms, thighs and shins). Joint ``j`` of performer ``k`` is *hidden* from
a camera at ``p`` when the segment from ``p`` to ``j`` passes within the radius of a capsule axis
of **another** performer (a performer does not hide itself). The visible fraction ``v_k`` is the
share of ``k``'s 13 joints not hidden.

The test runs for every azimuth of the viewing circle at every planning cycle and camera frame,
so it is one vectorized segment-to-segment distance over ``cameras × performers × joints ×
other performers' bones`` (Ericson, *Real-Time Collision Detection*, 5.1.9: the closest points of
two segments, clamped to both).
"""

from __future__ import annotations

import numpy as np

from dronecine.skeleton import SEGMENT_INDEX

CAPSULE_RADIUS = 0.12  # m (spec section 9)
_EPS = 1e-12


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """The shortest distance between segments ``p0–p1`` and ``q0–q1`` (arrays ``(..., 3)`` that
    broadcast; a segment of zero length is a point)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = _dot(d1, d1), _dot(d2, d2), _dot(d2, r)
    c, b = _dot(d1, r), _dot(d1, d2)
    a_ok, e_ok = a > _EPS, e > _EPS
    safe_a, safe_e = np.where(a_ok, a, 1.0), np.where(e_ok, e, 1.0)
    denom = a * e - b * b
    # the closest point on the infinite lines, clamped to the first segment ...
    s = np.where(denom > _EPS, np.clip((b * f - c * e) / np.where(denom > _EPS, denom, 1.0), 0.0, 1.0), 0.0)
    # ... the second segment's point nearest it, clamped, and the first's again where that clamped
    t = np.where(e_ok, (b * s + f) / safe_e, 0.0)
    t_clamped = np.clip(t, 0.0, 1.0)
    s = np.where(t_clamped != t, np.clip((b * t_clamped - c) / safe_a, 0.0, 1.0), s)
    t = t_clamped
    # degenerate segments: a point against the other segment
    s = np.where(a_ok, s, 0.0)
    t = np.where(a_ok, t, np.where(e_ok, np.clip(f / safe_e, 0.0, 1.0), 0.0))
    s = np.where(a_ok & ~e_ok, np.clip(-c / safe_a, 0.0, 1.0), s)
    diff = (p0 + d1 * s[..., None]) - (q0 + d2 * t[..., None])
    return np.sqrt(_dot(diff, diff))


def hidden_joints(cameras: np.ndarray, performers: np.ndarray, radius: float = CAPSULE_RADIUS) -> np.ndarray:
    """``(A, K, 13)``: whether joint ``j`` of performer ``k`` is hidden from camera ``a`` by another
    performer's capsule. ``cameras (A, 3)``, ``performers (K, 13, 3)``, one instant.

    Only ordered pairs of different performers are tested, and a bone is tested exactly only
    where its midpoint lies within half its length plus ``radius`` of the line of sight (every
    point of the bone is within half its length of the midpoint, so no bone that passes is
    culled); ``tests/test_occlusion.py`` checks the result against the test of every bone."""
    cams = np.asarray(cameras, dtype=float).reshape(-1, 3)
    bodies = np.asarray(performers, dtype=float)
    K, J = bodies.shape[:2]
    hidden = np.zeros((len(cams), K, J), dtype=bool)
    if K < 2:
        return hidden
    q0 = bodies[:, SEGMENT_INDEX[:, 0]]  # (K, 12, 3): the bones of every performer
    q1 = bodies[:, SEGMENT_INDEX[:, 1]]
    mid = (q0 + q1) / 2.0
    reach = np.linalg.norm(q1 - q0, axis=-1) / 2.0 + radius  # (K, 12)
    for k in range(K):
        p0 = cams[:, None, :]  # (A, 1, 3) -> the sight lines to k's joints, (A, J, 3)
        d = bodies[k][None, :, :] - p0
        dd = np.maximum(_dot(d, d), _EPS)
        for o in range(K):
            if o == k:  # a performer does not hide itself
                continue
            # distance from each bone's midpoint to each line of sight: (A, J, 12)
            r = mid[o][None, None, :, :] - p0[:, :, None, :]
            s = np.clip(_dot(r, d[:, :, None, :]) / dd[..., None], 0.0, 1.0)
            gap = r - d[:, :, None, :] * s[..., None]
            near = _dot(gap, gap) < reach[o][None, None, :] ** 2
            a, j, b = np.nonzero(near)
            if not a.size:
                continue
            exact = segment_distance(cams[a], bodies[k, j], q0[o, b], q1[o, b]) < radius
            hidden[a[exact], k, j[exact]] = True
    return hidden


def visible_fraction(cameras: np.ndarray, performers: np.ndarray, radius: float = CAPSULE_RADIUS) -> np.ndarray:
    """``v_k`` for every camera, ``(A, K)``: the share of each performer's joints not hidden."""
    return 1.0 - hidden_joints(cameras, performers, radius).mean(axis=-1)


def occluded_fraction(camera: np.ndarray, performers: np.ndarray, radius: float = CAPSULE_RADIUS) -> float:
    """The share of all performers' joints hidden from one camera position (spec: *occluded %*)."""
    return float(hidden_joints(np.asarray(camera, dtype=float)[None], performers, radius).mean())


__all__ = ["CAPSULE_RADIUS", "hidden_joints", "occluded_fraction", "segment_distance", "visible_fraction"]
