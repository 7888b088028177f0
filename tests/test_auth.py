"""Only the performers' sensor steers the drone: key files, signed skeleton datagrams (HMAC-SHA256
with a sender id and a counter), and MAVLink 2 signing against a pymavlink autopilot stand-in."""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import socket
import stat
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from dronecine.auth import generate_key, read_key
from dronecine.errors import InputError, OptionError
from dronecine.motion.live import Authenticator, FrameError, Signer, SkeletonReceiver, encode, parse_json_frame

from .conftest import t_pose

KEY = bytes(range(32))


def test_keygen_writes_a_key_its_owner_alone_reads_and_never_overwrites(tmp_path, capsys):
    from dronecine.cli import main

    f = tmp_path / "stream.key"
    assert main(["keygen", str(f)]) == 0
    assert stat.S_IMODE(f.stat().st_mode) == 0o600
    text = f.read_text()
    assert len(text.strip()) == 64 and text.endswith("\n") and len(read_key(f, "--key")) == 32
    assert main(["keygen", str(f)]) == 2 and f.read_text() == text  # kept
    assert "already exists" in capsys.readouterr().err
    os.chmod(f, 0o644)
    with pytest.raises(InputError, match=r"may be read by others \(mode 0644\); chmod 600"):
        read_key(f, "--key")
    bad = tmp_path / "bad.key"
    generate_key(bad)
    bad.write_text("not hex\n")
    with pytest.raises(InputError, match="not a key"):
        read_key(bad, "--skeleton-key")
    with pytest.raises(InputError, match="no such key file"):
        read_key(tmp_path / "none.key", "--skeleton-key")


def signed_by_hand(key: bytes, t: float, joints: np.ndarray, sender: str, counter: int) -> bytes:
    """docs/method.md section 19 written out by another sender: its own JSON formatting (spaces,
    member order), the HMAC over the object without the hmac member."""
    body = ('{ "sender" : "' + sender + '", "counter" : ' + str(counter) + ', "t" : ' + repr(t)
            + ', "joints" : ' + json.dumps(joints.tolist()) + " }").encode()
    digest = hmac.new(key, body, hashlib.sha256).hexdigest()
    return body[:-1] + b',"hmac":"' + digest.encode() + b'"}'


def test_json_frames_verify_and_the_rest_is_dropped_by_reason():
    auth = Authenticator(KEY)
    j = t_pose()
    signer = Signer(KEY, "kinect-pc", counter=100)
    good = encode("udp", 1.0, j, signer=signer)
    body = auth.check("udp", good)
    t, bodies = parse_json_frame(body)
    assert t == 1.0 and np.allclose(bodies[0], j, atol=1e-5)
    assert parse_json_frame(good)[0] == 1.0  # a receiver without a key reads it as a plain frame
    # another implementation of the layout verifies too, and its counter is its own
    assert parse_json_frame(auth.check("udp", signed_by_hand(KEY, 2.0, j, "mocap-bridge", 5)))[0] == 2.0
    cases = {
        "replayed": good,  # the same datagram again
        "unsigned": encode("udp", 3.0, j),
        "bad signature": good.replace(b'"t": 1.0', b'"t": 9.0'),  # a byte changed after signing
    }
    for reason, data in cases.items():
        with pytest.raises(FrameError) as e:
            auth.check("udp", data)
        assert e.value.reason == reason, (reason, e.value)
    with pytest.raises(FrameError) as e:  # a different key
        auth.check("udp", encode("udp", 4.0, j, signer=Signer(bytes(32), "kinect-pc", counter=500)))
    assert e.value.reason == "bad signature"
    assert auth.check("udp", encode("udp", 5.0, j, signer=signer))  # the next counter passes


def test_osc_frames_verify_with_trailing_sender_counter_and_hmac():
    from pythonosc.osc_message import OscMessage
    from pythonosc.osc_message_builder import OscMessageBuilder

    from dronecine.motion.live import OSC_ADDRESS, parse_osc_frame

    auth = Authenticator(KEY)
    j = t_pose()
    good = encode("osc", 1.0, j, body=3, signer=Signer(KEY, "kinect-pc", counter=7))
    address, params = auth.check("osc", good)
    t, bodies = parse_osc_frame(address, params)
    assert t == 1.0 and list(bodies) == [3] and np.allclose(bodies[3], j, atol=1e-5)
    # read without a key, the trailing sender, counter and HMAC are set aside
    msg = OscMessage(good)
    assert list(parse_osc_frame(msg.address, tuple(msg.params))[1]) == [3]
    # the layout written out by hand: the message without its last argument, then the HMAC appended
    b = OscMessageBuilder(address=OSC_ADDRESS)
    for v, kind in ((2.0, "d"), *((float(x), "f") for x in j.ravel()), ("bridge", "s"), (1, "h")):
        b.add_arg(v, kind)
    b.add_arg(hmac.new(KEY, b.build().dgram, hashlib.sha256).digest(), "b")
    assert parse_osc_frame(*auth.check("osc", b.build().dgram))[0] == 2.0
    for reason, data in (("replayed", good), ("unsigned", encode("osc", 3.0, j)),
                         ("bad signature", good[:-1] + bytes([good[-1] ^ 1]))):
        with pytest.raises(FrameError) as e:
            auth.check("osc", data)
        assert e.value.reason == reason


def _send(port: int, data: bytes, sock: socket.socket | None = None) -> None:
    s = sock or socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.sendto(data, ("127.0.0.1", port))
    if sock is None:
        s.close()


def _wait(pred, timeout=3.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end and not pred():
        time.sleep(0.02)
    return pred()


def test_a_keyed_receiver_passes_only_the_signed_stream_and_counts_the_rest():
    """Signed frames of one pose; unsigned, forged and replayed frames of another, newer: only the
    signed pose is the receiver's, and every other datagram is counted by its reason. A pinned
    source drops a second sender's datagrams, signed or not."""
    mine, theirs = t_pose((0.0, 0.0)), t_pose((3.0, 0.0))
    signer = Signer(KEY, "kinect-pc")
    with SkeletonReceiver("udp://127.0.0.1:0", key=KEY) as rx:
        port = rx.address[1]
        now = time.monotonic()
        first = encode("udp", now, mine, signer=signer)
        _send(port, first)
        assert _wait(lambda: rx.counts["accepted"] == 1)
        _send(port, encode("udp", now + 0.1, theirs))  # unsigned
        _send(port, encode("udp", now + 0.2, theirs, signer=Signer(bytes(32), "kinect-pc")))  # another key
        _send(port, first)  # a replay
        _send(port, encode("udp", now + 0.3, mine, signer=signer))
        assert _wait(lambda: rx.counts["accepted"] == 2)
        assert _wait(lambda: rx.counts["replayed"] == 1)
        counts = rx.counts
        assert counts["unsigned"] == 1 and counts["bad signature"] == 1 and counts["replayed"] == 1
        assert np.allclose(rx.latest().joints, mine, atol=1e-5)
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    pinned = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    pinned.bind(("127.0.0.1", 0))
    try:
        with SkeletonReceiver("udp://127.0.0.1:0", source=("127.0.0.1", pinned.getsockname()[1])) as rx:
            port = rx.address[1]
            _send(port, encode("udp", time.monotonic(), theirs), other)
            _send(port, encode("udp", time.monotonic(), mine), pinned)
            assert _wait(lambda: rx.counts["accepted"] == 1 and rx.counts["wrong source"] == 1)
            assert np.allclose(rx.latest().joints, mine, atol=1e-5)
    finally:
        other.close()
        pinned.close()


def test_fly_refuses_an_unsigned_stream_on_a_lan_address_without_insecure_stream():
    r = subprocess.run([sys.executable, "-m", "dronecine", "fly", "--mavlink", "udpout:127.0.0.1:9", "--skeleton",
                        "udp://0.0.0.0:0"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "--skeleton-key FILE" in r.stderr and "--insecure-stream" in r.stderr


class StandIn:
    """A pymavlink autopilot stand-in on ``udpin``, MAVLink 2 signing on with ``key`` (or off):
    heartbeats and SYSTEM_TIME at 10 Hz, and what it received from the ground station."""

    def __init__(self, key: bytes | None) -> None:
        from pymavlink import mavutil

        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        os.environ["MAVLINK20"] = "1"
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", source_system=1, source_component=1,
                                               dialect="common")
        self.rejected = 0
        if key is not None:
            def refuse(mav, msg_id):
                self.rejected += 1
                return False

            self.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=refuse)
        self.received: list[tuple[str, bool]] = []  # (type, signed)
        self.armed = False
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        M = self.conn.mav
        boot = time.monotonic()
        last = 0.0
        while not self.stop.is_set():
            now = time.monotonic()
            if now - last > 0.1:  # to every ground station heard from
                last = now
                try:
                    M.heartbeat_send(2, 12, 0, 0, 3)  # a quadrotor, PX4, standby
                    M.system_time_send(int(time.time() * 1e6), int((now - boot) * 1000))
                except OSError:
                    pass
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.05)
            except Exception:
                continue
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self.received.append((msg.get_type(), bool(msg.get_signed())))
            if msg.get_type() == "COMMAND_LONG" and msg.command == 400 and msg.param1 == 1:
                self.armed = True

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=2)
        self.conn.close()


def test_mavlink_signed_both_ways_and_the_timestamp_kept_between_flights(tmp_path):
    from dronecine.live.flight import connect
    from dronecine.live.signing import Signing

    key_file = tmp_path / "mav.key"
    generate_key(key_file)
    key = read_key(key_file, "--mavlink-key")
    stand_in = StandIn(key)
    try:
        signing = Signing(key_file, key)
        ap = connect(f"udpout:127.0.0.1:{stand_in.port}", 10.0, signing=signing)
        try:
            assert _wait(lambda: len(stand_in.received) >= 3, 5.0)
            assert ap.conn.mav.signing.goodsig_count > 0 and ap.refused == 0  # theirs, signed and checked
            first = int(ap.conn.mav.signing.timestamp)
        finally:
            ap.close()
        assert all(signed for _, signed in stand_in.received) and stand_in.rejected == 0  # ours, all signed
        kept = int(signing.timestamp_file.read_text())
        assert kept >= first
        assert Signing(key_file, key).initial_timestamp() > kept  # the next flight starts above it
    finally:
        stand_in.close()


@pytest.mark.parametrize("autopilot", ["another key", "unsigned"])
def test_fly_with_the_wrong_key_or_an_unsigned_autopilot_is_one_line_exit_2_never_armed(tmp_path, autopilot):
    key_file = tmp_path / "mav.key"
    generate_key(key_file)
    stand_in = StandIn(bytes(32) if autopilot == "another key" else None)
    try:
        r = subprocess.run([sys.executable, "-m", "dronecine", "fly", "--mavlink", f"udpout:127.0.0.1:{stand_in.port}",
                            "--skeleton", "udp://127.0.0.1:0", "--mavlink-key", str(key_file), "--timeout", "3",
                            "--takeoff"], capture_output=True, text=True, timeout=60)
    finally:
        stand_in.close()
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr
    expected = "signs with another key" if autopilot == "another key" else "does not sign"
    assert expected in r.stderr, r.stderr
    assert not stand_in.armed and not any(kind == "COMMAND_LONG" for kind, _ in stand_in.received)


def test_wrong_source_option_is_one_line():
    from dronecine.cli.fly import _source

    assert _source("127.0.0.1:9870") == ("127.0.0.1", 9870) and _source("localhost") == ("127.0.0.1", None)
    with pytest.raises(OptionError, match="the port must be"):
        _source("127.0.0.1:x")


def test_bench_measures_the_cost_of_letting_a_signed_frame_through(embedded_motion):
    """``dronecine bench``'s figure (its numbers are the bench's): every signed frame it times does
    verify (a frame that did not would raise), in both forms."""
    from dronecine.bench import verify_times

    out = verify_times(embedded_motion, frames=20)
    assert out["json"]["verify_us"] > 0 and out["osc"]["verify_us"] > 0
