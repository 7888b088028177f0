"""A simulated vehicle that flies an autopilot's *identified* closed loop (``--vehicle identified:FILE``).

``dronecine identify`` flies steps, an orbit and yaw turns on the autopilot, and fits this model
of its closed loop to what the autopilot's own estimate did (``dronecine.identify``); the fit is
a :class:`ClosedLoopModel` in a JSON file. This vehicle flies it at full simulation speed, so a
sweep or a table in simulation says what the autopilot will do.

The model has PX4's cascade structure (``mc_pos_control``: position P into velocity PID into
acceleration, then the attitude loop), each parameter fitted rather than read from the
autopilot's gains:

* the setpoint acts after a transport delay ``delay_s`` (the link, the autopilot's cycles);
* horizontally, per axis in the plane: ``v_sp = v_ref + kp (p_ref - p)`` (its speed at most
  ``speed_max``), ``a_cmd = a_ref + kv (v_sp - v) + ki ∫(v_sp - v)`` (at most ``accel_max``), and
  the achieved acceleration follows ``a_cmd`` with the time constant ``tau_s`` (the attitude
  loop's tilt response); vertically the same with its own gains;
* the heading: ``r_sp = ff r_ref + kp wrap(yaw_ref - yaw)`` (at most ``rate_max``), the achieved
  rate following ``r_sp`` with ``tau_s``.

It acts on the vehicle's *estimated* state, as the autopilot does: the configuration's
disturbances (:class:`~dronecine.vehicles.base.SimulatedVehicle`) move the truth by the estimate
error, and the wind pushes through linear drag against the air (``DRAG``, as the point mass),
which the velocity loop's integral takes out.
"""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from dronecine.config import DisturbanceConfig
from dronecine.errors import InputError
from dronecine.files import read_json
from dronecine.geometry import wrap_pi
from dronecine.records import Setpoint, VehicleState
from dronecine.vehicles.base import SimulatedVehicle
from dronecine.vehicles.disturbances import WindField

DRAG = 0.35  # 1/s, linear drag per unit mass against the air (as the point mass)
FORMAT = "dronecine-closed-loop/1"


@dataclass(frozen=True)
class AxisLoop:
    """One translational loop: position P, velocity PI, the acceleration's lag, the limits."""

    kp: float  # 1/s: velocity setpoint per metre of position error
    kv: float  # 1/s: acceleration per m/s of velocity error
    tau_s: float  # s: the achieved acceleration's time constant
    accel_max: float  # m/s^2
    speed_max: float  # m/s
    ki: float = 0.0  # 1/s^2: the velocity error's integral (not identifiable in still air: the autopilot's own)


@dataclass(frozen=True)
class YawLoop:
    kp: float  # 1/s: rate setpoint per radian of heading error
    ff: float  # the yaw rate setpoint's weight (0: the rate feed-forward is not used)
    tau_s: float  # s: the achieved rate's time constant
    rate_max: float  # rad/s


@dataclass(frozen=True)
class ClosedLoopModel:
    delay_s: float
    xy: AxisLoop
    z: AxisLoop
    yaw: YawLoop
    source: dict = field(default_factory=dict)  # what was identified, and how well the fit matches

    def to_dict(self) -> dict:
        return {"format": FORMAT, **asdict(self)}

    @staticmethod
    def from_dict(data: dict, where: str = "model") -> ClosedLoopModel:
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise InputError(where, f"not a dronecine closed-loop model (format {FORMAT!r} expected; "
                                    "write one with dronecine identify)")
        try:
            model = ClosedLoopModel(float(data["delay_s"]), AxisLoop(**data["xy"]), AxisLoop(**data["z"]),
                                    YawLoop(**data["yaw"]), dict(data.get("source", {})))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(where, f"malformed closed-loop model ({exc})") from None
        model.check(where)
        return model

    def check(self, where: str = "model") -> None:
        values = {"delay_s": self.delay_s, **{f"xy.{k}": v for k, v in asdict(self.xy).items()},
                  **{f"z.{k}": v for k, v in asdict(self.z).items()},
                  **{f"yaw.{k}": v for k, v in asdict(self.yaw).items()}}
        for name, value in values.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise InputError(where, f"{name} must be a finite number >= 0, got {value!r}")
        if self.delay_s > 2.0:
            raise InputError(where, f"delay_s {self.delay_s:g} s is beyond 2 s")
        for name in ("xy.tau_s", "z.tau_s", "yaw.tau_s"):
            if values[name] > 5.0:
                raise InputError(where, f"{name} {values[name]:g} s is beyond 5 s")

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n")

    @staticmethod
    def load(path: str | Path) -> ClosedLoopModel:
        return ClosedLoopModel.from_dict(read_json(path, "model file"), str(path))


def drag(wind: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """The air's acceleration on the vehicle (linear drag against the air; still air: ``wind`` 0)."""
    return DRAG * (np.asarray(wind, dtype=float) - velocity)


class ClosedLoopState:
    """The model's state and one step of it: position, velocity, achieved acceleration, the
    velocity integral, heading and rate. Used by the vehicle, and by the fit to replay a flight
    (so it steps on plain floats: a replay is thousands of steps, and a fit hundreds of replays)."""

    def __init__(self, model: ClosedLoopModel, position: np.ndarray, yaw: float,
                 velocity: np.ndarray | None = None, yaw_rate: float = 0.0) -> None:
        self.m = model
        self.p = [float(c) for c in position]
        self.vel = [0.0, 0.0, 0.0] if velocity is None else [float(c) for c in velocity]
        self.acc = [0.0, 0.0, 0.0]
        self.integral = [0.0, 0.0, 0.0]
        self.yaw = float(yaw)
        self.rate = float(yaw_rate)

    @property
    def x(self) -> np.ndarray:
        return np.array(self.p)

    @property
    def v(self) -> np.ndarray:
        return np.array(self.vel)

    def step(self, sp: Setpoint, dt: float, external: np.ndarray | None = None) -> None:
        """``dt`` s towards ``sp`` (already delayed); ``external`` adds an acceleration (wind, drag)."""
        m = self.m
        loops = (m.xy, m.xy, m.z)
        sp_p, sp_v, sp_a = sp.position, sp.velocity, sp.acceleration
        v_sp = [float(sp_v[k]) + loops[k].kp * (float(sp_p[k]) - self.p[k]) for k in range(3)]
        h = math.hypot(v_sp[0], v_sp[1])
        if h > m.xy.speed_max:
            v_sp[0] *= m.xy.speed_max / h
            v_sp[1] *= m.xy.speed_max / h
        v_sp[2] = min(max(v_sp[2], -m.z.speed_max), m.z.speed_max)
        a_cmd = [0.0, 0.0, 0.0]
        for k in range(3):
            ev = v_sp[k] - self.vel[k]
            self.integral[k] = min(max(self.integral[k] + ev * dt, -5.0), 5.0)
            a_cmd[k] = float(sp_a[k]) + loops[k].kv * ev + loops[k].ki * self.integral[k]
        h = math.hypot(a_cmd[0], a_cmd[1])
        if h > m.xy.accel_max:
            a_cmd[0] *= m.xy.accel_max / h
            a_cmd[1] *= m.xy.accel_max / h
        a_cmd[2] = min(max(a_cmd[2], -m.z.accel_max), m.z.accel_max)
        for k in range(3):
            f = 1.0 - math.exp(-dt / max(loops[k].tau_s, 1e-6))
            self.acc[k] += (a_cmd[k] - self.acc[k]) * f
            self.vel[k] += (self.acc[k] + (0.0 if external is None else float(external[k]))) * dt
            self.p[k] += self.vel[k] * dt
        y = m.yaw
        r_sp = min(max(y.ff * sp.yaw_rate + y.kp * wrap_pi(sp.yaw - self.yaw), -y.rate_max), y.rate_max)
        self.rate += (r_sp - self.rate) * (1.0 - math.exp(-dt / max(y.tau_s, 1e-6)))
        self.yaw = wrap_pi(self.yaw + self.rate * dt)


class DelayLine:
    """The setpoint as the autopilot acts on it: the newest one at least ``delay`` old (before
    any is, ``initial``: what it held when the line began)."""

    def __init__(self, delay: float, initial: Setpoint) -> None:
        self.delay = delay
        self.queue: deque[tuple[float, Setpoint]] = deque()
        self.current = initial

    def push(self, t: float, sp: Setpoint) -> Setpoint:
        self.queue.append((t, sp))
        while self.queue and self.queue[0][0] <= t - self.delay + 1e-9:
            self.current = self.queue.popleft()[1]
        return self.current


class IdentifiedVehicle(SimulatedVehicle):
    """:class:`ClosedLoopModel` as a simulated vehicle."""

    name = "identified"

    def __init__(self, model: ClosedLoopModel, disturbances: DisturbanceConfig, duration: float,
                 dt: float = 1.0 / 120.0, seed: int = 0, wind: WindField | None = None) -> None:
        super().__init__(disturbances, duration, dt, seed, wind)
        self.model = model
        self._reset_truth(np.zeros(3), 0.0)

    def _reset_truth(self, position: np.ndarray, yaw: float) -> None:
        self.state = ClosedLoopState(self.model, position, yaw)
        self.line = DelayLine(self.model.delay_s, Setpoint(np.array(position, dtype=float), yaw=yaw))

    def truth(self) -> VehicleState:
        s = self.state
        return VehicleState(self.t, s.x, s.v, s.yaw)

    def _advance(self, setpoint: Setpoint, dt: float) -> None:
        sp = self.line.push(self.t, self._setpoint_to_truth_frame(setpoint))
        self.state.step(sp, dt, drag(self.wind.update(self.t, self.state.x), self.state.v))


__all__ = ["DRAG", "FORMAT", "AxisLoop", "ClosedLoopModel", "ClosedLoopState", "DelayLine", "IdentifiedVehicle",
           "YawLoop", "drag"]
