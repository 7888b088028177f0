"""Shared fixtures: the real recordings in ../shared/data (read-only) and short clips."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from dronecine.skeleton import JOINT_INDEX, JOINT_NAMES, Motion

# CI replays the same examples every run (a red CI must be reproducible); locally hypothesis
# explores new ones each time and remembers failures in .hypothesis/.
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
CMU = SHARED / "cmu"
# CMU 05_02 and its skeleton 05.asf ship inside the package (the same files as in ../shared/data/cmu)
EMBEDDED = Path(__file__).resolve().parents[1] / "src" / "dronecine" / "data"


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared data not found: {path}")
    return path


@pytest.fixture(scope="session")
def cmu_dir() -> Path:
    return need(CMU)


@pytest.fixture(scope="session")
def embedded_motion():
    """The clip that ships inside the package (CMU 05_02): closed-loop tests fly it, so they run
    on a clone without ../shared."""
    from dronecine.motion import default_motion_path, load_motion

    return load_motion(default_motion_path())


@pytest.fixture(scope="session")
def motion_05_02(embedded_motion):
    return embedded_motion


def t_pose(center=(0.0, 0.0), facing_deg: float = 0.0) -> np.ndarray:
    """A hand-built T-pose (13, 3) facing ``facing_deg`` (0 = +x): arms spread sideways."""
    f = np.radians(facing_deg)
    fwd = np.array([np.cos(f), np.sin(f), 0.0])
    left = np.array([-np.sin(f), np.cos(f), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    local = {
        "head": (0, 0, 1.70), "spine_shoulder": (0, 0, 1.45), "spine_base": (0, 0, 0.95),
        "shoulder_left": (0, 0.20, 1.42), "shoulder_right": (0, -0.20, 1.42),
        "elbow_left": (0, 0.48, 1.42), "elbow_right": (0, -0.48, 1.42),
        "hand_left": (0, 0.75, 1.42), "hand_right": (0, -0.75, 1.42),
        "knee_left": (0, 0.10, 0.50), "knee_right": (0, -0.10, 0.50),
        "foot_left": (0, 0.10, 0.05), "foot_right": (0, -0.10, 0.05),
    }
    j = np.zeros((13, 3))
    for name, (a, b, c) in local.items():
        j[JOINT_INDEX[name]] = a * fwd + b * left + c * up + np.array([center[0], center[1], 0.0])
    return j


def walking_motion(duration: float = 4.0, fps: float = 30.0, speed: float = 1.0,
                   heading_deg: float = 0.0) -> Motion:
    """A T-pose translating at ``speed`` m/s along ``heading_deg``, facing that way."""
    t = np.arange(int(duration * fps)) / fps
    h = np.radians(heading_deg)
    base = t_pose(facing_deg=heading_deg)
    offs = speed * t[:, None] * np.array([np.cos(h), np.sin(h), 0.0])
    # a little arm swing so that the clip is not rigid
    j = base[None] + offs[:, None, :]
    j[:, JOINT_INDEX["hand_left"], 2] += 0.1 * np.sin(2 * np.pi * t)
    return Motion(t=t, joints=j, fps=fps, name="walk", source="synthetic")


__all__ = ["CMU", "EMBEDDED", "JOINT_NAMES", "SHARED", "need", "t_pose", "walking_motion"]
