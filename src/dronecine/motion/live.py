"""Live skeleton streams (evaluation spec section 8): one UDP datagram per frame.

* **OSC**: address ``/dronecine/skeleton``, arguments ``t`` then 39 floats ``x0 y0 z0 ... z12``;
  v3, several bodies: one message per body per frame, arguments ``t``, ``id`` (int), 39 floats;
* **JSON lines**: ``{"t": 12.345, "joints": [[x, y, z], ... 13 rows]}``, or a Kinect v2 body
  ``{"t": ..., "kinect": [[x, y, z], ... 25 rows]}`` in camera space (mapped as section 1:
  world ``(-x, z, y)``; live, the floor is where the sensor's calibration puts it); v3, several
  bodies: ``{"t": ..., "bodies": [{"id": 7, "joints": [... 13 rows]}, ...]}`` or
  ``{"t": ..., "kinect_bodies": [{"id": ..., "joints": [... 25 rows]}, ...]}``.

The single-body forms are body id 0. Bodies are told apart by id, never by their order in a
message; each body's frames must be newer than its own last (OSC sends one message per body with
the same ``t``).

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

import dronecine.auth as auth
from dronecine.errors import OptionError
from dronecine.motion.kinect import KINECT_JOINTS, KINECT_MAP, kinect_to_world
from dronecine.skeleton import JOINT_NAMES

OSC_ADDRESS = "/dronecine/skeleton"
FUTURE_TOLERANCE_S = 0.5
# a body that stops arriving is kept at its last pose (spec v3 section 8): by the safety guard for
# GUARD_KEEP_S after its last frame (a person out of the sensor's view is still in the room), by
# the planner and the framing for FRAMING_KEEP_S
GUARD_KEEP_S = 2.0
FRAMING_KEEP_S = 0.5
MAX_DATAGRAM = 65507
# the last four only with a key (``unsigned``, ``bad signature``, ``replayed``) or a pinned source
DROP_REASONS: tuple[str, ...] = ("malformed", "non-finite", "not newer", "from the future", "unsigned",
                                 "bad signature", "replayed", "wrong source")
UNAUTHENTICATED: tuple[str, ...] = ("unsigned", "bad signature")
_KINECT_INDEX = [KINECT_JOINTS.index(KINECT_MAP[name]) for name in JOINT_NAMES]
_URL = re.compile(r"^(?P<kind>udp|osc)://(?P<host>[^:/\s]+):(?P<port>[0-9]{1,5})$")


class Signer:
    """Signs a sender's datagrams (:mod:`dronecine.auth`): its ``sender`` id and a counter that
    starts at the Unix time in microseconds, so that it keeps increasing across restarts."""

    def __init__(self, key: bytes, sender: str, counter: int | None = None) -> None:
        self.key = key
        self.sender = sender
        self.counter = time.time_ns() // 1000 if counter is None else counter

    def next(self) -> int:
        self.counter += 1
        return self.counter


def encode(kind: str, t: float, joints: np.ndarray, body: int | None = None, signer: Signer | None = None) -> bytes:
    """One datagram in the spec's form (``kind`` is ``udp`` for JSON lines or ``osc``): one
    body's 13 joints, with its ``body`` id in OSC's v3 form when given, signed by ``signer``."""
    if kind == "osc":
        from pythonosc.osc_message_builder import OscMessageBuilder

        b = OscMessageBuilder(address=OSC_ADDRESS)
        b.add_arg(float(t), "d")  # a double: a float32 would round a monotonic clock to 10 ms
        if body is not None:
            b.add_arg(int(body), "i")
        for v in np.asarray(joints, dtype=float).ravel():
            b.add_arg(float(v), "f")
        if signer is not None:
            b.add_arg(signer.sender, "s")
            b.add_arg(signer.next(), "h")
            b.add_arg(auth.mac(signer.key, b.build().dgram), "b")
        return b.build().dgram
    if body is not None:
        return encode_bodies(kind, t, {body: joints}, signer)[0]
    return _json({"t": round(float(t), 6), "joints": np.round(joints, 5).tolist()}, signer)


def _json(frame: dict, signer: Signer | None) -> bytes:
    if signer is None:
        return json.dumps(frame).encode("utf-8")
    body = json.dumps({**frame, "sender": signer.sender, "counter": signer.next()}).encode("utf-8")
    return auth.sign_json(signer.key, body)


def encode_bodies(kind: str, t: float, bodies: dict[int, np.ndarray], signer: Signer | None = None) -> list[bytes]:
    """The datagrams of one frame of several bodies (spec v3): one JSON-lines datagram with
    ``bodies``, or one OSC message per body with its id; signed by ``signer``."""
    if kind == "osc":
        return [encode(kind, t, joints, body, signer) for body, joints in bodies.items()]
    return [_json({"t": round(float(t), 6), "bodies": [{"id": int(body), "joints": np.round(j, 5).tolist()}
                                                      for body, j in bodies.items()]}, signer)]


class Authenticator:
    """What a receiver with a key lets through: a datagram whose HMAC verifies and whose counter
    is above its sender's last (:mod:`dronecine.auth`); a FrameError says why not."""

    def __init__(self, key: bytes) -> None:
        self.key = key
        self.last: dict[str, int] = {}  # sender -> the highest counter accepted

    def check(self, kind: str, data: bytes) -> bytes | tuple[str, tuple]:
        """The JSON bytes to parse, or the OSC ``(address, arguments)`` without the signature's."""
        if kind == "osc":
            from pythonosc.osc_message import OscMessage, ParseError

            unsigned = self._verified(auth.osc_unsigned(data), "no HMAC argument")
            try:
                msg = OscMessage(unsigned)
            except (ParseError, IndexError, ValueError, TypeError):
                raise FrameError("malformed", "not an OSC message") from None
            params = tuple(msg.params)
            if len(params) < 2 or not isinstance(params[-2], str) or not isinstance(params[-1], int):
                raise FrameError("malformed", "a signed OSC message ends with sender, counter, HMAC")
            self._fresh(params[-2], params[-1])
            return msg.address, params[:-2]
        body = self._verified(auth.split_json(data), 'no "hmac" member')
        try:
            frame = json.loads(body.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise FrameError("malformed", "not JSON") from None
        sender, counter = (frame.get("sender"), frame.get("counter")) if isinstance(frame, dict) else (None, None)
        if not isinstance(sender, str) or not isinstance(counter, int) or isinstance(counter, bool):
            raise FrameError("malformed", 'a signed frame has "sender" (a string) and "counter" (an integer)')
        self._fresh(sender, counter)
        return body

    def _verified(self, split: tuple[bytes, bytes] | None, missing: str) -> bytes:
        """The signed part of a datagram whose HMAC verifies (``split``: it and the HMAC)."""
        if split is None:
            raise FrameError("unsigned", missing)
        signed, digest = split
        if not auth.verify(self.key, signed, digest):
            raise FrameError("bad signature", "the HMAC does not verify")
        return signed

    def _fresh(self, sender: str, counter: int) -> None:
        last = self.last.get(sender)
        if last is not None and counter <= last:
            raise FrameError("replayed", f"counter {counter} of {sender!r} is not above {last}")
        self.last[sender] = counter


class FrameError(ValueError):
    """A datagram that is not a valid frame; ``reason`` is one of :data:`DROP_REASONS`."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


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


def _body_id(v: object, where: str) -> int:
    if not isinstance(v, int) or isinstance(v, bool):
        raise FrameError("malformed", f"{where}: the body id must be an integer, got {v!r}")
    return v


def _bodies(rows: object, key: str, n: int, kinect: bool) -> dict[int, np.ndarray]:
    if not isinstance(rows, list) or not rows:
        raise FrameError("malformed", f'"{key}" must be a non-empty list of {{"id": ..., "joints": [...]}}')
    out: dict[int, np.ndarray] = {}
    for k, item in enumerate(rows):
        if not isinstance(item, dict) or "id" not in item or "joints" not in item:
            raise FrameError("malformed", f'{key}[{k}] is not {{"id": ..., "joints": [...]}}')
        body = _body_id(item["id"], f"{key}[{k}]")
        if body in out:
            raise FrameError("malformed", f"{key}: body id {body} appears twice")
        joints = _joints(item["joints"], n, f"{key}[{k}].joints")
        out[body] = kinect_to_world(joints[_KINECT_INDEX]) if kinect else joints
    return out


def parse_json_frame(data: bytes) -> tuple[float, dict[int, np.ndarray]]:
    """``(t, {body id: joints (13, 3)})`` from one JSON-lines datagram (single-body forms: id 0)."""
    try:
        frame = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FrameError("malformed", f"not JSON ({type(exc).__name__})") from None
    if not isinstance(frame, dict) or "t" not in frame or not isinstance(frame["t"], int | float) \
            or isinstance(frame["t"], bool):
        raise FrameError("malformed", 'expected {"t": seconds, "joints": [...]} or {"t": ..., "kinect": [...]}')
    if "joints" in frame:
        bodies = {0: _joints(frame["joints"], len(JOINT_NAMES), "joints")}
    elif "kinect" in frame:
        cam = _joints(frame["kinect"], len(KINECT_JOINTS), "kinect")[_KINECT_INDEX]
        bodies = {0: kinect_to_world(cam)}  # spec section 1
    elif "bodies" in frame:
        bodies = _bodies(frame["bodies"], "bodies", len(JOINT_NAMES), kinect=False)
    elif "kinect_bodies" in frame:
        bodies = _bodies(frame["kinect_bodies"], "kinect_bodies", len(KINECT_JOINTS), kinect=True)
    else:
        raise FrameError("malformed", 'no "joints", "kinect", "bodies" or "kinect_bodies"')
    return float(frame["t"]), bodies


def parse_osc_frame(address: str, args: tuple) -> tuple[float, dict[int, np.ndarray]]:
    """``(t, {body id: joints})`` from one OSC message's address and arguments (without an id: 0)."""
    if address != OSC_ADDRESS:
        raise FrameError("malformed", f"OSC address {address!r}, expected {OSC_ADDRESS}")
    n = 3 * len(JOINT_NAMES)
    if len(args) in (4 + n, 5 + n) and isinstance(args[-3], str) and isinstance(args[-2], int) \
            and isinstance(args[-1], bytes):
        args = args[:-3]  # a signed message read without a key: its sender, counter and HMAC
    if not all(isinstance(a, int | float) and not isinstance(a, bool) for a in args) or len(args) not in (1 + n, 2 + n):
        raise FrameError("malformed", f"{len(args)} OSC arguments, expected t, [id,] and {n} floats")
    body = 0
    if len(args) == 2 + n:
        body = _body_id(args[1], "OSC")
    return float(args[0]), {body: np.asarray(args[-n:], dtype=float).reshape(len(JOINT_NAMES), 3)}


@dataclass(frozen=True)
class SkeletonFrame:
    t: float  # sender's clock, s
    received: float  # receiver's clock (monotonic, or the autopilot's), s
    joints: np.ndarray  # (13, 3) world metres
    received_wall: float = 0.0  # time.monotonic() at arrival (latencies)
    body: int = 0  # the body's id (spec v3; 0 for the single-body forms)


@dataclass
class FrameValidator:
    """The spec's rules for what may pass: finite, newer than the body's last, not from the future."""

    last_t: dict[int, float] = field(default_factory=dict)  # per body id
    clock_offset: float | None = None  # receiver clock minus sender clock, from the earliest-looking frame
    dropped: dict[str, int] = field(default_factory=lambda: dict.fromkeys(DROP_REASONS, 0))
    accepted: int = 0

    def accept(self, t: float, joints: np.ndarray, received: float, wall: float = 0.0,
               body: int = 0) -> SkeletonFrame | None:
        if not (math.isfinite(t) and np.all(np.isfinite(joints))):
            self.drop("non-finite")
            return None
        last = self.last_t.get(body)
        if last is not None and t <= last:
            self.drop("not newer")
            return None
        offset = received - t
        if self.clock_offset is not None and -offset > -self.clock_offset + FUTURE_TOLERANCE_S:
            self.drop("from the future")
            return None
        # the sender's clock as the receiver sees it: the smallest transit so far
        self.clock_offset = offset if self.clock_offset is None else min(self.clock_offset, offset)
        self.last_t[body] = t
        self.accepted += 1
        return SkeletonFrame(t, received, joints, wall, body)

    def drop(self, reason: str) -> None:
        self.dropped[reason] += 1


class SkeletonReceiver:
    """Listens on a UDP port in a thread; :meth:`latest` is the lead's last good frame and
    :meth:`bodies` every body's. The lead is body ``lead`` when given, else the lowest id of the
    first datagram accepted."""

    def __init__(self, url: str, clock=time.monotonic, lead: int | None = None, key: bytes | None = None,
                 source: tuple[str, int | None] | None = None) -> None:
        self.url = url
        self.kind, host, port = parse_url(url, listen=True)
        self.clock = clock
        self.validator = FrameValidator()
        self.lead = lead
        self.auth = Authenticator(key) if key is not None else None  # only frames that verify
        self.source = source  # (host, port or None): datagrams from anywhere else are dropped
        self._latest: SkeletonFrame | None = None
        self._bodies: dict[int, SkeletonFrame] = {}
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
                data, sender = self._sock.recvfrom(MAX_DATAGRAM)
            except TimeoutError:
                continue
            except OSError:
                break
            received, wall = self.clock(), time.monotonic()
            try:
                if self.source is not None and (sender[0] != self.source[0]
                                                or self.source[1] not in (None, sender[1])):
                    raise FrameError("wrong source", f"from {sender[0]}:{sender[1]}")
                checked = self.auth.check(self.kind, data) if self.auth is not None else data
                if self.kind == "osc":
                    if isinstance(checked, tuple):
                        address, params = checked
                    else:
                        try:
                            msg = OscMessage(data)
                        except (ParseError, IndexError, ValueError, TypeError):
                            raise FrameError("malformed", "not an OSC message") from None
                        address, params = msg.address, tuple(msg.params)
                    t, bodies = parse_osc_frame(address, params)
                else:
                    assert isinstance(checked, bytes)
                    t, bodies = parse_json_frame(checked)
            except FrameError as err:
                with self._lock:
                    self.validator.drop(err.reason)
                continue
            with self._lock:
                for body in sorted(bodies):
                    frame = self.validator.accept(t, bodies[body], received, wall, body)
                    if frame is None:
                        continue
                    if self.lead is None:
                        self.lead = body  # the lowest id of the first frame accepted
                    self._bodies[body] = frame
                    if body == self.lead:
                        self._latest = frame

    def latest(self) -> SkeletonFrame | None:
        """The lead's last good frame."""
        with self._lock:
            return self._latest

    def bodies(self) -> dict[int, SkeletonFrame]:
        """Every body's last good frame, by id (the lead's among them)."""
        with self._lock:
            return dict(self._bodies)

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
