"""What a director looks at after a crew's take (spec v4 section 10): the top view with every
drone and the programme's shots coloured by camera (``crew_topview.png``), and the videos: each
camera's footage (``drone_K/footage.mp4``), the live cut (``program.mp4``), the offline edit
(``edit.mp4``) and every camera tiled with the live one marked, as a vision mixer shows them
(``multiview.mp4``). Each camera's frame is rendered once and goes to every video it is in; the
other drones are drawn where they are (a dark disc of the airframe's size), so a drone in view is
seen as the metric counts it."""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dronecine.camera.renderer import CameraPose, CameraRenderer, render_size  # noqa: E402
from dronecine.editing import CameraSheet  # noqa: E402
from dronecine.records import Recording  # noqa: E402
from dronecine.render.figures import save_figure  # noqa: E402
from dronecine.render.video import video_writer  # noqa: E402
from dronecine.skeleton import Motion, Take  # noqa: E402

DRONE_COLOURS = ("tab:blue", "tab:orange", "tab:purple")
DRONE_BGR = ((180, 119, 31), (14, 127, 255), (189, 103, 148))  # the same colours for OpenCV
DRONE_DIAMETER_M = 0.35  # drawn size of another drone in a camera's image
LIVE_BGR = (40, 40, 230)


def crew_top_view(recs: list[Recording], sheet: CameraSheet, cut: np.ndarray, edit: np.ndarray,
                  subject_xy: np.ndarray, path: str | Path) -> None:
    """Every drone's true path in its colour round the subject's, and below, the cut and the edit
    as strips of shots coloured by camera, with each camera's viewpoint error over time."""
    fig = plt.figure(figsize=(8, 10))
    ax = fig.add_axes((0.1, 0.38, 0.85, 0.58))
    ax.plot(subject_xy[:, 0], subject_xy[:, 1], color="tab:green", lw=2, label="subject centroid")
    for k, rec in enumerate(recs):
        colour = DRONE_COLOURS[k % len(DRONE_COLOURS)]
        ax.plot(rec.position[:, 0], rec.position[:, 1], color=colour, lw=1.2, label=f"drone {k}")
        ax.scatter(rec.position[0, 0], rec.position[0, 1], s=40, marker="o", color=colour, zorder=3)
        # where this camera was live in the cut: its path drawn thick
        live = np.where(cut == k, 1.0, np.nan)
        ax.plot(rec.position[:, 0] * live, rec.position[:, 1] * live, color=colour, lw=4, alpha=0.6)
    ax.plot([], [], color="gray", lw=4, alpha=0.6, label="live in the cut")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"A crew of {len(recs)} — {recs[0].clip}, method {recs[0].method}")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    strip = fig.add_axes((0.1, 0.1, 0.85, 0.22))
    t = sheet.t
    for k in range(sheet.cameras):
        strip.plot(t, sheet.error_deg[k], color=DRONE_COLOURS[k % len(DRONE_COLOURS)], lw=0.9,
                   label=f"camera {k} viewpoint error")
    top = float(np.nanmax(sheet.error_deg)) if sheet.error_deg.size else 1.0
    for row, (name, programme) in enumerate((("cut", cut), ("edit", edit))):
        y0 = top * (1.05 + 0.12 * row)
        for k in range(sheet.cameras):
            on = programme == k
            strip.fill_between(t, y0, y0 + top * 0.1, where=on, step="mid",
                               color=DRONE_COLOURS[k % len(DRONE_COLOURS)], linewidth=0)
        strip.text(t[0] if len(t) else 0.0, y0 + top * 0.02, f" {name}", fontsize=8, va="bottom")
    strip.set_xlabel("t (s)")
    strip.set_ylabel("viewpoint error (deg)")
    strip.legend(loc="upper left", bbox_to_anchor=(0.0, -0.22), ncol=3, fontsize=7)
    save_figure(fig, path)


def _draw_drones(img: np.ndarray, renderer: CameraRenderer, pose: CameraPose, others: list[np.ndarray],
                 colours: list[tuple[int, int, int]]) -> None:
    """The other drones as dark discs ringed in their colour, where they project."""
    if not others:
        return
    uv, z = renderer.project(np.stack(others), pose)
    f = renderer.intr.focal_px
    for (u, v), depth, colour in zip(uv, z, colours, strict=True):
        if not (np.isfinite(u) and np.isfinite(v)) or depth <= 0.1:
            continue
        r = max(2, int(round(f * DRONE_DIAMETER_M / 2 / depth)))
        centre = (int(round(u)), int(round(v)))
        cv2.circle(img, centre, r, (30, 30, 30), -1, cv2.LINE_AA)
        cv2.circle(img, centre, r, colour, 2, cv2.LINE_AA)


def _label(img: np.ndarray, text: str, colour: tuple[int, int, int] = (255, 255, 255)) -> None:
    cv2.rectangle(img, (0, 0), (8 + 9 * len(text), 22), (0, 0, 0), -1)
    cv2.putText(img, text, (5, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)


def write_crew_films(recs: list[Recording], sheet: CameraSheet, cut: np.ndarray, edit: np.ndarray,
                     motion: Motion | Take, out_dir: str | Path, size: tuple[int, int] = (640, 360)) -> None:
    """``drone_K/footage.mp4`` for every camera, ``program.mp4`` (the cut), ``edit.mp4`` and
    ``multiview.mp4`` (the cameras tiled in a row at half size, the live one framed in red)."""
    w, h = size
    renderer = CameraRenderer(render_size(w, h, recs[0].config.intrinsics.hfov_deg))
    bodies = motion.fused if isinstance(motion, Take) else motion.joints
    fps = 1.0 / float(np.median(np.diff(sheet.t)))
    out = Path(out_dir)
    n = len(recs)
    tile_w, tile_h = (w // 2) // 2 * 2, (h // 2) // 2 * 2
    with ExitStack() as stack:
        footage = [stack.enter_context(video_writer(out / f"drone_{k}" / "footage.mp4", w, h, fps)) for k in range(n)]
        program = stack.enter_context(video_writer(out / "program.mp4", w, h, fps))
        edited = stack.enter_context(video_writer(out / "edit.mp4", w, h, fps))
        multiview = stack.enter_context(video_writer(out / "multiview.mp4", tile_w * n, tile_h, fps))
        for i in range(len(sheet.t)):
            frames = []
            for k, rec in enumerate(recs):
                pose = CameraPose(rec.position[i], float(rec.yaw[i]), float(rec.pitch[i]))
                img, _ = renderer.render(bodies[rec.frame_index[i]], pose)
                others = [r.position[i] for j, r in enumerate(recs) if j != k]
                _draw_drones(img, renderer, pose, others, [DRONE_BGR[j % 3] for j in range(n) if j != k])
                footage[k](img)
                frames.append(img)
            live, chosen = int(cut[i]), int(edit[i])
            shot = frames[live].copy()
            _label(shot, f"PROGRAM  camera {live}   t = {sheet.t[i]:5.2f} s   viewpoint error "
                         f"{sheet.error_deg[live, i]:4.1f} deg")
            program(shot)
            cutaway = frames[chosen].copy()
            _label(cutaway, f"EDIT  camera {chosen}   t = {sheet.t[i]:5.2f} s   viewpoint error "
                            f"{sheet.error_deg[chosen, i]:4.1f} deg")
            edited(cutaway)
            tiles = []
            for k, img in enumerate(frames):
                tile = cv2.resize(img, (tile_w, tile_h), interpolation=cv2.INTER_AREA)
                note = f"cam {k}  {sheet.error_deg[k, i]:4.1f} deg" + ("  DRONE IN VIEW" if sheet.in_view[k, i] else "")
                _label(tile, ("LIVE  " if k == live else "") + note, LIVE_BGR if k == live else (255, 255, 255))
                if k == live:
                    cv2.rectangle(tile, (1, 1), (tile_w - 2, tile_h - 2), LIVE_BGR, 4)
                tiles.append(tile)
            multiview(np.concatenate(tiles, axis=1))


__all__ = ["crew_top_view", "write_crew_films"]
