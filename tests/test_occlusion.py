"""Who hides whom (spec v3 section 9): the segment distance against brute force, and occlusion
against geometry built by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dronecine.occlusion import CAPSULE_RADIUS, hidden_joints, occluded_fraction, segment_distance, visible_fraction
from dronecine.skeleton import JOINT_INDEX

from .conftest import t_pose


def brute_force(p0, p1, q0, q1, n: int = 801) -> float:
    s = np.linspace(0.0, 1.0, n)[:, None]
    a = p0 + s * (p1 - p0)
    b = q0 + s * (q1 - q0)
    return float(np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)))


@pytest.mark.parametrize("seed", range(12))
def test_the_segment_distance_is_the_closest_approach(seed):
    rng = np.random.default_rng(seed)
    p0, p1, q0, q1 = rng.normal(0.0, 1.0, (4, 3))
    if seed == 10:
        q1 = q0.copy()  # a point against a segment
    if seed == 11:
        q1 = q0 + 2.0 * (p1 - p0)  # parallel segments
    exact = float(segment_distance(p0, p1, q0, q1))
    scale = max(np.linalg.norm(p1 - p0), np.linalg.norm(q1 - q0))
    assert exact <= brute_force(p0, p1, q0, q1) + 1e-12
    assert exact == pytest.approx(brute_force(p0, p1, q0, q1), abs=2.0 * scale / 800)


def test_crossing_segments_by_hand():
    # x axis from -1 to 1, and a segment parallel to y at height 0.3 crossing over it
    d = segment_distance(np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]),
                         np.array([0.5, -1.0, 0.3]), np.array([0.5, 1.0, 0.3]))
    assert float(d) == pytest.approx(0.3)
    # beyond the end of the first: the ends' distance
    d = segment_distance(np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]),
                         np.array([2.0, 0.0, 0.0]), np.array([3.0, 0.0, 0.0]))
    assert float(d) == pytest.approx(1.0)


def couple(gap: float = 1.5) -> np.ndarray:
    """Two T-poses facing +x: A at the origin, B ``gap`` m in front of it (towards +x)."""
    return np.stack([t_pose((0.0, 0.0)), t_pose((gap, 0.0))])


def test_a_performer_in_the_line_of_sight_hides_what_is_behind_it():
    """The camera 5 m in front at the height of A's spine base: the ray to it runs along x through
    B's spine (at x = 1.5), so A's spine base is hidden; A's feet and hands lie off B's bones by
    more than the capsule radius, seen from there; nothing of B is hidden (A is behind it)."""
    bodies = couple()
    camera = np.array([[5.0, 0.0, 0.95]])
    hidden = hidden_joints(camera, bodies)[0]
    assert hidden[0, JOINT_INDEX["spine_base"]] and hidden[0, JOINT_INDEX["spine_shoulder"]]
    assert not hidden[1].any()
    # the right hand: the ray from (5, 0, 0.95) to (0, -0.75, 1.42) is at (1.5, -0.525, 1.279) where
    # it passes B; B's right arm axis runs at height 1.42 there: 0.141 m away, beyond the radius
    assert not hidden[0, JOINT_INDEX["hand_right"]]
    # seen from behind A instead, it is B that is hidden, and A not at all
    behind = hidden_joints(np.array([[-5.0, 0.0, 0.95]]), bodies)[0]
    assert behind[1, JOINT_INDEX["spine_base"]] and not behind[0].any()


def test_side_by_side_nobody_is_hidden_and_alone_never():
    bodies = np.stack([t_pose((0.0, -2.0)), t_pose((0.0, 2.0))])
    assert not hidden_joints(np.array([[5.0, 0.0, 2.2]]), bodies).any()  # both in full view
    assert not hidden_joints(np.array([[5.0, 0.0, 2.2]]), couple()[:1]).any()  # one performer hides nobody


def test_the_visible_fraction_round_the_viewing_circle():
    """Round the circle of 2.5 m at 2.2 m centred on the couple: from the line through both dancers
    the far one loses joints, from the side nobody does; the fraction is symmetric under a mirror."""
    bodies = couple(gap=0.8)
    centre = bodies.reshape(-1, 3).mean(axis=0)
    az = np.radians(np.arange(0, 360, 1.0))
    cams = np.stack([centre[0] + 2.5 * np.cos(az), centre[1] + 2.5 * np.sin(az), np.full(az.shape, 2.2)], axis=1)
    v = visible_fraction(cams, bodies)
    assert v.shape == (360, 2) and np.all((v >= 0) & (v <= 1))
    assert v[0, 0] < 1.0 and v[0, 1] == 1.0  # from +x (in front of B): A loses joints
    assert v[180, 1] < 1.0 and v[180, 0] == 1.0  # from -x: B does
    assert v[90].min() == 1.0 and v[270].min() == 1.0  # from the side: everyone in view
    np.testing.assert_array_equal(v[1:180], v[359:180:-1])  # the couple is mirror-symmetric in y
    assert occluded_fraction(cams[0], bodies) == pytest.approx((1 - v[0]).mean())


def test_a_bone_hides_a_ray_that_passes_within_the_specs_capsule_radius():
    """Spec section 9: bones are capsules of 0.12 m. A's spine base seen past B's spine: hidden
    when the ray passes B's spine axis at 0.11 m, seen at 0.13 m; the metrics' occluded share
    (what ``frame_metrics`` reports) changes with it."""
    bodies = couple()
    cam = np.array([[5.0, 0.0, 0.95]])
    shares = []
    for offset, hidden in ((0.11, True), (0.13, False)):
        moved = bodies.copy()
        moved[1, :, 1] += offset  # B shifted sideways: its spine axis is `offset` off the ray at y = 0
        h = hidden_joints(cam, moved)[0, 0, JOINT_INDEX["spine_base"]]
        assert h == hidden, offset
        shares.append(occluded_fraction(cam[0], moved))
    assert shares[0] > shares[1]


def spec_couple_projection(frame: np.ndarray, radius: float = CAPSULE_RADIUS, samples: int = 600) -> np.ndarray:
    """q_P of one frame ``(K, 13, 3)`` written from spec section 9 alone, another way: a pinhole
    camera per azimuth on the circle round the couple centroid, looking at it (pixels); a joint
    hidden when some point sampled along the camera's ray to it lies within ``radius`` of another
    performer's bone (point-to-segment distance)."""
    from dronecine.camera.pinhole import look_at_angles, project
    from dronecine.config import Intrinsics, ViewingCircle
    from dronecine.skeleton import SEGMENTS

    circle, intr = ViewingCircle(), Intrinsics()
    K = frame.shape[0]
    c = frame.mean(axis=1).mean(axis=0)  # the couple centroid: the mean of the performers' centroids
    bones = [(JOINT_INDEX[a], JOINT_INDEX[b]) for a, b in SEGMENTS]
    s = np.linspace(0.0, 1.0, samples)[:, None]
    q = np.empty(circle.n_azimuths)
    for i, th in enumerate(np.radians(circle.azimuths_deg)):
        cam = np.array([c[0] + circle.radius * math.cos(th), c[1] + circle.radius * math.sin(th), circle.height])
        yaw, pitch = look_at_angles(cam, c)
        worst = math.inf
        for k in range(K):
            uv = project(frame[k], cam, float(yaw), float(pitch), intr)
            spread = uv[:, 0].var() + uv[:, 1].var()
            visible = 0
            for j in range(13):
                ray = cam + s * (frame[k, j] - cam)  # (samples, 3)
                hidden = False
                for m in range(K):
                    if m == k:
                        continue
                    for a, b in bones:
                        p0, p1 = frame[m, a], frame[m, b]
                        d = p1 - p0
                        u = np.clip((ray - p0) @ d / max(d @ d, 1e-12), 0.0, 1.0)
                        if np.min(np.linalg.norm(ray - (p0 + u[:, None] * d), axis=1)) < radius:
                            hidden = True
                            break
                    if hidden:
                        break
                visible += not hidden
            worst = min(worst, visible / 13 * spread)
        q[i] = worst
    return (q - q.min()) / (q.max() - q.min())


@pytest.mark.parametrize("which", ["built", "60_01+61_01 at 10 s"])  # 9 s each: the second way is slow
def test_the_couple_projection_agrees_with_a_second_computation_from_the_spec(which):
    from dronecine.viewpoint import couple_projection

    from .conftest import CMU

    if which == "built":
        frame = np.stack([t_pose((0.0, 0.0)), t_pose((0.9, 0.3), facing_deg=200.0)])
    else:
        if not CMU.exists():
            pytest.skip("needs ../shared/data/cmu")
        from dronecine.motion import load_take

        names, at = which.split(" at ")
        take = load_take([CMU / f"{n}.amc" for n in names.split("+")])
        frame = take.joints[int(np.searchsorted(take.t, float(at.removesuffix(" s"))))]
    ours = couple_projection(frame)
    theirs = spec_couple_projection(frame)
    agree = np.abs(ours - theirs) < 1e-6
    assert agree.mean() >= 0.97, (agree.mean(), np.flatnonzero(~agree))
    assert abs(float(np.argmax(ours)) - float(np.argmax(theirs))) <= 1.0 or agree.all()


def test_bench_measures_the_couple_map_on_a_couple_in_hold():
    """``dronecine bench``'s couple map entry runs on the embedded clip (its figures are the bench's;
    here: that the couple it builds does occlude, so the cost measured is the occlusion test's)."""
    from dronecine.bench import couple_map_times
    from dronecine.motion import default_motion_path, load_motion

    motion = load_motion(default_motion_path())
    r = couple_map_times(motion, frames=2)
    assert r["frames"] == 2 and r["azimuths"] == 360 and r["q_P_ms_per_frame"] > 0 and r["occlusion_ms_per_frame"] > 0
    lead = motion.joints[0]
    c = lead.mean(axis=0)
    partner = 2 * c - lead + np.array([1.0, 0.0, 0.0])
    partner[:, 2] = lead[:, 2]
    th = np.radians(np.arange(360.0))
    centre = np.stack([lead, partner]).reshape(-1, 3).mean(axis=0)
    cams = np.stack([centre[0] + 2.5 * np.cos(th), centre[1] + 2.5 * np.sin(th), np.full(360, 2.2)], axis=1)
    assert visible_fraction(cams, np.stack([lead, partner])).min() < 1.0  # someone is hidden from some azimuth
