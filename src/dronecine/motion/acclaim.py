"""CMU / Acclaim ASF (skeleton) and AMC (motion) reader with forward kinematics.

No maintained Python library reads ASF/AMC and does the forward kinematics in a vectorized
way, so this module does it, following the Acclaim format as used by the CMU database:

* every bone has a rest ``direction`` (unit vector in the world frame of the rest pose), a
  ``length`` and a local frame given by ``axis a b c ORDER``; ``C`` is that frame's rotation;
* an AMC frame gives each bone's degrees of freedom (``dof rx ry rz`` …) in the ASF's order;
  their rotation is ``M = R_last ... R_first`` (rotations about fixed axes, applied in the
  listed order);
* the world rotation of a bone is ``G = G_parent C M C^-1`` and its distal end is
  ``p = p_parent + length * G direction``; the root's position is its AMC translation.

:func:`read_asf` and :func:`read_amc` parse; :func:`forward_kinematics` returns every bone's
distal end per frame; :func:`load_acclaim` turns both into the 13-joint :class:`Motion`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dronecine.errors import InputError
from dronecine.geometry import yup_to_zup
from dronecine.motion.io import clip_name, open_text
from dronecine.skeleton import JOINT_NAMES, Motion

CMU_FPS = 120.0
INCH = 0.0254

# spec section 1: each of the 13 joints is the distal end of one ASF bone ("root" = root position)
CMU_JOINT_BONES: dict[str, str] = {
    "head": "head",
    "spine_shoulder": "thorax",
    "spine_base": "root",
    "shoulder_left": "lclavicle",
    "shoulder_right": "rclavicle",
    "elbow_left": "lhumerus",
    "elbow_right": "rhumerus",
    "hand_left": "lhand",
    "hand_right": "rhand",
    "knee_left": "lfemur",
    "knee_right": "rfemur",
    "foot_left": "lfoot",
    "foot_right": "rfoot",
}

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass
class Bone:
    name: str
    direction: np.ndarray  # (3,) unit vector, rest pose, data frame
    length: float
    axis_deg: np.ndarray  # (3,) angles of the local frame
    axis_order: str  # e.g. "XYZ"
    dof: tuple[str, ...]  # e.g. ("rx", "ry", "rz")
    parent: str | None = None
    children: list[str] = field(default_factory=list)


@dataclass
class Skeleton:
    """A parsed ASF file."""

    path: str
    length_unit: float  # the ASF ':units length' value (CMU: 0.45)
    angle_unit: str  # "deg" or "rad"
    root_order: tuple[str, ...]  # e.g. ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis_order: str
    root_orientation_deg: np.ndarray
    bones: dict[str, Bone]

    @property
    def meters_per_unit(self) -> float:
        """CMU's conversion: ``meters = value * (1 / length) * 0.0254``."""
        return INCH / self.length_unit

    def topological_order(self) -> list[str]:
        """Bone names, every parent before its children (root excluded)."""
        out: list[str] = []
        stack = list(reversed(self.bones["root"].children))
        while stack:
            name = stack.pop()
            out.append(name)
            stack.extend(reversed(self.bones[name].children))
        return out


def rotation_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """Rotation about fixed axes applied in ``order`` (``"XYZ"`` -> ``Rz @ Ry @ Rx``).

    ``angles`` is ``(..., len(order))`` in radians, matching ``order`` letter by letter.
    Returns ``(..., 3, 3)``.
    """
    angles = np.asarray(angles, dtype=float)
    out = np.broadcast_to(np.eye(3), angles.shape[:-1] + (3, 3)).copy()
    for k, letter in enumerate(order.lower()):
        out = _elementary(angles[..., k], _AXES[letter]) @ out
    return out


def _elementary(a: np.ndarray, axis: int) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    r = np.zeros(np.shape(a) + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r[..., axis, axis] = 1.0
    r[..., i, i] = c
    r[..., j, j] = c
    r[..., i, j] = -s
    r[..., j, i] = s
    return r


# ----------------------------------------------------------------------------------------- ASF


def _floats(path: str, lineno: int, words: list[str], n: int, what: str) -> np.ndarray:
    if len(words) < n:
        raise InputError(path, f"{what} needs {n} numbers, found {len(words)}", line=lineno)
    try:
        vals = np.array([float(w) for w in words[:n]])
    except ValueError:
        raise InputError(path, f"{what} has a non-numeric value in {' '.join(words[:n])!r}", line=lineno) from None
    if not np.all(np.isfinite(vals)):
        raise InputError(path, f"{what} has a non-finite value", line=lineno)
    return vals


def read_asf(path: str | Path) -> Skeleton:
    """Parse an ASF skeleton file (plain or gzip-compressed)."""
    p = str(path)
    lines = open_text(path).splitlines()
    section = ""
    length_unit, angle_unit = 1.0, "deg"
    root_order: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis, root_orient = "XYZ", np.zeros(3)
    bones: dict[str, Bone] = {}
    current: dict | None = None
    hierarchy_started = False
    saw_bonedata = False

    for lineno, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        key = words[0].lower()
        if key.startswith(":"):
            section = key
            if section == ":bonedata":
                saw_bonedata = True
            if section in (":version", ":name"):
                section = ""
            continue
        if section == ":units":
            if key == "length":
                length_unit = float(_floats(p, lineno, words[1:], 1, "units length")[0])
                if length_unit <= 0:
                    raise InputError(p, "units length must be positive", line=lineno)
            elif key == "angle":
                if len(words) < 2 or words[1].lower() not in ("deg", "rad"):
                    raise InputError(p, "units angle must be 'deg' or 'rad'", line=lineno)
                angle_unit = words[1].lower()
        elif section == ":root":
            if key == "order":
                root_order = tuple(w.lower() for w in words[1:])
                bad = [w for w in root_order if w not in ("tx", "ty", "tz", "rx", "ry", "rz")]
                if bad or len(root_order) == 0:
                    raise InputError(p, f"root order has unknown channel {bad[0] if bad else '(none)'!r}",
                                     line=lineno)
            elif key == "axis":
                root_axis = _axis_order(p, lineno, words[1] if len(words) > 1 else "")
            elif key == "orientation":
                root_orient = _floats(p, lineno, words[1:], 3, "root orientation")
        elif section == ":bonedata":
            if key == "begin":
                current = {"dof": (), "axis": np.zeros(3), "order": "XYZ", "line": lineno}
            elif key == "end":
                if current is None:
                    raise InputError(p, "'end' without 'begin' in :bonedata", line=lineno)
                for need in ("name", "direction", "length"):
                    if need not in current:
                        raise InputError(p, f"bone defined at line {current['line']} has no {need}",
                                         line=lineno)
                d = current["direction"]
                n = np.linalg.norm(d)
                bones[current["name"]] = Bone(
                    name=current["name"],
                    direction=d / n if n > 0 else d,
                    length=current["length"],
                    axis_deg=current["axis"],
                    axis_order=current["order"],
                    dof=current["dof"],
                )
                current = None
            elif current is not None:
                if key == "name":
                    if len(words) < 2:
                        raise InputError(p, "bone name is missing", line=lineno)
                    current["name"] = words[1]
                elif key == "direction":
                    current["direction"] = _floats(p, lineno, words[1:], 3, "bone direction")
                elif key == "length":
                    current["length"] = float(_floats(p, lineno, words[1:], 1, "bone length")[0])
                elif key == "axis":
                    current["axis"] = _floats(p, lineno, words[1:], 3, "bone axis")
                    current["order"] = _axis_order(p, lineno, words[4] if len(words) > 4 else "XYZ")
                elif key == "dof":
                    dof = tuple(w.lower() for w in words[1:])
                    bad = [w for w in dof if w not in ("rx", "ry", "rz", "tx", "ty", "tz", "l")]
                    if bad:
                        raise InputError(p, f"unknown degree of freedom {bad[0]!r}", line=lineno)
                    current["dof"] = dof
        elif section == ":hierarchy":
            if key == "begin":
                hierarchy_started = True
                continue
            if key == "end":
                continue
            if not hierarchy_started:
                continue
            parent = words[0]
            if parent != "root" and parent not in bones:
                raise InputError(p, f"hierarchy names unknown bone {parent!r}", line=lineno)
            for child in words[1:]:
                if child not in bones:
                    raise InputError(p, f"hierarchy names unknown bone {child!r}", line=lineno)
                bones[child].parent = parent
                if parent == "root":
                    bones.setdefault("root", _root_bone()).children.append(child)
                else:
                    bones[parent].children.append(child)

    if not saw_bonedata or len(bones) == 0:
        raise InputError(p, "not an ASF skeleton (no :bonedata section)")
    if "root" not in bones or not bones["root"].children:
        raise InputError(p, "ASF has no :hierarchy linking bones to the root")
    orphans = [b for b, bone in bones.items() if b != "root" and bone.parent is None]
    if orphans:
        raise InputError(p, f"bone {orphans[0]!r} is not in the :hierarchy")
    return Skeleton(
        path=p,
        length_unit=length_unit,
        angle_unit=angle_unit,
        root_order=root_order,
        root_axis_order=root_axis,
        root_orientation_deg=root_orient,
        bones=bones,
    )


def _root_bone() -> Bone:
    return Bone("root", np.zeros(3), 0.0, np.zeros(3), "XYZ", ())


def _axis_order(path: str, lineno: int, word: str) -> str:
    w = word.upper()
    if sorted(w) != ["X", "Y", "Z"]:
        raise InputError(path, f"axis order {word!r} is not a permutation of XYZ", line=lineno)
    return w


# ----------------------------------------------------------------------------------------- AMC


def read_amc(path: str | Path, skeleton: Skeleton) -> dict[str, np.ndarray]:
    """Parse an AMC file against its skeleton.

    Returns ``{bone: (T, n_dof) array}`` (the root's columns follow ``skeleton.root_order``).
    Every frame must be complete: a truncated file or a bone with the wrong number of values
    is an :class:`InputError` naming the line.
    """
    p = str(path)
    text = open_text(path)
    n_dof = {name: len(b.dof) for name, b in skeleton.bones.items() if name != "root"}
    n_dof["root"] = len(skeleton.root_order)
    frames: list[dict[str, list[float]]] = []
    frame_lines: list[int] = []
    current: dict[str, list[float]] | None = None
    expected_next = None

    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#") or line.startswith(":"):
            continue
        words = line.split()
        if len(words) == 1 and words[0].isascii() and words[0].isdigit():
            number = int(words[0])
            if expected_next is not None and number != expected_next:
                raise InputError(p, f"frame number {number} follows frame {expected_next - 1}", line=lineno)
            if current is not None:
                _check_complete(p, frame_lines[-1], len(frames), current, n_dof)
            current = {}
            frames.append(current)
            frame_lines.append(lineno)
            expected_next = number + 1
            continue
        if current is None:
            raise InputError(p, f"expected a frame number, found {line[:40]!r}", line=lineno)
        bone = words[0]
        if bone not in n_dof:
            raise InputError(p, f"unknown bone {bone!r} (not in {Path(skeleton.path).name})", line=lineno)
        try:
            vals = [float(w) for w in words[1:]]
        except ValueError:
            raise InputError(p, f"non-numeric value for bone {bone!r}", line=lineno) from None
        if len(vals) != n_dof[bone]:
            raise InputError(p, f"bone {bone!r} has {len(vals)} values, its skeleton has {n_dof[bone]} "
                                "degrees of freedom", line=lineno)
        if not all(map(math.isfinite, vals)):
            raise InputError(p, f"non-finite value for bone {bone!r}", line=lineno)
        current[bone] = vals

    if not frames:
        raise InputError(p, "no motion frames (not an AMC file, or empty)")
    _check_complete(p, frame_lines[-1], len(frames), frames[-1], n_dof)
    out = {}
    for bone, n in n_dof.items():
        if n == 0:
            continue
        out[bone] = np.array([f[bone] for f in frames], dtype=float).reshape(len(frames), n)
    return out


def _check_complete(path: str, lineno: int, index: int, frame: dict, n_dof: dict[str, int]) -> None:
    missing = [b for b, n in n_dof.items() if n > 0 and b not in frame]
    if missing:
        more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
        raise InputError(path, f"AMC frame {index} is incomplete (truncated file?): no values for "
                               f"{missing[0]!r}{more}", line=lineno)


# ------------------------------------------------------------------------------ kinematics


def forward_kinematics(skeleton: Skeleton, channels: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Distal end of every bone per frame, in the data's own units and axes.

    Returns ``{bone: (T, 3)}``; ``"root"`` is the root position.
    """
    to_rad = np.pi / 180.0 if skeleton.angle_unit == "deg" else 1.0
    root = channels["root"]
    n_frames = root.shape[0]
    order = skeleton.root_order
    pos = np.zeros((n_frames, 3))
    for axis in "xyz":
        if "t" + axis in order:
            pos[:, _AXES[axis]] = root[:, order.index("t" + axis)]
    rot_letters = [c[1] for c in order if c.startswith("r")]
    rot_values = np.stack([root[:, order.index("r" + a)] for a in rot_letters], axis=-1) * to_rad
    c_root = rotation_matrix(skeleton.root_orientation_deg * to_rad, skeleton.root_axis_order)
    m_root = rotation_matrix(rot_values, "".join(rot_letters))
    world = {"root": c_root @ m_root @ c_root.T}
    ends = {"root": pos}

    for name in skeleton.topological_order():
        bone = skeleton.bones[name]
        parent = bone.parent or "root"
        c = rotation_matrix(bone.axis_deg * to_rad, bone.axis_order)
        rot_dof = [d for d in bone.dof if d.startswith("r")]
        if rot_dof:
            vals = channels[name][:, [bone.dof.index(d) for d in rot_dof]] * to_rad
            m = rotation_matrix(vals, "".join(d[1] for d in rot_dof))
            g = world[parent] @ (c @ m @ c.T)
        else:
            g = world[parent] @ np.broadcast_to(np.eye(3), (n_frames, 3, 3))
        world[name] = g
        ends[name] = ends[parent] + bone.length * (g @ bone.direction)
    return ends


def load_acclaim(amc_path: str | Path, asf_path: str | Path | None = None,
                 fps: float = CMU_FPS) -> Motion:
    """Read an AMC clip (and its ASF) into the 13-joint :class:`Motion`.

    Without ``asf_path``, the skeleton is ``<subject>.asf`` beside the AMC, where ``<subject>``
    is the part of the file name before the first underscore (CMU's ``05_02.amc`` -> ``05.asf``).
    """
    amc = Path(amc_path)
    asf = Path(asf_path) if asf_path is not None else find_skeleton(amc)
    skeleton = read_asf(asf)
    missing = [b for b in CMU_JOINT_BONES.values() if b not in skeleton.bones]
    if missing:
        raise InputError(asf, f"skeleton has no bone {missing[0]!r}, needed for the 13-joint model")
    channels = read_amc(amc, skeleton)
    ends = forward_kinematics(skeleton, channels)
    joints = np.stack([ends[CMU_JOINT_BONES[n]] for n in JOINT_NAMES], axis=1)
    joints = yup_to_zup(joints, skeleton.meters_per_unit)  # CMU's Y up -> the world's Z up, in metres
    t = np.arange(joints.shape[0]) / fps
    return Motion(t=t, joints=joints, fps=fps, name=clip_name(amc), source=str(amc))


def find_skeleton(amc: Path) -> Path:
    stem = clip_name(amc)
    subject = stem.split("_")[0]
    for candidate in (amc.with_name(subject + ".asf"), amc.with_name(subject + ".asf.gz"),
                      amc.with_name(stem + ".asf")):
        if candidate.is_file():
            return candidate
    raise InputError(amc, f"no skeleton file {subject}.asf beside it (give one with --skeleton FILE)")
