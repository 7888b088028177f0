"""The best azimuth path for a *known* choreography: dynamic programming over azimuth × time.

With the whole clip known, the viewpoint error of evaluation spec section 4 can be written down
in advance for every azimuth θ and every camera frame: ``e_t(θ) = min over o in O_t of
delta180(θ, o)``. The plan is the azimuth path θ_0, θ_1, … θ_K on a time grid of step ``dt``
that minimizes

    sum_k  mean over the frames in step k of e_t(θ_k)   +   effort · sum_k (ω_k · dt)²,

subject to the orbit envelope: ``|ω| <= ω_max`` and ``|ω_k - ω_{k-1}| <= α_max dt`` (angular
speed and acceleration on the viewing circle of radius R), and to the airframe's speed for the
orbit and the subject's own travel together (``|c_dot + R ω t(θ)| <= speed_margin v_max`` while
orbiting), starting from the spec's start azimuth at rest.

**Grid.** Azimuths every ``step_deg`` (1°); the angular speed is a whole number of grid steps
per time step, ``ω = j · step / dt`` with ``|j| <= J``; the time step is chosen so that one
grid step of speed change is exactly the acceleration bound, ``dt = sqrt(step / α_max)``, so a
change of ``j`` by one is the largest the envelope allows. With the defaults (``v_max`` 4 m/s,
``a_max`` 3 m/s², R = 2.5 m, ``envelope_fraction`` 0.5 and ``centripetal_fraction`` 0.5, the
rest left for following the subject's own motion): α_max = 34°/s², dt = 0.171 s,
ω_max = min(46°/s, sqrt(0.5 a_max / R) = 44°/s), J = 7. Both fractions were chosen by flying
``rehearsed`` on ``../shared/data/cmu`` (docs/results.md): a flown plan loses least when the
vehicle can follow it.

**The centre.** The drone orbits the rehearsal's centroid track, smoothed without lag (a
Gaussian of σ = ``centroid_smoothing_s``, 0.5 s, forwards and backwards in time, which only a
known choreography allows): the hips' sway and a salsa's back-and-forth steps (about 1 m/s
reversing every half second) ask for more acceleration than the airframe has, and a reference
that chases them overshoots by tens of degrees. The speed bound below uses the smoothed track's
velocity. (``rehearsed`` on ../shared/data/cmu, seed 0, with a 1.1 × routing circle: 24.1° with the
raw track, 22.2° smoothed; docs/method.md §16.)

**Recursion.** ``V_k(i, j)`` is the least cost of reaching azimuth index i with speed j at step
k; ``V_{k+1}(i + j', j') = e_{k+1}(i + j') + effort · (j' step)² + min over j in {j'-1, j', j'+1}
of V_k(i, j)``. Every step is three shifted array minima over the 360 × (2J + 1) states; the
back-pointers (int8) give the path. Exact on the grid; O(K · 360 · J).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from dronecine.config import AirframeLimits, QualityConfig, ViewingCircle
from dronecine.geometry import delta180
from dronecine.guidance import facing_azimuth
from dronecine.plans import AzimuthPlan
from dronecine.skeleton import Motion, Take, centroid, frame_index_at
from dronecine.viewpoint import kept_quality_maps

ERROR_SAMPLE_HZ = 30.0  # the camera rate of the evaluation (spec section 4)


@dataclass(frozen=True)
class OfflinePlanConfig:
    step_deg: float = 1.0  # azimuth grid
    envelope_fraction: float = 0.5  # of the airframe's speed and acceleration, spent on the orbit
    effort: float = 0.002  # weight of (deg per step)^2 against degrees of viewpoint error
    speed_margin: float = 0.9  # of the airframe's speed, for orbit plus the subject's motion together
    centripetal_fraction: float = 0.5  # of the airframe's acceleration, for R omega^2
    centroid_smoothing_s: float = 0.5  # s, sigma of the zero-phase smoothing of the orbit's centre track


def error_table(motion: Motion | Take, times: np.ndarray, circle: ViewingCircle, quality: QualityConfig,
                step_deg: float) -> np.ndarray:
    """``(len(times), A)`` viewpoint error (deg) of every grid azimuth at every time."""
    grid = np.arange(0.0, 360.0, step_deg)
    maps = kept_quality_maps(times, motion.t, motion.joints, circle, quality)  # an evaluation's metrics' maps
    optimal = maps.optimal_mask()
    opt_az = maps.azimuths_deg
    out = np.empty((len(times), grid.size))
    d = delta180(grid[:, None], opt_az[None, :])  # (G, A)
    for k in range(len(times)):
        out[k] = d[:, optimal[k]].min(axis=1)
    return out


def orbit_envelope(airframe: AirframeLimits, radius: float, cfg: OfflinePlanConfig) -> tuple[float, float]:
    """The orbit's angular acceleration and speed bounds (rad/s², rad/s): ``envelope_fraction``
    of the airframe's tangential acceleration and speed, and a speed whose centripetal
    acceleration ``R ω²`` stays within ``centripetal_fraction`` of the airframe's."""
    alpha = cfg.envelope_fraction * airframe.max_accel_xy / radius
    omega = min(cfg.envelope_fraction * airframe.max_speed_xy / radius,
                math.sqrt(cfg.centripetal_fraction * airframe.max_accel_xy / radius))
    return alpha, omega


def speed_grid(airframe: AirframeLimits, radius: float, cfg: OfflinePlanConfig, step_deg: float) -> tuple[float, int]:
    """The dynamic program's time step and top speed (in grid cells per step) on an azimuth grid
    of ``step_deg``: one cell of speed change per step is exactly the acceleration bound."""
    alpha, omega = orbit_envelope(airframe, radius, cfg)
    dt = math.sqrt(math.radians(step_deg) / alpha)
    return dt, max(1, int(math.floor(math.degrees(omega) * dt / step_deg)))


def cost_to_go(cost: np.ndarray, big_j: int, effort: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``V (cells × speeds)``: the least cost from each state at step 0 of ``cost`` to its last
    step, with the moves of :func:`dp_azimuth` and its accounting (the cost of each later step and
    the effort of the move into it; step 0's own cost not included)."""
    n_steps, n_az = cost.shape[0] - 1, cost.shape[1]
    speeds = np.arange(-big_j, big_j + 1)
    value = np.zeros((n_az, speeds.size))
    for k in range(n_steps, 0, -1):  # value: from step k on; make it from step k - 1 on
        into = np.stack([np.roll(cost[k] + effort[jn] * weights[k] + value[:, jn], -int(s))
                         for jn, s in enumerate(speeds)], axis=1)  # (cells, speeds): arriving at step k
        new = np.full_like(value, np.inf)
        for dj in (-1, 0, 1):
            lo, hi = max(0, -dj), min(speeds.size, speeds.size - dj)
            new[:, lo:hi] = np.minimum(new[:, lo:hi], into[:, lo + dj:hi + dj])
        value = new
    return value


def dp_azimuth(cost: np.ndarray, i0: int, big_j: int, effort: np.ndarray, allowed: np.ndarray | None,
               weights: np.ndarray, j0: int = 0, terminal: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The least-cost path over ``cost`` (steps × azimuth cells, periodic) from cell ``i0``
    moving ``j0`` cells a step (0: at rest), moving ``j`` cells a step with ``|j| <= big_j`` and
    ``j`` changing by at most one a step; ``effort[j + big_j] * weights[k]`` is added for moving
    ``j`` at step ``k``, and ``allowed`` (steps × cells × speeds; None: all) bars states;
    ``terminal`` (cells × speeds) is added to the last step's states (a cost-to-go beyond it).
    Returns the cells and the moves per step."""
    n_steps, n_az = cost.shape[0] - 1, cost.shape[1]
    speeds = np.arange(-big_j, big_j + 1)
    inf = np.inf
    value = np.full((n_az, speeds.size), inf)
    value[i0, big_j + max(-big_j, min(big_j, j0))] = cost[0, i0]
    back = np.zeros((n_steps + 1, n_az, speeds.size), dtype=np.int8)
    for k in range(1, n_steps + 1):
        new = np.full_like(value, inf)
        arg = np.zeros(value.shape, dtype=np.int8)
        for jn, s in enumerate(speeds):
            best = np.full(n_az, inf)
            best_d = np.zeros(n_az, dtype=np.int8)
            for dj in (-1, 0, 1):
                jp = jn - dj
                if 0 <= jp < speeds.size:
                    cand = np.roll(value[:, jp], int(s))  # from cell i - s to cell i
                    better = cand < best
                    best = np.where(better, cand, best)
                    best_d = np.where(better, dj, best_d).astype(np.int8)
            step_cost = best + cost[k] + effort[jn] * weights[k]
            new[:, jn] = step_cost if allowed is None else np.where(allowed[k, :, jn], step_cost, inf)
            arg[:, jn] = best_d
        value, back[k] = new, arg
    if terminal is not None:
        value = value + terminal
    i, j = (int(x) for x in np.unravel_index(int(np.argmin(value)), value.shape))
    path = np.empty(n_steps + 1, dtype=int)
    moves = np.zeros(n_steps + 1, dtype=int)
    for k in range(n_steps, 0, -1):
        path[k], moves[k] = i, speeds[j]
        dj = int(back[k, i, j])
        i = (i - int(speeds[j])) % n_az
        j = j - dj
    path[0] = i
    return path, moves


def plan_offline(motion: Motion | Take, start_azimuth_deg: float | None = None,
                 circle: ViewingCircle = ViewingCircle(), airframe: AirframeLimits = AirframeLimits(),
                 quality: QualityConfig = QualityConfig(), cfg: OfflinePlanConfig = OfflinePlanConfig()) -> AzimuthPlan:
    """The optimal azimuth path for ``motion`` (see the module docstring), from
    ``start_azimuth_deg`` (default: the spec's start pose, the side the subject faces at t = 0).

    For a take of several performers it is the couple's (spec v3 section 9): the error is against
    the couple's quality maps, and the orbit's centre is the couple centroid; the rehearsal poses
    a performance is aligned against are the lead's (every performer is on its clock)."""
    if isinstance(motion, Take) and motion.performers == 1:
        motion = motion.lead
    lead = motion.lead if isinstance(motion, Take) else motion
    if start_azimuth_deg is None:
        start_azimuth_deg = math.degrees(facing_azimuth(lead.joints[0]))
    step = cfg.step_deg
    n_az = int(round(360.0 / step))
    if abs(n_az * step - 360.0) > 1e-9:
        raise ValueError(f"step_deg must divide 360, got {step}")
    radius = circle.radius
    dt, big_j = speed_grid(airframe, radius, cfg, step)
    n_steps = max(1, int(math.ceil(motion.duration / dt)))
    t_grid = np.arange(n_steps + 1) * dt
    # the mean error over the camera frames within each step (frame times on the evaluation grid)
    frames = np.arange(0.0, motion.duration + 1e-9, 1.0 / ERROR_SAMPLE_HZ)
    e_frames = error_table(motion, frames, circle, quality, step)
    which = np.minimum(np.round(frames / dt).astype(int), n_steps)
    e = np.zeros((n_steps + 1, n_az))
    np.add.at(e, which, e_frames)
    counts = np.bincount(which, minlength=n_steps + 1).astype(float)
    e = np.where(counts[:, None] > 0, e / np.maximum(counts, 1.0)[:, None], 0.0)
    weights = counts / max(counts.sum(), 1.0)
    speeds = np.arange(-big_j, big_j + 1)
    # the drone flies the orbit *and* the subject's own motion: a moving state whose world speed
    # |c_dot + R omega t(theta)| exceeds the airframe's (times speed_margin) is not allowed
    cxy = (motion.centroid() if isinstance(motion, Take) else centroid(motion.joints))[:, :2]
    track = np.stack([np.interp(t_grid, motion.t, cxy[:, 0]), np.interp(t_grid, motion.t, cxy[:, 1])], axis=1)
    if cfg.centroid_smoothing_s > 0:  # the centre to orbit: the travel, without the hips' sway
        track = gaussian_filter1d(track, cfg.centroid_smoothing_s / dt, axis=0, mode="nearest")
    c_dot = np.gradient(track, dt, axis=0)
    theta = np.radians(np.arange(n_az) * step)
    tangent = np.stack([-np.sin(theta), np.cos(theta)], axis=1)  # (A, 2)
    omega_rad = np.radians(speeds * step / dt)  # (S,)
    v = c_dot[:, None, None, :] + radius * omega_rad[None, None, :, None] * tangent[None, :, None, :]
    allowed = (np.hypot(v[..., 0], v[..., 1]) <= airframe.max_speed_xy * cfg.speed_margin) \
        | (speeds == 0)[None, None, :]
    i0 = int(round((start_azimuth_deg % 360.0) / step)) % n_az
    path, moves = dp_azimuth(e * weights[:, None], i0, big_j, cfg.effort * (speeds * step) ** 2, allowed, weights)
    # unwrapped azimuths: the start azimuth plus the accumulated moves
    unwrapped = start_azimuth_deg + np.concatenate([[0.0], np.cumsum(moves[1:] * step)])
    cost = float(np.sum(e[np.arange(n_steps + 1), path] * weights))
    rt = np.arange(0.0, motion.duration + 1e-9, 1.0 / ERROR_SAMPLE_HZ)
    rj = lead.joints[frame_index_at(motion.t, rt)]
    return AzimuthPlan(t_grid, unwrapped, motion.name, cost, centroid_xy=track, rehearsal_t=rt, rehearsal_joints=rj,
                       info={
        "dt_s": dt, "step_deg": step, "max_rate_deg_s": big_j * step / dt,
        "max_accel_deg_s2": step / dt / dt, "envelope_fraction": cfg.envelope_fraction, "effort": cfg.effort})


__all__ = ["OfflinePlanConfig", "cost_to_go", "dp_azimuth", "error_table", "orbit_envelope", "plan_offline",
           "speed_grid"]
