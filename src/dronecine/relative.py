"""Where the subject is relative to the drone: the skeleton fused with the camera's measurement.

The skeleton arrives in its sensor's frame (mocap, or a Kinect on the ground with a calibrated
pose); the drone flies in its own navigation frame, whose error (GPS drift, up to about 1.5 m)
the skeleton does not share. The camera measures the subject *relative to the drone* —
a bearing through the camera's pose, and a range — so the subject's position in the navigation
frame is ``p_est + r``. Their difference from the skeleton's centroid is the offset ``b``
between the two frames, which this module estimates with a Kalman filter:

* state ``b`` (3,): it decays to zero with the navigation error's correlation time and changes
  at most at ``rate_sigma`` (the fused drift is smooth), its variance capped at the prior's;
* measurement ``z = p_est + range * R(yaw_est, pitch)^T bearing - c_observed``, with covariance
  from the bearing, heading and range errors, gated at ``gate_sigma``.

``joints + b`` is the subject in the drone's frame: planner azimuths, guidance, the safety
guard and the camera aim all use it. Without measurements (the subject out of the image) the
prediction decays ``b`` to zero and its variance to the prior's: back to the navigation
estimate alone, gracefully, and :attr:`RelativeSubjectEstimator.fused` says which it is.
"""

from __future__ import annotations

import math

import numpy as np

from dronecine.camera.pinhole import camera_axes
from dronecine.config import RelativeSensingConfig
from dronecine.records import CameraMeasurement, VehicleState

EYE3 = np.eye(3)
EYE3.setflags(write=False)


class RelativeSubjectEstimator:
    """Kalman filter on the skeleton-to-navigation-frame offset; see the module docstring."""

    def __init__(self, cfg: RelativeSensingConfig) -> None:
        self.cfg = cfg
        self.prior = np.array([cfg.prior_sigma_horizontal, cfg.prior_sigma_horizontal, cfg.prior_sigma_vertical]) ** 2
        self._prior = self.prior.tolist()
        self._step: tuple[float, float, np.ndarray] | None = None
        self.offset = np.zeros(3)
        self.P = np.diag(self.prior)
        self.last_update = -math.inf
        self.t = 0.0
        self.rejected = 0
        self.accepted = 0
        self.restarts = 0
        self._outliers: list[tuple[np.ndarray, np.ndarray]] = []  # consecutive rejected (offset, covariance)

    @property
    def fused(self) -> bool:
        """The offset had a camera update within ``fresh_s``."""
        return self.t - self.last_update <= self.cfg.fresh_s

    def predict(self, t: float, dt: float) -> None:
        """Decay towards zero (the navigation estimate alone) with the prior's correlation time;
        the uncertainty grows by the offset's rate, up to the prior's."""
        self.t = t
        if self._step is None or self._step[0] != dt:  # the step's decay and process noise, once per step size
            self._step = (dt, math.exp(-dt / self.cfg.prior_tau), np.eye(3) * (self.cfg.rate_sigma**2 * dt))
        _, phi, Q = self._step
        self.offset = self.offset * phi
        P = self.P * phi * phi + Q
        d = [math.sqrt(min(p, q) / max(p, 1e-18)) for p, q in zip(P.diagonal().tolist(), self._prior, strict=True)]
        # the variance never exceeds the prior's (P * outer(d, d); where d is 1 that is P itself)
        self.P = P if d == [1.0, 1.0, 1.0] else P * np.outer(d, d)

    def relative_vector(self, cam: CameraMeasurement, own: VehicleState) -> tuple[np.ndarray, np.ndarray] | None:
        """The measured vector from the drone to the subject's centroid in the navigation frame,
        and its covariance; None without a usable measurement."""
        cfg = self.cfg
        if cam.bearing is None or cam.range is None:
            return None
        bearing, rng = np.asarray(cam.bearing, dtype=float), float(cam.range)
        # a range read off a mask's box (camera.silhouette) is coarser than the modelled sensor's
        range_frac = cfg.vision_range_sigma_frac if cam.extent_px is not None else cfg.range_sigma_frac
        direction = camera_axes(own.yaw, cam.pitch).T @ bearing
        r = rng * direction
        s_perp = rng * math.hypot(math.radians(cfg.bearing_sigma_deg), math.radians(cfg.heading_sigma_deg))
        s_along = rng * range_frac
        u = direction / math.sqrt(float(direction @ direction))  # np.linalg.norm's own arithmetic
        cov = EYE3 * s_perp**2 + np.outer(u, u) * (s_along**2 - s_perp**2)
        return r, cov

    def update(self, cam: CameraMeasurement, own: VehicleState, centroid: np.ndarray, gate: bool = True) -> bool:
        """Fuse one camera measurement; False when there was none or it was gated out.

        ``gate=False`` (the framed start view) accepts it whatever it says. A run of
        ``reinit_after`` rejected measurements that agree with each other means the filter,
        not the camera, is wrong (the drift went beyond the prior): it restarts on them.
        """
        if not self.cfg.enabled:
            return False
        meas = self.relative_vector(cam, own)
        if meas is None:
            return False
        r, R = meas
        z = own.position + r - centroid
        y = z - self.offset
        S = self.P + R
        Sinv = np.linalg.inv(S)
        if gate and float(y @ Sinv @ y) > self.cfg.gate_sigma**2:
            self.rejected += 1
            self._outliers.append((z, R))
            if len(self._outliers) >= self.cfg.reinit_after and self._consistent():
                zs = np.array([o[0] for o in self._outliers])
                self.offset = zs.mean(axis=0)
                self.P = np.mean([o[1] for o in self._outliers], axis=0) / len(zs) + np.cov(zs.T) + 1e-6 * np.eye(3)
                self._outliers = []
                self.last_update = self.t
                self.restarts += 1
                return True
            return False
        self._outliers = []
        K = self.P @ Sinv
        self.offset = self.offset + K @ y
        self.P = (EYE3 - K) @ self.P
        self.last_update = self.t
        self.accepted += 1
        return True

    def _consistent(self) -> bool:
        """The recent outliers agree: each within the gate of their mean, by its own covariance."""
        recent = self._outliers[-self.cfg.reinit_after:]
        self._outliers = recent
        mean = np.mean([z for z, _ in recent], axis=0)
        return all(float((z - mean) @ np.linalg.inv(R) @ (z - mean)) <= self.cfg.gate_sigma**2 for z, R in recent)
