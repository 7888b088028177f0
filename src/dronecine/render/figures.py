"""Matplotlib figures in the style of the paper (Agg backend, PNG files).

* :func:`top_view` — Fig. 10a: subject path, camera path, camera headings, optimal viewpoints.
* :func:`quality_curves` — Fig. 5: normalized q_p and q_v over the azimuth at one instant.
* :func:`quality_map` — Fig. 7: the active quality map over time and azimuth with the action
  regions and the chosen waypoints.
* :func:`error_distributions` — Figs. 11-12: histograms of screen-space and viewpoint errors.
* :func:`azimuth_tracks` — Fig. 7 style: the quality map with several azimuth tracks over it
  (methods, the offline limit).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dronecine.camera.renderer import CENTRE_MARK_BGR, suit  # noqa: E402
from dronecine.files import atomic_path  # noqa: E402
from dronecine.metrics import FrameMetrics  # noqa: E402
from dronecine.records import Recording  # noqa: E402
from dronecine.viewpoint import QualityMaps  # noqa: E402


def save_figure(fig, path: str | Path) -> None:
    """Write ``fig`` as a PNG at ``path`` (the file appears complete or not at all) and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def suit_colour(k: int) -> tuple[float, float, float]:
    """Performer ``k``'s suit colour (the footage's) as matplotlib RGB."""
    b, g, r = suit(k)
    return (r / 255.0, g / 255.0, b / 255.0)


CENTRE_MARK = tuple(v / 255.0 for v in CENTRE_MARK_BGR[::-1])  # matplotlib RGB of the filmed centre's mark


def group_word(performers: int) -> str:
    """What the filmed performers are called: "couple" for two, "group" for more."""
    return "couple" if performers == 2 else "group"


def top_view(rec: Recording, fm: FrameMetrics, path: str | Path, every: float = 0.5) -> None:
    c = fm.subject_centroid
    radius = rec.config.circle.radius
    fig, ax = plt.subplots(figsize=(7, 7))
    performers = fm.performer_centroids.shape[1]
    if performers > 1:  # every performer in the footage's colours, the filmed centre in green
        for k in range(performers):
            p = fm.performer_centroids[:, k]
            ax.plot(p[:, 0], p[:, 1], color=suit_colour(k), lw=1.6, label="lead" if k == 0 else f"performer {k + 1}")
            ax.scatter(p[-1, 0], p[-1, 1], s=30, color=suit_colour(k), zorder=3)
    ax.plot(c[:, 0], c[:, 1], color=CENTRE_MARK, lw=2,
            label=f"{group_word(performers)} centroid" if fm.couple else "subject centroid")
    ax.plot(rec.position[:, 0], rec.position[:, 1], color="black", lw=1.2, label="camera path (true)")
    ax.plot(rec.position_est[:, 0], rec.position_est[:, 1], color="gray", lw=0.8, ls=":",
            label="camera path (estimated)")
    step = max(1, int(round(every / np.median(np.diff(rec.t)))))
    idx = np.arange(0, len(rec.t), step)
    ax.quiver(rec.position[idx, 0], rec.position[idx, 1], np.cos(rec.yaw[idx]), np.sin(rec.yaw[idx]),
              angles="xy", scale=14, width=0.004, color="tab:blue", label="camera heading")
    opt = fm.maps.optimal_mask()
    for i in idx:
        az = np.radians(fm.maps.azimuths_deg[opt[i]])
        ax.scatter(c[i, 0] + radius * np.cos(az), c[i, 1] + radius * np.sin(az), s=14, facecolors="none",
                   edgecolors="tab:red", lw=0.8)
    ax.scatter([], [], s=14, facecolors="none", edgecolors="tab:red", label="optimal viewpoints")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"Top view — {rec.clip}, method {rec.method}"
                 + (f", filming the {group_word(performers)} (occluded {100 * fm.occluded.mean():.1f} %)"
                    if fm.couple else ""))
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    save_figure(fig, path)


def quality_curves(fm: FrameMetrics, index: int, path: str | Path) -> None:
    maps = fm.maps
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot(maps.azimuths_deg, maps.q_p[index], label="projection area $q_p$")
    ax.plot(maps.azimuths_deg, maps.q_v[index], label="velocity perpendicular $q_v$")
    ax.axvline(fm.theta_deg[index], color="black", ls="--", lw=1, label="camera azimuth")
    state = "moving" if maps.moving[index] else "still"
    ax.set_title(f"Viewpoint quality at t = {maps.times[index]:.2f} s "
                 f"(speed {maps.speed[index]:.2f} m/s, {state})")
    ax.set_xlabel("camera azimuth θ (deg)")
    ax.set_ylabel("normalized quality")
    ax.set_xlim(0, 360)
    ax.set_ylim(-0.02, 1.05)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def quality_map(rec: Recording, fm: FrameMetrics, path: str | Path) -> None:
    maps = fm.maps
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.imshow(maps.active.T, origin="lower", aspect="auto", cmap="viridis",
              extent=(maps.times[0], maps.times[-1], 0, 360))
    ax.plot(rec.t, fm.theta_deg, ".", ms=1.5, color="white", label="camera azimuth (true)")
    plans = [p for p in rec.plans if "region_lo_deg" in p.info]
    if plans:
        t = np.array([p.t for p in plans])
        lo = np.array([p.info["region_lo_deg"] for p in plans]) % 360
        hi = lo + np.array([p.info["region_hi_deg"] - p.info["region_lo_deg"] for p in plans])
        ax.vlines(t, lo, np.minimum(hi, 360), color="orange", lw=2, alpha=0.8, label="action region")
        ax.scatter(t, np.array([p.info["waypoint_deg"] for p in plans]) % 360, s=10, color="red", zorder=3,
                   label="waypoint")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("azimuth (deg)")
    ax.set_ylim(0, 360)
    group = group_word(fm.performer_centroids.shape[1])
    ax.set_title(f"Active viewpoint quality of the {group} ($q_P$ still, $q_v$ moving; yellow = high)" if fm.couple
                 else "Active viewpoint quality over time (yellow = high)")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    save_figure(fig, path)


def azimuth_tracks(maps: QualityMaps, tracks: dict[str, tuple[np.ndarray, np.ndarray]], path: str | Path,
                   title: str = "") -> None:
    """The active quality map over time and azimuth, with each ``name: (t, azimuth_deg)`` track
    drawn over it (wrapped to 0..360, broken where it wraps)."""
    fig, ax = plt.subplots(figsize=(10, 4.2))
    ax.imshow(maps.active.T, origin="lower", aspect="auto", cmap="viridis",
              extent=(maps.times[0], maps.times[-1], 0, 360))
    colours = ["white", "tab:red", "tab:orange", "magenta", "cyan", "black"]
    for k, (name, (t, az)) in enumerate(tracks.items()):
        a = np.asarray(az, dtype=float) % 360.0
        a = np.where(np.abs(np.diff(a, prepend=a[0])) > 180.0, np.nan, a)  # no line across the wrap
        ax.plot(t, a, lw=1.6 if k == 0 else 1.1, color=colours[k % len(colours)], label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("azimuth (deg)")
    ax.set_ylim(0, 360)
    ax.set_title(title or "Active viewpoint quality over time (yellow = high)")
    ax.legend(fontsize=8, loc="upper right", framealpha=0.6)
    fig.tight_layout()
    save_figure(fig, path)


def methods_plane(result: dict, path: str | Path) -> None:
    """Every method of an evaluation on the plane of viewpoint error against the reference's
    mean squared jerk (lower left is better), with the offline limit's viewpoint error."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, s in result["methods"].items():
        ax.scatter(s["viewpoint_error_deg"], s["reference_jerk_sq"], s=40, zorder=3)
        ax.annotate(name, (s["viewpoint_error_deg"], s["reference_jerk_sq"]), textcoords="offset points",
                    xytext=(5, 4), fontsize=8)
    if "offline_limit" in result:
        ax.axvline(result["offline_limit"]["viewpoint_error_deg"], color="tab:green", ls="--", lw=1,
                   label=f"offline limit {result['offline_limit']['viewpoint_error_deg']:.1f}°")
        ax.legend(fontsize=8, loc="upper right")
    ax.set_xlabel("viewpoint error (deg)")
    ax.set_ylabel("reference jerk² (m²/s⁶)")
    ax.set_title(f"Methods on {len({r['clip'] for r in result['clips']})} clips, seed {result['config']['seed']}")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def error_distributions(fm: FrameMetrics, path: str | Path, label: str = "") -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    axes[0].hist(fm.screen_error_ratio, bins=np.linspace(0, 0.5, 26), color="tab:blue")
    axes[0].set_xlabel("screen-space error ratio")
    axes[0].set_ylabel("frames")
    axes[0].set_title(f"Visual composition (mean {fm.screen_error_ratio.mean():.3f})")
    axes[1].hist(fm.viewpoint_error_deg, bins=np.arange(0, 91, 5), color="tab:orange")
    axes[1].set_xlabel("viewpoint error (deg)")
    axes[1].set_title(f"Viewpoint quality (mean {fm.viewpoint_error_deg.mean():.1f}°)")
    for ax in axes:
        ax.grid(alpha=0.3)
    if label:
        fig.suptitle(label)
    fig.tight_layout()
    save_figure(fig, path)


def safety(rec: Recording, fm: FrameMetrics, path: str | Path) -> None:
    """Clearance to the nearest joint by truth over time, against the safe distance and the
    breach line; and how far the drone's idea of the subject's relative position was off (the
    camera-fused estimate) against the navigation estimate alone."""
    safety_cfg = rec.config.safety
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.2), sharex=True)
    ax = axes[0]
    ax.plot(rec.t, fm.clearance, color="black", lw=1.2, label="clearance to the nearest joint (truth, 3D)")
    ax.axhline(safety_cfg.safe_distance, color="tab:orange", ls="--", lw=1,
               label=f"safe distance {safety_cfg.safe_distance:g} m")
    ax.axhline(safety_cfg.breach_clearance, color="tab:red", lw=1, label=f"breach {safety_cfg.breach_clearance:g} m")
    ax.set_ylim(0, max(3.5, float(fm.clearance.max()) + 0.2))
    ax.set_ylabel("m")
    ax.set_title(f"Safety — {rec.clip}, method {rec.method}: minimum clearance {rec.clearance_min:.2f} m")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    ax = axes[1]
    nav = rec.position_est - rec.position  # the navigation error: where the drone thinks it is, less the truth
    ax.plot(rec.t, np.hypot(nav[:, 0], nav[:, 1]), color="tab:gray", lw=1, label="navigation estimate alone")
    rel = rec.subject_offset - nav
    ax.plot(rec.t, np.hypot(rel[:, 0], rel[:, 1]), color="tab:blue", lw=1.2, label="with the camera fused in")
    lost = ~rec.fused
    if lost.any():
        ax.fill_between(rec.t, 0, 1, where=lost, transform=ax.get_xaxis_transform(), color="tab:red", alpha=0.15,
                        label="not camera-fused")
    ax.set_ylabel("relative error (m)")
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def pareto_plot(result: dict, path: str | Path) -> None:
    """``dronecine sweep``: every setting's viewpoint error against its reference jerk and its screen
    error, the Pareto-optimal ones ringed and joined."""
    rows = result["rows"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    colours = dict(zip(methods, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    for ax, key, label in ((axes[0], "reference_jerk_sq", "reference jerk² (m²/s⁶): the method's own smoothness"),
                           (axes[1], "screen_error_ratio", "screen-space error ratio")):
        for method in methods:
            pts = [r for r in rows if r["method"] == method]
            ax.scatter([r[key] for r in pts], [r["viewpoint_error_deg"] for r in pts], s=28, color=colours[method],
                       label=method)
            for r in pts:
                text = " ".join(f"{k}={v:g}" for k, v in r["settings"].items())
                ax.annotate(text, (r[key], r["viewpoint_error_deg"]), fontsize=6, xytext=(3, 3),
                            textcoords="offset points")
        front = sorted((r for r in rows if r[f"pareto_{key}"]), key=lambda r: r[key])
        ax.plot([r[key] for r in front], [r["viewpoint_error_deg"] for r in front], color="black", lw=0.8, ls="--")
        ax.scatter([r[key] for r in front], [r["viewpoint_error_deg"] for r in front], s=90, facecolors="none",
                   edgecolors="black", lw=1, label="Pareto front")
        ax.set_xlabel(label)
        ax.set_ylabel("viewpoint error (deg)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle(f"dronecine sweep — {len(result['clips'])} clips × seeds {result['seeds']}")
    fig.tight_layout()
    save_figure(fig, path)


def identified_figure(t: np.ndarray, sp_position: np.ndarray, position: np.ndarray, model_position: np.ndarray,
                      sp_yaw: np.ndarray, yaw: np.ndarray, model_yaw: np.ndarray, path: str | Path,
                      title: str = "") -> None:
    """``dronecine identify``: the autopilot's flight against the identified model's replay of the
    same setpoints (x, y, height and heading over time)."""
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    for ax, k, label in zip(axes[:3], range(3), ("x (m)", "y (m)", "height (m)"), strict=True):
        ax.plot(t, sp_position[:, k], color="0.6", lw=1, label="setpoint")
        ax.plot(t, position[:, k], color="tab:blue", lw=1.4, label="autopilot (its estimate)")
        ax.plot(t, model_position[:, k], color="tab:orange", lw=1.2, ls="--", label="identified model")
        ax.set_ylabel(label)
    unwrap = np.degrees(np.unwrap(np.stack([sp_yaw, yaw, model_yaw]), axis=1))
    axes[3].plot(t, unwrap[0], color="0.6", lw=1)
    axes[3].plot(t, unwrap[1], color="tab:blue", lw=1.4)
    axes[3].plot(t, unwrap[2], color="tab:orange", lw=1.2, ls="--")
    axes[3].set_ylabel("heading (deg)")
    axes[3].set_xlabel("time (s)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"identified closed loop{': ' + title if title else ''}")
    save_figure(fig, path)


def loop_cost_figure(loop: dict, path: str | Path) -> None:
    """``dronecine bench --loop-figure``: each part's µs per step, stacked, for one drone and a crew
    of two, on the point mass and the quadrotor (``bench``'s ``loop``)."""
    runs = (("point mass", loop), ("point mass, 2 drones", loop["crew_of_two"]),
            ("quadrotor", loop["quadrotor"]), ("quadrotor, 2 drones", loop["quadrotor"]["crew_of_two"]))
    fig, ax = plt.subplots(figsize=(8, 4.6))
    bottom = np.zeros(len(runs))
    parts = [k[:-len("_us_per_step")] for k in loop if k.endswith("_us_per_step")]  # in the loop's order
    for part in parts:
        values = np.array([r[f"{part}_us_per_step"] for _, r in runs])
        ax.bar([name for name, _ in runs], values, bottom=bottom, label=part)
        bottom += values
    ax.scatter([name for name, _ in runs], [r["step_us"] for _, r in runs], color="black", zorder=3, marker="_",
               s=400, label="the step, untimed")
    ax.set_ylabel("µs per 120 Hz step")
    ax.set_title("Where a step of the loop goes (method paper)")
    ax.legend(fontsize=8, ncol=2)
    ax.grid(axis="y", alpha=0.3)
    save_figure(fig, path)
