"""``dronecine stream``: replay a motion file as a live skeleton stream, in real time.

For rehearsals, demos and tests of the live path: one UDP datagram per frame at ``rate`` Hz, in
the spec's JSON-lines or OSC form (:mod:`dronecine.motion.live`), stamped with this process's
monotonic clock. ``speed`` plays the clip faster or slower, ``loop`` plays it again and again as
one continuous performance (each repeat carried on from where the last one ended, position and
facing, the pose blended over the join: :mod:`dronecine.motion.looped`),
``stop_after`` ends after so many seconds of wall time. ``--profile kinect`` sends what a Kinect
would: 30 Hz samples 0.1 s late (stamped with their capture time), 1.5 cm joint noise, 5 % of the
frames not sent at all.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dronecine.config import SubjectSensorConfig
from dronecine.motion.live import Signer, encode, encode_bodies, parse_url
from dronecine.motion.looped import LoopedMotion
from dronecine.skeleton import Motion, Take


@dataclass(frozen=True)
class StreamReport:
    sent: int
    skipped: int  # dropped by the profile
    seconds: float
    loops: int
    interrupted: bool = False  # stopped by Ctrl-C (the way to end a looping stream)


def stream(motion: Motion | Take, url: str, rate: float = 30.0, speed: float = 1.0, loop: bool = False,
           stop_after: float | None = None, profile: SubjectSensorConfig | None = None, seed: int = 0,
           clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
           on_frame: Callable[[int], None] | None = None, signer: Signer | None = None) -> StreamReport:
    """Send ``motion`` to ``url`` in real time; returns what was sent. A take of several performers
    is sent as bodies 0, 1, ... (the lead first) in the spec's v3 form: one JSON-lines datagram
    per frame, or one OSC message per body per frame."""
    kind, host, port = parse_url(url)
    if profile is not None and profile.rate_hz:
        rate = profile.rate_hz
    rng = np.random.default_rng(seed)
    delay = profile.delay_s if profile is not None else 0.0
    noise = profile.joint_noise_m if profile is not None else 0.0
    drop = profile.drop_fraction if profile is not None else 0.0
    looped = LoopedMotion(motion)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = clock()
    sent = skipped = k = loops = 0
    try:
        while True:
            due = start + k / rate
            now = clock()
            if due > now:
                sleep(due - now)
            now = clock()
            elapsed = now - start
            if stop_after is not None and elapsed > stop_after:
                break
            clip_t = max((elapsed - delay) * speed, 0.0)
            if clip_t > motion.duration and not loop:
                break
            loops = looped.frame_index(clip_t)[0]
            joints = looped.joints(clip_t)  # (13, 3), or (K, 13, 3); the first repeat is the clip as it is
            if noise > 0:
                joints = joints + rng.normal(0.0, noise, joints.shape)
            k += 1
            if drop > 0 and rng.random() < drop:
                skipped += 1
                continue
            if isinstance(motion, Take) and motion.performers > 1:
                for dgram in encode_bodies(kind, now - delay, dict(enumerate(joints)), signer):
                    sock.sendto(dgram, (host, port))
            else:
                sock.sendto(encode(kind, now - delay, joints.reshape(-1, 3), signer=signer), (host, port))
            sent += 1
            if on_frame is not None:
                on_frame(sent)
    except KeyboardInterrupt:  # Ctrl-C ends the stream, and what was sent is still reported
        return StreamReport(sent, skipped, clock() - start, loops, interrupted=True)
    finally:
        sock.close()
    return StreamReport(sent, skipped, clock() - start, loops)
