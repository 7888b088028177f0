"""Loopback UDP proxies that put faults between two real peers (for the live path's fault tests).

:class:`UdpProxy` forwards datagrams between a client (whoever sends to :attr:`UdpProxy.port`)
and an upstream address, both on 127.0.0.1, through a fault function per direction; it can
also cut the link in both directions for a while (:meth:`UdpProxy.cut`). :func:`lossy` is the
skeleton stream's fault: loss, reordering, duplicates and bursts of garbage, from a seeded
generator. Every proxy stops by itself after ``lifetime_s`` and on :meth:`close`.
"""

from __future__ import annotations

import select
import socket
import threading
import time
from collections.abc import Callable

import numpy as np

Faults = Callable[[bytes], list[bytes]]


def passthrough(data: bytes) -> list[bytes]:
    return [data]


class Lossy:
    """Per datagram: lost with ``loss``, sent twice with ``duplicate``, held back and sent after
    the next one with ``reorder``; every ``burst_every`` datagrams, ``burst`` datagrams of garbage.
    Counts what it did."""

    GARBAGE = (b"\x00\xff garbage", b'{"t": "soon"}', b'{"t": 1.0, "joints": [[0, 0]]}', b"[]", b"",
               b'{"t": 1e400, "joints": 13}')

    def __init__(self, seed: int = 0, loss: float = 0.05, duplicate: float = 0.05, reorder: float = 0.05,
                 burst_every: int = 90, burst: int = 12) -> None:
        self.rng = np.random.default_rng(seed)
        self.loss, self.duplicate, self.reorder = loss, duplicate, reorder
        self.burst_every, self.burst = burst_every, burst
        self.held: bytes | None = None
        self.n = 0
        self.counts = {"in": 0, "lost": 0, "duplicated": 0, "reordered": 0, "garbage": 0}

    def __call__(self, data: bytes) -> list[bytes]:
        self.n += 1
        self.counts["in"] += 1
        out: list[bytes] = []
        if self.n % self.burst_every == 0:
            junk = [self.GARBAGE[int(k)] for k in self.rng.integers(0, len(self.GARBAGE), self.burst)]
            out += junk
            self.counts["garbage"] += len(junk)
        u = self.rng.random(3)
        if u[0] < self.loss:
            self.counts["lost"] += 1
        elif u[1] < self.reorder and self.held is None:
            self.held = data  # goes out after the next one
            self.counts["reordered"] += 1
        else:
            out.append(data)
            if u[2] < self.duplicate:
                out.append(data)
                self.counts["duplicated"] += 1
        if self.held is not None and out and out[-1] is data:
            out.append(self.held)
            self.held = None
        return out


class UdpProxy:
    """``client <-> 127.0.0.1:port <-> upstream`` with ``up`` faults towards upstream and ``down``
    faults back to the client (the last address that sent to :attr:`port`)."""

    def __init__(self, upstream: tuple[str, int], up: Faults = passthrough, down: Faults = passthrough,
                 lifetime_s: float = 600.0) -> None:
        self.upstream = upstream
        self.up, self.down = up, down
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.port = self.front.getsockname()[1]
        self.client: tuple[str, int] | None = None
        self.cut_from = self.cut_until = -1.0
        self.dropped_in_cut = 0
        self.deadline = time.monotonic() + lifetime_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name=f"proxy-{self.port}")
        self._thread.start()

    def cut(self, seconds: float) -> None:
        """Drop everything, both ways, for ``seconds`` from now."""
        self.cut_from = time.monotonic()
        self.cut_until = self.cut_from + seconds

    def _run(self) -> None:
        while not self._stop.is_set() and time.monotonic() < self.deadline:
            ready, _, _ = select.select([self.front, self.back], [], [], 0.05)
            for sock in ready:
                try:
                    data, src = sock.recvfrom(65535)
                except OSError:
                    continue
                if self.cut_from <= time.monotonic() < self.cut_until:
                    self.dropped_in_cut += 1
                    continue
                if sock is self.front:
                    self.client = src
                    for d in self.up(data):
                        self.back.sendto(d, self.upstream)
                elif self.client is not None:
                    for d in self.down(data):
                        self.front.sendto(d, self.client)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.front.close()
        self.back.close()

    def __enter__(self) -> UdpProxy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
