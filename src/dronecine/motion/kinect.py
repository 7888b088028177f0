"""Kinect v2 body recordings: the Labanotation-Suite CSV layout and a JSON-lines form.

CSV: no header; per row a timestamp in 100 ns ticks, then the 25 joints of the SDK's JointType
order, each ``x, y, z, state`` (metres, camera space: x to the sensor's left, y up, z away;
state 0 not tracked, 1 inferred, 2 tracked). JSON lines: one frame per line,
``{"t": seconds, "joints": {"Head": [x, y, z], ...}}`` with the SDK's joint names (a live
stream will reuse it).

Both become the 13-joint motion (spec section 1): world = ``(-x, z, y)``; not-tracked joints
are gaps (filled when at most 0.25 s long, reported otherwise); inferred joints are kept and
counted; the uneven frame times are resampled to a uniform rate; the floor is set so that the
lowest foot sample of the clip is at z = 0.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dronecine.errors import InputError
from dronecine.motion.gaps import MAX_GAP_S, fill_gaps
from dronecine.motion.io import clip_name, open_text
from dronecine.skeleton import JOINT_INDEX, JOINT_NAMES, Motion

KINECT_JOINTS: tuple[str, ...] = (
    "SpineBase", "SpineMid", "Neck", "Head", "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft",
    "HipRight", "KneeRight", "AnkleRight", "FootRight", "SpineShoulder", "HandTipLeft", "ThumbLeft",
    "HandTipRight", "ThumbRight",
)
# spec section 1: our joint -> Kinect v2 JointType
KINECT_MAP: dict[str, str] = {
    "head": "Head", "spine_shoulder": "SpineShoulder", "spine_base": "SpineBase",
    "shoulder_left": "ShoulderLeft", "shoulder_right": "ShoulderRight",
    "elbow_left": "ElbowLeft", "elbow_right": "ElbowRight", "hand_left": "HandLeft", "hand_right": "HandRight",
    "knee_left": "KneeLeft", "knee_right": "KneeRight", "foot_left": "FootLeft", "foot_right": "FootRight",
}
TICKS_PER_S = 1e7


def kinect_to_world(cam: np.ndarray) -> np.ndarray:
    """Kinect v2 camera space (x to the sensor's left, y up, z away) to the world: ``(-x, z, y)``."""
    return np.stack([-cam[..., 0], cam[..., 2], cam[..., 1]], axis=-1)


def _to_motion(path: Path, t: np.ndarray, cam: np.ndarray, state: np.ndarray, fps: float | None,
               t0: float | None = None, floor: float | None = None, name: str | None = None) -> Motion:
    """``cam (T, 13, 3)`` in camera space with ``state (T, 13)`` -> resampled world motion; ``t0``
    and ``floor`` (world z) put several bodies of one recording on one clock and one floor."""
    src = str(path)
    if len(t) < 2:
        raise InputError(src, f"{len(t)} frame(s); at least 2 are needed")
    order = np.argsort(t, kind="stable")
    t, cam, state = t[order], cam[order], state[order]
    keep = np.concatenate([[True], np.diff(t) > 0])  # drop repeated timestamps
    start = t[keep][0] if t0 is None else t0
    t, cam, state = t[keep] - start, cam[keep], state[keep]
    if len(t) < 2:
        raise InputError(src, "all frames share one timestamp")
    cam = np.where((state == 0)[..., None], np.nan, cam)
    notes = []
    inferred = int((state == 1).sum())
    if inferred:
        notes.append(f"{inferred} inferred joint samples kept")
    world = kinect_to_world(cam)
    world, filled = fill_gaps(t, world, MAX_GAP_S, src, JOINT_NAMES)
    notes += filled
    step = float(np.median(np.diff(t))) if fps is None else 1.0 / fps
    if not np.isfinite(step) or step <= 0:
        raise InputError(src, "cannot find a frame rate from the timestamps")
    grid = np.arange(t[0], t[-1] + 1e-9, step)
    uniform = np.empty((len(grid), len(JOINT_NAMES), 3))
    for j in range(len(JOINT_NAMES)):
        for a in range(3):
            uniform[:, j, a] = np.interp(grid, t, world[:, j, a])
    feet = uniform[:, [JOINT_INDEX["foot_left"], JOINT_INDEX["foot_right"]], 2]
    uniform[..., 2] -= feet.min() if floor is None else floor
    return Motion(t=grid, joints=uniform, fps=1.0 / step, name=name or clip_name(path), source=src,
                  notes=tuple(notes))


def read_kinect_csv(path: str | Path) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The bodies of a Kinect v2 CSV: ``{id: (t (s), camera-space joints (T, 13, 3), state (T, 13))}``
    in the order they first appear. The Labanotation-Suite layout (``timestamp`` + 25 x 4 columns)
    is one body, id 0; with a body column after the timestamp (``timestamp, body id, 25 x 4``, the
    SDK's ``TrackingId`` or a body index: rows of one timestamp are the bodies of one frame) there
    may be several."""
    p = Path(path)
    text = open_text(p)
    idx = [KINECT_JOINTS.index(KINECT_MAP[n]) for n in JOINT_NAMES]
    width = 4 * len(KINECT_JOINTS)
    layout: int | None = None
    bodies: dict[int, tuple[list, list, list]] = {}
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        cells = line.rstrip().rstrip(",").split(",")
        if layout is None and len(cells) in (1 + width, 2 + width):
            layout = len(cells)
        if len(cells) != (layout or 1 + width):
            raise InputError(p, f"{len(cells)} columns, expected {layout or 1 + width} (timestamp + 25 joints x "
                                "(x, y, z, state), or timestamp, body id + 25 joints x (x, y, z, state))",
                             line=lineno)
        try:
            vals = np.array([float(c) for c in cells])
        except ValueError:
            raise InputError(p, "non-numeric value", line=lineno) from None
        if not np.all(np.isfinite(vals)):
            raise InputError(p, "non-finite value (NaN or infinity)", line=lineno)
        body = 0
        if layout == 2 + width:
            if vals[1] != int(vals[1]) or vals[1] < 0:
                raise InputError(p, f"body id {cells[1]!r} is not a non-negative integer", line=lineno)
            body = int(cells[1]) if cells[1].strip().isdigit() else int(vals[1])
        joints = vals[-width:].reshape(len(KINECT_JOINTS), 4)
        st = joints[idx, 3]
        if not np.all(np.isin(st, (0, 1, 2))):
            raise InputError(p, "tracking state must be 0, 1 or 2", line=lineno)
        rows = bodies.setdefault(body, ([], [], []))
        rows[0].append(vals[0] / TICKS_PER_S)
        rows[1].append(joints[idx, :3])
        rows[2].append(st)
    if not bodies:
        raise InputError(p, "no frames")
    return {b: (np.array(r[0]), np.array(r[1]), np.array(r[2])) for b, r in bodies.items()}


def load_kinect_csv(path: str | Path, fps: float | None = None) -> Motion:
    p = Path(path)
    bodies = read_kinect_csv(p)
    if len(bodies) > 1:
        raise InputError(p, f"holds {len(bodies)} bodies (ids {', '.join(map(str, bodies))}): a take of several "
                            "performers, which film, evaluate, stream, stress and convert read as one")
    (t, cam, state), = bodies.values()
    return _to_motion(p, t, cam, state, fps)


def load_kinect_csv_bodies(path: str | Path, fps: float | None = None) -> list[Motion]:
    """Every body of a Kinect CSV as a motion on the recording's one clock and floor (the first
    body to appear first), named ``<file>-body<id>``."""
    p = Path(path)
    bodies = read_kinect_csv(p)
    t0 = min(float(t.min()) for t, _, _ in bodies.values())
    motions = [_to_motion(p, t, cam, state, fps, t0=t0, floor=0.0,
                          name=clip_name(p) if len(bodies) == 1 else f"{clip_name(p)}-body{b}")
               for b, (t, cam, state) in bodies.items()]
    feet = [JOINT_INDEX["foot_left"], JOINT_INDEX["foot_right"]]
    floor = min(float(m.joints[:, feet, 2].min()) for m in motions)  # one floor for all, as one body's
    return [Motion(m.t, m.joints - np.array([0.0, 0.0, floor]), m.fps, m.name, m.source, m.notes) for m in motions]


def load_kinect_jsonl(path: str | Path, fps: float | None = None) -> Motion:
    p = Path(path)
    text = open_text(p)
    rows_t, rows_xyz, rows_state = [], [], []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            frame = json.loads(line)
            t = float(frame["t"])
            joints = frame["joints"]
            if not isinstance(joints, dict):
                raise TypeError("'joints' is not an object")
            if not np.isfinite(t):
                raise ValueError("'t' is not finite")
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise InputError(p, f"not a frame object {{\"t\": …, \"joints\": {{…}}}} ({exc})", line=lineno) from None
        xyz = np.full((len(JOINT_NAMES), 3), np.nan)
        state = np.zeros(len(JOINT_NAMES))
        for j, name in enumerate(JOINT_NAMES):
            v = joints.get(KINECT_MAP[name])
            if v is None:
                continue
            try:
                arr = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise InputError(p, f"joint {KINECT_MAP[name]} is not [x, y, z]", line=lineno) from None
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise InputError(p, f"joint {KINECT_MAP[name]} is not three finite numbers", line=lineno)
            xyz[j] = arr
            state[j] = 2
        rows_t.append(t)
        rows_xyz.append(xyz)
        rows_state.append(state)
    if not rows_t:
        raise InputError(p, "no frames")
    return _to_motion(p, np.array(rows_t), np.array(rows_xyz), np.array(rows_state), fps)
