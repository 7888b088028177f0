"""The films of an episode: the drone's camera view (``footage.mp4``) and, in the style of the
paper's Fig. 10, a top view beside the camera view with time, method and both errors
(``overview.mp4``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from dronecine.camera.renderer import CENTRE_MARK_BGR, CameraPose, CameraRenderer, render_size, suit
from dronecine.metrics import FrameMetrics
from dronecine.records import Recording
from dronecine.render.video import video_writer
from dronecine.skeleton import Motion, Take

DEFAULT_SIZE = (640, 360)


class TopView:
    """A square map of the episode (metres -> pixels), drawn with OpenCV."""

    def __init__(self, rec: Recording, size: int, radius: float, centre: np.ndarray | None = None,
                 performers: np.ndarray | None = None) -> None:
        c = rec.centroid if centre is None else centre
        pts = np.concatenate([c[:, :2], rec.position[:, :2]])
        lo, hi = pts.min(axis=0) - radius * 0.6, pts.max(axis=0) + radius * 0.6
        span = float(max(hi - lo)) or 1.0
        self.center = (lo + hi) / 2
        self.scale = size / span
        self.size = size
        self.radius = radius
        self.subject = self.px(c[:, :2])
        self.camera = self.px(rec.position[:, :2])
        base = np.full((size, size, 3), 250, np.uint8)
        for k in range(-20, 21):  # 1 m grid
            for axis in (0, 1):
                a = np.array([k, -20.0]) if axis == 0 else np.array([-20.0, k])
                b = np.array([k, 20.0]) if axis == 0 else np.array([20.0, k])
                off = np.round(self.center).astype(float)
                p, q = self.px(np.stack([a + off, b + off]))
                cv2.line(base, tuple(p), tuple(q), (232, 232, 232), 1)
        cv2.polylines(base, [self.subject.reshape(-1, 1, 2)], False, (60, 160, 60), 2, cv2.LINE_AA)
        # a take's performers (N, K, 3), each drawn where it is in its suit's colour
        self.performers = None if performers is None or performers.shape[1] < 2 else self.px(performers[..., :2])
        self.base = base

    def px(self, xy: np.ndarray) -> np.ndarray:
        rel = (np.asarray(xy) - self.center) * self.scale
        return np.stack([self.size / 2 + rel[..., 0], self.size / 2 - rel[..., 1]], axis=-1).round().astype(np.int32)

    def frame(self, i: int, yaw: float, optimal_deg: np.ndarray, c_xy: np.ndarray) -> np.ndarray:
        img = self.base.copy()
        cv2.polylines(img, [self.camera[: i + 1].reshape(-1, 1, 2)], False, (30, 30, 30), 1, cv2.LINE_AA)
        for az in np.radians(optimal_deg):
            for a in (az, az + np.pi):  # the metric counts a view and its opposite alike
                p = self.px(c_xy + self.radius * np.array([np.cos(a), np.sin(a)]))
                cv2.circle(img, tuple(p), 5, (40, 40, 220), 1, cv2.LINE_AA)
        cam = self.camera[i]
        tip = self.px(self.center + (cam - self.size / 2) * np.array([1, -1]) / self.scale
                      + 0.6 * np.array([np.cos(yaw), np.sin(yaw)]))
        cv2.arrowedLine(img, tuple(cam), tuple(tip), (200, 90, 20), 2, cv2.LINE_AA, tipLength=0.3)
        cv2.circle(img, tuple(self.subject[i]), 5, CENTRE_MARK_BGR, -1, cv2.LINE_AA)
        if self.performers is not None:
            for k, p in enumerate(self.performers[i]):
                cv2.circle(img, tuple(p), 7, tuple(int(v) for v in suit(k)), -1, cv2.LINE_AA)
        return img


def _text(img: np.ndarray, lines: list[str]) -> None:
    """White text on a translucent dark box in the top-left corner."""
    font, scale = cv2.FONT_HERSHEY_SIMPLEX, 0.45
    width = max(cv2.getTextSize(line, font, scale, 1)[0][0] for line in lines)
    box = img[: 10 + 18 * len(lines), : width + 16]
    box[:] = (box * 0.45).astype(np.uint8)
    for k, line in enumerate(lines):
        cv2.putText(img, line, (8, 18 + 18 * k), font, scale, (255, 255, 255), 1, cv2.LINE_AA)


def write_films(rec: Recording, fm: FrameMetrics, motion: Motion | Take, out_dir: str | Path,
                size: tuple[int, int] = DEFAULT_SIZE) -> None:
    """Render ``footage.mp4`` and ``overview.mp4`` at the camera rate into ``out_dir``: every
    performer of a take in the footage, each in its own suit."""
    w, h = size
    renderer = CameraRenderer(render_size(w, h, rec.config.intrinsics.hfov_deg))
    top = TopView(rec, h, rec.config.circle.radius, fm.subject_centroid, fm.performer_centroids)
    bodies = motion.fused if isinstance(motion, Take) else motion.joints
    fps = 1.0 / float(np.median(np.diff(rec.t)))
    opt = fm.maps.optimal_mask()
    out = Path(out_dir)
    with video_writer(out / "footage.mp4", w, h, fps) as footage, \
            video_writer(out / "overview.mp4", w + h, h, fps) as overview:
        for i in range(len(rec.t)):
            joints = bodies[rec.frame_index[i]]
            img, _ = renderer.render(joints, CameraPose(rec.position[i], float(rec.yaw[i]), float(rec.pitch[i])))
            footage(img)
            panel = top.frame(i, float(rec.yaw[i]), fm.maps.azimuths_deg[opt[i]], fm.subject_centroid[i, :2])
            view = img.copy()
            _text(view, [f"t = {rec.t[i]:5.2f} s   method {rec.method}",
                         f"viewpoint error {fm.viewpoint_error_deg[i]:4.1f} deg",
                         f"screen error {fm.screen_error_ratio[i]:.3f}" + ("  LOST" if fm.lost[i] else "")]
                  + ([f"occluded {100 * fm.occluded[i]:4.1f} %" + ("" if fm.both_framed[i] else "  CUT")]
                     if fm.performer_centroids.shape[1] > 1 else []))
            overview(np.concatenate([panel, view], axis=1))
