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
