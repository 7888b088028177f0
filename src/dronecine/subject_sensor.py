"""The subject sensor of a simulated stage (spec section 5, v2): what the director sees of a
performer's skeleton, the true frame now or a sensor profile's samples."""

from __future__ import annotations

import math

import numpy as np

from dronecine.config import SubjectSensorConfig
from dronecine.skeleton import Motion, frame_index_at


class SubjectSensor:
    """What the director sees of the skeleton (spec section 5, v2): the true frame now, or a
    sensor profile's samples — at its rate, late by its delay, with white joint noise, some
    frames dropped (the last one held). Pre-drawn from the world's seeded stream."""

    def __init__(self, motion: Motion, cfg: SubjectSensorConfig, rng: np.random.Generator) -> None:
        self.motion = motion
        self.cfg = cfg
        self.samples: np.ndarray | None = None
        if cfg.rate_hz is None and cfg.delay_s == 0 and cfg.joint_noise_m == 0 and cfg.drop_fraction == 0:
            return
        rate = cfg.rate_hz or motion.fps
        ts = np.arange(0.0, motion.duration + 1.0 / rate, 1.0 / rate)
        captured = np.maximum(ts - cfg.delay_s, 0.0)
        idx = np.asarray(frame_index_at(motion.t, captured))
        samples = motion.joints[idx] + rng.normal(0.0, cfg.joint_noise_m, (len(ts),) + motion.joints.shape[1:])
        dropped = rng.random(len(ts)) < cfg.drop_fraction
        dropped[0] = False
        for k in np.flatnonzero(dropped):
            samples[k] = samples[k - 1]
            captured[k] = captured[k - 1]
        self.rate = rate
        self.samples = samples
        self.captured = captured  # when each sample's pose happened: the sensor's calibrated latency

    def _sample(self, t: float) -> int:
        assert self.samples is not None
        return min(int(math.floor(t * self.rate + 1e-9)), len(self.samples) - 1)

    def joints(self, t: float, k: int) -> np.ndarray:
        if self.samples is None:
            return self.motion.joints[k]
        return self.samples[self._sample(t)]

    def age(self, t: float) -> float:
        """How old the pose :meth:`joints` gives at ``t`` is (s)."""
        if self.samples is None:
            return 0.0
        return max(t - float(self.captured[self._sample(t)]), 0.0)


__all__ = ["SubjectSensor"]
