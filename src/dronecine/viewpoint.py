"""Viewpoint quality (evaluation spec section 3; paper Sec. III-A), as pure array functions.

For every frame and every azimuth ``theta`` on a grid (360 azimuths, 1 deg apart) the camera
sits on the viewing circle ``c_hat + R (cos theta, sin theta)`` at height ``H``, looking at the
centroid. Two descriptors score it:

* projection area ``q_p``: ``var(u) + var(v)`` of the 13 joints in normalized image
  coordinates, min-max normalized over ``theta``;
* velocity perpendicular ``q_v = 1 - delta180(theta, phi + 90 deg) / 90 deg`` with ``phi`` the
  direction of the horizontal centroid displacement over a window ``w``.

The active map is ``q_v`` when the subject moves (``speed >= v_th``) and ``q_p`` otherwise; the
optimal set is where it reaches its maximum.
"""

from __future__ import annotations

import functools
import hashlib
import warnings
from collections import OrderedDict
from dataclasses import dataclass, fields

import numpy as np

from dronecine.config import QualityConfig, ViewingCircle
from dronecine.geometry import delta180, wrap180
from dronecine.occlusion import CAPSULE_RADIUS, visible_fraction
from dronecine.skeleton import centroid, frame_index_at


@functools.lru_cache(maxsize=16)
def azimuth_trig(circle: ViewingCircle) -> tuple[np.ndarray, np.ndarray]:
    """The cosines and sines of the circle's azimuths (computed once a circle; read-only)."""
    th = np.radians(circle.azimuths_deg)
    cos, sin = np.cos(th), np.sin(th)
    cos.setflags(write=False)
    sin.setflags(write=False)
    return cos, sin


def circle_cameras(center: np.ndarray, circle: ViewingCircle) -> np.ndarray:
    """``(A, 3)``: the camera of every azimuth of the viewing circle round ``center``, at its height."""
    cos, sin = azimuth_trig(circle)
    return np.stack([center[0] + circle.radius * cos, center[1] + circle.radius * sin,
                     np.full(cos.shape, circle.height)], axis=1)


def minmax(q: np.ndarray, axis: int = -1) -> np.ndarray:
    """Min-max normalize to ``[0, 1]`` along ``axis``; a flat row becomes all ones."""
    lo = q.min(axis=axis, keepdims=True)
    span = q.max(axis=axis, keepdims=True) - lo
    return np.where(span > 1e-15, (q - lo) / np.where(span > 1e-15, span, 1.0), 1.0)


def projection_area(joints: np.ndarray, circle: ViewingCircle = ViewingCircle(),
                    normalize: bool = True) -> np.ndarray:
    """Projection area descriptor ``q_p`` for frames ``(T, 13, 3)`` -> ``(T, n_azimuths)``.

    Accepts a single frame ``(13, 3)`` too (returns ``(n_azimuths,)``).

    Closed form: a camera at ``c + (R cos t, R sin t, H - c_z)`` looking at the centroid ``c`` has
    the same pitch ``p`` at every azimuth, and for a joint at ``a = joint - c`` its camera
    coordinates are ``x = a_y cos t - a_x sin t`` (right), and with ``u = a_x cos t + a_y sin t``,
    ``z = cos p (R - u) + sin p (a_z - h)`` (forward) and ``y = sin p (R - u) - cos p (a_z - h)``
    (down), ``h = H - c_z``: two products with the cosines and sines of the azimuths instead of a
    rotation per azimuth (``tests/test_viewpoint.py`` checks it against a pinhole written out).
    """
    j = np.asarray(joints, dtype=float)
    single = j.ndim == 2
    if single:
        j = j[None]
    q = projection_spread(j, centroid(j), circle)
    if normalize:
        q = minmax(q)
    return q[0] if single else q


def projection_spread(joints: np.ndarray, center: np.ndarray, circle: ViewingCircle = ViewingCircle()) -> np.ndarray:
    """``var(u) + var(v)`` (normalized image coordinates, not min-max normalized) of the joints
    ``(T, N, 3)`` seen from every azimuth of the viewing circle round ``center (T, 3)``, the camera
    looking at ``center``: ``(T, n_azimuths)``. The closed form of :func:`projection_area`, whose
    centre is the joints' own centroid; for a take the centre is the couple's."""
    j = np.asarray(joints, dtype=float)
    c = np.asarray(center, dtype=float)
    a = j - c[:, None, :]  # (T, N, 3)
    cos, sin = azimuth_trig(circle)
    h = circle.height - c[:, 2]  # (T,)
    pitch = np.arctan2(-h, circle.radius)  # the look-down angle, the same at every azimuth
    cp, sp = np.cos(pitch)[:, None, None], np.sin(pitch)[:, None, None]
    ax, ay = a[..., 0:1], a[..., 1:2]  # (T, 13, 1)
    u = ax * cos + ay * sin  # (T, 13, A)
    x = ay * cos - ax * sin
    dz = (a[..., 2] - h[:, None])[..., None]
    z = cp * (circle.radius - u) + sp * dz
    y = sp * (circle.radius - u) - cp * dz
    front = z > 1e-9
    if front.all():  # every joint in front of every camera (the usual case): no NaN to skip
        q = (x / z).var(axis=1) + (y / z).var(axis=1)  # (T, A)
    else:
        # a camera with no joint of a performer in front of it (it stands in a partner's body) sees
        # no spread of it: 0, without numpy's warning about the empty slice
        with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            xn = np.where(front, x / np.where(front, z, 1.0), np.nan)
            yn = np.where(front, y / np.where(front, z, 1.0), np.nan)
            q = np.nanvar(xn, axis=1) + np.nanvar(yn, axis=1)
        q = np.nan_to_num(q, nan=0.0)
    return q


def couple_projection(joints: np.ndarray, circle: ViewingCircle = ViewingCircle(),
                      radius: float = CAPSULE_RADIUS) -> np.ndarray:
    """The couple projection descriptor ``q_P`` (spec v3 section 9) for frames ``(T, K, 13, 3)``:
    ``min over k of v_k(theta) a_k(theta)``, min-max normalized over ``theta``, with ``a_k`` the
    spread of performer ``k`` and ``v_k`` its visible fraction, from the circle round the couple's
    centroid (the mean of the performers' centroids) looking at it. ``(T, n_azimuths)``; a single
    frame ``(K, 13, 3)`` gives ``(n_azimuths,)``."""
    j = np.asarray(joints, dtype=float)
    single = j.ndim == 3
    if single:
        j = j[None]
    T, K = j.shape[:2]
    c = centroid(j).mean(axis=1)  # (T, 3) the couple centroid
    spread = np.stack([projection_spread(j[:, k], c, circle) for k in range(K)], axis=1)  # (T, K, A)
    q = np.empty((T, circle.n_azimuths))
    for i in range(T):
        v = visible_fraction(circle_cameras(c[i], circle), j[i], radius)  # (A, K)
        q[i] = (spread[i] * v.T).min(axis=0)
    q = minmax(q)
    return q[0] if single else q


def couple_visibility(performers: np.ndarray, circle: ViewingCircle = ViewingCircle(),
                      radius: float = CAPSULE_RADIUS) -> np.ndarray:
    """``min over k of v_k(theta)``, the visible fraction of the worst-seen performer from every
    azimuth of the circle round the couple centroid, for one frame ``(K, 13, 3)`` -> ``(A,)``."""
    p = np.asarray(performers, dtype=float)
    c = p.reshape(-1, 3).mean(axis=0)
    return visible_fraction(circle_cameras(c, circle), p, radius).min(axis=1)


def subject_projection(performers: np.ndarray, circle: ViewingCircle = ViewingCircle()) -> np.ndarray:
    """The projection descriptor of the filmed subject, ``(K, 13, 3)`` -> ``(n_azimuths,)``: ``q_p``
    of section 3 for one performer, the couple's ``q_P`` of section 9 for several."""
    p = np.asarray(performers, dtype=float)
    return projection_area(p[0], circle) if p.shape[0] == 1 else couple_projection(p, circle)


def displacement(times: np.ndarray, t: np.ndarray, joints: np.ndarray, window_s: float) -> np.ndarray:
    """Horizontal centroid displacement ``c_hat(t) - c_hat(t - w)`` at the given ``times``.

    The motion ``(t, joints)`` is sampled causally (latest frame at or before a time); the
    window is clamped to the start of the clip.
    """
    c = centroid(joints)[:, :2]
    now = frame_index_at(t, times)
    before = frame_index_at(t, np.maximum(np.asarray(times) - window_s, t[0]))
    return c[now] - c[before]


def velocity_perpendicular(d: np.ndarray, circle: ViewingCircle = ViewingCircle()) -> np.ndarray:
    """Velocity perpendicular descriptor ``q_v`` from displacements ``(..., 2)`` -> ``(..., A)``."""
    d = np.asarray(d, dtype=float)
    phi = np.degrees(np.arctan2(d[..., 1], d[..., 0]))
    return 1.0 - delta180(circle.azimuths_deg, phi[..., None] + 90.0) / 90.0


@dataclass(frozen=True)
class QualityMaps:
    """Everything section 3 defines, per sampled frame."""

    times: np.ndarray  # (N,)
    q_p: np.ndarray  # (N, A) normalized projection area
    q_v: np.ndarray  # (N, A) velocity perpendicular
    speed: np.ndarray  # (N,) m/s
    moving: np.ndarray  # (N,) bool
    active: np.ndarray  # (N, A) the map of the decision rule
    azimuths_deg: np.ndarray  # (A,)

    def optimal_mask(self, atol: float = 1e-9) -> np.ndarray:
        """``(N, A)`` True where the active map reaches its maximum (the optimal set ``O_t``)."""
        return self.active >= self.active.max(axis=-1, keepdims=True) - atol


def quality_maps(times: np.ndarray, t: np.ndarray, joints: np.ndarray,
                 circle: ViewingCircle = ViewingCircle(),
                 cfg: QualityConfig = QualityConfig(), still_only: bool = False) -> QualityMaps:
    """Quality maps at ``times`` for the motion ``(t, joints)`` (sampled causally): one performer's
    ``joints (T, 13, 3)`` (section 3), or a take's ``(T, K, 13, 3)``, whose maps are the couple's
    (section 9: ``q_P``, and the motion of the couple centroid). ``still_only``: the projection
    descriptor only at the frames whose active map it is (the subject still; NaN where it moves),
    for a reader of the active map alone (it is most of the cost)."""
    times = np.asarray(times, dtype=float)
    idx = np.asarray(frame_index_at(t, times))
    j = np.asarray(joints)
    couple = j.ndim == 4  # a take: the couple's descriptor, and the couple centroid's displacement
    flat = j.reshape(len(t), -1, 3) if couple else j  # every performer's 13 joints: their mean is the couple centroid
    d = displacement(times, t, flat, cfg.window_s)
    q_v = velocity_perpendicular(d, circle)
    speed = np.linalg.norm(d, axis=-1) / cfg.window_s
    moving = speed >= cfg.speed_threshold
    need = np.flatnonzero(~moving) if still_only else np.arange(len(times))
    q_p = np.full(q_v.shape, np.nan)
    if len(need):
        if not couple:
            q_p[need] = projection_area(j[idx[need]], circle)
        else:
            q_p[need] = projection_area(j[idx[need], 0], circle) if j.shape[1] == 1 else \
                couple_projection(j[idx[need]], circle)
    active = np.where(moving[:, None], q_v, q_p)
    return QualityMaps(times, q_p, q_v, speed, moving, active, circle.azimuths_deg)


_KEPT_MAPS: OrderedDict[tuple, QualityMaps] = OrderedDict()
KEPT_MAPS = 4  # the last takes' maps a process keeps


def kept_quality_maps(times: np.ndarray, t: np.ndarray, joints: np.ndarray, circle: ViewingCircle,
              quality: QualityConfig) -> QualityMaps:
    """:func:`quality_maps`, kept for the next call with the same values (every method of a take is
    measured at the same frames against the same motion, and its offline plan samples those frames
    too; a couple's maps cost seconds: the occlusion of every azimuth). Keyed by the arrays' bytes,
    so only the same values share; the kept arrays are read-only (shared)."""
    digest = hashlib.blake2b(digest_size=16)
    for a in (times, t, joints):
        a = np.ascontiguousarray(a)
        digest.update(str((a.dtype, a.shape)).encode())
        digest.update(a.data)
    key = (digest.digest(), circle, quality)
    maps = _KEPT_MAPS.get(key)
    if maps is None:
        maps = quality_maps(times, t, joints, circle, quality)
        for f in fields(maps):
            value = getattr(maps, f.name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
        _KEPT_MAPS[key] = maps
        while len(_KEPT_MAPS) > KEPT_MAPS:
            _KEPT_MAPS.popitem(last=False)
    else:
        _KEPT_MAPS.move_to_end(key)
    return maps


def viewpoint_error(theta_deg: np.ndarray, optimal: np.ndarray, azimuths_deg: np.ndarray) -> np.ndarray:
    """``e_t = min over o in O_t of delta180(theta_t, o)`` in degrees, ``(N,)``."""
    d = delta180(np.asarray(theta_deg)[:, None], azimuths_deg[None, :])
    return np.where(optimal, d, np.inf).min(axis=-1)


def read_map(active: np.ndarray, theta_deg: np.ndarray, azimuths_deg: np.ndarray) -> np.ndarray:
    """The active map read at the azimuths ``theta_deg`` (linear interpolation, periodic)."""
    step = 360.0 / active.shape[-1]
    x = (np.asarray(theta_deg) % 360.0) / step
    i0 = np.floor(x).astype(int) % active.shape[-1]
    i1 = (i0 + 1) % active.shape[-1]
    f = x - np.floor(x)
    rows = np.arange(active.shape[0])
    return (1 - f) * active[rows, i0] + f * active[rows, i1]


__all__ = ["QualityConfig", "QualityMaps", "ViewingCircle", "couple_projection", "couple_visibility", "delta180",
           "displacement", "kept_quality_maps", "minmax", "projection_area", "quality_maps", "read_map",
           "subject_projection", "velocity_perpendicular", "viewpoint_error", "wrap180"]
