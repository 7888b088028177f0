"""The normalized 13-joint skeleton every motion source becomes (evaluation spec, section 1).

A :class:`Motion` is ``joints (T, 13, 3)`` in world metres (right-handed, Z up, ground z = 0)
with frame times ``t (T,)`` in seconds from the first frame. Nothing here knows about drones.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

JOINT_NAMES: tuple[str, ...] = (
    "head",
    "spine_shoulder",
    "spine_base",
    "shoulder_left",
    "shoulder_right",
    "elbow_left",
    "elbow_right",
    "hand_left",
    "hand_right",
    "knee_left",
    "knee_right",
    "foot_left",
    "foot_right",
)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

# Limb segments (pairs of joint indices) used for drawing and for plausibility checks.
SEGMENTS: tuple[tuple[str, str], ...] = (
    ("head", "spine_shoulder"),
    ("spine_shoulder", "spine_base"),
    ("spine_shoulder", "shoulder_left"),
    ("spine_shoulder", "shoulder_right"),
    ("shoulder_left", "elbow_left"),
    ("shoulder_right", "elbow_right"),
    ("elbow_left", "hand_left"),
    ("elbow_right", "hand_right"),
    ("spine_base", "knee_left"),
    ("spine_base", "knee_right"),
    ("knee_left", "foot_left"),
    ("knee_right", "foot_right"),
)
SEGMENT_INDEX = np.array([(JOINT_INDEX[a], JOINT_INDEX[b]) for a, b in SEGMENTS])


@dataclass(frozen=True)
class Motion:
    """A clip of one subject, normalized to the 13 joints of :data:`JOINT_NAMES`.

    Attributes:
        t: frame times in seconds, shape ``(T,)``, strictly increasing, ``t[0] == 0``.
        joints: joint positions in world metres, shape ``(T, 13, 3)``, finite.
        fps: nominal frame rate in Hz.
        name: a short label (usually the file stem), used in tables.
        source: where the motion came from (a path, or a description).
        notes: what the reader had to repair (filled gaps, inferred joints, …).
    """

    t: np.ndarray
    joints: np.ndarray
    fps: float
    name: str = "motion"
    source: str = ""
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        j = np.asarray(self.joints, dtype=float)
        if j.ndim != 3 or j.shape[1:] != (len(JOINT_NAMES), 3):
            raise ValueError(f"joints must have shape (T, 13, 3), got {j.shape}")
        if t.shape != (j.shape[0],):
            raise ValueError(f"t must have shape ({j.shape[0]},), got {t.shape}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "joints", j)
        object.__setattr__(self, "_times", t.tolist())  # for frame_at's bisection

    @property
    def n_frames(self) -> int:
        return int(self.joints.shape[0])

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.n_frames else 0.0

    def joint(self, name: str) -> np.ndarray:
        """Trajectory ``(T, 3)`` of one joint by name."""
        return self.joints[:, JOINT_INDEX[name]]

    def frame_at(self, time: float) -> int:
        """Index of the latest frame at or before ``time`` (zero-order hold, causal): as
        :func:`frame_index_at`, by bisection of the frame times (the same comparisons)."""
        times: list[float] = self.__dict__["_times"]
        k = bisect.bisect_right(times, float(time) + 1e-9) - 1
        return min(max(k, 0), len(times) - 1)


def there_and_back(motion: Motion, duration: float) -> Motion:
    """``motion`` played forwards, then backwards, and so on, for at least ``duration`` seconds:
    a long continuous take from a short clip (a plain loop would teleport the subject at every
    wrap), at the clip's own frame spacing."""
    if motion.n_frames < 2:
        raise ValueError("a clip of one frame cannot be played there and back")
    dt = float(np.median(np.diff(motion.t)))
    n = int(math.ceil(duration / dt)) + 1
    period = 2 * (motion.n_frames - 1)
    k = np.arange(n) % period
    index = np.where(k < motion.n_frames, k, period - k)
    return Motion(np.arange(n) * dt, motion.joints[index], motion.fps, name=f"{motion.name}-there-and-back",
                  source=motion.source, notes=(*motion.notes, f"played there and back for {duration:g} s"))


def frame_index_at(t: np.ndarray, time: float | np.ndarray) -> np.ndarray | int:
    """Index of the latest frame with ``t[k] <= time`` (clamped to the clip)."""
    k = np.searchsorted(t, np.asarray(time) + 1e-9, side="right") - 1
    k = np.clip(k, 0, len(t) - 1)
    return int(k) if np.ndim(k) == 0 else k


def centroid(joints: np.ndarray) -> np.ndarray:
    """Subject centroid ``c_t``: the mean of the 13 joints, ``(..., 13, 3) -> (..., 3)``."""
    j = np.asarray(joints)
    if j.dtype != np.float64:
        return j.mean(axis=-2)
    return np.add.reduce(j, axis=-2) / j.shape[-2]  # what ``mean`` computes, without its dispatch


def facing(joints: np.ndarray) -> np.ndarray:
    """Horizontal facing direction, ``(shoulder_left - shoulder_right) x z``, normalized.

    Shape ``(..., 13, 3) -> (..., 2)``. For a person facing +x, the left shoulder is at +y, and
    ``(0, 1, 0) x (0, 0, 1) = (1, 0, 0)``.
    """
    j = np.asarray(joints)
    across = j[..., JOINT_INDEX["shoulder_left"], :] - j[..., JOINT_INDEX["shoulder_right"], :]
    f = np.stack([across[..., 1], -across[..., 0]], axis=-1)
    n = np.linalg.norm(f, axis=-1, keepdims=True)
    return f / np.where(n > 1e-12, n, 1.0)


def segment_lengths(joints: np.ndarray) -> np.ndarray:
    """Length of every segment of :data:`SEGMENTS` per frame, ``(T, 13, 3) -> (T, 12)``."""
    j = np.asarray(joints)
    return np.linalg.norm(j[:, SEGMENT_INDEX[:, 0]] - j[:, SEGMENT_INDEX[:, 1]], axis=-1)


@dataclass(frozen=True)
class Take:
    """K >= 1 performers on one clock and in one world frame (evaluation spec v3, section 9).

    The first performer is the *lead*; every performer is sampled at the lead's frame times over
    the span all of them cover (:func:`make_take`), so ``joints`` is ``(T, K, 13, 3)``."""

    t: np.ndarray  # (T,) s, from 0
    joints: np.ndarray  # (T, K, 13, 3)
    names: tuple[str, ...]  # one per performer, the lead first
    fps: float
    name: str = "take"
    sources: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        j = np.asarray(self.joints, dtype=float)
        if j.ndim != 4 or j.shape[2:] != (len(JOINT_NAMES), 3) or j.shape[1] != len(self.names) or j.shape[1] < 1:
            raise ValueError(f"joints must have shape (T, K, 13, 3) with K = {len(self.names)}, got {j.shape}")
        object.__setattr__(self, "joints", j)
        object.__setattr__(self, "t", np.asarray(self.t, dtype=float))

    @property
    def performers(self) -> int:
        return int(self.joints.shape[1])

    @property
    def source(self) -> str:
        """Where the performers came from, one source per performer, ``;``-separated."""
        return ";".join(self.sources)

    @property
    def fused(self) -> np.ndarray:
        """Every performer's joints per frame, ``(T, 13 K, 3)``: their mean is the couple centroid."""
        return self.joints.reshape(len(self.t), -1, 3)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def performer(self, k: int) -> Motion:
        """Performer ``k`` alone, as a :class:`Motion` on the take's clock (0: the lead)."""
        return Motion(self.t, self.joints[:, k], self.fps, name=self.names[k],
                      source=self.sources[k] if k < len(self.sources) else "")

    @property
    def lead(self) -> Motion:
        return self.performer(0)

    def centroid(self) -> np.ndarray:
        """The couple centroid ``c_t``: the mean of the performers' centroids, ``(T, 3)``."""
        return centroid(self.joints).mean(axis=1)


def make_take(motions: list[Motion] | tuple[Motion, ...], name: str | None = None) -> Take:
    """The performers of one take on the lead's clock: every performer is linearly interpolated at
    the lead's frame times within the span they all cover (a different rate is resampled; the
    same frames are kept as they are). A ValueError says when the performers' time ranges do not
    overlap."""
    if not motions:
        raise ValueError("a take needs at least one performer")
    lead = motions[0]
    start = max(float(m.t[0]) for m in motions)
    end = min(float(m.t[-1]) for m in motions)
    if not end > start:
        spans = ", ".join(f"{m.name} {m.t[0]:g}-{m.t[-1]:g} s" for m in motions)
        raise ValueError(f"the performers' time ranges do not overlap ({spans})")
    keep = (lead.t >= start - 1e-9) & (lead.t <= end + 1e-9)
    t = lead.t[keep]
    joints = np.empty((len(t), len(motions), len(JOINT_NAMES), 3))
    for k, m in enumerate(motions):
        if len(m.t) == len(lead.t) and np.array_equal(m.t, lead.t):
            joints[:, k] = m.joints[keep]
            continue
        flat = m.joints.reshape(len(m.t), -1)
        joints[:, k] = np.stack([np.interp(t, m.t, flat[:, c]) for c in range(flat.shape[1])],
                                axis=1).reshape(len(t), len(JOINT_NAMES), 3)
    return Take(t - t[0], joints, tuple(m.name for m in motions), lead.fps, name or lead.name,
                tuple(m.source for m in motions))
