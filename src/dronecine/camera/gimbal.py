"""The camera's pitch gimbal: stabilized, limited in angle and in rate (spec section 5)."""

from __future__ import annotations

import math

import numpy as np

from dronecine.config import GimbalLimits


class Gimbal:
    """Pitch-only stabilized gimbal with limits and a rate limit."""

    def __init__(self, limits: GimbalLimits, pitch: float) -> None:
        self.lo = math.radians(limits.pitch_min_deg)
        self.hi = math.radians(limits.pitch_max_deg)
        self.rate = math.radians(limits.rate_deg)
        self.pitch = float(np.clip(pitch, self.lo, self.hi))

    def step(self, command: float, dt: float) -> float:
        """Move towards ``command`` (rad, clamped to the limits) for ``dt`` seconds."""
        target = min(max(float(command), self.lo), self.hi)
        step = self.rate * dt
        self.pitch += min(max(target - self.pitch, -step), step)
        return self.pitch
