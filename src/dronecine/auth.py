"""Shared keys and message authentication for the links that move the drone.

A **key file** (``dronecine keygen FILE``) holds 32 random bytes as 64 lowercase hex digits and a
newline, readable by its owner only (mode 0600); a key file that others may read is refused, as
SSH refuses such a private key. The same key signs the skeleton stream (HMAC-SHA256, below) or
MAVLink 2 (the signing specification's SHA-256 over the secret key and the frame).

**Signed skeleton datagrams** (an extension of evaluation spec section 8; ``docs/method.md``
section 19 gives the layout a Kinect or mocap bridge implements):

* JSON lines: the frame object carries ``"sender"`` (a string naming the sender) and
  ``"counter"`` (an integer that increases strictly with every datagram of that sender, across
  its restarts too: dronecine starts it at the Unix time in microseconds), and ends with the
  member ``,"hmac":"<64 hex digits>"}``: HMAC-SHA256 with the key over the UTF-8 bytes of the
  object *without* that member, i.e. the datagram's bytes up to the ``,"hmac":"`` followed by
  ``}``;
* OSC: the message's arguments end with ``sender`` (string), ``counter`` (int64 ``h``) and the
  HMAC (blob ``b``, 32 bytes), computed over the OSC encoding of the same message without its
  last argument (the address, the type tags without the final ``b``, the other arguments).

A receiver with the key accepts a datagram only if its HMAC verifies and its counter is greater
than the last accepted one of its sender; it drops everything else, counted by reason.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import stat
from pathlib import Path

from dronecine.errors import InputError, OptionError

KEY_BYTES = 32
MAC_BYTES = 32
JSON_MAC_MARK = b',"hmac":"'


def generate_key(path: str | Path) -> None:
    """Write a new random key to ``path``, readable by its owner only; an existing file is kept."""
    p = Path(path)
    try:
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise OptionError(f"{p}: already exists; a key is never overwritten (remove it first)") from None
    except OSError as exc:
        raise OptionError(f"{p}: cannot create ({exc.strerror or exc})") from None
    with os.fdopen(fd, "w", encoding="ascii") as fh:
        fh.write(os.urandom(KEY_BYTES).hex() + "\n")


def read_key(path: str | Path, option: str) -> bytes:
    """The key in ``path`` (one line, a one-line error for ``option`` otherwise)."""
    p = Path(path)
    try:
        mode = p.stat().st_mode
        text = p.read_text(encoding="ascii").strip()
    except FileNotFoundError:
        raise InputError(p, f"{option}: no such key file (dronecine keygen {p} writes one)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(p, f"{option}: cannot read the key ({type(exc).__name__})") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise InputError(p, f"{option}: the key file may be read by others (mode {stat.S_IMODE(mode):04o}); "
                            f"chmod 600 {p}")
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES:
        raise InputError(p, f"{option}: not a key ({2 * KEY_BYTES} hex digits, as dronecine keygen writes)")
    return key


def mac(key: bytes, data: bytes) -> bytes:
    return hmac.new(key, data, hashlib.sha256).digest()


def sign_json(key: bytes, body: bytes) -> bytes:
    """The JSON object ``body`` (with its sender and counter) with its ``hmac`` member appended."""
    if not body.endswith(b"}"):
        raise ValueError("a JSON object ends with '}'")
    return body[:-1] + JSON_MAC_MARK + mac(key, body).hex().encode("ascii") + b'"}'


def split_json(data: bytes) -> tuple[bytes, bytes] | None:
    """``(the object without its hmac member, the MAC)`` of a signed JSON datagram; None when it
    carries no well-formed ``hmac`` member at its end."""
    k = data.rfind(JSON_MAC_MARK)
    if k < 0:
        return None
    tail = data[k + len(JSON_MAC_MARK):].rstrip(b"\r\n ")
    if len(tail) != 2 * MAC_BYTES + 2 or not tail.endswith(b'"}'):
        return None
    try:
        digest = bytes.fromhex(tail[:-2].decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        return None
    return data[:k] + b"}", digest


def verify(key: bytes, data: bytes, digest: bytes) -> bool:
    return hmac.compare_digest(mac(key, data), digest)


def _pad4(n: int) -> int:
    return (n + 4) & ~3  # an OSC string: its bytes, a NUL, NULs up to a multiple of 4


def osc_unsigned(data: bytes) -> tuple[bytes, bytes] | None:
    """``(the OSC message without its last argument, that argument's bytes)`` when the last
    argument is a blob of :data:`MAC_BYTES`; None otherwise."""
    end = data.find(b"\0")
    if end < 0:
        return None
    tags_at = _pad4(end)
    tags_end = data.find(b"\0", tags_at)
    if tags_end < 0 or not data[tags_at:tags_at + 1] == b",":
        return None
    tags = data[tags_at:tags_end]
    args_at = tags_at + _pad4(len(tags))
    blob = 4 + MAC_BYTES  # size, then the 32 bytes (already a multiple of 4)
    if not tags.endswith(b"b") or len(data) - args_at < blob:
        return None
    if int.from_bytes(data[-blob:-MAC_BYTES], "big") != MAC_BYTES:
        return None
    shorter = tags[:-1]
    head = data[:tags_at] + shorter + b"\0" * (_pad4(len(shorter)) - len(shorter))
    return head + data[args_at:-blob], data[-MAC_BYTES:]


__all__ = ["KEY_BYTES", "MAC_BYTES", "generate_key", "mac", "osc_unsigned", "read_key", "sign_json", "split_json",
           "verify"]
