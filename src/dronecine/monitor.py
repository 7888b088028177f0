"""A camera's monitor: what the live editor knows of one camera at a camera frame.

A vision mixer's editor cuts on what the monitors show, never on the truth. Each drone of a crew
tells the editor, at its camera frames, from what it knows itself (:class:`Monitor`):

* its **viewpoint error**: the section-3 quality maps of the skeleton stream as it arrived (its
  history over the descriptor's window, sampled as :func:`~dronecine.viewpoint.quality_maps`
  samples a recording, so causal), read at the drone's azimuth round the subject by its own fused
  relative estimate (the joints moved into its navigation frame by the director's offset);
* whether the subject is **framed**: every joint of the filmed subject inside the image, seen from
  the drone's estimated pose, heading and commanded gimbal pitch;
* whether **another drone is in view**: a peer's position as the crew told it, projected the same
  way (at any range), counted in view within ``edit.in_view_margin_deg`` outside the image too
  (the crew's relative estimate is not the truth the programme is measured by).

The editor (:class:`~dronecine.editing.Cutter`) cuts on these; the programme is then measured by
truth (:func:`~dronecine.editing.crew_summary`). The live editor of a flight reads the monitors
from the crew board, the simulated one from the stage.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from dronecine.camera.pinhole import in_image, project
from dronecine.config import EpisodeConfig
from dronecine.records import Command, Observation
from dronecine.skeleton import centroid, frame_index_at
from dronecine.viewpoint import QualityMaps, quality_maps, viewpoint_error

HISTORY_SLACK_S = 0.2  # s kept beyond the descriptor's window (a late frame still finds its start)


@dataclass(frozen=True)
class MonitorReading:
    """One camera at one frame, by its drone's knowledge."""

    t: float
    error_deg: float
    framed: bool
    drone_in_view: bool

    @property
    def eligible(self) -> bool:
        """A cut may go to this camera: the subject framed and no other drone in view."""
        return self.framed and not self.drone_in_view


class StreamQuality:
    """The section-3 quality maps of one skeleton stream as it arrived, at its newest frame: its
    history over the descriptor's window, sampled as :func:`~dronecine.viewpoint.quality_maps`
    samples a recording. The maps are the stream's, not a camera's: the monitors of a crew that
    shares a stream share one (each reads it at its own azimuth), and it is computed once a frame."""

    def __init__(self, cfg: EpisodeConfig) -> None:
        self.circle, self.quality = cfg.circle, cfg.quality
        self._keep = cfg.quality.window_s + HISTORY_SLACK_S
        self._history: deque[tuple[float, np.ndarray]] = deque()  # (the frame's time, the filmed joints)
        self._last: tuple[float, QualityMaps] | None = None  # the newest frame's time and maps

    def maps(self, frame_t: float, joints: np.ndarray) -> QualityMaps:
        """The maps at the frame captured at ``frame_t`` (the filmed subject's ``joints``, a couple's
        ``(K, 13, 3)``), the history kept up to it."""
        h = self._history
        if not h or frame_t > h[-1][0] + 1e-9:
            h.append((frame_t, joints))
        while len(h) > 1 and h[1][0] <= frame_t - self._keep:
            h.popleft()
        if self._last is None or self._last[0] != frame_t:
            # the maps sample two frames of the history: the newest at frame_t and the one the
            # descriptor's window reaches back to (quality_maps' own sampling, the history's first
            # time its clamp); given only those two, it samples the same two
            times = np.array([x[0] for x in h])
            now = int(frame_index_at(times, frame_t))
            before = int(frame_index_at(times, max(frame_t - self.quality.window_s, float(times[0]))))
            pick = [before, now]
            self._last = (frame_t, quality_maps(np.array([frame_t]), times[pick], np.stack([h[k][1] for k in pick]),
                                                self.circle, self.quality, still_only=True))
        return self._last[1]


class Monitor:
    """One drone's monitor (see the module docstring); :meth:`read` at each of its camera frames.
    ``stream``: the stream's quality maps (a crew's monitors share one); its own by default."""

    def __init__(self, cfg: EpisodeConfig, stream: StreamQuality | None = None) -> None:
        self.intr = cfg.intrinsics
        self.stream = StreamQuality(cfg) if stream is None else stream
        # the image's half fields of view grown by the margin, as tangents (in view: inside both)
        m = math.radians(cfg.edit.in_view_margin_deg)
        self._tan_h = math.tan(min(math.radians(self.intr.hfov_deg) / 2 + m, math.pi / 2 - 1e-6))
        self._tan_v = math.tan(min(math.radians(self.intr.vfov_deg) / 2 + m, math.pi / 2 - 1e-6))

    def _subject(self, obs: Observation) -> np.ndarray:
        """The filmed subject's joints as the stream gave them: ``(13, 3)``, a couple's ``(K, 13, 3)``."""
        if obs.couple and obs.others is not None and len(obs.others):
            return np.concatenate([obs.joints[None], np.asarray(obs.others)], axis=0)
        return obs.joints

    def read(self, obs: Observation, cmd: Command) -> MonitorReading:
        """The camera at ``obs.t`` (``cmd``: the director's command of that step)."""
        frame_t = obs.t - obs.joints_age  # when the newest frame was captured
        joints = self._subject(obs)
        maps = self.stream.maps(frame_t, joints)
        seen = joints.reshape(-1, 3) + cmd.subject_offset  # the subject in this drone's navigation frame
        own = obs.own
        rel = own.position[:2] - centroid(seen)[:2]
        theta = math.degrees(math.atan2(rel[1], rel[0])) % 360.0
        error = float(viewpoint_error(np.array([theta]), maps.optimal_mask(), maps.azimuths_deg)[0])
        pos, yaw, pitch = own.position, float(own.yaw), float(cmd.gimbal_pitch)
        uv = project(seen, pos, yaw, pitch, self.intr)
        framed = bool(in_image(uv, self.intr).all())
        in_view = False
        if obs.peers:
            peers = np.array([p.position for p in obs.peers])
            uv = project(peers, pos, yaw, pitch, self.intr)
            (cx, cy), f = self.intr.center, self.intr.focal_px
            in_view = bool((np.isfinite(uv).all(axis=1) & (np.abs(uv[:, 0] - cx) <= f * self._tan_h)
                            & (np.abs(uv[:, 1] - cy) <= f * self._tan_v)).any())
        return MonitorReading(obs.t, error, framed, in_view)


__all__ = ["Monitor", "MonitorReading", "StreamQuality"]
