"""Motion detection from a moving camera (paper Sec. III-C, its reference [20]), as a Detector.

Per frame: track background corners from the previous frame (Shi-Tomasi + pyramidal
Lucas-Kanade), fit the ground's homography with RANSAC, warp the previous frames into the
current view, and keep what moved on its own. Three-frame differencing (current against the
frames one and ``lag`` steps back, both compensated) removes the ghost where the subject *was*;
thresholding, morphology and the connected component nearest the last detection give the moving
edges, which are grown into the whole body by their colour (frame differencing of a uniformly
coloured body only sees its edges); the binary mask's centre goes to the same PID as the
geometric detector.

Filming a couple (``bodies`` > 1, spec v3 section 9) the mask is the *union*: every moving
component within the gate, up to ``bodies`` of them by score, each grown by its own colour (a
performer's suit), and when nothing moves each colour's region nearest the last centre; the
centre handed to the PID is the union's.

When nothing moves (the subject still), the detector follows the region of the colour the last
moving mask had, near where it was (counted in ``held``). After ``reacquire_after`` frames in a
row without a mask it looks again from the image centre, where the camera aims the subject's
estimate (a search anchored where the subject was last seen never finds it elsewhere). When
there is no usable mask at all (first frames, too few background tracks, a homography that
does not hold, no such region) it says so (``None``): the PID holds its correction and the miss
is counted. Corners on the last mask are not used for the homography, so the subject's own
motion does not pull the background estimate.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

from dronecine.camera.base import CameraView
from dronecine.camera.renderer import silhouette_center


@dataclass(frozen=True)
class VisionConfig:
    downscale: int = 2  # detect on a half-size image (the mask is scaled back; centres stay sub-pixel)
    max_corners: int = 400
    min_tracks: int = 30  # background tracks needed for a homography
    ransac_px: float = 2.0
    lag: int = 3  # frames between the current frame and the second reference
    threshold: int = 28  # grey levels
    min_area_frac: float = 0.0008  # of the image, for a component to count
    gate_frac: float = 0.35  # of the image width: how far from the last detection a component may be
    max_area_frac: float = 0.25  # a subject at the filming distance never fills more of the frame
    min_saturation: int = 100  # of 255: colour is only trusted where it is vivid
    hue_tolerance: int = 12  # OpenCV hue units (of 180): the moving pixels' colour, grown into the body
    reacquire_after: int = 5  # frames without a mask, after which the search starts again at the image centre
    bodies: int = 1  # performers filmed together: the mask is the union of up to this many (spec v3 section 9)


def hue_modes(hues: np.ndarray, n: int, tolerance: int) -> list[int]:
    """Up to ``n`` distinct hues (OpenCV units, of 180) among ``hues``, the commonest first: the
    fullest window of ``2 tolerance + 1`` hues (round the circle), its median, then the same of
    what lies outside the hues found; a mode needs a tenth of the pixels."""
    h = np.asarray(hues, dtype=np.int16).ravel()
    out: list[int] = []
    left = h
    for _ in range(n):
        if left.size < max(20, h.size // 10):
            break
        counts = np.bincount(left, minlength=180)[:180]
        window = np.convolve(np.concatenate([counts[-tolerance:], counts, counts[:tolerance]]),
                             np.ones(2 * tolerance + 1, dtype=np.int64), mode="valid")
        peak = int(np.argmax(window))
        off = (left - peak + 90) % 180 - 90  # signed hue difference from the window's centre
        near = np.abs(off) <= tolerance
        out.append(int(round(peak + float(np.median(off[near])))) % 180)
        left = left[~near]
    return out


class MotionDetector:
    """Ego-motion-compensated frame differencing on the rendered frames (``CameraView.image``)."""

    name = "vision"
    needs_image = True

    def __init__(self, cfg: VisionConfig = VisionConfig()) -> None:
        self.cfg = cfg
        self.prev_gray: np.ndarray | None = None  # for the tracks of the homography
        self.colour: deque[np.ndarray] = deque(maxlen=cfg.lag + 1)  # frames for differencing, oldest first
        self.homographies: deque[np.ndarray] = deque(maxlen=cfg.lag)  # frame k-1 -> k
        self.last_mask: np.ndarray | None = None
        self.last_center: np.ndarray | None = None
        self.mask: np.ndarray | None = None
        self.misses = 0
        self.hsv: np.ndarray | None = None
        self.hue: int | None = None  # colour of the last moving mask
        self.hues: list[int] = []  # a couple's: one colour per performer seen moving
        self.held = 0  # frames followed by colour alone (no motion)
        self.streak = 0  # frames without a mask in a row
        self.reacquired = 0  # times the search started again at the image centre

    def locate(self, view: CameraView) -> np.ndarray | None:
        if view.image is None:
            raise ValueError("the vision detector needs rendered frames (CameraView.image)")
        full = view.image
        k = max(1, self.cfg.downscale)
        image = full if k == 1 else cv2.resize(full, (full.shape[1] // k, full.shape[0] // k),
                                               interpolation=cv2.INTER_AREA)
        if self.last_center is None:  # the camera is aimed at the subject: start looking at the centre
            self.last_center = np.array([image.shape[1] / 2, image.shape[0] / 2])
        self.hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        self.colour.append(image)
        # the work happens at the reduced size; the mask handed out is full size
        if self._detect(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)) is None or self.mask is None:
            self.misses += 1
            self.mask = None
            self.streak += 1
            if self.streak == self.cfg.reacquire_after:
                # lost where it was last seen: the camera is aimed at the subject's estimate, so
                # look again where that puts it
                self.last_center = np.array([image.shape[1] / 2, image.shape[0] / 2])
                self.reacquired += 1
            return None
        self.streak = 0
        if k > 1:
            self.mask = cv2.resize(self.mask, (full.shape[1], full.shape[0]), interpolation=cv2.INTER_NEAREST)
        return silhouette_center(self.mask)

    def select(self, view: CameraView, mask: np.ndarray) -> np.ndarray | None:
        """The operator's selection of the subject in the framed first view (``mask``, the frame's
        size: what a box drawn round the subject picks out, as a tracking app's first frame asks):
        where the subject is and the colour each performer wears are learnt from it, its centre is
        this frame's detection, and the motion history starts with this frame."""
        if view.image is None:
            raise ValueError("the vision detector needs rendered frames (CameraView.image)")
        full = view.image
        k = max(1, self.cfg.downscale)
        size = (full.shape[1] // k, full.shape[0] // k)
        image = full if k == 1 else cv2.resize(full, size, interpolation=cv2.INTER_AREA)
        picked = mask if k == 1 else cv2.resize(mask, size, interpolation=cv2.INTER_NEAREST)
        self.hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        self.colour.append(image)
        self.prev_gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        sel = (picked > 0) & (self.hsv[..., 1] > self.cfg.min_saturation)
        if sel.sum() >= 20:
            modes = hue_modes(self.hsv[..., 0][sel], self.cfg.bodies, self.cfg.hue_tolerance)
            self.hue = modes[0]
            self.hues = modes
        if not picked.any():
            self.mask = None
            return None
        self.last_mask = picked
        self.last_center = silhouette_center(picked)
        self.mask = mask.copy()
        self.streak = 0
        return silhouette_center(mask)

    def _detect(self, gray: np.ndarray) -> np.ndarray | None:
        cfg = self.cfg
        self.mask = None
        prev, self.prev_gray = self.prev_gray, gray
        if prev is None:
            return None
        h = self._homography(prev, gray)
        if h is None:  # start again from this frame
            self.homographies.clear()
            self.colour = deque([self.colour[-1]], maxlen=cfg.lag + 1)
            return None
        self.homographies.append(h)
        if len(self.colour) < cfg.lag + 1:  # too few frames to difference yet: by colour, if one is known
            return self._union_by_colour() if cfg.bodies > 1 else self._by_colour()
        size = (gray.shape[1], gray.shape[0])
        # compensate the frame one step back and the one `lag` steps back into the current view
        h_lag = np.eye(3)
        for hk in self.homographies:
            h_lag = hk @ h_lag
        # differences in colour: a subject as bright as the ground still differs in hue
        d1 = self._diff(self.colour[-1], self.colour[-2], h, size)
        d2 = self._diff(self.colour[-1], self.colour[0], h_lag, size)
        motion = cv2.bitwise_and(d1, d2)
        motion = cv2.morphologyEx(motion, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        motion = cv2.dilate(motion, np.ones((9, 9), np.uint8))
        motion = cv2.morphologyEx(motion, cv2.MORPH_CLOSE, np.ones((15, 15), np.uint8))
        n, labels, stats, centroids = cv2.connectedComponentsWithStats(motion, connectivity=8)
        min_area = cfg.min_area_frac * gray.size
        if cfg.bodies > 1:
            return self._union(n, labels, stats, centroids, gray)
        best, best_score = -1, -np.inf
        for k in range(1, n):
            area = stats[k, cv2.CC_STAT_AREA]
            if area < min_area or area > cfg.max_area_frac * gray.size:
                continue
            score = float(area)
            if self.last_center is not None:
                dist = float(np.linalg.norm(centroids[k] - self.last_center))
                if dist > cfg.gate_frac * gray.shape[1]:
                    continue
                score -= 4.0 * dist * dist / max(gray.shape[1], 1)
            if score > best_score:
                best, best_score = k, score
        if best < 0:
            return self._by_colour()
        mask = self._complete((labels == best).astype(np.uint8) * 255)
        self.mask = mask
        self.last_mask = mask
        if mask is None:
            return None
        center = silhouette_center(mask)
        self.last_center = center
        return center

    def _union(self, n: int, labels: np.ndarray, stats: np.ndarray, centroids: np.ndarray,
               gray: np.ndarray) -> np.ndarray | None:
        """A couple's mask: up to ``bodies`` moving components near the last centre, each grown
        by its own colour, united (by colour alone when nothing moves)."""
        cfg = self.cfg
        scored = []
        for k in range(1, n):
            area = stats[k, cv2.CC_STAT_AREA]
            if area < cfg.min_area_frac * gray.size or area > cfg.max_area_frac * gray.size:
                continue
            dist = float(np.linalg.norm(centroids[k] - self.last_center)) if self.last_center is not None else 0.0
            if dist > cfg.gate_frac * gray.shape[1]:
                continue
            scored.append((float(area) - 4.0 * dist * dist / max(gray.shape[1], 1), k))
        if not scored:
            return self._union_by_colour()
        mask = np.zeros(gray.shape, np.uint8)
        grown_by: set[int] = set()
        for _, k in sorted(scored, reverse=True)[:cfg.bodies]:
            moving = (labels == k).astype(np.uint8) * 255
            region, hue = self._grow(moving)
            mask |= region
            if hue is not None:
                grown_by.add(hue)
        # a performer standing still while the other moves is in the couple all the same: each
        # learnt colour that no moving component had, by its region nearest the last centre
        for hue in self.hues:
            still = None if hue in grown_by else self._nearest_region(self._hue_mask(hue))
            if still is not None:
                mask |= still
        self.mask = self.last_mask = mask
        center = silhouette_center(mask)
        self.last_center = center
        return center

    def _grow(self, motion: np.ndarray) -> tuple[np.ndarray, int | None]:
        """One performer's moving edges grown by the colour they have, learnt per performer; the
        colour grown by (None: the bare motion mask)."""
        if self.hsv is None:
            return motion, None
        hue, sat = self.hsv[..., 0].astype(np.int16), self.hsv[..., 1]
        sel = (motion > 0) & (sat > self.cfg.min_saturation)
        if sel.sum() < 20:
            return motion, None
        h = int(np.median(hue[sel]))
        near = [c for c in self.hues if min(abs(h - c), 180 - abs(h - c)) <= self.cfg.hue_tolerance]
        if not near:
            if len(self.hues) >= self.cfg.bodies:
                return motion, None  # a colour no performer has: the bare motion mask
            self.hues.append(h)
            near = [h]
        return self._region_of(motion, self._hue_mask(near[0])), near[0]

    def _region_of(self, motion: np.ndarray, body: np.ndarray) -> np.ndarray:
        """The connected region of ``body`` (a colour's mask) that overlaps ``motion`` most; the
        bare motion mask when none does, or when that region is too large to be a performer."""
        n, labels, stats, _ = cv2.connectedComponentsWithStats(body, connectivity=8)
        if n <= 1:
            return motion
        overlap = np.bincount(labels[motion > 0], minlength=n)[1:]
        k = 1 + int(np.argmax(overlap))
        if overlap[k - 1] == 0 or stats[k, cv2.CC_STAT_AREA] > self.cfg.max_area_frac * body.size:
            return motion
        return (labels == k).astype(np.uint8) * 255

    def _nearest_region(self, body: np.ndarray) -> np.ndarray | None:
        """The region of ``body`` of a performer's size nearest the last centre, within the gate."""
        assert self.last_center is not None
        n, labels, stats, centroids = cv2.connectedComponentsWithStats(body, connectivity=8)
        h, w = labels.shape
        best, best_d = -1, self.cfg.gate_frac * w
        for k in range(1, n):
            area = stats[k, cv2.CC_STAT_AREA]
            if area < self.cfg.min_area_frac * h * w or area > self.cfg.max_area_frac * h * w:
                continue
            d = float(np.linalg.norm(centroids[k] - self.last_center))
            if d < best_d:
                best, best_d = k, d
        return None if best < 0 else (labels == best).astype(np.uint8) * 255

    def _hold_on(self, mask: np.ndarray) -> np.ndarray | None:
        """Follow ``mask`` found by colour alone (nothing moved): its centre, counted as held."""
        self.mask = mask
        self.held += 1
        center = silhouette_center(mask)
        self.last_center = center
        return None if center is None else center.copy()

    def _union_by_colour(self) -> np.ndarray | None:
        """Nothing moved: each learnt colour's region nearest the last centre, united."""
        if not self.hues or self.last_center is None or self.hsv is None:
            return None
        h, w = self.hsv.shape[:2]
        mask = np.zeros((h, w), np.uint8)
        for hue in self.hues:
            region = self._nearest_region(self._hue_mask(hue))
            if region is not None:
                mask |= region
        return self._hold_on(mask) if mask.any() else None

    def _hue_mask(self, hue_value: int) -> np.ndarray:
        assert self.hsv is not None
        hue = self.hsv[..., 0].astype(np.int16)
        dh = np.abs(hue - hue_value)
        dh = np.minimum(dh, 180 - dh)
        body = ((dh <= self.cfg.hue_tolerance) & (self.hsv[..., 1] > self.cfg.min_saturation)).astype(np.uint8) * 255
        return cv2.morphologyEx(body, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))

    def _complete(self, motion: np.ndarray) -> np.ndarray | None:
        """Grow the moving edges into the whole subject: the connected region of the colour of
        what moved (frame differencing of a uniformly coloured body only sees its edges)."""
        if self.hsv is None:
            return motion
        hue = self.hsv[..., 0].astype(np.int16)
        sat = self.hsv[..., 1]
        sel = (motion > 0) & (sat > self.cfg.min_saturation)
        if sel.sum() < 20:
            return motion
        h = int(np.median(hue[sel]))
        if self.hue is not None and min(abs(h - self.hue), 180 - abs(h - self.hue)) > self.cfg.hue_tolerance:
            return motion  # what moved is not the colour the subject had: keep the bare motion mask
        self.hue = h if self.hue is None else self.hue
        return self._region_of(motion, self._colour_mask())

    def _colour_mask(self) -> np.ndarray:
        if self.hsv is None or self.hue is None:
            raise RuntimeError("colour mask before a colour was learnt")
        return self._hue_mask(self.hue)

    def _by_colour(self) -> np.ndarray | None:
        """No motion this frame (the subject is still): follow the region of the colour the last
        moving mask had, near where it was. None when there is no such region."""
        if self.hue is None or self.last_center is None:
            return None
        region = self._nearest_region(self._colour_mask())
        return None if region is None else self._hold_on(region)

    def _homography(self, prev: np.ndarray, gray: np.ndarray) -> np.ndarray | None:
        cfg = self.cfg
        keep = None
        if self.last_mask is not None:
            keep = cv2.bitwise_not(cv2.dilate(self.last_mask, np.ones((25, 25), np.uint8)))
        pts = cv2.goodFeaturesToTrack(prev, cfg.max_corners, 0.01, 8, mask=keep, blockSize=7)
        if pts is None or len(pts) < cfg.min_tracks:
            return None
        nxt, status, _ = cv2.calcOpticalFlowPyrLK(prev, gray, pts, None, winSize=(21, 21), maxLevel=3)
        ok = status.ravel() == 1
        if ok.sum() < cfg.min_tracks:
            return None
        h, inliers = cv2.findHomography(pts[ok], nxt[ok], cv2.RANSAC, cfg.ransac_px)
        if h is None or inliers is None or int(inliers.sum()) < cfg.min_tracks:
            return None
        return h

    def _diff(self, now: np.ndarray, old: np.ndarray, h: np.ndarray, size: tuple[int, int]) -> np.ndarray:
        warped = cv2.warpPerspective(old, h, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        valid = cv2.warpPerspective(np.full(old.shape[:2], 255, np.uint8), h, size, flags=cv2.INTER_NEAREST)
        d = cv2.absdiff(now, warped).max(axis=2)
        d = cv2.GaussianBlur(d, (5, 5), 0)
        _, th = cv2.threshold(d, self.cfg.threshold, 255, cv2.THRESH_BINARY)
        return cv2.bitwise_and(th, valid)
