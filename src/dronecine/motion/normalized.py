"""The normalized 13-joint formats written by ``dronecine convert`` and read back exactly.

* CSV: header ``t,head_x,head_y,head_z,…,foot_right_z`` (spec joint order), seconds and metres,
  written with 17 significant digits so that a round trip is exact.
* NPZ: ``t (T,)``, ``joints (T, 13, 3)``, ``names (13,)``, ``fps``.
"""

from __future__ import annotations

import csv
import io
import zipfile
from pathlib import Path

import numpy as np

from dronecine.errors import InputError
from dronecine.files import atomic_output, atomic_path
from dronecine.motion.io import clip_name, open_text, read_bytes
from dronecine.skeleton import JOINT_NAMES, Motion

CSV_HEADER: tuple[str, ...] = ("t",) + tuple(f"{j}_{a}" for j in JOINT_NAMES for a in "xyz")


def write_csv(motion: Motion, path: str | Path) -> None:
    with atomic_output(path) as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(CSV_HEADER)
        flat = motion.joints.reshape(motion.n_frames, -1)
        for t, row in zip(motion.t, flat, strict=True):
            w.writerow([repr(float(t))] + [repr(float(v)) for v in row])


def write_npz(motion: Motion, path: str | Path) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, t=motion.t, joints=motion.joints, names=np.array(JOINT_NAMES),
                     fps=np.float64(motion.fps))


def write_motion(motion: Motion, path: str | Path) -> None:
    """Write ``OUT.csv`` or ``OUT.npz`` by the extension."""
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        write_csv(motion, path)
    elif suffix == ".npz":
        write_npz(motion, path)
    else:
        raise InputError(path, f"unknown output format {suffix or '(none)'!r}: use .csv or .npz")


def read_csv(path: str | Path) -> Motion:
    text = open_text(path)
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise InputError(path, f"malformed CSV ({exc})") from None
    if not rows or tuple(c.strip() for c in rows[0]) != CSV_HEADER:
        raise InputError(path, "not a normalized dronecine CSV (header must be t,head_x,…,foot_right_z)",
                         line=1)
    values = np.empty((len(rows) - 1, len(CSV_HEADER)))
    for i, row in enumerate(rows[1:]):
        if len(row) != len(CSV_HEADER):
            raise InputError(path, f"row has {len(row)} columns, expected {len(CSV_HEADER)}", line=i + 2)
        try:
            values[i] = [float(c) for c in row]
        except ValueError:
            raise InputError(path, "non-numeric value", line=i + 2) from None
        if not np.all(np.isfinite(values[i])):
            raise InputError(path, "non-finite value (NaN or infinity)", line=i + 2)
    return _motion(path, values[:, 0], values[:, 1:].reshape(-1, len(JOINT_NAMES), 3), fps=None)


def read_npz(path: str | Path) -> Motion:
    data = read_bytes(path)
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            missing = [k for k in ("t", "joints") if k not in z.files]
            if missing:
                raise InputError(path, f"NPZ has no array {missing[0]!r}")
            t = np.asarray(z["t"], dtype=float)
            joints = np.asarray(z["joints"], dtype=float)
            fps = float(z["fps"]) if "fps" in z.files else None
            if "names" in z.files and tuple(str(n) for n in z["names"]) != JOINT_NAMES:
                raise InputError(path, "NPZ joint names differ from the 13-joint model")
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as exc:
        raise InputError(path, f"not a readable NPZ file ({type(exc).__name__}: {exc})") from None
    if joints.ndim != 3 or joints.shape[1:] != (len(JOINT_NAMES), 3) or t.shape != (joints.shape[0],):
        raise InputError(path, f"NPZ arrays have shapes t{t.shape}, joints{joints.shape}; "
                               "expected t (T,), joints (T, 13, 3)")
    if not (np.all(np.isfinite(joints)) and np.all(np.isfinite(t))):
        raise InputError(path, "NPZ has non-finite values (NaN or infinity)")
    return _motion(path, t, joints, fps)


def _motion(path: str | Path, t: np.ndarray, joints: np.ndarray, fps: float | None) -> Motion:
    if len(t) == 0:
        raise InputError(path, "no frames")
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise InputError(path, f"frame times are not increasing at frame {k + 1}")
    if fps is None:
        fps = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return Motion(t=t, joints=joints, fps=float(fps), name=clip_name(path), source=str(path))
