"""Camera adjustment (paper Sec. III-C): keep the subject at the image centre.

The camera's heading is the vehicle's yaw; its pitch is the gimbal's. Both are aimed at the
observed subject from the drone's *estimated* position (feed-forward), and a PID on the
subject's screen-space error (from a detector, :mod:`dronecine.camera.detectors`) corrects what
the estimate gets wrong.

The PID's error is by default the *aim's*: the measured screen angle plus how far the camera
still was from the aim's last command when the frame was taken (``framing.error`` "aim"). So the
PID estimates the feed-forward's bias alone, and the vehicle's yaw response (PX4 SIH's heading
rate lags its setpoint by 0.26-0.39 s, identified) stays outside its loop: with the measured error, an autopilot's lag
inside it made the PID cycle (docs/method.md section 21). The heading the aim asks for moves at
the bearing's rate (:meth:`CameraAim.bearing_rate`), which goes out as the yaw rate's
feed-forward.
"""

from __future__ import annotations

import math

import numpy as np

from dronecine.config import FramingConfig, Intrinsics


class ScreenPID:
    """PID on the angular screen error ``(atan((u - cx)/f), atan((v - cy)/f))``."""

    def __init__(self, cfg: FramingConfig) -> None:
        self.cfg = cfg
        self.integral = np.zeros(2)
        self.previous: np.ndarray | None = None
        self.correction = np.zeros(2)

    def preset(self, correction: np.ndarray) -> None:
        """Start with a given correction (held in the integrator)."""
        self.integral = np.asarray(correction, dtype=float) / max(self.cfg.ki, 1e-9)
        self.correction = np.asarray(correction, dtype=float).copy()

    def decay(self, dt: float) -> np.ndarray:
        """No measurement for ``dt``: the held correction decays (time constant ``lost_decay_s``),
        so that the feed-forward from the subject estimate takes over again."""
        f = math.exp(-dt / self.cfg.lost_decay_s) if self.cfg.lost_decay_s > 0 else 1.0
        self.integral = self.integral * f
        self.correction = self.correction * f
        self.previous = None
        return self.correction

    def update(self, error: np.ndarray, dt: float) -> np.ndarray:
        if not self.cfg.enabled:
            return self.correction
        lim = math.radians(self.cfg.integral_limit_deg) / max(self.cfg.ki, 1e-9)
        self.integral = np.clip(self.integral + error * dt, -lim, lim)
        deriv = np.zeros(2) if self.previous is None else (error - self.previous) / dt
        self.previous = error.copy()
        self.correction = self.cfg.kp * error + self.cfg.ki * self.integral + self.cfg.kd * deriv
        return self.correction


def angular_error(uv: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Screen position ``uv`` (px) as angles (rad) off the optical axis, right and down positive."""
    cx, cy = intr.center
    return np.arctan((np.asarray(uv) - np.array([cx, cy])) / intr.focal_px)


class CameraAim:
    """Feed-forward look-at from the estimate, corrected by the screen PID."""

    def __init__(self, cfg: FramingConfig) -> None:
        self.pid = ScreenPID(cfg)
        self.cfg = cfg
        self.last: np.ndarray | None = None  # the last command (yaw, pitch), rad

    @staticmethod
    def feed_forward(est_position: np.ndarray, target: np.ndarray) -> tuple[float, float]:
        """The yaw and pitch looking from ``est_position`` at ``target``
        (:func:`~dronecine.camera.pinhole.look_at_angles` for one pair, by floats)."""
        dx, dy, dz = (float(b) - float(a) for a, b in zip(est_position, target, strict=True))
        return math.atan2(dy, dx), math.atan2(dz, float(np.hypot(dx, dy)))

    def frame(self, est_position: np.ndarray, target: np.ndarray, yaw: float, pitch: float) -> None:
        """The subject is centred now with the camera at ``yaw`` and ``pitch``: preset the
        correction that the feed-forward from the estimate needs to point there."""
        ff_yaw, ff_pitch = self.feed_forward(est_position, target)
        self.pid.preset(np.array([ff_yaw - yaw, ff_pitch - pitch]))

    @staticmethod
    def bearing_rate(position: np.ndarray, velocity: np.ndarray, target: np.ndarray,
                     target_velocity: np.ndarray) -> float:
        """The rate (rad/s) of the horizontal bearing from ``position`` to ``target`` as both move
        (0 within 0.5 m, where the bearing is ill-defined)."""
        dx, dy = float(target[0]) - float(position[0]), float(target[1]) - float(position[1])
        wx, wy = float(target_velocity[0]) - float(velocity[0]), float(target_velocity[1]) - float(velocity[1])
        r2 = dx * dx + dy * dy
        return (dx * wy - dy * wx) / r2 if r2 > 0.25 else 0.0

    def command(self, est_position: np.ndarray, target: np.ndarray) -> tuple[float, float]:
        yaw, pitch = self.feed_forward(est_position, target)
        out = yaw - float(self.pid.correction[0]), pitch - float(self.pid.correction[1])
        self.last = np.array(out)
        return out

    def measure(self, uv: np.ndarray, dt: float, intr: Intrinsics, camera: tuple[float, float] | None = None) -> None:
        """Feed one detection (pixel ``uv`` in ``intr``) to the PID. ``camera`` is the camera's
        (estimated) yaw and pitch when the frame was taken: with ``framing.error`` "aim" the
        error is moved to where the aim last asked the camera to be."""
        error = angular_error(uv, intr)
        if self.cfg.error == "aim" and camera is not None and self.last is not None:
            lag = self.last - np.asarray(camera, dtype=float)  # the yaw right of the command is positive error
            lag[0] = math.remainder(float(lag[0]), 2 * math.pi)
            error = error + lag
        self.pid.update(error, dt)

    def lose(self, dt: float) -> None:
        """A camera frame without a detection: the correction decays, and the aim points at the
        subject's estimated position to find it again."""
        self.pid.decay(dt)
