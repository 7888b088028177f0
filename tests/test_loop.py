"""``stream --loop`` plays a clip as one continuous performance: no jump at the joins.

Streamed for real over loopback (JSON lines and OSC, one body and a take of two) with a
simulated clock, every datagram decoded as a receiver would: across three loop points the
centroid never steps more than 0.15 m between two 30 Hz frames (restarting the embedded CMU clip
where it began jumps 1.4 m), and each repeat starts where the last one ended, facing the same way.
"""

from __future__ import annotations

import socket

import numpy as np
import pytest
from pythonosc.osc_message import OscMessage

from dronecine.motion.live import parse_json_frame, parse_osc_frame
from dronecine.motion.looped import LoopedMotion
from dronecine.skeleton import centroid, facing, make_take
from dronecine.stream import stream

from .conftest import walking_motion


def _streamed(motion, kind: str, seconds: float) -> list[tuple[float, dict[int, np.ndarray]]]:
    """Every frame ``stream(..., loop=True)`` sends in ``seconds`` of simulated time, decoded."""
    now = [0.0]
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    frames: dict[float, dict[int, np.ndarray]] = {}

    def drain(_sent: int) -> None:  # after every frame sent: read what arrived
        while True:
            try:
                data = rx.recv(65536)
            except BlockingIOError:
                return
            if kind == "udp":
                t, bodies = parse_json_frame(data)
            else:
                msg = OscMessage(data)
                t, bodies = parse_osc_frame(msg.address, tuple(msg.params))
            frames.setdefault(t, {}).update(bodies)

    def sleep(dt: float) -> None:
        now[0] += dt

    try:
        stream(motion, f"{kind}://127.0.0.1:{rx.getsockname()[1]}", rate=30.0, loop=True, stop_after=seconds,
               clock=lambda: now[0], sleep=sleep, on_frame=drain)
    finally:
        rx.close()
    return sorted(frames.items())


def _couple_centroids(frames) -> np.ndarray:
    return np.array([np.mean([centroid(j) for j in bodies.values()], axis=0) for _, bodies in frames])


@pytest.mark.parametrize("kind", ["udp", "osc"])
@pytest.mark.parametrize("performers", [1, 2])
def test_a_looped_stream_never_jumps(kind, performers, embedded_motion):
    motion = embedded_motion
    if performers == 2:  # the embedded dancer and a partner 1.5 m to her side, one take
        partner = type(motion)(motion.t, motion.joints + np.array([0.0, 1.5, 0.0]), motion.fps, "partner")
        motion = make_take([motion, partner])
    frames = _streamed(motion, kind, 3.2 * motion.duration)  # three loop points
    assert all(len(bodies) == performers for _, bodies in frames)
    c = _couple_centroids(frames)
    steps = np.linalg.norm(np.diff(c, axis=0), axis=1)
    assert steps.max() < 0.15, steps.max()
    # what a plain restart would have sent at a join: the clip's end and its start
    whole = motion.joints if motion.joints.ndim == 3 else motion.joints.reshape(len(motion.t), -1, 3)
    assert np.linalg.norm(centroid(whole[-1]) - centroid(whole[0])) > 1.0


def test_each_repeat_carries_on_where_the_last_one_ended():
    """A dancer walking 1 m/s along +x for 2 s, turning a quarter turn left on the way: the second
    repeat starts at the first one's end, walking +y; the third at the second's end, walking -x."""
    walk = walking_motion(duration=2.0, fps=30.0, speed=1.0)
    j = walk.joints.copy()
    turn = np.linspace(0.0, np.pi / 2, len(j))  # turn the body in place as it walks
    for k, a in enumerate(turn):
        c = j[k].mean(axis=0)
        rot = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
        j[k] = (j[k] - c) @ rot.T + c
    walk = type(walk)(walk.t, j, walk.fps, "turning walk")
    looped = LoopedMotion(walk, blend_s=0.0)
    assert looped.turn == pytest.approx(np.pi / 2, abs=1e-6)
    d = walk.duration
    end0, start1 = centroid(looped.joints(d - 1e-6)), centroid(looped.joints(d + 1e-6))
    assert np.linalg.norm((end0 - start1)[:2]) < 0.05  # one frame's walk, no jump
    # the second repeat walks the clip's own path turned a quarter left: +x becomes +y
    move1 = centroid(looped.joints(2 * d - 1e-6)) - start1
    assert move1[:2] == pytest.approx([0.0, walk.t[-1]], abs=0.05)
    move2 = centroid(looped.joints(3 * d - 1e-6)) - centroid(looped.joints(2 * d + 1e-6))
    assert move2[:2] == pytest.approx([-walk.t[-1], 0.0], abs=0.05)
    # and faces on: the last frame's facing is the next repeat's first
    assert facing(looped.joints(d + 1e-6)) == pytest.approx(facing(looped.joints(d - 1e-6)), abs=0.1)


def test_the_join_is_blended_joint_by_joint(embedded_motion):
    """At the join the new repeat starts in the last frame's pose, and after the blend it is the
    clip's own pose (moved): no joint jumps, and the clip is not changed beyond the blend."""
    looped = LoopedMotion(embedded_motion)
    d = embedded_motion.duration
    last, first = looped.joints(d - 1e-6), looped.joints(d + 1e-6)
    assert np.abs(first - last).max() < 0.1  # one frame's motion of any joint
    late = looped.joints(d + 1.0)  # past the blend: the clip's frame at 1 s, moved rigidly
    own = embedded_motion.joints[embedded_motion.frame_at(1.0)]
    assert np.linalg.norm(late - late.mean(axis=0), axis=1) == pytest.approx(
        np.linalg.norm(own - own.mean(axis=0), axis=1), abs=1e-9)
    assert np.array_equal(looped.joints(1.0), own)  # the first repeat is the clip as it is
