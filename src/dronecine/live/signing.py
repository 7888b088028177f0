"""MAVLink 2 signing with a key file (``--mavlink-key``): the key and the timestamp a link's
signatures start from, kept between flights beside the key."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from dronecine.files import atomic_output

SIGNING_EPOCH = 1420070400.0  # 2015-01-01 00:00:00 UTC: MAVLink 2 signing timestamps count from it
SIGNING_TICK_S = 1e-5  # in units of 10 microseconds


@dataclass
class Signing:
    """MAVLink 2 signing with the key in ``path`` (``--mavlink-key``): the key, and its timestamp
    kept between flights in ``<path>.timestamp`` (the signing specification: a link's timestamps
    never go back, so a restarted ground station starts above the last one it used)."""

    path: Path
    key: bytes
    link_id: int = 0

    @property
    def timestamp_file(self) -> Path:
        return self.path.with_name(self.path.name + ".timestamp")

    def initial_timestamp(self) -> int:
        now = int((time.time() - SIGNING_EPOCH) / SIGNING_TICK_S)
        try:
            kept = int(self.timestamp_file.read_text(encoding="ascii").strip())
        except (OSError, ValueError):
            kept = 0
        return max(now, kept + 1)

    def keep_timestamp(self, timestamp: int) -> None:
        try:
            with atomic_output(self.timestamp_file) as fh:
                fh.write(f"{timestamp}\n")
        except OSError:
            pass  # a read-only key folder: the next flight starts from the clock, still above this one


__all__ = ["SIGNING_EPOCH", "SIGNING_TICK_S", "Signing"]
