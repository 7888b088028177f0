"""Plausibility checks every loaded motion passes before it reaches the planner."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dronecine.errors import InputError
from dronecine.skeleton import JOINT_INDEX, JOINT_NAMES, Motion

MIN_FPS, MAX_FPS = 1.0, 2000.0
MIN_HEIGHT_M, MAX_HEIGHT_M = 0.5, 2.6
MAX_JOINT_SPEED = 40.0  # m/s: faster than any human limb (a pitcher's hand peaks near 40 m/s)
MAX_EXTENT_M = 200.0  # m from the origin: a capture volume, not a corrupted sample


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
    far = np.abs(motion.joints).max(axis=(1, 2))
    if far.max() > MAX_EXTENT_M:
        k = int(np.argmax(far > MAX_EXTENT_M))
        raise InputError(src, f"frame {k} has a joint {far[k]:.3g} m from the origin (corrupt sample or wrong units)")
    spread = np.ptp(motion.joints, axis=0).max()
    if spread < 1e-6:
        raise InputError(src, "joints never move (a frozen or constant clip)")
    speed = np.linalg.norm(np.diff(motion.joints, axis=0), axis=2) / np.diff(motion.t)[:, None]
    jumps = int((speed > MAX_JOINT_SPEED).sum())
    if jumps:
        # real captures have the odd glitch (CMU 05_06 has a 47 m/s knee flip): report, do not refuse
        k, j = (int(v) for v in np.unravel_index(int(np.argmax(speed)), speed.shape))
        note = (f"{jumps} joint jump(s) faster than {MAX_JOINT_SPEED:g} m/s, the largest "
                f"{JOINT_NAMES[j]} at t = {motion.t[k]:.3f} s ({speed[k, j]:.0f} m/s)")
        motion = replace(motion, notes=motion.notes + (note,))
    return motion
