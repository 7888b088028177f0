"""``dronecine bench``: planning-cycle time and episode simulation speed, per vehicle model.

Speed is measured here, by a command, never by a timed unit test.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from dronecine.compose import build_planner
from dronecine.config import EpisodeConfig
from dronecine.episode import run_episode
from dronecine.planners import PLANNERS
from dronecine.records import Observation, VehicleState
from dronecine.report import console
from dronecine.skeleton import Motion, there_and_back
from dronecine.start_pose import start_pose
from dronecine.vehicles import VEHICLES


def planning_cycle_times(motion: Motion, method: str, cycles: int = 200) -> np.ndarray:
    """Seconds per ``plan()`` call over ``cycles`` calls spread across the clip."""
    cfg = EpisodeConfig()
    planner = build_planner(replace(cfg, method=method), motion)
    pos, yaw, _ = start_pose(motion, cfg.circle)
    own = VehicleState(0.0, pos, np.zeros(3), yaw)
    planner.reset(Observation(0.0, motion.joints[0], own))
    times = np.linspace(0.0, motion.duration, cycles)
    out = np.empty(cycles)
    for i, t in enumerate(times):
        obs = Observation(float(t), motion.joints[motion.frame_at(t)], own)
        planner.observe(obs)
        t0 = time.perf_counter()
        planner.plan(obs)
        out[i] = time.perf_counter() - t0
    return out


def plan_offline_time(motion: Motion, seconds: float = 30.0) -> dict[str, float]:
    """Wall time of ``plan-offline`` on a ``seconds``-long take (the clip played there and back)."""
    from dronecine.planners.offline import plan_offline

    clip = there_and_back(motion, seconds)
    cfg = EpisodeConfig()
    t0 = time.perf_counter()
    plan = plan_offline(clip, None, cfg.circle, cfg.airframe, cfg.quality)
    return {"clip_s": clip.duration, "wall_s": time.perf_counter() - t0, "cost_deg": plan.cost_deg}


def vision_stage_times(motion: Motion, size: tuple[int, int] = (640, 360), frames: int = 150) -> dict[str, object]:
    """Milliseconds per frame of rendering and of each detection stage, on this (single) thread.

    The frames follow a recorded point-mass episode of the clip, so the camera moves as in flight.
    """
    import cv2

    from dronecine.camera.base import CameraView
    from dronecine.camera.renderer import CameraPose, CameraRenderer, render_size
    from dronecine.camera.vision import MotionDetector

    cv2.setNumThreads(1)
    rec = run_episode(motion, replace(EpisodeConfig(), vehicle="point-mass"))
    intr = render_size(*size)
    renderer, det = CameraRenderer(intr), MotionDetector()
    stages = {"render": 0.0, "homography": 0.0, "detect_total": 0.0}
    orig = det._homography

    def timed_homography(prev: np.ndarray, gray: np.ndarray) -> np.ndarray | None:
        t0 = time.perf_counter()
        out = orig(prev, gray)
        stages["homography"] += time.perf_counter() - t0
        return out

    det._homography = timed_homography  # type: ignore[method-assign]  # time one stage of the detector
    n = min(frames, len(rec.t))
    for i in range(n):
        joints = motion.joints[rec.frame_index[i]]
        t0 = time.perf_counter()
        img, _ = renderer.render(joints, CameraPose(rec.position[i], float(rec.yaw[i]), float(rec.pitch[i])))
        t1 = time.perf_counter()
        det.locate(CameraView(rec.t[i], rec.position[i], float(rec.yaw[i]), float(rec.pitch[i]), intr, joints, img))
        t2 = time.perf_counter()
        stages["render"] += t1 - t0
        stages["detect_total"] += t2 - t1
    ms = {k: v / n * 1e3 for k, v in stages.items()}
    ms["differencing_and_mask"] = ms["detect_total"] - ms["homography"]
    ms["fps_render_plus_detect"] = 1e3 / (ms["render"] + ms["detect_total"])
    return {**ms, "frames": n, "size": f"{size[0]}x{size[1]}"}


def agreement(motion: Motion, path: str | None = None) -> dict[str, Any]:
    """The fast quadrotor against RotorPy's own integration on the whole clip: same seed, no wind
    (the estimate error on), closed loop. Position difference over time (and a figure). The
    commands depend on the vehicle (the safety guard's disc grows with the vehicle's lag behind
    its reference), so the paths part by centimetres where the guard acts; on the *same*
    setpoints they agree to micrometres (``tests/test_fast_quad.py``)."""
    from dronecine.config import DISTURBANCE_CHOICES
    from dronecine.metrics import frame_metrics, summarize

    calm = DISTURBANCE_CHOICES["no-wind"]
    recs = {v: run_episode(motion, replace(EpisodeConfig(), vehicle=v, disturbances=calm))
            for v in ("quadrotor", "quadrotor-rotorpy")}
    d = np.linalg.norm(recs["quadrotor"].position - recs["quadrotor-rotorpy"].position, axis=1)
    s = {v: summarize(r, frame_metrics(r, motion)) for v, r in recs.items()}
    rms = float(np.sqrt((d**2).mean()))
    out: dict[str, Any] = {"position_rms_m": rms, "position_max_m": float(d.max()),
           "viewpoint_error_deg": {v: x.viewpoint_error_deg for v, x in s.items()},
           "screen_error_ratio": {v: x.screen_error_ratio for v, x in s.items()}}
    if path is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from dronecine.files import atomic_path

        fig, ax = plt.subplots(figsize=(8, 3.4))
        ax.plot(recs["quadrotor"].t, d * 1000, color="tab:blue")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("position difference (mm)")
        ax.set_title(f"Fast RK4 path vs RotorPy's solve_ivp, {motion.name}, closed loop, no wind: "
                     f"RMS {rms * 1000:.2f} mm")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        plt.close(fig)
    return out


def couple_map_times(motion: Motion, frames: int = 20) -> dict:
    """The couple quality map's cost per frame (spec v3 section 9: ``q_P`` over 360 azimuths, the
    occlusion test inside it): ``motion`` danced by two, the partner mirrored 1 m in front of it,
    facing it (a salsa's hold), over ``frames`` frames spread across the clip."""
    from dronecine.occlusion import visible_fraction
    from dronecine.viewpoint import couple_projection

    k = np.linspace(0, motion.n_frames - 1, frames).astype(int)
    lead = motion.joints[k]
    c = lead.mean(axis=1, keepdims=True)
    partner = 2 * c - lead + np.array([1.0, 0.0, 0.0])  # turned round its centre, then 1 m ahead
    partner[..., 2] = lead[..., 2]
    couple = np.stack([lead, partner], axis=1)  # (F, 2, 13, 3)
    t0 = time.perf_counter()
    couple_projection(couple)
    total = time.perf_counter() - t0
    th = np.radians(np.arange(360.0))
    cams = np.stack([2.5 * np.cos(th), 2.5 * np.sin(th), np.full(360, 2.2)], axis=1)
    t0 = time.perf_counter()
    for f in couple:
        visible_fraction(cams + f.reshape(-1, 3).mean(axis=0) * [1, 1, 0], f)
    occ = time.perf_counter() - t0
    return {"frames": frames, "azimuths": 360, "q_P_ms_per_frame": total / frames * 1e3,
            "occlusion_ms_per_frame": occ / frames * 1e3}


def verify_times(motion: Motion, frames: int = 2000) -> dict:
    """The cost of letting one signed skeleton datagram through (:mod:`dronecine.auth`: the HMAC
    check and the replay check, then the parse), and of the parse alone, per form, in µs."""
    from dronecine.motion.live import Authenticator, Signer, encode, parse_json_frame

    key = bytes(range(32))
    out: dict = {"frames": frames}
    for kind in ("udp", "osc"):
        signer = Signer(key, "bench", counter=0)
        poses = motion.joints[np.arange(frames) % motion.n_frames]
        signed = [encode(kind, 1.0 + k * 1e-3, poses[k], signer=signer) for k in range(frames)]
        plain = [encode(kind, 1.0 + k * 1e-3, poses[k]) for k in range(frames)]
        auth = Authenticator(key)
        t0 = time.perf_counter()
        for data in signed:
            auth.check(kind, data)
        verify = time.perf_counter() - t0
        if kind == "udp":
            t0 = time.perf_counter()
            for data in plain:
                parse_json_frame(data)
        else:
            from pythonosc.osc_message import OscMessage

            from dronecine.motion.live import parse_osc_frame

            t0 = time.perf_counter()
            for data in plain:
                m = OscMessage(data)
                parse_osc_frame(m.address, tuple(m.params))
        parse = time.perf_counter() - t0
        from dronecine.auth import osc_unsigned, split_json
        from dronecine.auth import verify as verify_mac

        pairs = [(split_json(d) if kind == "udp" else osc_unsigned(d)) for d in signed]
        t0 = time.perf_counter()
        for pair in pairs:
            assert pair is not None
            verify_mac(key, pair[0], pair[1])
        mac_only = time.perf_counter() - t0
        out["json" if kind == "udp" else "osc"] = {"verify_us": verify / frames * 1e6, "parse_us": parse / frames * 1e6,
                                                   "hmac_us": mac_only / frames * 1e6}
    return out


TRACKED_METHODS = ("paper", "predictive", "rehearsed")


def tracking_figures(motion: Motion) -> dict:
    """How closely the flight follows the plan (``dronecine.tracking``): the orbit probe (±15° at
    0.25 Hz round the clip's first pose) and, per orbiting method on the clip, the flown azimuth's
    lag behind its plan state and the viewpoint error each scores."""
    from dronecine.tracking import plan_lag, probe

    return {"probe": probe(motion, 15.0, 0.25), **{m: plan_lag(motion, m) for m in TRACKED_METHODS}}


def crew_step_times(motion: Motion, vehicles: tuple[str, ...] = ("point-mass", "quadrotor")) -> dict:
    """A crew's cost per 120 Hz step (every drone stepped, the crew's guards, the editor's sheet
    not included) against one drone's, flown in the same run, per vehicle."""
    from dronecine.episode import run_crew

    out: dict = {}
    for vehicle in vehicles:
        cfg = replace(EpisodeConfig(), vehicle=vehicle, method="paper")
        row: dict[str, dict[str, float]] = {}
        for n in (1, 2, 3):
            t0 = time.perf_counter()
            recs = run_crew(motion, cfg, n)
            wall = time.perf_counter() - t0
            row[str(n)] = {"wall_s": wall, "us_per_step": wall / recs[0].sim_steps * 1e6}
        for key in ("2", "3"):
            row[key]["x_one_drone"] = row[key]["us_per_step"] / row["1"]["us_per_step"]
        out[vehicle] = row
    return out


def loop_figures(motion: Motion) -> dict:
    """The loop's cost per part per step (:mod:`dronecine.loop_cost`): the point-mass episode's at
    the top (``loop.<part>_us_per_step``), a crew of two's under ``crew_of_two``, and the same for
    the fast quadrotor under ``quadrotor``."""
    from dronecine.loop_cost import loop_cost

    def both(vehicle: str) -> dict:
        return {**loop_cost(motion, vehicle, 1), "crew_of_two": loop_cost(motion, vehicle, 2)}

    return {**both("point-mass"), "quadrotor": both("quadrotor")}


def run_benchmark(motion: Motion) -> dict:
    result: dict = {"clip": motion.name, "duration_s": motion.duration, "planning_cycle_ms": {}, "episode": {}}
    for method in PLANNERS:
        dt = planning_cycle_times(motion, method)
        result["planning_cycle_ms"][method] = {"median": float(np.median(dt) * 1e3),
                                               "p95": float(np.percentile(dt, 95) * 1e3)}
    result["plan_offline"] = plan_offline_time(motion)
    result["vision"] = vision_stage_times(motion)
    result["couple_map"] = couple_map_times(motion)
    result["stream_auth"] = verify_times(motion)
    for vehicle in VEHICLES:
        cfg = replace(EpisodeConfig(), vehicle=vehicle, method="paper")
        t0 = time.perf_counter()
        rec = run_episode(motion, cfg)
        wall = time.perf_counter() - t0
        result["episode"][vehicle] = {"wall_s": wall, "x_real_time": motion.duration / wall,
                                      "sim_steps": rec.sim_steps, "us_per_step": wall / rec.sim_steps * 1e6}
    result["crew"] = crew_step_times(motion)
    result["loop"] = loop_figures(motion)
    result["agreement"] = agreement(motion)
    result["tracking"] = tracking_figures(motion)
    _print(result)
    return result


def _print(result: dict) -> None:
    from rich.table import Table

    t = Table(title=f"Planning cycle — {result['clip']}")
    t.add_column("method")
    t.add_column("median (ms)", justify="right")
    t.add_column("95th pct (ms)", justify="right")
    for m, v in result["planning_cycle_ms"].items():
        t.add_row(m, f"{v['median']:.3f}", f"{v['p95']:.3f}")
    console.print(t)
    po = result["plan_offline"]
    console.print(f"plan-offline of a {po['clip_s']:.1f} s take: {po['wall_s']:.2f} s")
    cm = result["couple_map"]
    console.print(f"couple quality map q_P ({cm['azimuths']} azimuths, two performers): "
                  f"{cm['q_P_ms_per_frame']:.1f} ms per frame, of which the occlusion test "
                  f"{cm['occlusion_ms_per_frame']:.1f} ms")
    sa = result["stream_auth"]
    console.print("signed skeleton datagram, the whole check (HMAC, replay, the signed part's parse) / the HMAC alone: "
                  + ", ".join(f"{k} {sa[k]['verify_us']:.1f} / {sa[k]['hmac_us']:.1f} µs (an unsigned frame's parse "
                              f"{sa[k]['parse_us']:.1f} µs)" for k in ("json", "osc")))
    v = result["vision"]
    t = Table(title=f"Rendering and vision detection, {v['size']}, one thread, {v['frames']} frames")
    t.add_column("stage")
    t.add_column("ms / frame", justify="right")
    for k in ("render", "homography", "differencing_and_mask", "detect_total"):
        t.add_row(k.replace("_", " "), f"{v[k]:.2f}")
    t.add_row("frames per second (render + detect)", f"{v['fps_render_plus_detect']:.1f}")
    console.print(t)
    t = Table(title=f"Episode simulation — {result['clip']} ({result['duration_s']:.1f} s), method paper")
    for col in ("vehicle", "wall (s)", "x real time", "µs / step"):
        t.add_column(col, justify="right" if col != "vehicle" else "left")
    for v, r in result["episode"].items():
        t.add_row(v, f"{r['wall_s']:.2f}", f"{r['x_real_time']:.1f}", f"{r['us_per_step']:.0f}")
    console.print(t)
    t = Table(title=f"A crew's step — {result['clip']}, method paper (µs per 120 Hz step; × one drone's)")
    for col in ("vehicle", "1 drone", "2 drones", "3 drones"):
        t.add_column(col, justify="right" if col != "vehicle" else "left")
    for v, r in result["crew"].items():
        t.add_row(v, f"{r['1']['us_per_step']:.0f}", f"{r['2']['us_per_step']:.0f} ({r['2']['x_one_drone']:.2f}×)",
                  f"{r['3']['us_per_step']:.0f} ({r['3']['x_one_drone']:.2f}×)")
    console.print(t)
    from dronecine.loop_cost import PARTS

    t = Table(title=f"The loop's cost per part — {result['clip']}, method paper (µs per 120 Hz step)")
    for col in ("part", "point mass", "point mass, 2 drones", "quadrotor", "quadrotor, 2 drones"):
        t.add_column(col, justify="right" if col != "part" else "left")
    lp = result["loop"]
    runs = (lp, lp["crew_of_two"], lp["quadrotor"], lp["quadrotor"]["crew_of_two"])
    for part in PARTS:
        t.add_row(part, *(f"{r[f'{part}_us_per_step']:.0f}" for r in runs))
    t.add_row("the step, untimed", *(f"{r['step_us']:.0f}" for r in runs))
    console.print(t)
    a = result["agreement"]
    console.print(f"fast quadrotor vs RotorPy's integration (closed loop, no wind): position RMS "
                  f"{a['position_rms_m'] * 1000:.2f} mm, max {a['position_max_m'] * 1000:.2f} mm; viewpoint error "
                  + " vs ".join(f"{v:.2f}°" for v in a["viewpoint_error_deg"].values()))
    tr = result["tracking"]
    pr = tr["probe"]
    console.print(f"orbit probe ±{pr['amplitude_deg']:g}° at {pr['frequency_hz']:g} Hz: flown ±{pr['swing_deg']:.1f}°, "
                  f"{pr['late_s']:.2f} s late, {pr['residual_deg']:.2f}° apart after that, at {pr['distance_m']:.2f} m")
    t = Table(title=f"Flown against the plan — {result['clip']}")
    for col in ("method", "lag (s)", "|flown − plan| (°)", "viewpoint error flown / plan (°)"):
        t.add_column(col, justify="right" if col != "method" else "left")
    for m in TRACKED_METHODS:
        r = tr[m]
        t.add_row(m, f"{r['lag_s']:.2f}", f"{r['gap_deg']:.1f}",
                  f"{r['flown_error_deg']:.1f} / {r['plan_error_deg']:.1f}")
    console.print(t)


def live_latency(motion: Motion, seconds: float = 60.0, method: str = "paper") -> dict:
    """Fly ``seconds`` of ``motion`` (played there and back) on PX4 SITL in real time, through the
    live path (the clip streamed as JSON-lines datagrams to the receiver), and read the flight log:
    stream-to-setpoint latency, setpoint rate, time in OFFBOARD and the true clearance."""
    import tempfile

    from dronecine.config import FlightConfig
    from dronecine.live.flightlog import live_figures, read_flight_log
    from dronecine.metrics import frame_metrics, summarize
    from dronecine.sitl_episode import run_px4_episode

    clip = there_and_back(motion, seconds)
    cfg = replace(EpisodeConfig(), method=method, px4_speed=1.0)
    flight = FlightConfig(duration_s=seconds, takeoff=True, at_end="land", clock="wall")
    with tempfile.TemporaryDirectory(prefix="dronecine-bench-") as log_dir:
        with console.status(f"flying {seconds:g} s of {motion.name} on PX4 SITL (real time) …"):
            rec = run_px4_episode(clip, cfg, flight=flight, log_dir=log_dir)
        log = read_flight_log(log_dir)
    figures = live_figures(log)
    summary = summarize(rec, frame_metrics(rec, clip))
    out = {"clip": motion.name, "seconds": seconds, "method": method,
           **{k: figures[k] for k in ("stream_to_setpoint_latency_ms", "setpoint_rate_hz", "offboard_fraction",
                                      "control_mode", "truth_source", "filming_s")},
           "clearance_min_m": summary.clearance_min_m}
    lat = out["stream_to_setpoint_latency_ms"] or {"median": float("nan"), "p95": float("nan"), "samples": 0}
    console.print(f"live path on PX4 SITL, {out['filming_s']:.1f} s filmed with {method}: skeleton datagram → next "
                  f"setpoint median {lat['median']:.1f} ms, 95th pct {lat['p95']:.1f} ms ({lat['samples']} frames); "
                  f"setpoints {out['setpoint_rate_hz']:.1f} Hz, {out['control_mode']} "
                  f"{100 * out['offboard_fraction']:.0f} % of the time, true clearance "
                  f"≥ {out['clearance_min_m']:.2f} m")
    return out
