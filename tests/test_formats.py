"""BVH, C3D, Kinect (CSV and JSON lines) against the spec's facts and each other."""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest

from dronecine.errors import InputError
from dronecine.motion import detect_format, load_motion
from dronecine.motion.kinect import KINECT_JOINTS
from dronecine.skeleton import JOINT_INDEX, JOINT_NAMES, SEGMENTS, segment_lengths

from .conftest import EMBEDDED, SHARED, need

THORAX_M = 2.11039 * 0.0254 / 0.45  # the ASF thorax bone, which the BVH conversion does not have


@pytest.fixture(scope="module")
def bvh_and_amc():
    return (load_motion(need(SHARED / "bvh" / "05_03.bvh")), load_motion(need(SHARED / "cmu" / "05_03.amc")))


def test_bvh_matches_amc_frame_by_frame(bvh_and_amc):
    b, a = bvh_and_amc
    assert b.n_frames == a.n_frames == 434  # the rest-pose row is dropped: row k is AMC frame k + 1
    assert b.fps == pytest.approx(120.0, rel=1e-4)
    d = np.linalg.norm(b.joints - a.joints, axis=2)
    for name in ("spine_base", "knee_left", "knee_right", "foot_left", "foot_right"):
        assert d[:, JOINT_INDEX[name]].max() < 0.01, name  # within 1 cm on every frame
    # the upper body sits one thorax bone (11.9 cm) away, rigidly: same rotations, shorter spine
    for name in ("spine_shoulder", "shoulder_left", "shoulder_right", "elbow_left", "elbow_right"):
        assert d[:, JOINT_INDEX[name]] == pytest.approx(THORAX_M, abs=0.002), name
    assert d[:, JOINT_INDEX["head"]].max() < THORAX_M + 0.01
    # hands: the thorax plus the conversion's hand point at the wrist, not the hand's end
    assert d[:, [JOINT_INDEX["hand_left"], JOINT_INDEX["hand_right"]]].max() < 0.23


def test_bvh_mixamo_prefixed_names(tmp_path):
    src = need(SHARED / "bvh" / "05_03.bvh").read_text()
    renamed = src
    for name in ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RightUpLeg", "RightLeg", "RightFoot",
                 "RightToeBase", "Neck", "Head", "LeftArm", "RightArm", "LeftForeArm", "RightForeArm", "LeftHand",
                 "RightHand"):
        renamed = renamed.replace(f"JOINT {name}\n", f"JOINT mixamorig:{name}\n").replace(
            f"ROOT {name}\n", f"ROOT mixamorig:{name}\n")
    p = tmp_path / "rig.bvh"
    p.write_text(renamed)
    from dronecine.motion.bvh import load_bvh

    m = load_bvh(p, name_map="mixamo", units_to_m=0.0254 / 0.45)
    assert m.n_frames == 435  # mixamo files have no rest-pose row to drop
    ref = load_motion(SHARED / "bvh" / "05_03.bvh")
    np.testing.assert_allclose(m.joints[1:], ref.joints, atol=1e-6)
    # in Mixamo's default unit (cm) this rig is 23 cm tall: the sanity check says so
    with pytest.raises(InputError, match="implausible for a person"):
        load_motion(p, bvh_map="mixamo")


def test_c3d_plausible_skeleton():
    m = load_motion(need(SHARED / "c3d" / "85_02.c3d"))
    assert m.n_frames == 810 and m.fps == 120.0
    sd = segment_lengths(m.joints).std(axis=0)
    for (a, b), s in zip(SEGMENTS, sd, strict=True):
        # pelvis-centre -> knee crosses the hip and knee -> toe the ankle: they bend, and are not limbs
        if (a, b) in (("spine_base", "knee_left"), ("spine_base", "knee_right"),
                      ("knee_left", "foot_left"), ("knee_right", "foot_right")):
            assert s < 0.05, (a, b, s)
        else:
            assert s < 0.03, (a, b, s)
    feet = m.joints[:, [JOINT_INDEX["foot_left"], JOINT_INDEX["foot_right"]], 2].min(axis=1)
    assert 0.0 < np.percentile(feet, 10) < 0.06  # toe markers a few cm above the floor when standing
    head = m.joints[:, JOINT_INDEX["head"], 2]
    assert 1.4 < np.median(head - feet) < 2.0


def _c3d_variant(tmp_path, edit):
    import ezc3d

    c = ezc3d.c3d(str(need(SHARED / "c3d" / "85_02.c3d")))
    edit(c)
    p = tmp_path / "v.c3d"
    c.write(str(p))
    return p


def test_c3d_gaps_prefixes_and_duplicates(tmp_path):
    base = load_motion(need(SHARED / "c3d" / "85_02.c3d"))

    def short_gap(c):
        pts = c["data"]["points"]
        labels = [s.split(":")[-1] for s in c["parameters"]["POINT"]["LABELS"]["value"]]
        pts[:3, labels.index("LELB"), 100:120] = np.nan  # 20 frames = 0.17 s
        c["data"]["points"] = pts

    m = load_motion(_c3d_variant(tmp_path, short_gap))
    k = JOINT_INDEX["elbow_left"]
    assert np.all(np.isfinite(m.joints))
    assert np.abs(m.joints[100:120, k] - base.joints[100:120, k]).max() < 0.05
    assert any("filled elbow_left" in n for n in m.notes)

    def long_gap(c):
        pts = c["data"]["points"]
        labels = [s.split(":")[-1] for s in c["parameters"]["POINT"]["LABELS"]["value"]]
        pts[:3, labels.index("RKNE"), 200:300] = np.nan
        c["data"]["points"] = pts

    with pytest.raises(InputError, match=r"knee_right is missing from 1\.667 s to 2\.492 s"):
        load_motion(_c3d_variant(tmp_path, long_gap))

    def relabel(c):
        # no subject prefix, and LTHI relabelled LFWT: a duplicate label, whose first occurrence counts
        labels = [s.split(":")[-1] for s in c["parameters"]["POINT"]["LABELS"]["value"]]
        labels[4] = "LFWT"
        c["parameters"]["POINT"]["LABELS"]["value"] = labels

    m = load_motion(_c3d_variant(tmp_path, relabel))
    np.testing.assert_allclose(m.joints, base.joints, atol=1e-6)


def _jsonl_from_csv(csv_path, out):
    lines = []
    for row in csv_path.read_text().splitlines():
        cells = row.rstrip(",").split(",")
        t = int(cells[0]) / 1e7
        joints = {}
        for k, name in enumerate(KINECT_JOINTS):
            x, y, z, state = (float(v) for v in cells[1 + 4 * k: 5 + 4 * k])
            if state > 0:
                joints[name] = [x, y, z]
        lines.append(json.dumps({"t": t, "joints": joints}))
    out.write_text("\n".join(lines) + "\n")
    return out


@pytest.mark.parametrize("clip", ["Ges01_wavehand", "Ges02_balancinghands", "Ges03_drawlines"])
def test_kinect_standing_person_floor_and_uniform_rate(clip, tmp_path):
    src = need(SHARED / "kinect" / f"{clip}.csv")
    assert detect_format(src) == "kinect"
    m = load_motion(src)
    assert np.allclose(np.diff(m.t), np.diff(m.t)[0])  # resampled to a uniform rate
    assert 25 < m.fps < 35
    feet = m.joints[:, [JOINT_INDEX["foot_left"], JOINT_INDEX["foot_right"]], 2]
    assert feet.min() == pytest.approx(0.0, abs=1e-12)
    assert np.median(feet.min(axis=1)) < 0.05
    height = np.median(m.joints[:, JOINT_INDEX["head"], 2] - feet.min(axis=1))
    assert 1.3 < height < 1.9  # the Kinect head joint is the head's centre
    assert m.joints[:, JOINT_INDEX["head"], 2].min() > m.joints[:, JOINT_INDEX["spine_shoulder"], 2].max() - 0.1
    j = load_motion(_jsonl_from_csv(src, tmp_path / f"{clip}.jsonl"))
    np.testing.assert_allclose(j.joints, m.joints, atol=1e-9)


def test_kinect_world_axes():
    m = load_motion(need(SHARED / "kinect" / "Ges01_wavehand.csv"))
    row = (SHARED / "kinect" / "Ges01_wavehand.csv").read_text().splitlines()[0].rstrip(",").split(",")
    head = [float(v) for v in row[1 + 4 * 3: 4 + 4 * 3]]
    base = [float(v) for v in row[1: 4]]
    # world = (-x, z, y): the head is above the spine base by the camera-space y difference
    dz = m.joints[0, JOINT_INDEX["head"], 2] - m.joints[0, JOINT_INDEX["spine_base"], 2]
    assert dz == pytest.approx(head[1] - base[1], abs=1e-9)
    dx = m.joints[0, JOINT_INDEX["head"], 0] - m.joints[0, JOINT_INDEX["spine_base"], 0]
    assert dx == pytest.approx(-(head[0] - base[0]), abs=1e-9)


def test_gzip_is_transparent(tmp_path):
    src = need(SHARED / "kinect" / "Ges01_wavehand.csv")
    gz = tmp_path / "g.csv.gz"
    gz.write_bytes(gzip.compress(src.read_bytes()))
    np.testing.assert_array_equal(load_motion(gz).joints, load_motion(src).joints)


def test_sanity_checks(tmp_path):
    from dronecine.motion.normalized import write_motion
    from dronecine.skeleton import Motion

    m = load_motion(EMBEDDED / "05_02.amc")
    cases = {
        "tiny.npz": (Motion(t=m.t, joints=m.joints / 10, fps=m.fps), "implausible for a person"),
        "frozen.npz": (Motion(t=m.t, joints=np.repeat(m.joints[:1], m.n_frames, 0), fps=m.fps), "never move"),
        "one.npz": (Motion(t=m.t[:1], joints=m.joints[:1], fps=m.fps), "at least 2"),
        "slow.npz": (Motion(t=m.t * 1000, joints=m.joints, fps=0.12), "frame rate"),
    }
    for name, (motion, message) in cases.items():
        write_motion(motion, tmp_path / name)
        with pytest.raises(InputError, match=message):
            load_motion(tmp_path / name)
    assert len(JOINT_NAMES) == 13


def test_c3d_with_analog_channels(tmp_path):
    import ezc3d

    src = ezc3d.c3d(str(need(SHARED / "c3d" / "85_02.c3d")))
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [120]
    c["parameters"]["POINT"]["LABELS"]["value"] = list(src["parameters"]["POINT"]["LABELS"]["value"])
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1200]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ["force_x", "force_y"]
    c["data"]["points"] = src["data"]["points"]
    c["data"]["analogs"] = np.zeros((1, 2, 8100))
    c.add_parameter("POINT", "UNITS", "mm")
    p = tmp_path / "analog.c3d"
    c.write(str(p))
    m = load_motion(p)
    np.testing.assert_allclose(m.joints, load_motion(SHARED / "c3d" / "85_02.c3d").joints, atol=1e-6)
    # and cut short, it is refused rather than padded
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(p.read_bytes()[: p.stat().st_size // 3])
    with pytest.raises(InputError, match="truncated C3D"):
        load_motion(cut)
