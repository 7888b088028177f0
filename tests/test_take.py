"""A take of several performers on one clock (spec v3 section 9): made from motions, from files
named together, and from a folder's scenes.json; bad input is one line."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from dronecine.errors import InputError
from dronecine.motion import find_takes, load_motion, load_take, read_scenes
from dronecine.skeleton import Motion, make_take

from .conftest import CMU, EMBEDDED, need, t_pose


def walker(fps: float, duration: float, speed: float, start: float = 0.0, name: str = "w") -> Motion:
    t = np.arange(0.0, duration + 1e-9, 1.0 / fps) + start
    joints = np.repeat(t_pose()[None], len(t), axis=0)
    joints[:, :, 0] += speed * t[:, None]
    return Motion(t, joints, fps, name=name)


def test_the_same_frames_are_kept_and_another_rate_is_resampled_on_the_leads_clock():
    lead = walker(120.0, 4.0, 1.0, name="lead")
    partner = walker(30.0, 3.0, -0.5, name="partner")  # a quarter of the rate, a shorter clip
    take = make_take([lead, partner])
    assert take.names == ("lead", "partner") and take.performers == 2
    assert take.t[0] == 0.0 and take.duration == pytest.approx(3.0)  # the span both cover
    np.testing.assert_array_equal(take.joints[:, 0], lead.joints[: len(take.t)])  # the lead as it was
    # the partner linearly interpolated at the lead's 120 Hz: exact for a walk at constant speed
    expected = t_pose()[None] + np.zeros((len(take.t), 1, 1))
    expected[:, :, 0] += -0.5 * take.t[:, None]
    np.testing.assert_allclose(take.joints[:, 1], expected, atol=1e-12)
    np.testing.assert_allclose(take.centroid(), take.joints.mean(axis=2).mean(axis=1))
    assert take.lead.name == "lead" and take.performer(1).n_frames == len(take.t)


def test_performers_whose_time_ranges_do_not_overlap_are_refused():
    with pytest.raises(ValueError, match="time ranges do not overlap"):
        make_take([walker(30.0, 2.0, 1.0, name="a"), walker(30.0, 2.0, 1.0, start=5.0, name="b")])


@pytest.mark.skipif(not CMU.exists(), reason="needs ../shared/data/cmu")
def test_the_shared_couple_is_one_take_and_the_folder_holds_fifteen():
    take = load_take([CMU / "60_01.amc", CMU / "61_01.amc"])
    a, b = load_motion(CMU / "60_01.amc"), load_motion(CMU / "61_01.amc")
    assert take.names == ("60_01", "61_01") and len(take.t) == a.n_frames == b.n_frames
    np.testing.assert_array_equal(take.joints[:, 1], b.joints)  # same frames: nothing resampled
    scenes = read_scenes(CMU)
    assert sorted(scenes) == [f"60_0{k}" for k in range(1, 6)]
    takes = dict(find_takes([CMU]))
    # every solo file and each scene's lead: the 10 solo clips of subject 5 and the 5 couples
    assert len(takes) == 15 and not [n for n in takes if n.startswith("61_")]
    assert [p.name for p in takes["60_03"]] == ["60_03.amc", "61_03.amc"]
    assert [p.name for p in takes["05_02"]] == ["05_02.amc"]


def test_scenes_naming_a_missing_file_or_malformed_are_one_line(tmp_path):
    shutil.copy(need(EMBEDDED / "05.asf"), tmp_path / "05.asf")
    shutil.copy(EMBEDDED / "05_02.amc", tmp_path / "05_02.amc")
    (tmp_path / "scenes.json").write_text(json.dumps({"duet": ["05_02.amc", "05_99.amc"]}))
    with pytest.raises(InputError, match=r"scenes.json: take 'duet' names 05_99.amc, which is not in"):
        find_takes([tmp_path])
    (tmp_path / "scenes.json").write_text('{"duet": "05_02.amc"}')
    with pytest.raises(InputError, match='expected {"TAKE"'):
        read_scenes(tmp_path)
    (tmp_path / "scenes.json").write_text("{not json")
    with pytest.raises(InputError, match="not a JSON object"):
        read_scenes(tmp_path)
    (tmp_path / "scenes.json").unlink()
    assert find_takes([tmp_path]) == [("05_02", [tmp_path / "05_02.amc"])]  # no scenes: every file solo


def test_the_guard_keeps_clear_of_a_partner_the_planner_does_not_film():
    """A lead walking at 1 m/s along x, Follow-Me holding its start offset 2.5 m in front of it; a
    partner walking with it along x and across, from 4 m to the side, through the point the drone
    holds (at 4 s). Filming the lead alone, blind to the partner, the drone meets her; with the take
    the guard sees her too: no commanded position within the safe distance of any joint, no breach
    by truth, and the recorded clearance is to anyone."""
    from dataclasses import replace

    from dronecine.config import DISTURBANCE_CHOICES, EpisodeConfig
    from dronecine.episode import run_episode
    from dronecine.metrics import frame_metrics, summarize

    from .conftest import walking_motion

    lead = walking_motion(duration=8.0, speed=1.0)
    cfg = replace(EpisodeConfig(method="follow-me", vehicle="point-mass", subject="lead"),
                  disturbances=DISTURBANCE_CHOICES["off"])
    blind = run_episode(lead, cfg)  # blind to the partner, so its path does not depend on her
    k = int(np.searchsorted(blind.t, 4.0))
    ahead = blind.position[k, :2] - blind.centroid[k, :2]  # where the drone flies, relative to the lead
    # the partner keeps step with the lead and walks across, through that point at 4 s (T-pose centre)
    crossing = np.stack([np.full_like(lead.t, ahead[0]), ahead[1] + 4.0 - 1.0 * lead.t, np.zeros_like(lead.t)],
                        axis=1)
    partner = Motion(lead.t, lead.joints + crossing[:, None, :], lead.fps, name="partner")
    take = make_take([lead, partner], name="walk")
    to_partner = np.linalg.norm(partner.joints[blind.frame_index] - blind.position[:, None, :], axis=2).min()
    assert to_partner < 1.0  # today's system: within a metre of the dancer it cannot see
    rec = run_episode(take, cfg)
    fm = frame_metrics(rec, take)
    s = summarize(rec, fm)
    joints = take.joints.reshape(len(take.t), -1, 3)[rec.frame_index]
    by_truth = np.linalg.norm(joints - rec.position[:, None, :], axis=2).min(axis=1)
    assert s.clearance_min_m == pytest.approx(by_truth.min(), abs=1e-9) and s.safety_breaches == 0
    assert s.clearance_min_m >= 1.0 and fm.clearance.min() == pytest.approx(by_truth.min(), abs=1e-9)
    assert s.setpoint_clearance_min_m >= cfg.safety.safe_distance - 1e-6
    # the lead is still what is filmed: the same clip, the same seed, the same frames
    assert rec.clip == blind.clip and len(rec.t) == len(blind.t)


def test_evaluate_films_a_scenes_takes_once_each_with_the_clearance_to_anyone(tmp_path, capsys):
    """A folder with a solo clip and a couple named in scenes.json: Table I has one row per take
    (never one per file), the couple's named by its scene and flown with both performers."""
    from dronecine.cli import main
    from dronecine.motion.normalized import write_motion

    shutil.copy(need(EMBEDDED / "05.asf"), tmp_path / "05.asf")
    shutil.copy(EMBEDDED / "05_02.amc", tmp_path / "05_02.amc")
    lead = load_motion(EMBEDDED / "05_02.amc")
    write_motion(Motion(lead.t, lead.joints, lead.fps, name="lead"), tmp_path / "lead.npz")
    # the partner dances the lead's steps 3 m to its side
    write_motion(Motion(lead.t, lead.joints + [0.0, 3.0, 0.0], lead.fps), tmp_path / "partner.npz")
    (tmp_path / "scenes.json").write_text(json.dumps({"duet": ["lead.npz", "partner.npz"]}))
    out = tmp_path / "t.json"
    assert main(["evaluate", str(tmp_path), "--method", "fixed", "--vehicle", "point-mass", "--json", str(out)]) == 0
    rows = {r["clip"]: r for r in json.loads(out.read_text())["clips"]}
    assert sorted(rows) == ["05_02", "duet"] and rows["duet"]["performers"] == 2
    assert "performers" not in rows["05_02"] and rows["duet"]["safety_breaches"] == 0
    assert "Table I — 2 clips" in capsys.readouterr().out


def test_a_takes_start_pose_turns_the_least_that_clears_every_other_performer():
    """The spec's start pose (in front of the subject) where the partner stands is turned round the
    subject by the smallest whole degree that puts the partner's every joint the clearance away;
    a solo take starts where the spec says."""
    import math

    from dronecine.config import ViewingCircle
    from dronecine.safety import nearest_joint_distance
    from dronecine.start_pose import start_pose

    from .conftest import walking_motion

    lead = walking_motion(duration=2.0, speed=0.5)  # facing +x: the spec's start is (2.5, 0)
    circle = ViewingCircle()
    solo, _, _ = start_pose(lead, circle)
    np.testing.assert_allclose(solo[:2], [2.5, 0.0], atol=1e-12)
    np.testing.assert_array_equal(start_pose(lead, circle, np.empty((0, 13, 3)), 2.0)[0], solo)
    partner = t_pose((2.3, 0.2), facing_deg=180.0)[None]  # facing the lead, just inside the circle
    pos, _, _ = start_pose(lead, circle, partner, 2.0)
    assert nearest_joint_distance(pos[:2], partner[0]) >= 2.0
    c = lead.joints[0].mean(axis=0)
    turn = round(math.degrees(math.atan2(pos[1] - c[1], pos[0] - c[0])))
    for smaller in range(-abs(turn) + 1, abs(turn)):  # every smaller turn, either way, is too near
        p = np.array([c[0] + 2.5 * math.cos(math.radians(smaller)), c[1] + 2.5 * math.sin(math.radians(smaller))])
        assert nearest_joint_distance(p, partner[0]) < 2.0, smaller


def test_a_take_round_trips_through_the_normalized_csv_and_npz_with_its_performers(tmp_path, capsys):
    """``convert A B OUT``: a performer column (CSV) or axis (NPZ), read back exactly as the take;
    a file of one performer's reader says what such a file is, in one line."""
    from dronecine.cli import main
    from dronecine.motion import load_performance
    from dronecine.motion.normalized import write_motion

    lead = walker(30.0, 2.0, 1.0, name="lead")
    partner = walker(30.0, 2.0, -0.5, name="partner")
    partner = Motion(partner.t, partner.joints + [0.0, 1.5, 0.0], partner.fps, name="partner")
    write_motion(lead, tmp_path / "lead.npz")
    write_motion(partner, tmp_path / "partner.npz")
    for ext in ("csv", "npz"):
        out = tmp_path / f"duet.{ext}"
        assert main(["convert", str(tmp_path / "lead.npz"), str(tmp_path / "partner.npz"), str(out)]) == 0
        assert "2 performers (lead, partner)" in capsys.readouterr().out
        take = load_performance([out])
        assert take.names == ("lead", "partner") and take.performers == 2
        np.testing.assert_array_equal(take.joints[:, 0], lead.joints)
        np.testing.assert_array_equal(take.joints[:, 1], partner.joints)
        np.testing.assert_array_equal(take.t, lead.t)
        with pytest.raises(InputError, match="a take of several performers"):
            load_motion(out)
    text = (tmp_path / "duet.csv").read_text().splitlines()
    assert text[0].startswith("t,performer,head_x") and text[1].split(",")[1] == "lead"
    (tmp_path / "bad.csv").write_text("\n".join(text[:4] + text[5:]) + "\n")  # a frame without its partner row
    with pytest.raises(InputError, match=r"bad.csv:5: frame t = 0.0333+ has 1 performers' rows, expected 2"):
        load_performance([tmp_path / "bad.csv"])


@pytest.mark.skipif(not (CMU.parent / "kinect" / "Ges01_wavehand.csv").exists(), reason="needs ../shared/data/kinect")
def test_a_kinect_csv_with_a_body_column_is_a_take_on_one_clock_and_floor(tmp_path):
    """The real Labanotation-Suite recording, written again with a body column (timestamp, body id,
    25 x 4) and a second body 1 m to the sensor's left (camera x + 1 m: world x - 1 m) that starts
    a few frames later: a take whose lead is the recording as it was, the partner that body."""
    from dronecine.motion import load_performance
    from dronecine.motion.kinect import load_kinect_csv

    src = CMU.parent / "kinect" / "Ges01_wavehand.csv"
    rows = [r.rstrip().rstrip(",").split(",") for r in src.read_text().splitlines() if r.strip()]
    lines = []
    for k, r in enumerate(rows):
        lines.append(",".join([r[0], "72057594037928000", *r[1:]]))
        if k >= 3:  # the second body is tracked from the fourth frame on
            moved = [str(float(v) + 1.0) if i % 4 == 0 else v for i, v in enumerate(r[1:])]
            lines.append(",".join([r[0], "72057594037928001", *moved]))
    (tmp_path / "two.csv").write_text("\n".join(lines) + "\n")
    take = load_performance([tmp_path / "two.csv"])
    solo = load_kinect_csv(src)
    assert take.performers == 2 and take.names == ("two-body72057594037928000", "two-body72057594037928001")
    # the take is the span both are tracked in, on the lead's clock; the lead is the recording as
    # one body reads it (the same grid) but for the floor, one for both: the lowest foot of either,
    # which the second body's own resampling grid puts a hair lower (the same raw feet)
    late = (float(rows[3][0]) - float(rows[0][0])) / 1e7
    k0 = int(np.searchsorted(solo.t, late - 1e-9))
    same = solo.joints[k0:k0 + len(take.t)]
    np.testing.assert_allclose(take.joints[:, 0, :, :2], same[..., :2], atol=1e-12)
    dz = take.joints[:, 0, :, 2] - same[..., 2]
    assert dz.std() < 1e-12 and 0.0 <= dz.mean() < 1e-3
    # the second body, resampled on the lead's clock: 1 m along world -x (to within the resampling)
    shift = take.joints[:, 1] - take.joints[:, 0]
    np.testing.assert_allclose(shift.mean(axis=(0, 1)), [-1.0, 0.0, 0.0], atol=0.01)
    with pytest.raises(InputError, match="holds 2 bodies"):
        load_motion(tmp_path / "two.csv")


@pytest.mark.skipif(not (CMU.parent / "c3d" / "85_02.c3d").exists(), reason="needs ../shared/data/c3d")
def test_a_c3d_file_of_two_vicon_subjects_is_a_take(tmp_path):
    """Vicon's convention for several subjects in one file: each subject's labels carry its name as
    a prefix. The shared trial's 41 markers written again beside a copy 1 m along x under another
    prefix: a take whose lead is the trial as one subject reads it, the partner 1 m along x."""
    import ezc3d

    from dronecine.motion import load_performance

    src = CMU.parent / "c3d" / "85_02.c3d"
    c = ezc3d.c3d(str(src))
    labels = [str(s) for s in c["parameters"]["POINT"]["LABELS"]["value"]]
    pts = np.array(c["data"]["points"])
    two = ezc3d.c3d()
    two["parameters"]["POINT"]["RATE"]["value"] = [float(np.ravel(c["parameters"]["POINT"]["RATE"]["value"])[0])]
    two["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    two["parameters"]["POINT"]["LABELS"]["value"] = labels + [s.replace("Male:", "Partner:") for s in labels]
    two["data"]["points"] = np.concatenate([pts, pts + np.array([1000.0, 0.0, 0.0, 0.0])[:, None, None]], axis=1)
    two.write(str(tmp_path / "duet.c3d"))
    take = load_performance([tmp_path / "duet.c3d"])
    solo = load_motion(src)
    assert take.names == ("duet-Male", "duet-Partner")
    np.testing.assert_allclose(take.joints[:, 0], solo.joints, atol=1e-9)
    shift = np.broadcast_to([1.0, 0.0, 0.0], solo.joints.shape)
    np.testing.assert_allclose(take.joints[:, 1] - take.joints[:, 0], shift, atol=1e-9)
    with pytest.raises(InputError, match="holds 2 subjects"):
        load_motion(tmp_path / "duet.c3d")
