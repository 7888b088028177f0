"""The normalized 13-joint formats written by ``dronecine convert`` and read back exactly.

* CSV: header ``t,head_x,head_y,head_z,…,foot_right_z`` (spec joint order), seconds and metres,
  written with 17 significant digits so that a round trip is exact.
* NPZ: ``t (T,)``, ``joints (T, 13, 3)``, ``names (13,)``, ``fps``.

A take of several performers (spec v3 section 9) has a performer column or axis:

* CSV: header ``t,performer,head_x,…``, one row per frame and performer (the lead's rows first
  in each frame), ``performer`` its name; every performer has a row at every frame time;
* NPZ: ``joints (T, K, 13, 3)`` and ``performers (K,)``, the lead first.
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
from dronecine.skeleton import JOINT_NAMES, Motion, Take

CSV_HEADER: tuple[str, ...] = ("t",) + tuple(f"{j}_{a}" for j in JOINT_NAMES for a in "xyz")
TAKE_HEADER: tuple[str, ...] = ("t", "performer") + CSV_HEADER[1:]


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


def write_take_csv(take: Take, path: str | Path) -> None:
    with atomic_output(path) as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(TAKE_HEADER)
        flat = take.joints.reshape(len(take.t), take.performers, -1)
        for t, rows in zip(take.t, flat, strict=True):
            for name, row in zip(take.names, rows, strict=True):
                w.writerow([repr(float(t)), name] + [repr(float(v)) for v in row])


def write_take_npz(take: Take, path: str | Path) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, t=take.t, joints=take.joints, names=np.array(JOINT_NAMES),
                     performers=np.array(take.names), fps=np.float64(take.fps))


def write_motion(motion: Motion | Take, path: str | Path) -> None:
    """Write ``OUT.csv`` or ``OUT.npz`` by the extension (a take with its performer column or axis)."""
    suffix = Path(path).suffix.lower()
    take = isinstance(motion, Take)
    if suffix == ".csv":
        write_take_csv(motion, path) if isinstance(motion, Take) else write_csv(motion, path)
    elif suffix == ".npz":
        write_take_npz(motion, path) if isinstance(motion, Take) else write_npz(motion, path)
    else:
        raise InputError(path, f"unknown output format {suffix or '(none)'!r}: use .csv or .npz"
                         + (" (a take of several performers too)" if take else ""))


def read_normalized_take(path: str | Path) -> Take | None:
    """The take a normalized CSV or NPZ file holds when it has a performer column or axis; None
    for a file of one performer (read it with :func:`read_csv` / :func:`read_npz`)."""
    suffix = Path(str(path).lower().removesuffix(".gz")).suffix
    if suffix == ".csv":
        text = open_text(path)
        first = text.split("\n", 1)[0].strip().split(",")
        if tuple(c.strip() for c in first) != TAKE_HEADER:
            return None
        return _take_csv(path, text)
    if suffix == ".npz":
        data = read_bytes(path)
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                if "performers" not in z.files:
                    return None
                t = np.asarray(z["t"], dtype=float)
                joints = np.asarray(z["joints"], dtype=float)
                names = tuple(str(n) for n in z["performers"])
                fps = float(z["fps"]) if "fps" in z.files else None
        except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as exc:
            raise InputError(path, f"not a readable NPZ file ({type(exc).__name__}: {exc})") from None
        if joints.ndim != 4 or joints.shape[1:] != (len(names), len(JOINT_NAMES), 3) or t.shape != (joints.shape[0],):
            raise InputError(path, f"NPZ arrays have shapes t{t.shape}, joints{joints.shape}, performers "
                                   f"({len(names)},); expected t (T,), joints (T, K, 13, 3), performers (K,)")
        if not (np.all(np.isfinite(joints)) and np.all(np.isfinite(t))):
            raise InputError(path, "NPZ has non-finite values (NaN or infinity)")
        return _take(path, t, joints, names, fps)
    return None


def _take_csv(path: str | Path, text: str) -> Take:
    try:
        rows = list(csv.reader(io.StringIO(text)))[1:]
    except csv.Error as exc:
        raise InputError(path, f"malformed CSV ({exc})") from None
    names: list[str] = []
    times: list[float] = []
    frames: list[list[np.ndarray]] = []
    for i, row in enumerate(rows):
        line = i + 2
        if len(row) != len(TAKE_HEADER):
            raise InputError(path, f"row has {len(row)} columns, expected {len(TAKE_HEADER)}", line=line)
        try:
            t = float(row[0])
            values = np.array([float(c) for c in row[2:]])
        except ValueError:
            raise InputError(path, "non-numeric value", line=line) from None
        if not (np.isfinite(t) and np.all(np.isfinite(values))):
            raise InputError(path, "non-finite value (NaN or infinity)", line=line)
        name = row[1].strip()
        if not times or t != times[-1]:
            if frames and len(frames[-1]) != len(names):
                raise InputError(path, f"frame t = {times[-1]!r} has {len(frames[-1])} performers' rows, "
                                       f"expected {len(names)}", line=line)
            times.append(t)
            frames.append([])
        if len(times) == 1 and name not in names:
            names.append(name)
        k = len(frames[-1])
        if k >= len(names) or names[k] != name:
            raise InputError(path, f"performer {name!r} where {names[k] if k < len(names) else 'a new frame'!r} "
                                   "was expected (every frame lists the performers in the first frame's order)",
                             line=line)
        frames[-1].append(values.reshape(len(JOINT_NAMES), 3))
    if not frames:
        raise InputError(path, "no frames")
    if len(frames[-1]) != len(names):
        raise InputError(path, f"the last frame has {len(frames[-1])} performers' rows, expected {len(names)}")
    return _take(path, np.array(times), np.array(frames), tuple(names), None)


def _take(path: str | Path, t: np.ndarray, joints: np.ndarray, names: tuple[str, ...], fps: float | None) -> Take:
    if len(t) == 0:
        raise InputError(path, "no frames")
    if len(set(names)) != len(names) or not all(names):
        raise InputError(path, f"performer names must be distinct and not empty, got {list(names)}")
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise InputError(path, f"frame times are not increasing at frame {k + 1}")
    if fps is None:
        fps = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return Take(t - t[0], joints, names, float(fps), clip_name(path), (str(path),) * len(names))


def read_csv(path: str | Path) -> Motion:
    text = open_text(path)
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise InputError(path, f"malformed CSV ({exc})") from None
    if rows and tuple(c.strip() for c in rows[0]) == TAKE_HEADER:
        raise InputError(path, "a take of several performers (a performer column): film, evaluate, stream, "
                               "stress and convert read it as one", line=1)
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
            if "performers" in z.files:
                raise InputError(path, "a take of several performers (a performers axis): film, evaluate, "
                                       "stream, stress and convert read it as one")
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
