"""Live skeleton streams on loopback (spec section 8): what passes, what is dropped and counted,
the stale state, and `dronecine stream` end to end in both forms."""

from __future__ import annotations

import json
import math
import socket
import threading
import time

import numpy as np
import pytest

from dronecine.errors import OptionError
from dronecine.motion.kinect import KINECT_JOINTS
from dronecine.motion.live import (
    FrameError,
    FrameValidator,
    SkeletonReceiver,
    encode,
    parse_json_frame,
    parse_osc_frame,
    parse_url,
)
from dronecine.stream import stream

from .conftest import t_pose


def test_urls():
    assert parse_url("udp://127.0.0.1:9000") == ("udp", "127.0.0.1", 9000)
    assert parse_url("osc://localhost:57120") == ("osc", "localhost", 57120)
    for bad in ("udp://h", "tcp://h:1", "osc://h:0", "udp://h:70000", "127.0.0.1:9000"):
        with pytest.raises(OptionError):
            parse_url(bad)


def test_json_frames_and_the_kinect_form():
    j = t_pose()
    t, got = parse_json_frame(json.dumps({"t": 1.5, "joints": j.tolist()}).encode())
    assert t == 1.5 and list(got) == [0] and np.array_equal(got[0], j)  # the single-body form is body 0
    cam = np.zeros((25, 3))
    cam[KINECT_JOINTS.index("ShoulderLeft")] = (-0.2, 1.4, 2.5)  # camera space: x to the sensor's left
    _, w = parse_json_frame(json.dumps({"t": 2.0, "kinect": cam.tolist()}).encode())
    assert w[0][3] == pytest.approx([0.2, 2.5, 1.4])  # world = (-x, z, y)
    for bad in (b"\xff", b"[1, 2]", b'{"t": "x", "joints": []}', b'{"t": 1}', b'{"t": 1, "joints": [[1, 2, 3]]}',
                b'{"t": true, "joints": []}'):
        with pytest.raises(FrameError) as e:
            parse_json_frame(bad)
        assert e.value.reason == "malformed"


def test_osc_frames():
    j = t_pose()
    t, got = parse_osc_frame("/dronecine/skeleton", (3.0, *j.ravel()))
    assert t == 3.0 and list(got) == [0] and np.allclose(got[0], j)
    with pytest.raises(FrameError):
        parse_osc_frame("/other", (3.0, *j.ravel()))
    with pytest.raises(FrameError):
        parse_osc_frame("/dronecine/skeleton", (3.0, 1.0))


def test_several_bodies_by_id_in_json_kinect_and_osc():
    """Spec v3 section 8: bodies told apart by id, never by their order; a Kinect body mapped."""
    from dronecine.motion.live import encode_bodies

    a, b = t_pose((0.0, 0.0)), t_pose((1.0, 0.5))
    t, got = parse_json_frame(json.dumps({"t": 4.0, "bodies": [{"id": 7, "joints": b.tolist()},
                                                               {"id": 3, "joints": a.tolist()}]}).encode())
    assert t == 4.0 and sorted(got) == [3, 7] and np.array_equal(got[3], a) and np.array_equal(got[7], b)
    cam = np.zeros((25, 3))
    cam[KINECT_JOINTS.index("ShoulderLeft")] = (-0.2, 1.4, 2.5)
    _, k = parse_json_frame(json.dumps({"t": 5.0, "kinect_bodies": [{"id": 72057594037930000,
                                                                     "joints": cam.tolist()}]}).encode())
    assert list(k) == [72057594037930000] and k[72057594037930000][3] == pytest.approx([0.2, 2.5, 1.4])
    t, got = parse_osc_frame("/dronecine/skeleton", (3.0, 9, *b.ravel()))
    assert list(got) == [9] and np.allclose(got[9], b)
    for bad in (b'{"t": 1, "bodies": []}', b'{"t": 1, "bodies": [{"id": 1}]}',
                b'{"t": 1, "bodies": [{"id": "x", "joints": []}]}',
                json.dumps({"t": 1, "bodies": [{"id": 1, "joints": a.tolist()}, {"id": 1, "joints": b.tolist()}]}
                           ).encode()):
        with pytest.raises(FrameError) as e:
            parse_json_frame(bad)
        assert e.value.reason == "malformed", bad
    # what the sender encodes, the parser reads back, both forms
    (dgram,) = encode_bodies("udp", 6.0, {0: a, 1: b})
    t, got = parse_json_frame(dgram)
    assert t == 6.0 and np.allclose(got[1], b, atol=1e-5)
    from pythonosc.osc_message import OscMessage

    msgs = [OscMessage(d) for d in encode_bodies("osc", 6.0, {0: a, 1: b})]
    parsed = [parse_osc_frame(m.address, tuple(m.params)) for m in msgs]
    assert [sorted(p[1]) for p in parsed] == [[0], [1]] and np.allclose(parsed[1][1][1], b, atol=1e-5)


def test_each_body_is_newer_than_its_own_last_frame():
    """OSC sends one message per body per frame, with the same t: the second body is not 'not newer'."""
    v = FrameValidator()
    j = t_pose()
    assert v.accept(10.0, j, received=100.0, body=0) is not None
    assert v.accept(10.0, j, received=100.0, body=1) is not None
    assert v.accept(10.0, j, received=100.01, body=1) is None and v.dropped["not newer"] == 1


def test_the_rules_for_what_passes():
    v, j = FrameValidator(), t_pose()
    assert v.accept(10.0, j, received=100.0) is not None
    assert v.accept(10.0, j, received=100.1) is None  # not newer
    assert v.accept(9.0, j, received=100.1) is None  # older
    bad = j.copy()
    bad[0, 0] = np.nan
    assert v.accept(10.1, bad, received=100.1) is None  # non-finite
    assert v.accept(20.0, j, received=100.2) is None  # 9.8 s ahead of the sender's clock: from the future
    assert v.accept(10.2, j, received=100.2) is not None
    assert v.dropped == {"malformed": 0, "non-finite": 1, "not newer": 2, "from the future": 1, "unsigned": 0,
                         "bad signature": 0, "replayed": 0, "wrong source": 0}
    assert v.accepted == 2


def _send(port: int, data: bytes) -> None:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.sendto(data, ("127.0.0.1", port))
    s.close()


def _wait(pred, timeout=3.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not pred():
        time.sleep(0.02)
    return pred()


@pytest.mark.parametrize("kind", ["udp", "osc"])
def test_a_streamed_clip_arrives_and_then_goes_stale(kind, embedded_motion):
    with SkeletonReceiver(f"{kind}://127.0.0.1:0") as rx:
        port = rx.address[1]
        assert rx.stale(0.5)  # nothing yet
        report = stream(embedded_motion, f"{kind}://127.0.0.1:{port}", rate=50.0, stop_after=1.0)
        assert report.sent >= 30  # 50 Hz for 1 s, on a loaded machine too
        assert _wait(lambda: rx.counts["accepted"] == report.sent)
        f = rx.latest()
        k = embedded_motion.frame_at(report.seconds)
        assert np.abs(f.joints - embedded_motion.joints[k]).max() < 0.05  # about the last frame sent
        assert not rx.stale(2.0)
        _send(port, b"garbage")  # dropped, counted, never passed on
        assert _wait(lambda: rx.counts["malformed"] == 1)
        assert rx.latest() is f
        time.sleep(0.6)
        assert rx.stale(0.5)


def test_a_port_in_use_is_one_line():
    with SkeletonReceiver("udp://127.0.0.1:0") as rx, pytest.raises(OptionError, match="cannot listen"):
        SkeletonReceiver(f"udp://127.0.0.1:{rx.address[1]}")


def test_the_kinect_profile_drops_and_delays(embedded_motion):
    from dronecine.config import SUBJECT_PROFILES

    with SkeletonReceiver("udp://127.0.0.1:0") as rx:
        url = f"udp://127.0.0.1:{rx.address[1]}"
        r = stream(embedded_motion, url, stop_after=2.0, profile=SUBJECT_PROFILES["kinect"])
        assert 0 < r.skipped < 0.2 * (r.sent + r.skipped)  # about 5 % not sent
        assert _wait(lambda: rx.counts["accepted"] == r.sent)
        f = rx.latest()
        assert f.received - f.t > 0.09  # stamped with the capture time, 0.1 s before sending


def test_stream_command_and_bad_input(capsys, embedded_motion, tmp_path):
    from dronecine.cli import main

    from .conftest import EMBEDDED

    with SkeletonReceiver("osc://127.0.0.1:0") as rx:
        url = f"osc://127.0.0.1:{rx.address[1]}"
        t = threading.Thread(target=main, args=(["stream", str(EMBEDDED / "05_02.amc"), "--to", url,
                                                  "--stop-after", "0.5", "--speed", "2"],))
        t.start()
        t.join(10)
        assert _wait(lambda: rx.counts["accepted"] > 5)
    assert "sent" in capsys.readouterr().out
    assert main(["stream", str(EMBEDDED / "05_02.amc"), "--to", "tcp://x:1"]) == 2
    assert main(["stream", str(EMBEDDED / "05_02.amc"), "--to", "udp://127.0.0.1:9", "--rate", "0"]) == 2
    assert "dronecine:" in capsys.readouterr().err
    assert encode("udp", 1.0, t_pose())[:1] == b"{"


def test_bodies_by_id_and_a_vanished_one_kept_2s_by_the_guard_half_a_second_by_the_framing():
    """Spec v3 section 8: the lead is the lowest id of the first frame whatever the order in the
    message; a body that stops arriving is kept at its last pose by the guard for 2 s after its
    last frame, by the planner and the framing for 0.5 s."""
    from dronecine.live.devices import SensorPose, SkeletonSensor
    from dronecine.records import Observation, VehicleState

    now = [100.0]
    a, b = t_pose((0.0, 0.0)), t_pose((1.0, 0.0), facing_deg=180.0)

    def frame(t: float, bodies: dict) -> bytes:
        return json.dumps({"t": t, "bodies": [{"id": i, "joints": j.tolist()} for i, j in bodies.items()]}).encode()

    with SkeletonReceiver("udp://127.0.0.1:0", clock=lambda: now[0]) as rx:
        port = rx.address[1]
        _send(port, frame(1.0, {4: b, 2: a}))  # the partner listed first
        assert _wait(lambda: rx.counts["accepted"] == 2)
        assert rx.lead == 2 and np.array_equal(rx.latest().joints, a)
        sensor = SkeletonSensor(rx, SensorPose(1.0, 0.0, 0.0, 0.0), lambda: now[0])
        own = VehicleState(0.0, np.array([4.0, 0.0, 2.2]), np.zeros(3), math.pi)
        _send(port, frame(1.1, {2: a}))  # from here on the partner is gone
        assert _wait(lambda: rx.counts["accepted"] == 3)
        for dt, guard, framing in ((0.4, True, True), (1.0, True, False), (1.9, True, False), (2.1, False, False)):
            now[0] = 100.0 + dt
            r = sensor.read()
            assert (r.others is not None) == guard, dt
            if guard:
                assert r.ids == (4,) and np.allclose(r.others[0], b + [1.0, 0.0, 0.0])  # at its last pose, placed
                assert bool(r.fresh[0]) == framing, dt
            obs = Observation(0.0, r.joints, own, others=r.others, couple=True, fresh=r.fresh)
            assert len(obs.everyone) == (26 if guard else 13) and len(obs.filmed) == (26 if framing else 13)


@pytest.mark.parametrize("how", ["SIGINT", "SIGTERM"])
def test_the_stream_command_stops_on_ctrl_c_or_sigterm_even_if_its_parent_ignored_ctrl_c(how, tmp_path):
    """``dronecine stream --loop`` started with Ctrl-C ignored (as a test runner's worker may pass
    it on) still ends on SIGINT, and on SIGTERM, and reports what it sent."""
    import signal
    import subprocess
    import sys

    from .conftest import EMBEDDED

    with SkeletonReceiver("udp://127.0.0.1:0") as rx:
        proc = subprocess.Popen([sys.executable, "-m", "dronecine", "stream", str(EMBEDDED / "05_02.amc"), "--to",
                                 f"udp://127.0.0.1:{rx.address[1]}", "--loop"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
        try:
            assert _wait(lambda: rx.counts["accepted"] > 5, 30.0)
            proc.send_signal(getattr(signal, how))
            out, _ = proc.communicate(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert proc.returncode == 0 and out.startswith("sent ") and "stopped by Ctrl-C" in out
