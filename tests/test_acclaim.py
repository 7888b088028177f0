"""The ASF/AMC reader against the real CMU files and an independent forward kinematics."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dronecine.errors import InputError
from dronecine.motion import load_motion
from dronecine.motion.acclaim import forward_kinematics, read_amc, read_asf
from dronecine.skeleton import JOINT_INDEX

from .conftest import CMU, EMBEDDED, need

SCALE = (1 / 0.45) * 0.0254

FRAMES = {"05_01": 598, "05_02": 1123, "05_03": 434, "05_10": 817, "60_01": 2242, "60_05": 1678}


@pytest.mark.parametrize("clip,frames", FRAMES.items())
def test_frame_counts_and_rate(clip, frames):
    m = load_motion(need(CMU / f"{clip}.amc"))
    assert m.n_frames == frames
    assert m.fps == 120.0
    assert m.t[0] == 0.0 and m.t[1] == pytest.approx(1 / 120)


def test_unit_and_axis_conversion_of_the_root(motion_05_02):
    # first frame's root line: "root 4.32281 16.5929 -15.2362 ..."; CMU (x, y, z) Y-up -> (x, -z, y)
    expected = np.array([4.32281, 15.2362, 16.5929]) * SCALE
    np.testing.assert_allclose(motion_05_02.joint("spine_base")[0], expected, atol=1e-9)


def _independent_chain(asf_text: str, amc_frame: dict[str, list[float]], chain: list[str]) -> np.ndarray:
    """Hand-computed FK of one chain with SciPy rotations (extrinsic 'xyz' = Rz Ry Rx)."""
    bones = {}
    for block in re.findall(r"begin(.*?)end", asf_text.split(":bonedata")[1].split(":hierarchy")[0], re.S):
        name = re.search(r"name\s+(\S+)", block).group(1)
        direction = np.array([float(v) for v in re.search(r"direction\s+(\S+)\s+(\S+)\s+(\S+)", block).groups()])
        length = float(re.search(r"length\s+(\S+)", block).group(1))
        axis = [float(v) for v in re.search(r"axis\s+(\S+)\s+(\S+)\s+(\S+)", block).groups()]
        dof = re.search(r"dof\s+([^\n]+)", block)
        bones[name] = (direction, length, axis, dof.group(1).split() if dof else [])
    root = amc_frame["root"]
    pos = np.array(root[:3])
    g = Rotation.from_euler("xyz", root[3:6], degrees=True)
    for name in chain:
        direction, length, axis, dof = bones[name]
        c = Rotation.from_euler("xyz", axis, degrees=True)
        vals = dict(zip(dof, amc_frame.get(name, []), strict=False))
        m = Rotation.from_euler("xyz", [vals.get("rx", 0.0), vals.get("ry", 0.0), vals.get("rz", 0.0)], degrees=True)
        g = g * c * m * c.inv()
        pos = pos + length * g.apply(direction)
    return np.array([pos[0], -pos[2], pos[1]]) * SCALE


def _amc_frame(path, index: int) -> dict[str, list[float]]:
    lines = path.read_text().splitlines()
    start = lines.index(str(index + 1))
    out = {}
    for line in lines[start + 1:]:
        w = line.split()
        if len(w) == 1 and w[0].isdigit():
            break
        out[w[0]] = [float(v) for v in w[1:]]
    return out


_SPINE = ["lowerback", "upperback", "thorax"]
CHAINS = {
    "head": _SPINE + ["lowerneck", "upperneck", "head"],
    "spine_shoulder": _SPINE,
    "spine_base": [],
    "shoulder_left": _SPINE + ["lclavicle"],
    "shoulder_right": _SPINE + ["rclavicle"],
    "elbow_left": _SPINE + ["lclavicle", "lhumerus"],
    "elbow_right": _SPINE + ["rclavicle", "rhumerus"],
    "hand_left": _SPINE + ["lclavicle", "lhumerus", "lradius", "lwrist", "lhand"],
    "hand_right": _SPINE + ["rclavicle", "rhumerus", "rradius", "rwrist", "rhand"],
    "knee_left": ["lhipjoint", "lfemur"],
    "knee_right": ["rhipjoint", "rfemur"],
    "foot_left": ["lhipjoint", "lfemur", "ltibia", "lfoot"],
    "foot_right": ["rhipjoint", "rfemur", "rtibia", "rfoot"],
}


@pytest.mark.parametrize("frame", [0, 1, 400, 777, 1122])
@pytest.mark.parametrize("joint", CHAINS)
def test_forward_kinematics_matches_an_independent_chain(motion_05_02, frame, joint):
    asf_text = need(EMBEDDED / "05.asf").read_text()
    expected = _independent_chain(asf_text, _amc_frame(EMBEDDED / "05_02.amc", frame), CHAINS[joint])
    got = motion_05_02.joints[frame, JOINT_INDEX[joint]]
    assert np.linalg.norm(got - expected) < 1e-3  # the bound: 1 mm
    assert np.linalg.norm(got - expected) < 1e-6  # in fact: a micrometre (quaternion round-off)


def test_bone_lengths_are_constant_over_time():
    sk = read_asf(need(EMBEDDED / "05.asf"))
    ends = forward_kinematics(sk, read_amc(EMBEDDED / "05_02.amc", sk))
    for name, bone in sk.bones.items():
        if name == "root":
            continue
        d = np.linalg.norm(ends[name] - ends[bone.parent or "root"], axis=1)
        np.testing.assert_allclose(d, bone.length, rtol=0, atol=1e-9)


@pytest.mark.parametrize("clip", ["05_02", "60_03"])
def test_plausible_body(clip):
    m = load_motion(need(CMU / f"{clip}.amc"))
    j = m.joints
    head = j[:, JOINT_INDEX["head"], 2]
    shoulders = j[:, [JOINT_INDEX["shoulder_left"], JOINT_INDEX["shoulder_right"]], 2].max(axis=1)
    assert np.all(head > shoulders)
    feet = j[:, [JOINT_INDEX["foot_left"], JOINT_INDEX["foot_right"]], 2]
    # standing: the lower foot stays within a few centimetres of the ground
    assert np.percentile(feet.min(axis=1), 50) == pytest.approx(0.05, abs=0.06)
    height = np.median(head - feet.min(axis=1))
    assert 1.4 < height < 2.0


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_truncated_amc_names_the_frame_and_line(tmp_path):
    src = (EMBEDDED / "05_02.amc").read_text().splitlines()
    cut = _write(tmp_path, "05_02.amc", "\n".join(src[:40]) + "\n")
    (tmp_path / "05.asf").write_text((EMBEDDED / "05.asf").read_text())
    with pytest.raises(InputError, match=r"05_02.amc:34: AMC frame 2 is incomplete"):
        load_motion(cut)


def test_non_numeric_and_unknown_bone(tmp_path):
    (tmp_path / "05.asf").write_text(need(EMBEDDED / "05.asf").read_text())
    src = (EMBEDDED / "05_02.amc").read_text().splitlines()
    bad = list(src)
    bad[5] = "lowerback -18.546 abc 3.95342"
    with pytest.raises(InputError, match=r":6: non-numeric value for bone 'lowerback'"):
        load_motion(_write(tmp_path, "05_02.amc", "\n".join(bad)))
    bad = list(src)
    bad[5] = "tail 1 2 3"
    with pytest.raises(InputError, match=r":6: unknown bone 'tail'"):
        load_motion(_write(tmp_path, "05_02.amc", "\n".join(bad)))


def test_missing_skeleton(tmp_path):
    p = _write(tmp_path, "07_01.amc", "1\nroot 0 0 0 0 0 0\n")
    with pytest.raises(InputError, match="no skeleton file 07.asf beside it"):
        load_motion(p)


def test_explicit_skeleton_and_gzip(tmp_path):
    import gzip

    gz = tmp_path / "clip.amc.gz"
    gz.write_bytes(gzip.compress((EMBEDDED / "05_02.amc").read_bytes()))
    m = load_motion(gz, skeleton=EMBEDDED / "05.asf")
    assert m.n_frames == 1123
    np.testing.assert_array_equal(m.joints, load_motion(EMBEDDED / "05_02.amc").joints)


def test_unicode_digits_are_not_frame_numbers(tmp_path):
    (tmp_path / "05.asf").write_text(need(EMBEDDED / "05.asf").read_text())
    p = _write(tmp_path, "05_01.amc", "²\n")  # str.isdigit() says True; int() would raise
    with pytest.raises(InputError, match="expected a frame number"):
        load_motion(p)
