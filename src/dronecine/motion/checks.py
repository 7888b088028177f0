"""Plausibility checks every loaded motion passes before it reaches the planner."""

from __future__ import annotations

import numpy as np

from dronecine.errors import InputError
from dronecine.skeleton import JOINT_INDEX, Motion

MIN_FPS, MAX_FPS = 1.0, 2000.0
MIN_HEIGHT_M, MAX_HEIGHT_M = 0.5, 2.6


def validate_motion(motion: Motion) -> Motion:
    """Raise :class:`InputError` naming the source when the motion is not usable."""
    src = motion.source or motion.name
    if motion.n_frames < 2:
        raise InputError(src, f"clip has {motion.n_frames} frame(s); at least 2 are needed")
    if not np.all(np.isfinite(motion.joints)):
        bad = int(np.argmax(~np.isfinite(motion.joints).all(axis=(1, 2))))
        raise InputError(src, f"frame {bad} has a non-finite joint position")
    if not np.all(np.diff(motion.t) > 0):
        raise InputError(src, "frame times are not strictly increasing")
    if not (MIN_FPS <= motion.fps <= MAX_FPS):
        raise InputError(src, f"frame rate {motion.fps:g} Hz is implausible (expected {MIN_FPS:g}-{MAX_FPS:g})")
    head = motion.joints[:, JOINT_INDEX["head"], 2]
    feet = motion.joints[:, [JOINT_INDEX["foot_left"], JOINT_INDEX["foot_right"]], 2].min(axis=1)
    height = float(np.median(head - feet))
    if not (MIN_HEIGHT_M <= height <= MAX_HEIGHT_M):
        raise InputError(src, f"subject is {height:.2f} m from feet to head, implausible for a person "
                              "(wrong units or axes?)")
    spread = np.ptp(motion.joints, axis=0).max()
    if spread < 1e-6:
        raise InputError(src, "joints never move (a frozen or constant clip)")
    return motion
