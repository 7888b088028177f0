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
