"""The motion detector finds a moving blob over a panning textured background."""

from __future__ import annotations

import cv2
import numpy as np

from dronecine.camera import Intrinsics
from dronecine.camera.base import CameraView
from dronecine.camera.renderer import ground_texture, silhouette_center
from dronecine.camera.vision import MotionDetector


def _frames(n: int = 40):
    """A textured background panning 3 px/frame right and 1 px/frame down, with an orange disc
    moving on its own (5 px/frame left) in the middle."""
    tex = ground_texture(3)[:600, :900]
    for k in range(n):
        x0, y0 = 100 + 3 * k, 60 + k
        img = np.ascontiguousarray(tex[y0:y0 + 360, x0:x0 + 640])
        truth = np.zeros((360, 640), np.uint8)
        c = (420 - 5 * k, 180 + (k % 7))
        cv2.circle(img, c, 30, (70, 110, 220), -1, cv2.LINE_AA)
        cv2.circle(truth, c, 30, 255, -1)
        yield img, truth


def test_detector_finds_the_moving_blob_over_a_panning_background():
    det = MotionDetector()
    intr = Intrinsics(640, 360)
    errors, ious = [], []
    for k, (img, truth) in enumerate(_frames()):
        view = CameraView(k / 30, np.zeros(3), 0.0, 0.0, intr, np.zeros((13, 3)), img)
        uv = det.locate(view)
        if k < det.cfg.lag:
            assert uv is None  # needs lag + 1 frames first
            continue
        assert uv is not None, k
        errors.append(np.linalg.norm(uv - silhouette_center(truth)))
        a, b = det.mask > 0, truth > 0
        ious.append((a & b).sum() / (a | b).sum())
    assert np.median(errors) < 3.0
    assert np.mean(ious) > 0.8
    assert det.misses == det.cfg.lag


def test_a_static_scene_gives_no_motion_mask():
    det = MotionDetector()
    intr = Intrinsics(640, 360)
    tex = np.ascontiguousarray(ground_texture(3)[:360, :640])
    hits = [det.locate(CameraView(k / 30, np.zeros(3), 0.0, 0.0, intr, np.zeros((13, 3)), tex)) for k in range(10)]
    assert all(h is None for h in hits)


def test_a_subject_lost_and_seen_again_elsewhere_is_found_again():
    """The disc moves on the right, is hidden for 10 frames, and comes back left of the centre,
    farther from where it was last seen than the detector's gate: after ``reacquire_after``
    frames without a mask the search starts again at the image centre and finds it."""
    tex = ground_texture(3)[:600, :900]
    det = MotionDetector()
    intr = Intrinsics(640, 360)
    found_again = []
    for k in range(45):
        x0, y0 = 100 + 3 * k, 60 + k
        img = np.ascontiguousarray(tex[y0:y0 + 360, x0:x0 + 640])
        truth = np.zeros((360, 640), np.uint8)
        c = (560 - 5 * k, 180) if k < 15 else (200 + 5 * (k - 25), 200)
        if not 15 <= k < 25:
            cv2.circle(img, c, 30, (70, 110, 220), -1, cv2.LINE_AA)
            cv2.circle(truth, c, 30, 255, -1)
        uv = det.locate(CameraView(k / 30, np.zeros(3), 0.0, 0.0, intr, np.zeros((13, 3)), img))
        if k == 14:
            assert uv is not None and abs(uv[0] - c[0]) < 5  # tracked on the right
            assert abs(c[0] - 200) > det.cfg.gate_frac * 640  # where it comes back is outside the gate
        if k >= 30:
            found_again.append(uv is not None and np.linalg.norm(uv - silhouette_center(truth)) < 5)
    assert det.reacquired >= 1
    assert all(found_again)


def _two_discs(n: int = 40, partner_still: bool = False):
    """The panning background with two discs in two suits' colours (the lead's red-orange, the
    partner's blue), 160 px apart, each moving on its own (against the ground: 6 and 5 px a frame),
    or the partner standing still on the ground."""
    from dronecine.camera.renderer import SUITS

    tex = ground_texture(3)[:600, :900]
    for k in range(n):
        x0, y0 = 100 + 3 * k, 60 + k
        img = np.ascontiguousarray(tex[y0:y0 + 360, x0:x0 + 640])
        truth = np.zeros((360, 640), np.uint8)
        partner = (360 - 3 * k, 200 - k) if partner_still else (360 + 2 * k, 200)
        for c, suit in (((200 + 3 * k, 180), SUITS[0]), (partner, SUITS[1])):
            cv2.circle(img, c, 28, tuple(float(v) for v in suit), -1, cv2.LINE_AA)
            cv2.circle(truth, c, 28, 255, -1)
        yield img, truth


def test_a_couple_is_found_as_the_union_of_both_performers_masks():
    """Filming a couple the vision detector hands the PID the centre of both performers' union
    mask; filming one, it follows one of them (the centre of the union is between the two)."""
    from dronecine.camera.vision import VisionConfig

    intr = Intrinsics(640, 360)
    for bodies in (2, 1):
        det = MotionDetector(VisionConfig(bodies=bodies))
        errors, ious = [], []
        for k, (img, truth) in enumerate(_two_discs()):
            uv = det.locate(CameraView(k / 30, np.zeros(3), 0.0, 0.0, intr, np.zeros((26, 3)), img))
            if k < 10 or uv is None:
                continue
            errors.append(np.linalg.norm(uv - silhouette_center(truth)))
            a, b = det.mask > 0, truth > 0
            ious.append((a & b).sum() / (a | b).sum())
        if bodies == 2:
            assert len(errors) >= 25 and np.median(errors) < 4.0 and np.mean(ious) > 0.75
            assert len(det.hues) == 2
        else:
            assert np.median(errors) > 30.0 and np.mean(ious) < 0.6  # one disc: half the union


def test_a_partner_standing_still_is_in_the_couple_all_the_same():
    """The operator picks the couple out in the first frame (``select``); then only the lead moves.
    The union mask still holds the partner, found by the colour learnt from the selection (before
    issue 32 the mask was the lead's alone and the PID centred her, off the couple by 80 px)."""
    from dronecine.camera.vision import VisionConfig

    intr = Intrinsics(640, 360)
    det = MotionDetector(VisionConfig(bodies=2))
    errors, ious = [], []
    for k, (img, truth) in enumerate(_two_discs(partner_still=True)):
        view = CameraView(k / 30, np.zeros(3), 0.0, 0.0, intr, np.zeros((26, 3)), img)
        uv = det.select(view, truth) if k == 0 else det.locate(view)
        if k == 0:
            assert len(det.hues) == 2 and np.linalg.norm(uv - silhouette_center(truth)) < 1.0
        assert uv is not None  # by colour from the first frame on, before any motion can be seen
        errors.append(np.linalg.norm(uv - silhouette_center(truth)))
        a, b = det.mask > 0, truth > 0
        ious.append((a & b).sum() / (a | b).sum())
    assert np.median(errors) < 4.0 and np.mean(ious) > 0.75
