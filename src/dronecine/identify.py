"""``dronecine identify``: fly an autopilot through test manoeuvres and fit its closed loop.

The vehicle takes off, holds, and flies :data:`MANOEUVRES` through the same MAVLink link a filming
flight uses (position, velocity, acceleration, heading and heading rate in every setpoint):
position steps (small, and one large enough to reach the tilt limit), a climb, heading steps (one
large enough to reach the yaw-rate limit), and an orbit at two angular rates with its velocity,
acceleration and heading rate fed forward, as a filming flight sends them. Every tick records what
was sent and what the autopilot's estimate did (its ground truth too, where it has one).

:func:`fit` then finds the :class:`~dronecine.vehicles.identified.ClosedLoopModel` whose replay of
the same setpoints (:class:`~dronecine.vehicles.identified.ClosedLoopState`, exactly what the
identified vehicle flies) comes nearest the estimate, by SciPy's bounded least squares: first the
delay and the translational loops on the position, then the heading loop on the heading. The
speed limits no manoeuvre reaches are the autopilot's own parameters (``MPC_XY_VEL_MAX``,
``MPC_Z_VEL_MAX_UP``), and so is the velocity loop's integral (still air does not show it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from dronecine.errors import DronecineError
from dronecine.geometry import wrap_pi
from dronecine.records import Setpoint
from dronecine.vehicles.identified import AxisLoop, ClosedLoopModel, ClosedLoopState, DelayLine, YawLoop, drag

RATE_HZ = 50.0  # setpoints per second, as a filming flight sends them
REPLAY_DT = 0.01  # s: the replay's step (and the resolution of the fitted delay)
DELAY_GUESS_S = 0.05  # s: the delay the loops are first fitted at
DELAY_MAX_S = 0.3  # s: the longest delay the scan looks for
ORBIT_RADIUS = 3.0  # m
# PX4 parameters read for the limits no manoeuvre reaches (and for the record)
READ_PARAMS = ("MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_TILTMAX_AIR", "MPC_XY_P", "MPC_XY_VEL_P_ACC",
               "MPC_XY_VEL_I_ACC", "MPC_Z_P", "MPC_Z_VEL_P_ACC", "MPC_Z_VEL_I_ACC", "MC_YAW_P", "MC_YAWRATE_MAX")


@dataclass(frozen=True)
class Segment:
    name: str
    start: float  # s after the manoeuvres begin
    end: float


def _orbit(t: float, t0: float, az0: float, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """A point on the orbit round (``ORBIT_RADIUS``, 0) from the start, looking at its centre."""
    az = az0 + rate * (t - t0)
    r = ORBIT_RADIUS
    c = np.array([r, 0.0, 0.0])
    u = np.array([math.cos(az), math.sin(az), 0.0])
    tangent = np.array([-math.sin(az), math.cos(az), 0.0])
    return c + r * u, r * rate * tangent, -r * rate * rate * u, az + math.pi, rate


def reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """The manoeuvres' setpoint ``t`` s after they begin, relative to the start pose: position,
    velocity, acceleration offsets (m, Z up) and heading offset and rate (rad)."""
    zero = np.zeros(3)

    def hold(x: float, y: float, z: float = 0.0, yaw_deg: float = 0.0):
        return np.array([x, y, z]), zero, zero, math.radians(yaw_deg), 0.0

    if t < 2.0:
        return hold(0, 0)
    if t < 6.0:
        return hold(2, 0)
    if t < 10.0:
        return hold(2, 2)
    if t < 14.0:
        return hold(0, 0)
    if t < 17.0:
        return hold(0, 0, 1.0)
    if t < 20.0:
        return hold(0, 0)
    if t < 23.0:
        return hold(0, 0, 0, 90)
    if t < 26.0:
        return hold(0, 0)
    if t < 29.0:
        return hold(0, 0, 0, 170)
    if t < 32.0:
        return hold(0, 0)
    if t < 38.0:  # 30 deg/s for 180 deg, then 60 deg/s for 180 deg: back where it began
        return _orbit(t, 32.0, math.pi, math.radians(30.0))
    if t < 41.0:
        return _orbit(t, 38.0, 2 * math.pi, math.radians(60.0))
    if t < 44.0:
        return hold(0, 0)
    if t < 49.0:
        return hold(6, 0)
    return hold(0, 0)


MANOEUVRES = (Segment("hold", 0, 2), Segment("step x 2 m", 2, 6), Segment("step y 2 m", 6, 10),
              Segment("step back", 10, 14), Segment("climb 1 m", 14, 17), Segment("descend 1 m", 17, 20),
              Segment("yaw +90 deg", 20, 23), Segment("yaw back", 23, 26), Segment("yaw +170 deg", 26, 29),
              Segment("yaw back", 29, 32), Segment("orbit 30 deg/s", 32, 38), Segment("orbit 60 deg/s", 38, 41),
              Segment("hold", 41, 44), Segment("step x 6 m", 44, 49), Segment("step back", 49, 54))
DURATION_S = MANOEUVRES[-1].end


@dataclass
class Flight:
    """What was sent and what the autopilot did, per tick (local frame, Z up)."""

    t: np.ndarray  # (N,) s since the manoeuvres began
    sp_position: np.ndarray  # (N, 3)
    sp_velocity: np.ndarray
    sp_acceleration: np.ndarray
    sp_yaw: np.ndarray  # (N,) rad
    sp_yaw_rate: np.ndarray
    position: np.ndarray  # (N, 3) the autopilot's estimate
    velocity: np.ndarray
    yaw: np.ndarray
    true_position: np.ndarray | None = None  # ground truth, where the autopilot has it (SITL)
    true_yaw: np.ndarray | None = None

    def to_dict(self) -> dict:
        return {k: (None if v is None else np.asarray(v).tolist()) for k, v in self.__dict__.items()}


def fly_manoeuvres(ap, say: Callable[[str], None] = lambda _: None,
                   progress: Callable[[float], None] | None = None) -> Flight:
    """Fly :data:`MANOEUVRES` from where the vehicle hovers (external control already granted)
    and record every tick; ``ap`` is a :class:`~dronecine.live.mavlink.MavlinkAutopilot`."""
    import time

    est = ap.estimate()
    if est is None:
        raise DronecineError(f"--mavlink {ap.url}: the autopilot sends no position estimate")
    p0, yaw0 = est.position.copy(), est.yaw
    period = 1.0 / RATE_HZ
    speed = ap.speed or 1.0
    rows: dict[str, list] = {k: [] for k in ("t", "sp_p", "sp_v", "sp_a", "sp_yaw", "sp_rate", "p", "v", "yaw",
                                             "tp", "tyaw")}
    clock = ap.autopilot_time
    t0 = clock()
    if t0 is None:
        raise DronecineError(f"--mavlink {ap.url}: the autopilot sends no time")
    k = 0
    say(f"identify: {len(MANOEUVRES)} manoeuvres, {DURATION_S:g} s")
    while True:
        t = k * period
        if t > DURATION_S:
            break
        while (left := t0 + t - (clock() or 0.0)) > 0:
            time.sleep(min(left / speed, 0.005))
        dp, v, a, dyaw, rate = reference(t)
        ap.send_setpoint(p0 + dp, v, wrap_pi(yaw0 + dyaw), rate, a)
        e, tr = ap.estimate(), ap.truth()
        rows["t"].append(t)
        rows["sp_p"].append(p0 + dp)
        rows["sp_v"].append(v)
        rows["sp_a"].append(a)
        rows["sp_yaw"].append(wrap_pi(yaw0 + dyaw))
        rows["sp_rate"].append(rate)
        rows["p"].append(e.position)
        rows["v"].append(e.velocity)
        rows["yaw"].append(e.yaw)
        rows["tp"].append(None if tr is None else tr.position)
        rows["tyaw"].append(None if tr is None else tr.yaw)
        if not ap.in_control_mode:
            raise DronecineError(f"the autopilot left {ap.flavour.control_mode} during the manoeuvres "
                                 f"(mode {ap.mode}; last: {ap.last_text()})")
        if progress is not None:
            progress(t / DURATION_S)
        k += 1
    truth = all(x is not None for x in rows["tp"])
    return Flight(np.array(rows["t"]), np.array(rows["sp_p"]), np.array(rows["sp_v"]), np.array(rows["sp_a"]),
                  np.array(rows["sp_yaw"]), np.array(rows["sp_rate"]), np.array(rows["p"]), np.array(rows["v"]),
                  np.array(rows["yaw"]), np.array(rows["tp"]) if truth else None,
                  np.array(rows["tyaw"]) if truth else None)


def identify_px4(speed: float = 1.0, profile: str | None = None, altitude: float = 2.2,
                 say: Callable[[str], None] = lambda _: None,
                 progress: Callable[[float], None] | None = None) -> tuple[ClosedLoopModel, Flight, dict]:
    """Start a PX4 SITL instance, take off, fly the manoeuvres (with the parameter profile
    ``profile`` written first, as ``fly --autopilot-params`` writes it), land it, stop it, and fit.
    Returns the model, the flight and the parameters read."""
    import time

    from dronecine.live.autopilot_params import AppliedProfile
    from dronecine.live.flight import connect
    from dronecine.live.mavlink import hand_over
    from dronecine.live.px4_sitl import Px4Sitl

    with Px4Sitl(speed=speed) as sitl:
        say(f"identify: PX4 SITL instance {sitl.instance} at speed {speed:g}")
        ap = connect(sitl.api_url, 60.0 / min(speed, 1.0), speed)
        try:
            ap.request_streams()
            with AppliedProfile(ap, profile, say):
                params = {name: ap.param_get(name) for name in READ_PARAMS}
                ap.takeoff(altitude)
                est = ap.estimate()
                assert est is not None  # takeoff waited for it
                if not hand_over(ap, 1.5 / speed, lambda: ap.send_setpoint(est.position, np.zeros(3), est.yaw),
                                 time.monotonic, lambda: time.sleep(0.02 / speed)):
                    raise DronecineError(f"PX4 SITL refused {ap.flavour.control_mode} (mode {ap.mode})")
                flight = fly_manoeuvres(ap, say, progress)
                ap.set_mode(ap.flavour.safe_mode("hold"))
        finally:
            ap.close()
    model = fit(flight, params, say)
    source = {"autopilot": "PX4 v1.16 SITL (SIH, sihsim_quadx)", "px4_speed": speed, "profile": profile,
              "params": params, "manoeuvres_s": DURATION_S, **model.source}
    return ClosedLoopModel(model.delay_s, model.xy, model.z, model.yaw, source), flight, params


def replay(model: ClosedLoopModel, flight: Flight) -> tuple[np.ndarray, np.ndarray]:
    """The model's position and heading at the flight's ticks, flying the flight's setpoints one
    manoeuvre at a time, each from the state the autopilot's estimate was in when it began
    (multiple shooting: the estimate's own slow wander, a few tenths of a metre on SIH, does not
    pile up over the flight). Still air: the same drag the identified vehicle feels."""
    setpoints = [Setpoint(flight.sp_position[k], flight.sp_velocity[k], flight.sp_acceleration[k],
                          float(flight.sp_yaw[k]), float(flight.sp_yaw_rate[k])) for k in range(len(flight.t))]
    rates = np.gradient(np.unwrap(flight.yaw), flight.t)
    pos = np.empty((len(flight.t), 3))
    yaw = np.empty(len(flight.t))
    zero = np.zeros(3)
    bounds = np.searchsorted(flight.t, [m.start for m in MANOEUVRES[1:]] + [math.inf], side="left")
    i0 = 0
    for i1 in bounds:
        i1 = int(min(i1, len(flight.t)))
        if i1 <= i0:
            continue
        state = ClosedLoopState(model, flight.position[i0], float(flight.yaw[i0]), flight.velocity[i0],
                                float(rates[i0]))
        line = DelayLine(model.delay_s, setpoints[max(i0 - 1, 0)])
        pos[i0], yaw[i0] = state.p, state.yaw
        t0 = float(flight.t[i0])
        out, j, k = i0 + 1, 0, i0
        while out < i1:
            tj = t0 + j * REPLAY_DT
            while k + 1 < len(flight.t) and flight.t[k + 1] <= tj + 1e-9:  # the setpoint in force at tj
                k += 1
            state.step(line.push(tj, setpoints[k]), REPLAY_DT, drag(zero, np.array(state.vel)))
            j += 1
            while out < i1 and flight.t[out] <= t0 + j * REPLAY_DT + 1e-9:
                pos[out], yaw[out] = state.p, state.yaw
                out += 1
        i0 = i1
    return pos, yaw


def _model(theta: np.ndarray, yaw: YawLoop, limits: dict[str, float]) -> ClosedLoopModel:
    delay, kp, kv, tau, amax, kpz, kvz, tauz = (float(x) for x in theta)
    xy = AxisLoop(kp, kv, tau, amax, limits["speed_xy"], limits["ki_xy"])
    z = AxisLoop(kpz, kvz, tauz, limits["accel_z"], limits["speed_z"], limits["ki_z"])
    return ClosedLoopModel(delay, xy, z, yaw)


def fit(flight: Flight, params: dict[str, float | None] | None = None,
        say: Callable[[str], None] = lambda _: None) -> ClosedLoopModel:
    """The closed loop that replays ``flight`` best (``params``: the autopilot's parameters read,
    for the limits and the integral the manoeuvres cannot show; PX4's defaults where missing)."""
    got = {k: v for k, v in (params or {}).items() if v is not None}
    limits = {"speed_xy": got.get("MPC_XY_VEL_MAX", 12.0), "speed_z": got.get("MPC_Z_VEL_MAX_UP", 3.0),
              "accel_z": 9.81 * 0.5, "ki_xy": got.get("MPC_XY_VEL_I_ACC", 0.4), "ki_z": got.get("MPC_Z_VEL_I_ACC", 2.0)}
    still_yaw = YawLoop(3.0, 1.0, 0.1, math.radians(got.get("MC_YAWRATE_MAX", 200.0)))

    say("identify: fitting the position loops")
    # the loops' gains by least squares, the delay by a scan: the replay acts on the setpoint in
    # force a delay ago, so its residual is flat between replay steps and a finite difference in the
    # delay sees nothing (a least-squares delay stayed where it started)
    start = np.array([1.0, 2.0, 0.1, 8.0, 1.0, 4.0, 0.1])
    lo = np.array([0.1, 0.2, 0.005, 1.0, 0.1, 0.2, 0.005])
    hi = np.array([10.0, 20.0, 1.0, 20.0, 10.0, 30.0, 1.0])

    def loops(delay: float, x0: np.ndarray) -> np.ndarray:
        def residual(theta: np.ndarray) -> np.ndarray:
            pos, _ = replay(_model(np.r_[delay, theta], still_yaw, limits), flight)
            return (pos - flight.position).ravel()

        return least_squares(residual, x0, bounds=(lo, hi), x_scale=hi - lo, diff_step=1e-3).x

    def cost(delay: float, theta: np.ndarray) -> float:
        pos, _ = replay(_model(np.r_[delay, theta], still_yaw, limits), flight)
        return float(np.mean((pos - flight.position) ** 2))

    theta = loops(DELAY_GUESS_S, start)
    delays = np.arange(0.0, DELAY_MAX_S + 1e-9, REPLAY_DT)
    delay = float(delays[int(np.argmin([cost(float(d), theta) for d in delays]))])
    if abs(delay - DELAY_GUESS_S) > 1e-9:
        theta = loops(delay, theta)
    base = _model(np.r_[delay, theta], still_yaw, limits)

    def yaw_residual(phi: np.ndarray) -> np.ndarray:
        m = ClosedLoopModel(base.delay_s, base.xy, base.z, YawLoop(*(float(x) for x in phi)))
        _, yaw = replay(m, flight)
        return np.asarray(wrap_pi(yaw - flight.yaw))

    say("identify: fitting the heading loop")
    yaw_fit = least_squares(yaw_residual, np.array([3.0, 1.0, 0.1, 3.0]),
                            bounds=(np.array([0.1, 0.0, 0.005, 0.2]), np.array([20.0, 2.0, 1.0, 20.0])),
                            x_scale=np.array([20.0, 2.0, 1.0, 20.0]), diff_step=1e-3)
    model = ClosedLoopModel(base.delay_s, base.xy, base.z, YawLoop(*(float(x) for x in yaw_fit.x)))
    return ClosedLoopModel(model.delay_s, model.xy, model.z, model.yaw, {"fit": fit_quality(model, flight)})


def fit_quality(model: ClosedLoopModel, flight: Flight) -> dict:
    """How near the model's replay comes to the flight: RMS position (m) and heading (deg) error,
    over everything and per manoeuvre."""
    pos, yaw = replay(model, flight)
    dp = np.linalg.norm(pos - flight.position, axis=1)
    dy = np.degrees(np.abs(wrap_pi(yaw - flight.yaw)))

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(x ** 2))) if x.size else float("nan")

    segments = []
    for s in MANOEUVRES:
        m = (flight.t >= s.start) & (flight.t < s.end)
        segments.append({"name": s.name, "position_rms_m": rms(dp[m]), "yaw_rms_deg": rms(dy[m])})
    return {"position_rms_m": rms(dp), "yaw_rms_deg": rms(dy), "segments": segments}


__all__ = ["DURATION_S", "MANOEUVRES", "READ_PARAMS", "Flight", "Segment", "fit", "fit_quality", "fly_manoeuvres",
           "identify_px4", "reference", "replay"]
