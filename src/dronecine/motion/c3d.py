"""CMU Vicon markers (C3D) through ezc3d, mapped to the 13 joints (spec section 1).

Labels may carry a subject prefix (``Male:LFWT``); a duplicated label uses its first
occurrence; a marker sample is missing when it is NaN or its residual is negative. A joint
averages its available markers; a joint with none in a frame is a gap, filled when at most
0.25 s long, reported otherwise.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np

from dronecine.errors import InputError
from dronecine.motion.gaps import fill_gaps
from dronecine.motion.io import read_bytes
from dronecine.skeleton import JOINT_NAMES, Motion

MAX_GAP_S = 0.25

CMU_MARKERS: dict[str, tuple[str, ...]] = {
    "head": ("LFHD", "RFHD", "LBHD", "RBHD"),
    "spine_shoulder": ("C7", "CLAV"),
    "spine_base": ("LFWT", "RFWT", "LBWT", "RBWT"),
    "shoulder_left": ("LSHO",),
    "shoulder_right": ("RSHO",),
    "elbow_left": ("LELB",),
    "elbow_right": ("RELB",),
    "hand_left": ("LWRA", "LWRB", "LFIN"),
    "hand_right": ("RWRA", "RWRB", "RFIN"),
    "knee_left": ("LKNE",),
    "knee_right": ("RKNE",),
    "foot_left": ("LTOE", "LMT5"),
    "foot_right": ("RTOE", "RMT5"),
}

UNIT_SCALE = {"mm": 0.001, "cm": 0.01, "m": 1.0}


def _read(path: Path):
    import ezc3d  # noqa: PLC0415

    data = read_bytes(path)
    if len(data) < 512:
        raise InputError(path, f"not a C3D file ({len(data)} bytes, shorter than one header block)")
    if data[1] != 0x50:
        raise InputError(path, "not a C3D file (no C3D signature in the header)")
    fd, tmp = tempfile.mkstemp(suffix=".c3d")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        try:
            c = ezc3d.c3d(tmp, extract_forceplat_data=False)
        except Exception as exc:  # ezc3d raises RuntimeError/IndexError/... on corrupt files
            raise InputError(path, f"unreadable C3D ({type(exc).__name__}: {str(exc)[:120] or 'no detail'})") from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    _check_size(path, c, len(data))
    return c


def _check_size(path: Path, c, size: int) -> None:
    """ezc3d pads a truncated file's missing frames; refuse it instead of passing zeros on."""
    try:
        start = int(np.ravel(c["parameters"]["POINT"]["DATA_START"]["value"])[0])
        scale = float(np.ravel(c["parameters"]["POINT"]["SCALE"]["value"])[0])
        hp = c["header"]["points"]
        frames = int(hp["last_frame"]) - int(hp["first_frame"]) + 1
        # a lower bound: the point data alone (analog samples, when present, come on top)
        per_frame = int(hp["size"]) * 4
    except (KeyError, IndexError, ValueError, TypeError) as exc:
        raise InputError(path, f"C3D header lacks its data layout ({type(exc).__name__})") from None
    expected = (start - 1) * 512 + frames * per_frame * (4 if scale < 0 else 2)
    if frames < 1 or start < 2:
        raise InputError(path, f"C3D header declares {frames} frames from block {start}")
    if size < expected:
        raise InputError(path, f"truncated C3D: {size} bytes, the header's {frames} frames need {expected}")


def load_c3d(path: str | Path, markers: dict[str, tuple[str, ...]] | None = None,
             max_gap_s: float = MAX_GAP_S) -> Motion:
    p = Path(path)
    c = _read(p)
    try:
        labels = [str(s).strip() for s in c["parameters"]["POINT"]["LABELS"]["value"]]
        rate = float(np.ravel(c["parameters"]["POINT"]["RATE"]["value"])[0])
        units = str(c["parameters"]["POINT"].get("UNITS", {"value": ["mm"]})["value"][0]).strip().lower()
        pts = np.asarray(c["data"]["points"], dtype=float)  # (4, M, T)
        res = np.asarray(c["data"]["meta_points"]["residuals"], dtype=float)  # (1, M, T)
    except (KeyError, IndexError, ValueError, TypeError) as exc:
        raise InputError(p, f"C3D lacks point data or parameters ({exc})") from None
    if not (0 < rate < 1e5) or not np.isfinite(rate):
        raise InputError(p, f"implausible point rate {rate:g} Hz")
    if pts.shape[2] == 0:
        raise InputError(p, "C3D has no frames")
    scale = UNIT_SCALE.get(units)
    if scale is None:
        raise InputError(p, f"unknown point units {units!r}")
    index: dict[str, int] = {}
    for i, label in enumerate(labels):
        index.setdefault(label.split(":")[-1].strip().upper(), i)  # first occurrence of a duplicate
    markers = markers or CMU_MARKERS
    xyz = pts[:3].transpose(2, 1, 0) * scale  # (T, M, 3)
    missing = ~np.isfinite(xyz).all(axis=2)
    if res.size:
        missing |= res[0].T < 0
    xyz = np.where(missing[..., None], np.nan, xyz)
    n = xyz.shape[0]
    joints = np.full((n, len(JOINT_NAMES), 3), np.nan)
    for j, name in enumerate(JOINT_NAMES):
        cols = [index[m] for m in markers[name] if m in index]
        if not cols:
            raise InputError(p, f"no marker of {name} ({', '.join(markers[name])}) in the file")
        with np.errstate(invalid="ignore"), _quiet():
            joints[:, j] = np.nanmean(xyz[:, cols], axis=1)
    t = np.arange(n) / rate
    joints, notes = fill_gaps(t, joints, max_gap_s, str(p), JOINT_NAMES)
    return Motion(t=t, joints=joints, fps=rate, name=p.name.split(".")[0], source=str(p), notes=tuple(notes))


@contextlib.contextmanager
def _quiet():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield
