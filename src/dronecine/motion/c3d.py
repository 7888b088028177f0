"""CMU Vicon markers (C3D) through ezc3d, mapped to the 13 joints (spec section 1).

Several subjects in one file follow Vicon's convention: each subject's labels carry its name as a
prefix (``Alice:LFWT``, ``Bob:LFWT``); every prefix with a whole marker set is a performer of one
take (:func:`load_c3d_subjects`).

Labels may carry a subject prefix (``Male:LFWT``); a duplicated label uses its first
occurrence; a marker sample is missing when it is NaN or its residual is negative. A joint
averages its available markers; a joint with none in a frame is a gap, filled when at most
0.25 s long, reported otherwise.
"""

from __future__ import annotations

import contextlib
import os
import struct
import tempfile
from pathlib import Path

import numpy as np

from dronecine.errors import InputError
from dronecine.motion.gaps import MAX_GAP_S, fill_gaps
from dronecine.motion.io import clip_name, read_bytes
from dronecine.skeleton import JOINT_NAMES, Motion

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
    _check_size(path, data)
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
    return c


def _check_size(path: Path, data: bytes) -> None:
    """Refuse a file shorter than its own header says (ezc3d reads a cut-short file as fewer,
    or zero-padded, frames without a word).

    Read from the raw 512-byte header: words 2-5 (points, analog samples per frame, first and
    last frame), the scale factor (words 7-8: negative means 4-byte floats, else 2-byte
    integers) and the data start block (word 9), in the byte order of the processor type stored
    in the parameter section (84 Intel, 85 DEC, 86 MIPS).
    """
    param_block = data[0]
    proc_at = (param_block - 1) * 512 + 3 if param_block >= 1 else 3
    processor = data[proc_at] if proc_at < len(data) else 84
    order = ">" if processor == 86 else "<"
    points, analog, first, last = struct.unpack(order + "4H", data[2:10])
    if processor == 85:  # DEC: the sign bit of the float is the top bit of its second byte
        negative_scale = bool(data[13] & 0x80)
    else:
        negative_scale = struct.unpack(order + "f", data[12:16])[0] < 0
    start = struct.unpack(order + "H", data[16:18])[0]
    frames = last - first + 1
    if frames < 1 or start < 2:
        raise InputError(path, f"C3D header declares {frames} frames from block {start}")
    expected = (start - 1) * 512 + frames * (points * 4 + analog) * (4 if negative_scale else 2)
    if len(data) < expected:
        raise InputError(path, f"truncated C3D: {len(data)} bytes, the header's {frames} frames need {expected}")


def _subjects(labels: list[str], markers: dict[str, tuple[str, ...]]) -> dict[str, dict[str, int]]:
    """The label prefixes (Vicon's ``Subject:Marker``; "" for none) whose markers cover every
    joint, each with its marker -> column index (a duplicated label: its first occurrence)."""
    by_prefix: dict[str, dict[str, int]] = {}
    for i, label in enumerate(labels):
        prefix, _, marker = label.rpartition(":")
        by_prefix.setdefault(prefix.strip(), {}).setdefault(marker.strip().upper(), i)
    return {prefix: index for prefix, index in by_prefix.items()
            if all(any(m in index for m in markers[name]) for name in JOINT_NAMES)}


def load_c3d(path: str | Path, markers: dict[str, tuple[str, ...]] | None = None,
             max_gap_s: float = MAX_GAP_S) -> Motion:
    """One subject's motion; a file of several subjects (Vicon's label prefixes, each with a
    whole marker set) is a take, read by :func:`load_c3d_subjects`."""
    motions = load_c3d_subjects(path, markers, max_gap_s)
    if len(motions) > 1:
        raise InputError(path, f"holds {len(motions)} subjects ({', '.join(m.name for m in motions)}): a take of "
                               "several performers, which film, evaluate, stream, stress and convert read as one")
    return motions[0]


def load_c3d_subjects(path: str | Path, markers: dict[str, tuple[str, ...]] | None = None,
                      max_gap_s: float = MAX_GAP_S) -> list[Motion]:
    """Every subject of a C3D file, in the order their labels first appear: the labels' Vicon
    subject prefixes (``Alice:LFWT``, ``Bob:LFWT``) that each carry the whole marker set; a file
    without prefixes, or with one subject, gives one motion (as the CMU files do)."""
    p = Path(path)
    c = _read(p)
    try:
        labels = [str(s).strip() for s in c["parameters"]["POINT"]["LABELS"]["value"]]
        rate = float(np.ravel(c["parameters"]["POINT"]["RATE"]["value"])[0])
        units = str((list(c["parameters"]["POINT"].get("UNITS", {}).get("value", [])) or ["mm"])[0]).strip().lower()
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
    markers = markers or CMU_MARKERS
    subjects = _subjects(labels, markers)
    if len(subjects) < 2:  # one subject (whatever its prefix): every label, its prefix stripped
        index: dict[str, int] = {}
        for i, label in enumerate(labels):
            index.setdefault(label.split(":")[-1].strip().upper(), i)  # first occurrence of a duplicate
        subjects = {"": index}
    xyz = pts[:3].transpose(2, 1, 0) * scale  # (T, M, 3)
    missing = np.asarray(~np.isfinite(xyz).all(axis=2))
    if res.size:
        missing |= res[0].T < 0
    xyz = np.where(missing[..., None], np.nan, xyz)
    return [_subject(p, xyz, index, markers, rate, max_gap_s, prefix if len(subjects) > 1 else "")
            for prefix, index in subjects.items()]


def _subject(p: Path, xyz: np.ndarray, index: dict[str, int], markers: dict[str, tuple[str, ...]], rate: float,
             max_gap_s: float, prefix: str) -> Motion:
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
    name = clip_name(p) if not prefix else f"{clip_name(p)}-{prefix}"
    return Motion(t=t, joints=joints, fps=rate, name=name, source=str(p), notes=tuple(notes))


@contextlib.contextmanager
def _quiet():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield
