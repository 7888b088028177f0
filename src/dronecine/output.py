"""Results as files: metrics JSON and the per-frame trajectory CSV of ``dronecine film``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from dronecine.files import atomic_output
from dronecine.metrics import FrameMetrics
from dronecine.records import Recording

TRAJECTORY_COLUMNS: tuple[str, ...] = (
    "t", "x", "y", "z", "x_est", "y_est", "z_est", "yaw_deg", "yaw_cmd_deg", "gimbal_pitch_deg",
    "centroid_x", "centroid_y", "centroid_z", "azimuth_deg", "moving", "optimal_viewpoints_deg",
    "viewpoint_error_deg", "screen_error_ratio", "lost", "quality_ratio", "clearance_m", "relative_fused",
    # v3 (spec section 9): the share of all performers' joints hidden, whether all of them are in
    # the image, and the couple centroid (a solo take's: its subject's); clearance_m is to anyone
    "occluded_fraction", "both_framed", "couple_x", "couple_y", "couple_z",
)


def write_trajectory_csv(rec: Recording, fm: FrameMetrics, path: str | Path) -> None:
    c = rec.centroid
    opt = fm.maps.optimal_mask()
    with atomic_output(path) as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(TRAJECTORY_COLUMNS)
        for i in range(len(rec.t)):
            optimal = " ".join(f"{a:g}" for a in fm.maps.azimuths_deg[opt[i]])
            w.writerow([
                f"{rec.t[i]:.4f}", *(f"{v:.4f}" for v in rec.position[i]), *(f"{v:.4f}" for v in rec.position_est[i]),
                f"{np.degrees(rec.yaw[i]):.3f}", f"{np.degrees(rec.yaw_cmd[i]):.3f}",
                f"{np.degrees(rec.pitch[i]):.3f}", *(f"{v:.4f}" for v in c[i]), f"{fm.theta_deg[i]:.3f}",
                int(fm.maps.moving[i]), optimal, f"{fm.viewpoint_error_deg[i]:.3f}",
                f"{fm.screen_error_ratio[i]:.5f}", int(fm.lost[i]), f"{fm.quality_ratio[i]:.4f}",
                f"{fm.clearance[i]:.4f}", int(rec.fused[i]), f"{fm.occluded[i]:.4f}", int(fm.both_framed[i]),
                *(f"{v:.4f}" for v in fm.couple_centroid[i]),
            ])


def write_json(data: dict, path: str | Path) -> None:
    with atomic_output(path) as fh:
        json.dump(data, fh, indent=2)
        fh.write("\n")
