"""Left is left, for every reader: the facing that the 13 joints give (``(shoulder_left -
shoulder_right) x up``, spec section 1) must point where the body independently says it faces.

The independent facts are anatomical, taken from the raw files with the spec's axis maps
written out here: toes point forward of the ankle (CMU ASF/AMC bone ends, Kinect ankle -> foot),
the sternum is in front of the neck's back (C3D CLAV vs C7) and the heel behind the toe, a
person recorded by a Kinect faces the sensor, and a BVH and an AMC of one take face alike. A
reader that swaps left and right, or mirrors an axis, turns the facing round and fails here.
"""

from __future__ import annotations

import numpy as np
import pytest

from dronecine.motion import load_motion
from dronecine.motion.acclaim import forward_kinematics, read_amc, read_asf
from dronecine.motion.kinect import KINECT_JOINTS
from dronecine.motion.normalized import write_motion
from dronecine.skeleton import facing

from .conftest import EMBEDDED, SHARED, need


def _unit_xy(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)[..., :2]
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _agreement(f: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Cosine, per frame, between the facing and a horizontal reference direction."""
    return np.sum(f * _unit_xy(reference), axis=-1)


def test_amc_facing_agrees_with_the_feet():
    asf, amc = EMBEDDED / "05.asf", EMBEDDED / "05_02.amc"
    m = load_motion(amc)
    sk = read_asf(asf)
    ends = forward_kinematics(sk, read_amc(amc, sk))
    # CMU data axes (x, y, z), Y up -> world (x, -z, y); the bone ends: tibia = ankle, foot = ball of the foot
    to_world = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    toes = sum((ends[f] - ends[t]) @ to_world.T for t, f in (("ltibia", "lfoot"), ("rtibia", "rfoot")))
    cos = _agreement(facing(m.joints), toes)
    assert np.median(cos) > 0.8
    assert (cos > 0).mean() > 0.95


def test_bvh_faces_like_the_amc_of_the_same_take():
    b = load_motion(need(SHARED / "bvh" / "05_03.bvh"))
    a = load_motion(need(SHARED / "cmu" / "05_03.amc"))
    cos = np.sum(facing(b.joints) * facing(a.joints), axis=-1)
    assert cos.min() > 0.95


def test_c3d_facing_agrees_with_the_chest_and_the_feet():
    import ezc3d

    path = need(SHARED / "c3d" / "85_02.c3d")
    m = load_motion(path)
    c = ezc3d.c3d(str(path))
    labels = [str(s).split(":")[-1] for s in c["parameters"]["POINT"]["LABELS"]["value"]]
    pts = c["data"]["points"][:3]  # (3, markers, frames), Z up (spec section 1: world = (x, y, z) / 1000)

    def marker(name: str) -> np.ndarray:
        return pts[:, labels.index(name), :].T

    chest = marker("CLAV") - marker("C7")  # the sternum is in front of the back of the neck
    feet = (marker("LTOE") - marker("LHEE")) + (marker("RTOE") - marker("RHEE"))
    n = min(m.n_frames, chest.shape[0])
    f = facing(m.joints[:n])
    # subject 85 jumps and flips: while the body is inverted the chest's horizontal direction
    # turns round, so the agreement is judged by the median and a clear majority of frames
    for ref in (chest[:n], feet[:n]):
        ok = np.all(np.isfinite(ref), axis=1) & (np.linalg.norm(ref[:, :2], axis=1) > 1e-6)
        cos = _agreement(f[ok], ref[ok])
        assert np.median(cos) > 0.9
        assert (cos > 0).mean() > 0.8


def _kinect_raw(path):
    """Camera-space joints by Kinect name, from the CSV columns (timestamp, 25 x (x, y, z, state))."""
    rows = np.array([[float(v) for v in line.rstrip(",").split(",")] for line in path.read_text().splitlines()])
    xyz = rows[:, 1:].reshape(len(rows), len(KINECT_JOINTS), 4)[..., :3]
    return {name: xyz[:, k] for k, name in enumerate(KINECT_JOINTS)}


def _kinect_to_world(p: np.ndarray) -> np.ndarray:
    # Kinect camera space: x to the sensor's left, y up, z away from the sensor -> world (-x, z, y)
    return np.stack([-p[:, 0], p[:, 2], p[:, 1]], axis=-1)


@pytest.mark.parametrize("clip", ["Ges01_wavehand", "Ges02_balancinghands", "Ges03_drawlines"])
@pytest.mark.parametrize("form", ["csv", "jsonl"])
def test_kinect_person_faces_the_sensor_and_their_toes(clip, form, tmp_path):
    src = need(SHARED / "kinect" / f"{clip}.csv")
    if form == "jsonl":
        from .test_formats import _jsonl_from_csv

        src_loaded = load_motion(_jsonl_from_csv(src, tmp_path / f"{clip}.jsonl"))
    else:
        src_loaded = load_motion(src)
    f = facing(src_loaded.joints)
    raw = _kinect_raw(src)
    # the sensor sits at the world origin: a person recorded by it faces it
    base = _kinect_to_world(raw["SpineBase"])
    toward_sensor = -np.median(base, axis=0)
    cos = f @ _unit_xy(toward_sensor)
    assert np.median(cos) > 0.8 and (cos > 0).mean() > 0.95
    # and their toes point the way they face (ankle -> foot, both feet; the resampled clip keeps the rate)
    toes = sum(_kinect_to_world(raw[b]) - _kinect_to_world(raw[a]) for a, b in (("AnkleLeft", "FootLeft"),
                                                                               ("AnkleRight", "FootRight")))
    toes_dir = _unit_xy(np.median(toes, axis=0))
    assert np.median(f @ toes_dir) > 0.7


def test_a_synthetic_kinect_frame_of_a_person_facing_the_sensor(tmp_path):
    """Built from the physical description, not the reader's formula: a person 2.5 m in front of
    the sensor faces it, so their left hand is on the sensor's right, which is camera -x."""
    cam = {name: (0.0, 0.0, 2.5) for name in KINECT_JOINTS}
    cam.update({"Head": (0.0, 0.6, 2.5), "SpineShoulder": (0.0, 0.4, 2.5), "SpineBase": (0.0, -0.1, 2.5),
                "ShoulderLeft": (-0.2, 0.38, 2.5), "ShoulderRight": (0.2, 0.38, 2.5),
                "ElbowLeft": (-0.45, 0.38, 2.5), "ElbowRight": (0.45, 0.38, 2.5),
                "HandLeft": (-0.7, 0.5, 2.5), "HandRight": (0.7, 0.38, 2.5),  # the left hand is raised
                "KneeLeft": (-0.1, -0.55, 2.45), "KneeRight": (0.1, -0.55, 2.45),
                "FootLeft": (-0.1, -1.0, 2.4), "FootRight": (0.1, -1.0, 2.4)})
    lines = []
    for k in range(10):
        cells = [str(int(k * 333_333))]
        for name in KINECT_JOINTS:
            x, y, z = cam[name]
            y += 0.2 * k / 9 if name == "HandLeft" else 0.0  # waving, so that the clip is not frozen
            cells += [f"{x:.4f}", f"{y:.4f}", f"{z:.4f}", "2"]
        lines.append(",".join(cells))
    p = tmp_path / "facing.csv"
    p.write_text("\n".join(lines) + "\n")
    m = load_motion(p)
    assert facing(m.joints[0]) == pytest.approx([0.0, -1.0], abs=1e-9)  # the sensor is at -y from the person
    j = {name: m.joints[0, k] for k, name in enumerate(("head", "spine_shoulder", "spine_base", "shoulder_left",
                                                         "shoulder_right", "elbow_left", "elbow_right", "hand_left",
                                                         "hand_right", "knee_left", "knee_right", "foot_left",
                                                         "foot_right"))}
    assert j["hand_left"][2] > j["hand_right"][2]  # the raised hand is the left one
    # facing -y, the person's left is +x in the world (left = up x forward = z x -y = +x)
    assert j["shoulder_left"][0] > j["shoulder_right"][0]


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_normalized_files_keep_left_and_right(tmp_path, suffix):
    m = load_motion(EMBEDDED / "05_02.amc")
    p = tmp_path / f"m{suffix}"
    write_motion(m, p)
    np.testing.assert_allclose(facing(load_motion(p).joints), facing(m.joints), atol=1e-6)
