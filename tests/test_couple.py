"""Filming a couple as a couple (evaluation spec v3, section 9): what the planners, the camera and
the metrics see of a take of several performers, and the paper-lead baseline blind to the partner."""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dronecine.config import DISTURBANCE_CHOICES, EpisodeConfig
from dronecine.episode import run_episode
from dronecine.metrics import frame_metrics, summarize
from dronecine.records import Observation, VehicleState
from dronecine.skeleton import JOINT_INDEX, SEGMENTS, Motion, make_take

from .conftest import EMBEDDED, need, t_pose

CALM = DISTURBANCE_CHOICES["off"]


def still(frame: np.ndarray, duration: float = 4.0, fps: float = 30.0, name: str = "p") -> Motion:
    t = np.arange(0.0, duration + 1e-9, 1.0 / fps)
    return Motion(t, np.repeat(frame[None], len(t), axis=0), fps, name=name)


def own(position=(3.0, 0.0, 2.2)) -> VehicleState:
    return VehicleState(0.0, np.asarray(position, dtype=float), np.zeros(3), math.pi)


def test_a_couple_observation_sees_the_couple_and_a_lead_observation_the_lead():
    lead, partner = t_pose((0.0, 0.0)), t_pose((1.0, 0.6), facing_deg=180.0)
    c_lead, c_partner = lead.mean(axis=0), partner.mean(axis=0)
    couple = Observation(0.0, lead, own(), others=partner[None], couple=True)
    np.testing.assert_allclose(couple.centroid, (c_lead + c_partner) / 2, atol=1e-12)  # by hand: the midpoint
    assert couple.performers.shape == (2, 13, 3) and couple.filmed.shape == (26, 3)
    alone = Observation(0.0, lead, own(), others=partner[None])
    np.testing.assert_allclose(alone.centroid, c_lead, atol=1e-12)
    assert alone.performers.shape == (1, 13, 3) and alone.everyone.shape == (26, 3)  # the guard's view


def test_the_couples_quality_maps_move_with_the_couple_centroid():
    """The lead stands still while the partner walks at 1 m/s along x: the couple centroid moves at
    0.5 m/s (moving, q_v perpendicular to x) where the lead alone is still (q_p)."""
    from dronecine.viewpoint import couple_projection, quality_maps

    lead = still(t_pose((0.0, 0.0)), name="lead")
    walk = np.repeat(t_pose((0.0, 1.5))[None], len(lead.t), axis=0)
    walk[:, :, 0] += 1.0 * lead.t[:, None]
    take = make_take([lead, Motion(lead.t, walk, lead.fps, name="partner")])
    times = np.array([1.0, 2.0, 3.0])
    maps = quality_maps(times, take.t, take.joints)
    np.testing.assert_allclose(maps.speed, 0.5, atol=1e-9)
    assert maps.moving.all()
    best = maps.azimuths_deg[np.argmax(maps.q_v, axis=1)] % 180.0
    np.testing.assert_allclose(best, 90.0)  # perpendicular to the couple's travel
    idx = np.searchsorted(take.t, times + 1e-9, side="right") - 1
    np.testing.assert_allclose(maps.q_p, couple_projection(take.joints[idx]), atol=1e-12)
    solo = quality_maps(times, lead.t, lead.joints)
    assert not solo.moving.any()


def side_by_side(duration: float = 6.0):
    """Two still performers 1.4 m apart across the lead's facing (+x): the couple centroid is
    0.7 m to the lead's left."""
    return make_take([still(t_pose((0.0, 0.0)), duration, name="lead"),
                      still(t_pose((0.0, 1.4)), duration, name="partner")], name="pair")


def test_filming_the_couple_centres_the_couple_and_paper_lead_the_lead():
    take = side_by_side()
    cfg = EpisodeConfig(method="fixed", vehicle="point-mass", disturbances=CALM)
    couple = run_episode(take, cfg)
    lead = run_episode(take, replace(cfg, method="paper-lead"))
    assert replace(cfg, method="paper-lead").films_couple is False and cfg.films_couple is True
    on_couple = {name: np.median(frame_metrics(r, take, subject="couple").screen_error_ratio) for name, r in
                 (("couple", couple), ("lead", lead))}
    on_lead = {name: np.median(frame_metrics(r, take, subject="lead").screen_error_ratio) for name, r in
               (("couple", couple), ("lead", lead))}
    # the couple is centred when filmed, the lead when it alone is; each off-centre in the other's view
    # (medians: the guard moves the drone out at the start, and the aim catches up within a second)
    assert on_couple["couple"] < 0.01 and on_couple["lead"] > 0.05
    assert on_lead["lead"] < 0.01 and on_lead["couple"] > 0.05
    # the start pose is on the circle round the couple centroid (0, 0.7) when the couple is filmed
    c = np.array([take.centroid()[0, 0], take.centroid()[0, 1]])
    np.testing.assert_allclose(c, [0.0, 0.7], atol=1e-12)
    assert np.hypot(*(couple.position[0, :2] - c)) == pytest.approx(2.5, abs=0.02)
    assert np.hypot(*(lead.position[0, :2] - take.lead.joints[0].mean(axis=0)[:2])) == pytest.approx(2.5, abs=0.02)
    # the recorded subject is what was filmed
    np.testing.assert_allclose(couple.centroid[0], take.centroid()[0], atol=1e-12)
    np.testing.assert_allclose(lead.centroid[0], take.lead.joints[0].mean(axis=0), atol=1e-12)


def spec_hidden(cam: np.ndarray, bodies: np.ndarray, radius: float = 0.12, samples: int = 400) -> np.ndarray:
    """Spec section 9 written out another way: a joint is hidden when a point sampled along the
    camera's ray to it lies within ``radius`` of another performer's bone. ``(K, 13)``."""
    bones = [(JOINT_INDEX[a], JOINT_INDEX[b]) for a, b in SEGMENTS]
    s = np.linspace(0.0, 1.0, samples)[:, None]
    out = np.zeros(bodies.shape[:2], dtype=bool)
    for k in range(len(bodies)):
        for j in range(13):
            ray = cam + s * (bodies[k, j] - cam)
            for m in range(len(bodies)):
                if m == k:
                    continue
                for a, b in bones:
                    p0, d = bodies[m, a], bodies[m, b] - bodies[m, a]
                    u = np.clip((ray - p0) @ d / max(d @ d, 1e-12), 0.0, 1.0)
                    if np.min(np.linalg.norm(ray - (p0 + u[:, None] * d), axis=1)) < radius:
                        out[k, j] = True
    return out


def test_both_framed_and_occluded_agree_with_the_spec_written_out():
    """The lead at the origin, the partner 1 m in front of it on the camera's line of sight, the
    camera at (5, 0) looking back: the partner hides most of the lead. Then the partner 3 m to the
    side, out of the 66 degree image: nobody hidden, the lead framed, not both."""
    from dronecine.camera.pinhole import look_at_angles, project

    behind = make_take([still(t_pose((0.0, 0.0)), 2.0, name="lead"),
                        still(t_pose((1.0, 0.0), facing_deg=180.0), 2.0, name="partner")])
    cfg = EpisodeConfig(method="fixed", vehicle="point-mass", disturbances=CALM, subject="lead")
    rec = run_episode(behind, cfg)
    cam = np.array([5.0, 0.0, 1.2])
    yaw, pitch = look_at_angles(cam, behind.lead.joints[0].mean(axis=0))
    n = len(rec.t)
    rec = replace(rec, position=np.repeat(cam[None], n, axis=0), yaw=np.full(n, float(yaw)),
                  pitch=np.full(n, float(pitch)))
    fm = frame_metrics(rec, behind, subject="lead")
    hidden = spec_hidden(cam, behind.joints[0])
    assert hidden[0].sum() >= 6 and not hidden[1].any()  # the lead's body behind the partner's
    np.testing.assert_allclose(fm.occluded, hidden.mean(), atol=1e-12)
    aside = make_take([behind.lead, still(t_pose((0.0, 3.0)), 2.0, name="partner")])
    fm = frame_metrics(rec, aside, subject="lead")
    uv = project(aside.joints[0].reshape(-1, 3), cam, float(yaw), float(pitch), rec.config.intrinsics)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] <= rec.config.intrinsics.width) & (uv[:, 1] >= 0) \
        & (uv[:, 1] <= rec.config.intrinsics.height)
    assert inside[:13].all() and not inside[13:].all()
    assert fm.framed.all() and not fm.both_framed.any() and not fm.occluded.any()
    assert summarize(rec, fm).both_framed_fraction == 0.0


def test_a_solo_take_is_filmed_the_same_under_either_subject():
    from .conftest import walking_motion

    clip = walking_motion(duration=3.0, speed=0.8)
    cfg = EpisodeConfig(method="paper", vehicle="point-mass")
    a, b = run_episode(clip, cfg), run_episode(clip, replace(cfg, subject="lead"))
    np.testing.assert_array_equal(a.position, b.position)
    s = summarize(a, frame_metrics(a, clip))
    assert s.occluded_fraction == 0.0 and s.both_framed_fraction == s.framed_fraction


def test_a_couples_rehearsal_orbits_the_couple_centroid():
    from dronecine.planners.offline import plan_offline

    take = side_by_side(3.0)
    plan = plan_offline(take)
    np.testing.assert_allclose(plan.centroid_xy, np.broadcast_to([0.0, 0.7], plan.centroid_xy.shape), atol=1e-9)
    np.testing.assert_allclose(plan.rehearsal_joints[0], take.lead.joints[0])  # aligned on the lead's poses
    solo = plan_offline(take.lead)
    np.testing.assert_allclose(solo.centroid_xy[0], take.lead.joints[0].mean(axis=0)[:2], atol=1e-9)


def test_evaluate_prints_and_writes_the_couples_table(tmp_path, capsys):
    """A folder with a couple in scenes.json: the solo Table I films its lead; the couples table
    films it as a couple, with paper-lead beside paper, every v3 key in every row, and the couple's
    offline limit."""
    from dronecine.cli import main
    from dronecine.motion import load_motion
    from dronecine.motion.normalized import write_motion

    lead = load_motion(need(EMBEDDED / "05_02.amc"))
    short = Motion(lead.t[:720], lead.joints[:720], lead.fps, name="lead")  # 6 s
    write_motion(short, tmp_path / "lead.npz")
    write_motion(Motion(short.t, short.joints + [0.0, 3.0, 0.0], short.fps), tmp_path / "partner.npz")
    (tmp_path / "scenes.json").write_text(json.dumps({"duet": ["lead.npz", "partner.npz"]}))
    out = tmp_path / "t.json"
    assert main(["evaluate", str(tmp_path), "--method", "paper", "--vehicle", "point-mass", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    printed = capsys.readouterr().out
    assert "Couples" in printed and "offline limit of" in printed  # (rich wraps the words to the width)
    couples = result["couples"]
    assert list(couples["methods"]) == ["paper", "paper-lead"]
    assert [(r["clip"], r["method"]) for r in couples["takes"]] == [("duet", "paper"), ("duet", "paper-lead")]
    v3 = ("both_framed_fraction", "occluded_fraction", "clearance_min_m", "safety_breaches", "viewpoint_error_deg",
          "screen_error_ratio", "quality_ratio")
    for row in [*couples["takes"], *couples["methods"].values(), *result["clips"], *result["methods"].values()]:
        assert all(k in row for k in v3), row
    assert couples["offline_limit"]["clips"].keys() == {"duet"}
    # the solo row films the lead: the same flight as paper-lead's, measured on the lead
    solo = result["clips"][0]
    assert solo["clip"] == "duet" and solo["method"] == "paper"
    paper_lead = couples["takes"][1]
    assert paper_lead["clearance_min_m"] == solo["clearance_min_m"]  # one flight, two measures
    assert paper_lead["viewpoint_error_deg"] != solo["viewpoint_error_deg"]


def test_film_of_two_files_films_the_couple_and_writes_the_v3_columns(tmp_path, capsys):
    import csv

    from dronecine.cli import main
    from dronecine.motion import load_motion
    from dronecine.motion.normalized import write_motion
    from dronecine.output import TRAJECTORY_COLUMNS

    lead = load_motion(need(EMBEDDED / "05_02.amc"))
    short = Motion(lead.t[:480], lead.joints[:480], lead.fps, name="lead")
    shutil.copy(EMBEDDED / "05.asf", tmp_path / "05.asf")
    write_motion(short, tmp_path / "lead.npz")
    write_motion(Motion(short.t, short.joints + [0.8, 0.4, 0.0], short.fps), tmp_path / "partner.npz")
    out = tmp_path / "film"
    assert main(["film", str(tmp_path / "lead.npz"), str(tmp_path / "partner.npz"), "--vehicle", "point-mass",
                 "--no-video", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["performers"] == ["lead", "partner"]
    assert metrics["summary"]["clearance_min_m"] >= 1.0
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == TRAJECTORY_COLUMNS
    both = short.joints.mean(axis=1) / 2 + (short.joints + [0.8, 0.4, 0.0]).mean(axis=1) / 2
    assert float(rows[0]["couple_x"]) == pytest.approx(both[0, 0], abs=1e-3)
    assert float(rows[0]["centroid_x"]) == pytest.approx(both[0, 0], abs=1e-3)  # the couple is filmed
    assert {r["both_framed"] for r in rows} <= {"0", "1"}
    assert any(float(r["occluded_fraction"]) >= 0.0 for r in rows)


def test_the_footage_shows_each_performer_in_its_own_suit():
    """Two performers side by side in front of the camera: the rendered frame holds both suits'
    colours, the lead's where the lead projects and the partner's where the partner does."""
    import cv2

    from dronecine.camera.pinhole import look_at_angles
    from dronecine.camera.renderer import SUITS, CameraPose, CameraRenderer, render_size

    bodies = np.stack([t_pose((0.0, -0.6)), t_pose((0.0, 0.6))])  # the lead on the camera's left
    cam = np.array([4.0, 0.0, 1.2])
    yaw, pitch = look_at_angles(cam, bodies.reshape(-1, 3).mean(axis=0))
    renderer = CameraRenderer(render_size(320, 180))
    img, mask = renderer.render(bodies.reshape(-1, 3), CameraPose(cam, float(yaw), float(pitch)))
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    hues = [int(cv2.cvtColor(np.uint8([[s]]), cv2.COLOR_BGR2HSV)[0, 0, 0]) for s in SUITS[:2]]
    cols = np.arange(img.shape[1])
    for k, hue in enumerate(hues):
        near = (np.abs(hsv[..., 0].astype(int) - hue) <= 4) & (hsv[..., 1] > 100) & (mask > 0)
        assert near.sum() > 50, k
        centre = float((near.sum(axis=0) * cols).sum() / near.sum())
        # seen from +x looking towards -x the image's right is +y: the lead (y = -0.6) is on the left
        assert (centre < img.shape[1] / 2) == (k == 0), (k, centre)


def test_stress_takes_of_two_include_a_dancer_crossing_between_the_drone_and_the_other():
    """``stress --couples``: a crossing's second dancer walks straight across the line from the lead
    to the drone, at half the window exactly on it; flown, it passes between them, and the guard
    keeps the drone clear of both (the invariants of every stress episode)."""
    from dronecine.occlusion import segment_distance
    from dronecine.skeleton import centroid
    from dronecine.stress import StressCase, case_take, run_case

    from .conftest import walking_motion

    lead = walking_motion(duration=8.0, speed=0.0)  # a dancer standing, facing +x
    case = StressCase(seed=3, clip=0, start_s=0.0, method="paper", wind_mps=0.0, drift_sigma_m=0.0, dropout=0.0,
                      delay_s=0.0, partner_kind="crossing", partner_distance_m=1.2, partner_bearing_deg=90.0,
                      partner_speed=1.0)
    take = case_take(case, [lead], [])
    walker = centroid(take.joints[:, 1])
    mid = int(np.searchsorted(take.t, take.duration / 2))
    c0 = centroid(lead.joints[0])
    np.testing.assert_allclose(walker[mid, :2], c0[:2] + [1.2, 0.0], atol=0.05)  # on the line, 1.2 m ahead
    assert walker[0, 1] < -2.9 and walker[-1, 1] > 2.9  # from 3 m to one side to 3 m to the other
    row = run_case((case, take, "point-mass", EpisodeConfig(disturbances=CALM), 1))
    assert row["violations"] == [] and row["clearance_min_m"] >= 1.0
    rec = run_episode(take, replace(EpisodeConfig(method="paper", vehicle="point-mass", disturbances=CALM),
                                    seed=3))
    lead_c = centroid(take.joints[rec.frame_index, 0])
    walker_c = centroid(take.joints[rec.frame_index, 1])
    between = segment_distance(rec.position * [1, 1, 0], lead_c * [1, 1, 0], walker_c * [1, 1, 0],
                               walker_c * [1, 1, 0])
    assert between.min() < 0.3  # it did walk between them


def test_stress_draws_every_kind_of_take_of_two():
    from dronecine.stress import PARTNER_KINDS, draw_case

    kinds = {draw_case(s, 3, [10.0, 12.0, 9.0], ["paper"], couples=[15.0], two=True).partner_kind for s in range(40)}
    assert kinds == set(PARTNER_KINDS)
    assert {draw_case(s, 3, [10.0, 12.0, 9.0], ["paper"], two=True).partner_kind for s in range(40)} == \
        {"pair", "crossing"}
    assert draw_case(1, 3, [10.0, 12.0, 9.0], ["paper"]).partner_kind == ""  # solo stress unchanged


def test_the_couples_visibility_is_lowest_looking_along_the_line_through_them():
    """Two performers one behind the other along x: seen from +x or -x the front one hides the
    back one; seen from +y or -y nobody is hidden."""
    from dronecine.viewpoint import couple_visibility

    pair = np.stack([t_pose((-0.5, 0.0)), t_pose((0.5, 0.0), facing_deg=180.0)])
    v = couple_visibility(pair)
    assert v[0] < 0.7 and v[180] < 0.7 and v[90] == 1.0 and v[270] == 1.0
    assert v.min() >= 0.0 and v.max() == 1.0


@pytest.mark.skipif(not (Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu" / "scenes.json").exists(),
                    reason="needs ../shared/data/cmu")
@pytest.mark.parametrize("seed", [2614757762, 575919545])
def test_stress_episodes_that_drove_the_reference_to_the_speed_limit_keep_the_jerk_limit(seed):
    """Two episodes of ``stress ../shared/data/cmu --couples`` (a dancer crossing, with
    ``rehearsed``; a couple, with ``px4-follow``) in which the reference reached 4 m/s while
    turning: the clip of the velocity at the limit was a jerk spike (94 and 57 m/s^3 against
    12). The acceleration that adds speed now comes down first, within the jerk limit. (Since the
    trajectories are tracked with feed-forward these episodes no longer reach the limit; the
    mechanism itself is tested at the limit in ``test_jerk_limited.py``.)"""
    from dronecine.motion import find_takes, load_performance
    from dronecine.planners import PLANNERS
    from dronecine.skeleton import Take
    from dronecine.stress import case_take, draw_case, run_case

    cmu = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"
    motions, couples = [], []
    for name, files in find_takes([cmu]):
        take = load_performance(files, name)
        if isinstance(take, Take):
            couples.append(take)
            motions += [take.performer(k) for k in range(take.performers)]
        else:
            motions.append(take)
    case = draw_case(seed, len(motions), [m.duration for m in motions], list(PLANNERS.names),
                     [c.duration for c in couples], two=True)
    row = run_case((case, case_take(case, motions, couples), "point-mass", EpisodeConfig(), 1))
    assert row["peak_speed_xy"] <= EpisodeConfig().airframe.max_speed_xy * (1 + 1e-6)
    assert row["violations"] == [] and row["peak_jerk_xy"] <= EpisodeConfig().airframe.max_jerk_xy * (1 + 1e-6)


def test_a_couples_start_pose_is_clear_of_every_performer_the_lead_too():
    """Round the couple centroid the lead is nearer than R: the start turns clear of everyone by
    the clearance, the lead included (a live take-off there is refused otherwise); where nowhere on
    the circle is that clear, it is the point farthest from everyone."""
    from dronecine.safety import nearest_joint_distance
    from dronecine.start_pose import start_pose

    circle = EpisodeConfig().circle
    lead, partner = t_pose((0.0, 0.0)), t_pose((1.2, 0.0), facing_deg=180.0)  # face to face, 1.2 m apart
    everyone = np.concatenate([lead, partner])
    c = everyone.mean(axis=0)
    pos, _, _ = start_pose(still(lead, 1.0), circle, partner[None], 1.85, couple=True)
    assert nearest_joint_distance(pos[:2], everyone) >= 1.85
    assert np.hypot(*(pos[:2] - c[:2])) == pytest.approx(2.5)
    # 2.0 m: no point of the circle is that far from both; the start is the farthest there is
    pos, _, _ = start_pose(still(lead, 1.0), circle, partner[None], 2.0, couple=True)
    th = np.radians(np.arange(0.0, 360.0, 0.25))
    ring = np.stack([c[0] + 2.5 * np.cos(th), c[1] + 2.5 * np.sin(th)], axis=1)
    farthest = max(nearest_joint_distance(p, everyone) for p in ring)
    assert nearest_joint_distance(pos[:2], everyone) == pytest.approx(farthest, abs=0.02)


def test_a_simulated_episode_starts_clear_of_the_partner_by_the_safe_distance_and_the_margin():
    """The start pose in front of the lead (4 m out on +x, filming the lead) has the partner 1.75 m
    from it: clear of the safe distance (1.5 m) but not of it and the margin (2.0 m), which the take-off
    rule asks for. The episode's own start turns round the lead until the partner is 2.0 m away."""
    from dronecine.safety import nearest_joint_distance

    cfg = EpisodeConfig(vehicle="point-mass", disturbances=CALM, subject="lead")
    radius = cfg.circle.radius
    partner = t_pose((radius - 1.75, 0.0))
    take = make_take([still(t_pose(), 1.0, name="lead"), still(partner, 1.0, name="partner")])
    rec = run_episode(take, cfg)
    start = rec.position[0, :2]
    safety = cfg.safety
    assert nearest_joint_distance(np.array([radius, 0.0]), partner) < safety.safe_distance + safety.margin
    assert nearest_joint_distance(start, partner) >= safety.safe_distance + safety.margin - 1e-6
    assert np.hypot(*start) == pytest.approx(radius, abs=1e-6)  # still on the circle round the lead
