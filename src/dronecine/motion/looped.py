"""A clip played over and over as one continuous performance (``dronecine stream --loop``).

Starting a clip again where it began makes the performer jump from where the clip ended back to
where it started (0.6-4.8 m on the shared clips): to a live director, a dancer running at 100 m/s.
Here each repeat carries on from where the last one ended instead:

* repeat ``n`` is the clip moved rigidly in the horizontal plane: turned about the vertical by
  ``n`` times the clip's change of facing, and shifted so that its first centroid falls on the
  last centroid of repeat ``n - 1``. Position and facing therefore run on across the join;
* what is left at the join (the pose itself: arms and legs where the last frame had them, and the
  centroid's height) is blended away over the first ``blend_s`` of the new repeat: the join's
  difference, joint by joint, is added in full at the join and faded out with a smoothstep.

A take of several performers moves as one (the couple centroid, the lead's facing), so the
performers keep their places relative to each other.
"""

from __future__ import annotations

import math

import numpy as np

from dronecine.skeleton import Motion, Take, centroid, facing

BLEND_S = 0.5  # s over which the pose at a join is blended into the new repeat's


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class LoopedMotion:
    """``motion`` repeated without end; :meth:`joints` at any clip time ``t >= 0``."""

    def __init__(self, motion: Motion | Take, blend_s: float = BLEND_S) -> None:
        if blend_s < 0:
            raise ValueError(f"the loop's blend must be >= 0 s, got {blend_s}")
        self.motion = motion
        self.blend_s = min(blend_s, motion.duration / 2)
        frames = motion.joints if motion.joints.ndim == 4 else motion.joints[:, None]  # (T, K, 13, 3)
        self._frames = frames
        lead = frames[:, 0]
        f0, f1 = facing(lead[0]), facing(lead[-1])
        self.turn = math.atan2(f1[1], f1[0]) - math.atan2(f0[1], f0[0])  # rad per repeat
        c = centroid(frames).mean(axis=1)  # (T, 3) the couple centroid
        self._start = np.array([c[0, 0], c[0, 1], 0.0])
        self._end = np.array([c[-1, 0], c[-1, 1], 0.0])
        # the join of repeats 0 and 1, in repeat 0's frame: last frame against the next repeat's first
        self._origins = [self._start]  # where repeat n starts, grown as the repeats are reached
        self._gap = frames[-1] - self._place(frames[0], 1)

    def _place(self, joints: np.ndarray, n: int) -> np.ndarray:
        """``joints`` of the clip as repeat ``n`` places them (the first repeat: as they are)."""
        if n == 0:
            return joints.copy()
        # where repeat n starts: the previous repeat's end, the clip's displacement turned by it
        while len(self._origins) <= n:
            k = len(self._origins) - 1
            self._origins.append(self._origins[k] + _rotation(k * self.turn) @ (self._end - self._start))
        return (joints - self._start) @ _rotation(n * self.turn).T + self._origins[n]

    def frame_index(self, t: float) -> tuple[int, int]:
        """``(repeat, frame)`` shown at clip time ``t``: the last frame at or before it."""
        d = self.motion.duration
        n = int(t // d) if d > 0 else 0
        tau = t - n * d
        k = int(np.searchsorted(self.motion.t, max(tau, 0.0) + 1e-9, side="right")) - 1
        return n, min(max(k, 0), len(self.motion.t) - 1)

    def joints(self, t: float) -> np.ndarray:
        """The joints at clip time ``t`` (``(13, 3)`` for one performer, ``(K, 13, 3)`` for a take)."""
        n, k = self.frame_index(t)
        out = self._place(self._frames[k], n)
        tau = float(self.motion.t[k])
        if n > 0 and self.blend_s > 0 and tau < self.blend_s:
            s = tau / self.blend_s
            fade = 1.0 - s * s * (3.0 - 2.0 * s)
            out = out + fade * (self._gap @ _rotation((n - 1) * self.turn).T)
        return out if self.motion.joints.ndim == 4 else out[0]


__all__ = ["BLEND_S", "LoopedMotion"]
