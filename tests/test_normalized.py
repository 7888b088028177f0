"""``convert`` formats round-trip exactly."""

from __future__ import annotations

import numpy as np
import pytest

from dronecine.errors import InputError
from dronecine.motion import load_motion
from dronecine.motion.normalized import CSV_HEADER, write_motion


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_round_trip_is_exact(motion_05_02, tmp_path, suffix):
    out = tmp_path / ("m" + suffix)
    write_motion(motion_05_02, out)
    back = load_motion(out)
    np.testing.assert_array_equal(back.joints, motion_05_02.joints)
    np.testing.assert_array_equal(back.t, motion_05_02.t)
    assert back.fps == pytest.approx(120.0)


def test_csv_header(motion_05_02, tmp_path):
    out = tmp_path / "m.csv"
    write_motion(motion_05_02, out)
    header = out.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "head_x", "head_y", "head_z"]
    assert header[-1] == "foot_right_z" and len(header) == 40 and tuple(header) == CSV_HEADER


def test_bad_csv_values(motion_05_02, tmp_path):
    out = tmp_path / "m.csv"
    write_motion(motion_05_02, out)
    lines = out.read_text().splitlines()
    lines[3] = lines[3].replace(lines[3].split(",")[5], "nan", 1)
    out.write_text("\n".join(lines))
    with pytest.raises(InputError, match=r"m.csv:4: non-finite value"):
        load_motion(out)


def test_there_and_back_is_continuous_and_long_enough(motion_05_02):
    """A short clip made long without a jump: forwards, then backwards; no step between frames
    larger than the clip's own largest step, and the turnarounds land on the end frames."""
    from dronecine.skeleton import there_and_back

    m = motion_05_02
    long = there_and_back(m, 3.0 * m.duration)
    assert long.duration >= 3.0 * m.duration
    assert np.all(np.diff(long.t) > 0)
    own = np.abs(np.diff(m.joints, axis=0)).max()
    assert np.abs(np.diff(long.joints, axis=0)).max() <= own + 1e-12
    n = m.n_frames
    np.testing.assert_array_equal(long.joints[:n], m.joints)
    np.testing.assert_array_equal(long.joints[n - 1:2 * n - 1], m.joints[::-1])
    np.testing.assert_array_equal(long.joints[2 * n - 2], m.joints[0])
