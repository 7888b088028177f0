"""Live skeleton streams (evaluation spec v2, section 8): one UDP datagram per frame.

* **OSC**: address ``/dronecine/skeleton``, arguments ``t`` then 39 floats ``x0 y0 z0 ... z12``;
* **JSON lines**: ``{"t": 12.345, "joints": [[x, y, z], ... 13 rows]}``, or a Kinect v2 body
  ``{"t": ..., "kinect": [[x, y, z], ... 25 rows]}`` in camera space (mapped as section 1:
  world ``(-x, z, y)``; live, the floor is where the sensor's calibration puts it).

Timestamps are seconds on the sender's monotonic clock, joints metres in the sender's world frame
(Z up). A frame that is malformed, non-finite, not newer than the previous one, or from the future
(by more than ``FUTURE_TOLERANCE_S`` beyond the sender's clock as estimated from the stream) is
dropped and counted by reason, never passed on. A receiver whose last good frame is older than a
timeout is *stale*.
"""

from __future__ import annotations

import json
import math
import re
import socket
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from dronecine.errors import OptionError
from dronecine.motion.kinect import KINECT_JOINTS, KINECT_MAP, kinect_to_world
from dronecine.skeleton import JOINT_NAMES

OSC_ADDRESS = "/dronecine/skeleton"
FUTURE_TOLERANCE_S = 0.5
MAX_DATAGRAM = 65507
DROP_REASONS: tuple[str, ...] = ("malformed", "non-finite", "not newer", "from the future")
_KINECT_INDEX = [KINECT_JOINTS.index(KINECT_MAP[name]) for name in JOINT_NAMES]
_URL = re.compile(r"^(?P<kind>udp|osc)://(?P<host>[^:/\s]+):(?P<port>[0-9]{1,5})$")


def encode(kind: str, t: float, joints: np.ndarray) -> bytes:
    """One datagram in the spec's form (``kind`` is ``udp`` for JSON lines or ``osc``)."""
    if kind == "osc":
        from pythonosc.osc_message_builder import OscMessageBuilder

        b = OscMessageBuilder(address=OSC_ADDRESS)
        b.add_arg(float(t), "d")  # a double: a float32 would round a monotonic clock to 10 ms
        for v in np.asarray(joints, dtype=float).ravel():
            b.add_arg(float(v), "f")
        return b.build().dgram
    return json.dumps({"t": round(float(t), 6), "joints": np.round(joints, 5).tolist()}).encode("utf-8")


class FrameError(ValueError):
    """A datagram that is not a valid frame; ``reason`` is one of :data:`DROP_REASONS`."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


@dataclass(frozen=True)
class SkeletonFrame:
    t: float  # sender's clock, s
    received: float  # receiver's clock (monotonic, or the autopilot's), s
    joints: np.ndarray  # (13, 3) world metres
    received_wall: float = 0.0  # time.monotonic() at arrival (latencies)


def parse_url(url: str, listen: bool = False) -> tuple[str, str, int]:
    """``udp://HOST:PORT`` (JSON lines) or ``osc://HOST:PORT`` -> ``(kind, host, port)``; a
    receiver may ask for port 0 (any free port, see :attr:`SkeletonReceiver.address`)."""
    m = _URL.match(url)
    if not m or not (0 if listen else 1) <= int(m.group("port")) < 65536:
        raise OptionError(f"expected udp://HOST:PORT (JSON lines) or osc://HOST:PORT, got {url!r}")
    return m.group("kind"), m.group("host"), int(m.group("port"))


def _joints(rows: object, n: int, what: str) -> np.ndarray:
    try:
        a = np.asarray(rows, dtype=float)
    except (TypeError, ValueError):
        raise FrameError("malformed", f"{what} is not {n} rows of [x, y, z]") from None
    if a.shape != (n, 3):
        raise FrameError("malformed", f"{what} has shape {a.shape}, expected ({n}, 3)")
    return a


def parse_json_frame(data: bytes) -> tuple[float, np.ndarray]:
    """``(t, joints (13, 3))`` from one JSON-lines datagram."""
    try:
        frame = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FrameError("malformed", f"not JSON ({type(exc).__name__})") from None
    if not isinstance(frame, dict) or "t" not in frame or not isinstance(frame["t"], int | float) \
            or isinstance(frame["t"], bool):
        raise FrameError("malformed", 'expected {"t": seconds, "joints": [...]} or {"t": ..., "kinect": [...]}')
    if "joints" in frame:
        joints = _joints(frame["joints"], len(JOINT_NAMES), "joints")
    elif "kinect" in frame:
        cam = _joints(frame["kinect"], len(KINECT_JOINTS), "kinect")[_KINECT_INDEX]
        joints = kinect_to_world(cam)  # spec section 1
    else:
        raise FrameError("malformed", 'no "joints" and no "kinect"')
    return float(frame["t"]), joints


def parse_osc_frame(address: str, args: tuple) -> tuple[float, np.ndarray]:
    """``(t, joints)`` from one OSC message's address and arguments."""
    if address != OSC_ADDRESS:
        raise FrameError("malformed", f"OSC address {address!r}, expected {OSC_ADDRESS}")
    if len(args) != 1 + 3 * len(JOINT_NAMES) or not all(isinstance(a, int | float) for a in args):
        raise FrameError("malformed", f"{len(args)} OSC arguments, expected t and {3 * len(JOINT_NAMES)} floats")
    return float(args[0]), np.asarray(args[1:], dtype=float).reshape(len(JOINT_NAMES), 3)


@dataclass
class FrameValidator:
    """The spec's rules for what may pass: finite, newer than the last, not from the future."""

    last_t: float | None = None
    clock_offset: float | None = None  # receiver clock minus sender clock, from the earliest-looking frame
    dropped: dict[str, int] = field(default_factory=lambda: dict.fromkeys(DROP_REASONS, 0))
    accepted: int = 0

    def accept(self, t: float, joints: np.ndarray, received: float, wall: float = 0.0) -> SkeletonFrame | None:
        if not (math.isfinite(t) and np.all(np.isfinite(joints))):
            self.drop("non-finite")
            return None
        if self.last_t is not None and t <= self.last_t:
            self.drop("not newer")
            return None
        offset = received - t
        if self.clock_offset is not None and -offset > -self.clock_offset + FUTURE_TOLERANCE_S:
            self.drop("from the future")
            return None
        # the sender's clock as the receiver sees it: the smallest transit so far
        self.clock_offset = offset if self.clock_offset is None else min(self.clock_offset, offset)
        self.last_t = t
        self.accepted += 1
        return SkeletonFrame(t, received, joints, wall)

    def drop(self, reason: str) -> None:
        self.dropped[reason] += 1


class SkeletonReceiver:
    """Listens on a UDP port in a thread; :meth:`latest` is the last good frame."""

    def __init__(self, url: str, clock=time.monotonic) -> None:
        self.url = url
        self.kind, host, port = parse_url(url, listen=True)
        self.clock = clock
        self.validator = FrameValidator()
        self._latest: SkeletonFrame | None = None
        self._lock = threading.Lock()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((host, port))
        except OSError as exc:
            self._sock.close()
            raise OptionError(f"cannot listen on {url}: {exc.strerror or exc}") from None
        self._sock.settimeout(0.1)
        self.address = self._sock.getsockname()
        self._running = True
        self._thread = threading.Thread(target=self._run, name=f"skeleton-{url}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        from pythonosc.osc_message import OscMessage, ParseError

        while self._running:
            try:
                data, _ = self._sock.recvfrom(MAX_DATAGRAM)
            except TimeoutError:
                continue
            except OSError:
                break
            received, wall = self.clock(), time.monotonic()
            try:
                if self.kind == "osc":
                    try:
                        msg = OscMessage(data)
                    except (ParseError, IndexError, ValueError, TypeError):
                        raise FrameError("malformed", "not an OSC message") from None
                    t, joints = parse_osc_frame(msg.address, tuple(msg.params))
                else:
                    t, joints = parse_json_frame(data)
            except FrameError as err:
                with self._lock:
                    self.validator.drop(err.reason)
                continue
            with self._lock:
                frame = self.validator.accept(t, joints, received, wall)
                if frame is not None:
                    self._latest = frame

    def latest(self) -> SkeletonFrame | None:
        with self._lock:
            return self._latest

    def stale(self, timeout: float, now: float | None = None) -> bool:
        """No good frame for ``timeout`` seconds (or none yet)."""
        f = self.latest()
        return f is None or (self.clock() if now is None else now) - f.received > timeout

    @property
    def counts(self) -> dict[str, int]:
        with self._lock:
            return {"accepted": self.validator.accepted, **self.validator.dropped}

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=1.0)
        self._sock.close()

    def __enter__(self) -> SkeletonReceiver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
