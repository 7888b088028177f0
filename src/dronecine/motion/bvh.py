"""BVH through bvhio (pinned in pyproject), behind a small adapter.

bvhio parses the file and does the forward kinematics; this module only picks the 13 joints by
a configurable name map, converts units and axes, and drops the CMU conversion's rest-pose row.

Shipped name maps: ``cmu`` (the widely used BVH conversion of the CMU database; spec section 1)
and ``mixamo`` (Mixamo / many game rigs, optionally prefixed ``mixamorig:``). A map names, per
joint, a BVH joint whose *position* is used, or ``"<joint>/end"`` for that joint's end site.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from dronecine.errors import InputError
from dronecine.geometry import yup_to_zup
from dronecine.motion.io import clip_name, read_bytes
from dronecine.skeleton import JOINT_NAMES, Motion

INCH = 0.0254

_CMU_NAMES: dict[str, str | tuple[str, ...]] = {
    "head": "Head/end", "spine_shoulder": "Neck", "spine_base": "Hips",
    "shoulder_left": "LeftArm", "shoulder_right": "RightArm",
    "elbow_left": "LeftForeArm", "elbow_right": "RightForeArm",
    "hand_left": "LeftHand", "hand_right": "RightHand",
    "knee_left": "LeftLeg", "knee_right": "RightLeg",
    "foot_left": "LeftToeBase", "foot_right": "RightToeBase",
}
# Mixamo rigs use the same names (behind an optional "mixamorig:" prefix) and end the head
# with a HeadTop_End joint; a tuple lists candidates, the first one present is used.
NAME_MAPS: dict[str, dict[str, str | tuple[str, ...]]] = {
    "cmu": _CMU_NAMES,
    "mixamo": {**_CMU_NAMES, "head": ("HeadTop_End", "Head/end")},
}


def check_structure(path: Path, data: bytes) -> None:
    """Refuse what bvhio cannot cope with before handing it over (a hierarchy cut short makes
    its parser loop forever): balanced braces, a MOTION section with its frame count and time,
    and that many rows of exactly one finite number per channel."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(path, "not a BVH file (not text)") from None
    lines = text.splitlines()
    if not lines or lines[0].strip() != "HIERARCHY":
        raise InputError(path, "not a BVH file (it must start with HIERARCHY)", line=1)
    try:
        motion_at = next(i for i, line in enumerate(lines) if line.strip() == "MOTION")
    except StopIteration:
        raise InputError(path, "no MOTION section (truncated in the hierarchy?)") from None
    depth, channels = 0, 0
    for i, line in enumerate(lines[1:motion_at], start=2):
        words = line.split()
        depth += line.count("{") - line.count("}")
        if depth < 0:
            raise InputError(path, "unbalanced '}' in the hierarchy", line=i)
        if words and words[0] == "CHANNELS":
            try:
                n = int(words[1])
            except (IndexError, ValueError):
                raise InputError(path, "CHANNELS needs a count", line=i) from None
            if n != len(words) - 2:
                raise InputError(path, f"CHANNELS says {n} but lists {len(words) - 2}", line=i)
            channels += n
    if depth != 0:
        raise InputError(path, "unbalanced braces in the hierarchy", line=motion_at + 1)
    if channels == 0:
        raise InputError(path, "the hierarchy has no channels")
    header = lines[motion_at + 1: motion_at + 3]
    try:
        frames = int(header[0].split(":")[1]) if header[0].strip().lower().startswith("frames:") else -1
        frame_time = float(header[1].split(":")[1]) if header[1].strip().lower().startswith("frame time:") else -1
    except (IndexError, ValueError):
        frames, frame_time = -1, -1.0
    if frames < 1 or not (0 < frame_time < 10):
        raise InputError(path, "MOTION needs 'Frames: N' (N >= 1) and 'Frame Time: seconds'", line=motion_at + 2)
    rows = [r for r in lines[motion_at + 3:] if r.strip()]
    if len(rows) < frames:
        raise InputError(path, f"header says {frames} frames, the file has {len(rows)} (truncated?)")
    for k, row in enumerate(rows[:frames]):
        lineno = motion_at + 4 + k
        words = row.split()
        if len(words) != channels:
            raise InputError(path, f"frame {k} has {len(words)} values, the hierarchy has {channels} channels",
                             line=lineno)
        try:
            vals = [float(w) for w in words]
        except ValueError:
            raise InputError(path, f"frame {k} has a non-numeric value", line=lineno) from None
        if not all(math.isfinite(v) for v in vals):
            raise InputError(path, f"frame {k} has a non-finite value", line=lineno)


def _bvh_source(path: Path) -> tuple[str, bool]:
    """A path bvhio can open (gunzipped into a temporary file if needed) and whether it is temporary."""
    data = read_bytes(path)
    check_structure(path, data)
    if data == path.read_bytes():
        return str(path), False
    tmp = tempfile.NamedTemporaryFile(suffix=".bvh", delete=False)
    tmp.write(data)
    tmp.close()
    return tmp.name, True


def load_bvh(path: str | Path, name_map: str | dict[str, str] = "cmu", units_to_m: float | None = None,
             y_up: bool = True, drop_rest_pose: bool | None = None) -> Motion:
    """Read a BVH file into the 13-joint :class:`Motion`.

    Args:
        name_map: ``"cmu"``, ``"mixamo"`` or a dict ``{joint: bvh name or "name/end"}``.
        units_to_m: metres per BVH unit; default: CMU's ``(1 / 0.45) * 0.0254`` for the ``cmu``
            map, centimetres (0.01) for ``mixamo``.
        y_up: the BVH's vertical axis is Y (BVH convention); it becomes the world's Z.
        drop_rest_pose: drop row 0 (the CMU conversion's rest pose); default True for ``cmu``.
    """
    import bvhio  # noqa: PLC0415  (a heavy import, only when a BVH is read)

    p = Path(path)
    mapping = NAME_MAPS.get(name_map) if isinstance(name_map, str) else dict(name_map)
    if mapping is None:
        raise InputError(p, f"unknown BVH name map {name_map!r}; known: {', '.join(NAME_MAPS)}")
    if units_to_m is None:
        units_to_m = INCH / 0.45 if name_map == "cmu" else 0.01
    if drop_rest_pose is None:
        drop_rest_pose = name_map == "cmu"
    src, temporary = _bvh_source(p)
    try:
        try:
            container = bvhio.readAsBvh(src)
            root = bvhio.readAsHierarchy(src)
        except Exception as exc:  # bvhio raises bare exceptions of many kinds on malformed files
            detail = str(exc).splitlines()[0][:120] if str(exc).strip() else "no detail"
            raise InputError(p, f"malformed BVH ({type(exc).__name__}: {detail})") from None
    finally:
        if temporary:
            Path(src).unlink(missing_ok=True)
    joints = {j.Name: j for j, _, _ in root.layout()}
    end_sites = {j.Name: j.EndSite for j, _, _ in container.Root.layout() if j.EndSite is not None}
    prefix = _common_prefix(joints, mapping)
    wanted = []
    for name in JOINT_NAMES:
        entry = mapping[name]
        candidates: tuple[str, ...] = tuple(entry) if isinstance(entry, tuple | list) else (entry,)
        present = [c for c in candidates if prefix + c.partition("/")[0] in joints]
        base, _, end = (present[0] if present else candidates[0]).partition("/")
        bvh_name = prefix + base
        if bvh_name not in joints:
            raise InputError(p, f"no joint {bvh_name!r} for {name} (give a name map for this rig)")
        if end and bvh_name not in end_sites:
            raise InputError(p, f"joint {bvh_name!r} has no end site for {name}")
        wanted.append((joints[bvh_name], end_sites.get(bvh_name) if end else None))

    n = int(container.FrameCount)
    if n < 1 or not container.FrameTime or not math.isfinite(container.FrameTime) or container.FrameTime <= 0:
        raise InputError(p, f"bad frame count {n} or frame time {container.FrameTime}")
    keyframes = len(container.Root.Keyframes)
    if keyframes < n:
        raise InputError(p, f"header says {n} frames, the file has {keyframes} (truncated?)")
    out = np.empty((n, len(JOINT_NAMES), 3))
    for f in range(n):
        root.loadPose(f)
        for k, (joint, end_site) in enumerate(wanted):
            pos = joint.PositionWorld
            if end_site is not None:
                pos = pos + joint.RotationWorld * end_site
            out[f, k] = (pos.x, pos.y, pos.z)
    if not np.all(np.isfinite(out)):
        raise InputError(p, "non-finite joint positions (NaN or infinite values in the motion)")
    if drop_rest_pose and n > 1:
        out = out[1:]
    world = yup_to_zup(out, units_to_m) if y_up else out * units_to_m
    fps = 1.0 / float(container.FrameTime)
    t = np.arange(world.shape[0]) / fps
    return Motion(t=t, joints=world, fps=fps, name=clip_name(p), source=str(p))


def _common_prefix(joints: dict, mapping: dict[str, str | tuple[str, ...]] | dict[str, str]) -> str:
    """A rig-wide name prefix such as ``mixamorig:`` (empty when names match as they are)."""
    hips = str(mapping["spine_base"]).partition("/")[0]
    if hips in joints:
        return ""
    for name in joints:
        if name.endswith(hips):
            return name[: -len(hips)]
    return ""
