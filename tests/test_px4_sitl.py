"""``dronecine fly`` against the real PX4 flight stack (v1.16 SITL, SIH physics).

Each test starts its own SITL instance on a free instance number and stops it by the PID it
started (:class:`~dronecine.live.px4_sitl.Px4Sitl`); ``dronecine fly`` runs as a separate
process, as a user runs it, fed by a skeleton stream from this process. Judged from the flight
log and SIH's ground truth. Skipped where ``../shared/px4`` is not there.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from dronecine.errors import OptionError
from dronecine.live.flightlog import read_flight_log
from dronecine.live.px4_sitl import SIH_HOME, Px4Sitl, home_east_of, px4_dir
from dronecine.motion import default_motion_path, load_motion
from dronecine.motion.live import encode
from dronecine.review import replay
from dronecine.skeleton import centroid, facing

try:
    px4_dir()
except OptionError:
    pytest.skip("no PX4 SITL build (../shared/px4)", allow_module_level=True)

os.environ.setdefault("MAVLINK20", "1")
# one PX4 at a time (make test runs pytest -n 2 --dist loadgroup): two SITL instances and their fly
# processes on two cores starved SIH's lockstep once ("Preflight Fail: Battery unhealthy", a landing
# mid-take-off); the other worker runs the rest of the suite meanwhile
pytestmark = pytest.mark.xdist_group("px4-sitl")
SHARED_CLIP = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu" / "05_01.amc"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Streamer:
    """The clip as a live JSON-lines stream (played forwards, then backwards, and so on), optionally
    with garbage between the frames, until :meth:`stop`."""

    def __init__(self, motion, port: int, garbage: bool = False) -> None:
        self.motion, self.port, self.garbage = motion, port, garbage
        self.stopped = threading.Event()
        self.sent = self.bad = 0
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        start = time.monotonic()
        k = 0
        junk = [b"\x00garbage", b'{"t": "soon", "joints": []}',
                json.dumps({"t": 1.0, "joints": [[0, 0]] * 13}).encode(),
                b'{"t": 1e300, "joints": ' + json.dumps([[float("nan")] * 3] * 13).encode() + b"}"]
        while not self.stopped.is_set():
            now = time.monotonic()
            sock.sendto(encode("udp", now, self.joints(now, start)), ("127.0.0.1", self.port))
            self.sent += 1
            if self.garbage and k % 3 == 0:
                sock.sendto(junk[(k // 3) % len(junk)], ("127.0.0.1", self.port))
                self.bad += 1
            k += 1
            time.sleep(max(start + k / 30.0 - time.monotonic(), 0.0))
        sock.close()

    def joints(self, now: float, start: float) -> np.ndarray:
        """The pose sent at ``now``: there and back again (a looped clip would teleport the dancer
        at every wrap)."""
        d = self.motion.duration
        return self.motion.joints[self.motion.frame_at(d - abs((now - start) % (2 * d) - d))]

    def stop(self) -> None:
        self.stopped.set()
        self.thread.join(timeout=2)


def behind_subject_pose(motion) -> str:
    """A sensor pose that puts the subject 3 m in front of the vehicle's take-off point with its
    start pose (2.5 m in front of the subject) beyond it: the straight way there runs through the
    dancer, so the approach must go round."""
    j0 = motion.joints[0]
    f = facing(j0)
    f = f / np.hypot(*f)
    target = 3.0 * np.array([f[0], f[1]])
    c = centroid(j0)
    return f"{target[0] - c[0]:.4f},{target[1] - c[1]:.4f},0,0"


def fly(sitl: Px4Sitl, port: int, log: Path, *extra: str, clock: str = "wall",
        mavlink: str | None = None) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "dronecine", "fly", "--mavlink", mavlink or sitl.api_url, "--skeleton",
           f"udp://127.0.0.1:{port}", "--log", str(log), "--timeout", "30", "--clock", clock,
           "--speed", f"{sitl.speed:g}", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_event(log: Path, text: str, timeout: float, proc: subprocess.Popen) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        f = log / "flight.jsonl"
        if f.exists():
            for line in f.read_text().splitlines():
                if '"kind":"event"' in line and text in line:
                    return json.loads(line)
        if proc.poll() is not None:
            raise AssertionError(f"dronecine fly ended before {text!r}: {proc.stderr.read() if proc.stderr else ''}")
        time.sleep(0.1)
    raise AssertionError(f"no {text!r} event within {timeout} s")


def finish(proc: subprocess.Popen, timeout: float) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
        raise AssertionError(f"dronecine fly did not end within {timeout} s: {err}") from None
    return proc.returncode, out, err


def true_clearance(steps: list[dict]) -> float:
    """Min true 3D distance, vehicle to the nearest joint, over every step with ground truth
    (the approach included)."""
    d = [float(np.min(np.linalg.norm(np.array(s.get("subject") or s["joints"]) - np.array(s["truth"][:3]), axis=1)))
         for s in steps if "truth" in s]
    assert d, "no ground truth in the log"
    return min(d)


@pytest.fixture
def motion():
    return load_motion(SHARED_CLIP) if SHARED_CLIP.exists() else load_motion(default_motion_path())


@pytest.fixture
def embedded_motion():
    """The embedded clip whatever is beside the checkout: its sensor pose starts with a minus
    (``-0.3719,-3.9024,0,0``), the path a clone without ../shared/data takes."""
    return load_motion(default_motion_path())


def test_fly_px4_end_to_end(tmp_path, motion):
    """Take off, reach OFFBOARD, fly round the dancer to the start pose, film 20 s of the streamed
    clip with the paper's method (garbage datagrams mixed into the stream), land."""
    port = free_udp_port()
    with Px4Sitl(speed=1.0) as sitl:
        stream = Streamer(motion, port, garbage=True)
        try:
            proc = fly(sitl, port, tmp_path, "--takeoff", "--duration", "20", "--method", "paper",
                       "--sensor-pose", behind_subject_pose(motion))
            code, out, err = finish(proc, 150)
        finally:
            stream.stop()
    assert code == 0, err
    assert "flight ended: filmed 20 s" in out and "malformed" in out
    log = read_flight_log(tmp_path)
    assert log.end is not None and log.end["reason"] == "filmed 20 s"
    events = [e["what"] for e in log.events]
    assert "OFFBOARD: commanding" in events and "mode AUTO.LAND set" in events
    rec, _, live = replay(log)
    assert live["truth_source"] == "ground truth"
    assert live["setpoint_rate_hz"] >= 20.0
    assert live["offboard_fraction"] == 1.0 and live["control_mode"] == "OFFBOARD"
    assert live["filming_s"] >= 19.9
    assert rec.clearance_min >= 1.0  # by ground truth, while filming
    assert true_clearance(log.steps) >= 1.0  # and on the way to the start pose
    approach = [s for s in log.steps if s["phase"] == "approach"]
    assert approach, "no approach"
    # the approach went round the subject: somewhere its ground track left the straight line by > 1 m
    p = np.array([s["truth"][:2] for s in approach if "truth" in s])
    a, b = p[0], p[-1]
    u = (b - a) / np.linalg.norm(b - a)
    off_line = np.abs((p - a) @ np.array([-u[1], u[0]]))
    assert off_line.max() > 1.0
    # the setpoints were streamed without a gap of half PX4's offboard-loss timeout (COM_OF_LOSS_T,
    # 1 s) while filming (a loaded 2-core machine stalls every process for ~0.25 s now and then)
    wall = np.array([s["sent_wall"] for s in log.steps if s["phase"] == "film" and s.get("sent")])
    assert np.diff(wall).max() < 0.5
    # every bad datagram was dropped, none passed on
    assert np.all(np.isfinite(np.array([s["joints"] for s in log.steps])))


def test_stream_stopped_holds_within_1s_then_on_lost_and_geofence(tmp_path, motion):
    port = free_udp_port()
    with Px4Sitl(speed=2.0) as sitl:
        stream = Streamer(motion, port)
        try:
            proc = fly(sitl, port, tmp_path, "--takeoff", "--max-alt", "2.3",
                       "--on-lost", "land", "--sensor-pose", behind_subject_pose(motion), clock="autopilot")
            filming = wait_for_event(tmp_path, '"filming"', 120, proc)
            time.sleep(4.0)  # 8 s of SITL time
            stream.stop()
            code, out, err = finish(proc, 60)
        finally:
            stream.stop()
    assert code == 1, err
    log = read_flight_log(tmp_path)
    steps = log.steps
    first_hold = next(k for k, s in enumerate(steps) if s["phase"] == "hold")
    # hold began at the first tick whose reading of the stream was past the 1 s lost timeout: the tick
    # before it read a fresh frame and filmed (each step logs the one clock reading its tick decided on;
    # between two readings lie one control tick and the tick's own work, which a loaded 2-core machine
    # can stretch: the world's own stall threshold, 0.25 s, bounds it)
    assert steps[first_hold - 1]["phase"] == "film"
    assert steps[first_hold - 1]["age"] <= 1.0 < steps[first_hold]["age"] <= 1.0 + 0.25
    hold = [s for s in steps[first_hold:] if s["phase"] == "hold" and s.get("sent")]
    held = np.array([s["sent"][:3] for s in hold])
    assert np.ptp(held, axis=0).max() < 1e-6 and np.abs(np.array([s["sent"][3:6] for s in hold])).max() == 0.0
    # 5 s after the stream went stale: the on-lost action (land), and the flight ended
    assert "skeleton stream lost for 6 s: land" == log.end["reason"]
    assert "mode AUTO.LAND set" in [e["what"] for e in log.events]
    hold_s = steps[-1]["t"] - steps[first_hold]["t"]
    assert 4.9 <= hold_s <= 5.2
    # the ceiling: no setpoint sent above 2.3 m
    sent = np.array([s["sent"][:3] for s in steps if s["phase"] in ("film", "hold") and s.get("sent")])
    assert sent[:, 2].max() <= 2.3 + 1e-3
    assert filming["max_alt_m"] == 2.3


def test_second_client_switches_mode_dronecine_stops_by_the_next_heartbeat(tmp_path, embedded_motion):
    from pymavlink import mavutil

    motion = embedded_motion
    assert behind_subject_pose(motion).startswith("-")

    port = free_udp_port()
    with Px4Sitl(speed=2.0) as sitl:
        stream = Streamer(motion, port)
        try:
            proc = fly(sitl, port, tmp_path, "--takeoff", "--sensor-pose", behind_subject_pose(motion),
                       clock="autopilot")
            wait_for_event(tmp_path, '"filming"', 120, proc)
            time.sleep(2.0)
            pilot = mavutil.mavlink_connection(sitl.gcs_url, source_system=254, source_component=191, dialect="common")
            M = mavutil.mavlink
            pilot.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            switched = time.monotonic()
            pilot.mav.command_long_send(sitl.instance + 1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 3, 0, 0, 0, 0)
            code, out, err = finish(proc, 30)
            pilot.close()
        finally:
            stream.stop()
    assert code == 1, err
    assert "the mode changed to AUTO.LOITER" in out
    log = read_flight_log(tmp_path)
    sent_wall = [s["sent_wall"] for s in log.steps if s.get("sent")]
    # PX4 reports its mode only in its HEARTBEAT, 1 Hz of its own time, and refuses to send it faster
    # (SET_MESSAGE_INTERVAL for HEARTBEAT: MAV_RESULT_FAILED on v1.16): the last setpoint went out
    # within that period of the switch, plus 0.1 s for the commander and one control tick
    assert sent_wall[-1] - switched <= (1.0 + 0.1) / sitl.speed
    # the loop ended at the first tick that saw the new mode, and never asked for OFFBOARD again
    assert "the mode changed to AUTO.LOITER" in log.end["reason"]
    assert all(s["mode"] == "OFFBOARD" for s in log.steps if s["phase"] == "film")
    assert [e["what"] for e in log.events].count("OFFBOARD: commanding") == 1


def test_garbage_only_stream_exits_2_and_never_arms(tmp_path):
    port = free_udp_port()
    with Px4Sitl(speed=1.0) as sitl:
        stop = threading.Event()

        def junk() -> None:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                while not stop.is_set():
                    s.sendto(b"\xff\xfenot a frame", ("127.0.0.1", port))
                    time.sleep(0.05)
        th = threading.Thread(target=junk, daemon=True)
        th.start()
        try:
            proc = subprocess.run([sys.executable, "-m", "dronecine", "fly", "--mavlink", sitl.api_url, "--skeleton",
                                   f"udp://127.0.0.1:{port}", "--timeout", "3", "--takeoff", "--log", str(tmp_path)],
                                  capture_output=True, text=True, timeout=60)
        finally:
            stop.set()
            th.join()
    assert proc.returncode == 2
    log = read_flight_log(tmp_path)  # the stream is checked before anything is asked of the vehicle
    assert not log.steps and "taking off" not in [e["what"] for e in log.events]
    assert "no valid skeleton frame" in log.end["reason"]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no valid skeleton frame on udp://" in lines[0] and "within 3 s (" in lines[0]
    assert "malformed)" in lines[0]
    assert "Traceback" not in proc.stderr


def test_sitl_leaves_nothing_behind():
    with Px4Sitl() as sitl:
        pid, work = sitl.proc.pid, sitl.workdir
        assert sitl.running and work.exists()
    assert not work.exists()
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_sitl_interrupted_while_starting_leaves_nothing_behind(monkeypatch):
    """Ctrl-C while PX4 is starting (in the wait after it is spawned): the PX4 just started is
    stopped by its PID and its folder removed before the interrupt goes on."""
    sitl = Px4Sitl()
    real_sleep = time.sleep
    seen: dict = {}

    def interrupt_once(seconds: float) -> None:
        if not seen and sitl.proc is not None:  # the first wait after PX4 was spawned
            seen.update(pid=sitl.proc.pid, work=sitl.workdir)
            raise KeyboardInterrupt
        real_sleep(seconds)

    monkeypatch.setattr(time, "sleep", interrupt_once)
    with pytest.raises(KeyboardInterrupt):
        sitl.start()
    monkeypatch.undo()
    assert seen and sitl.proc is None and not seen["work"].exists()
    with pytest.raises(ProcessLookupError):
        os.kill(seen["pid"], 0)


def test_the_filming_profile_is_written_within_px4s_range_and_restored():
    """``--autopilot-params filming`` on the real PX4: every parameter is read first, written,
    confirmed as PX4 reports it back, and written back when the block ends (an error inside it
    included); a value outside PX4's documented range is refused before anything is written."""
    from dataclasses import replace

    from dronecine.live import autopilot_params
    from dronecine.live.autopilot_params import PROFILES, AppliedProfile
    from dronecine.live.flight import connect

    said: list[str] = []
    with Px4Sitl() as sitl:
        ap = connect(sitl.api_url, 60.0)
        try:
            before = {c.name: ap.param_get(c.name) for c in PROFILES["filming"]}
            assert before == {c.name: pytest.approx(c.default) for c in PROFILES["filming"]}  # PX4 v1.16's own
            with pytest.raises(RuntimeError, match="inside"), AppliedProfile(ap, "filming", said.append):
                for c in PROFILES["filming"]:
                    assert ap.param_get(c.name) == pytest.approx(c.value)
                raise RuntimeError("inside")
            assert {c.name: ap.param_get(c.name) for c in PROFILES["filming"]} == before
            assert any("MC_YAWRATE_K = 2" in line for line in said) and any("restored" in line for line in said)
            bad = (replace(PROFILES["filming"][0], value=7.0),)
            with pytest.MonkeyPatch.context() as mp:
                mp.setitem(autopilot_params.PROFILES, "filming", bad)
                with pytest.raises(OptionError, match="outside PX4's range"):
                    AppliedProfile(ap, "filming")
            assert ap.param_get("MC_YAWRATE_K") == pytest.approx(before["MC_YAWRATE_K"])
        finally:
            ap.close()


def test_px4_follow_target_engages_north_then_orbits_west_to_south():
    """The fact the ``px4-follow`` emulation is built on (planners/px4_follow.py): PX4 v1.16's
    Follow Target, engaged with the drone 2.5 m west of a still target (FLW_TGT_FA 180), heads for
    the point north of it first, then orbits through west to south — not from where the drone is."""
    import math

    from dronecine.geometry import ned_to_geodetic, zup_to_ned
    from dronecine.live.flight import connect

    with Px4Sitl(speed=2.0) as sitl:
        ap = connect(sitl.api_url, 30.0, 2.0)
        try:
            ap.request_streams()
            ap.takeoff(2.5)
            for name, value in (("FLW_TGT_DST", 2.5), ("FLW_TGT_HT", 2.5), ("FLW_TGT_FA", 180.0)):
                assert ap.param_set(name, value)
            est = ap.estimate()
            assert est is not None and ap.state.origin is not None
            target = est.position + np.array([0.0, -2.5, 0.0])  # world -y: east; the drone is west of it
            ned = zup_to_ned(target)
            lat, lon = ned_to_geodetic(float(ned[0]), float(ned[1]), ap.state.origin[:2])

            def send() -> None:
                ap.send_follow_target(lat, lon, ap.state.origin[2])

            for _ in range(5):
                send()
                time.sleep(0.1)
            assert ap.set_mode("AUTO.FOLLOW_TARGET")
            bearings = []
            t_end = (ap.autopilot_time() or 0.0) + 14.0
            while (ap.autopilot_time() or 0.0) < t_end:
                send()
                time.sleep(0.1)
                e = ap.estimate()
                assert e is not None
                d = e.position[:2] - target[:2]
                bearings.append((math.degrees(math.atan2(d[1], d[0])) % 360.0, float(np.hypot(*d))))
            ap.set_mode("AUTO.LAND")
        finally:
            ap.close()
    b = np.array([x for x, _ in bearings])
    r = np.array([x for _, x in bearings])
    assert b[: len(b) // 4].min() < 75.0  # first towards north (bearing 0)
    assert np.all((b > 30.0) & (b < 200.0))  # round by west, never by east
    assert b[-10:].mean() == pytest.approx(180.0, abs=15.0)  # ends south: behind a course of north
    assert r.min() < 2.35  # cutting inside the 2.5 m follow distance on the way


def test_sitl_command_runs_px4_until_ctrl_c():
    """``dronecine sitl --east 10``: PX4 answers on the URL it prints, its GPS origin 10 m east of
    SIH's home (within the GPS fix's noise); Ctrl-C stops it and its folder goes."""
    from dronecine.geometry import geodetic_to_ned
    from dronecine.live.flight import connect

    proc = subprocess.Popen([sys.executable, "-m", "dronecine", "sitl", "--east", "10"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    pid = instance = None
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        assert first.startswith("PX4 SITL instance "), first + (proc.stderr.read() if proc.poll() is not None else "")
        instance = int(first.split()[3])
        pid = int(first.rsplit(" ", 1)[1])
        url = proc.stdout.readline().split("--mavlink ", 1)[1].split()[0]
        ap = connect(url, 30.0)
        try:
            assert ap.wait_origin(20), "no GPS origin"
            north, east = geodetic_to_ned(ap.state.origin[0], ap.state.origin[1], SIH_HOME[:2])
        finally:
            ap.close()
        assert abs(north) < 0.5 and abs(east - 10.0) < 0.5, (north, east)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if pid is not None and proc.returncode != 0:  # the command did not stop PX4: the test does, by its PID
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pid, signal.SIGKILL)
            for folder in Path("/tmp").glob(f"dronecine-px4-{instance}-*"):
                shutil.rmtree(folder, ignore_errors=True)
    assert proc.returncode == 0, err
    assert "PX4 SITL stopped" in out
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert not list(Path("/tmp").glob(f"dronecine-px4-{instance}-*"))


def stranger_pose(motion) -> tuple[np.ndarray, float]:
    """A pose the rehearsal does not hold (arms raised overhead, at the facing farthest from every
    rehearsal pose; a T-pose is not one: 05_02 spreads its arms at 5.3 s), and its RMS distance to
    the nearest rehearsal pose as the aligner measures it (m)."""
    from dronecine.planners.alignment import pose_features
    from dronecine.skeleton import JOINT_INDEX

    from .conftest import t_pose

    rehearsal = pose_features(motion.joints)
    best, far = None, -1.0
    for facing_deg in range(0, 360, 30):
        j = t_pose(facing_deg=facing_deg)
        for side in ("left", "right"):
            shoulder = j[JOINT_INDEX[f"shoulder_{side}"]]
            j[JOINT_INDEX[f"elbow_{side}"]] = shoulder + [0.0, 0.0, 0.28]
            j[JOINT_INDEX[f"hand_{side}"]] = shoulder + [0.0, 0.0, 0.55]
        d = float(np.sqrt(((rehearsal - pose_features(j)) ** 2).sum(-1).mean(-1)).min())
        if d > far:
            best, far = j, d
    assert best is not None
    return best, far


class PerformanceStreamer(Streamer):
    """The rehearsal's first pose until :meth:`go`, then the rehearsal once, then a pose that is
    in no rehearsal (:func:`stranger_pose`, standing where the dance ended)."""

    def __init__(self, motion, port: int) -> None:
        self.went: float | None = None
        pose, _ = stranger_pose(motion)
        end = centroid(motion.joints[-1])
        self.stranger = pose - centroid(pose) + np.array([end[0], end[1], centroid(pose)[2]])
        super().__init__(motion, port)

    def go(self) -> None:
        self.went = time.monotonic()

    def joints(self, now: float, start: float) -> np.ndarray:
        if self.went is None:
            return self.motion.joints[0]
        if now - self.went <= self.motion.duration:
            return self.motion.joints[self.motion.frame_at(now - self.went)]
        return self.stranger


def test_fly_rehearsed_live_aligns_then_hands_over(tmp_path, motion):
    """``dronecine fly --method rehearsed --plan`` on PX4: the dancer performs the rehearsal from
    when filming begins (aligned: the plan is flown), then stands in a pose no rehearsal has (lost:
    predictive flies); 12 s filmed, safe by truth throughout."""
    from dronecine.planners.alignment import AlignmentConfig

    # the premise: the pose after the dance is farther from every rehearsal pose than the aligner's
    # lost distance (with a margin for the stream's own noise)
    assert stranger_pose(motion)[1] >= AlignmentConfig().lost_distance_m + 0.05
    plan = tmp_path / "plan.json"
    clip = tmp_path / "clip.npz"
    from dronecine.motion.normalized import write_motion

    write_motion(motion, clip)
    r = subprocess.run([sys.executable, "-m", "dronecine", "plan-offline", str(clip), "-o", str(plan)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    port = free_udp_port()
    log = tmp_path / "log"
    with Px4Sitl(speed=1.0) as sitl:
        stream = PerformanceStreamer(motion, port)
        try:
            proc = fly(sitl, port, log, "--takeoff", "--duration", str(motion.duration + 4.0), "--method",
                       "rehearsed", "--plan", str(plan), "--sensor-pose", behind_subject_pose(motion))
            wait_for_event(log, '"filming"', 120, proc)
            stream.go()
            code, out, err = finish(proc, 150)
        finally:
            stream.stop()
    assert code == 0, err
    flight = read_flight_log(log)
    assert flight.end is not None and flight.end["reason"].startswith("filmed")
    plans = [s["plan"] for s in flight.steps if s["phase"] == "film" and s.get("plan")]
    during = [p for p in plans if p["t"] < motion.duration - 0.5]
    after = [p for p in plans if p["t"] > motion.duration + 1.5]
    assert sum(bool(p.get("aligned")) for p in during) >= 0.8 * len(during)
    # while aligned it knew where in the dance it was (within 0.5 s, the poll for "filming" included)
    err = [abs(p["plan_t"] - p["t"]) for p in during if p.get("aligned")]
    assert np.median(err) <= 0.5
    assert sum(p.get("aligned") is False for p in after) >= 0.8 * len(after)
    assert all("p_moving" in p for p in after if p.get("aligned") is False)  # predictive's waypoints
    assert true_clearance(flight.steps) >= 1.0


# -- the live path's reliability against the real PX4: faults put in by loopback proxies ----------------
def film_gaps(steps: list[dict]) -> float:
    """The largest gap between two setpoints sent while filming (wall clock, s)."""
    wall = np.array([s["sent_wall"] for s in steps if s["phase"] == "film" and s.get("sent")])
    return float(np.diff(wall).max()) if wall.size > 1 else math.inf


def test_a_lossy_reordered_garbled_skeleton_stream_is_filmed_through(tmp_path, embedded_motion):
    """The stream through a proxy that loses 5 % of the datagrams, reorders 5 %, duplicates 5 % and
    sends a burst of 12 garbage datagrams every 3 s: every bad datagram is dropped and counted
    (an older or repeated frame as "not newer"), filming never holds, the setpoints flow without a
    gap of half PX4's offboard-loss timeout, and the dancer is kept clear by truth."""
    from .proxies import Lossy, UdpProxy

    motion = embedded_motion
    port = free_udp_port()
    faults = Lossy(seed=18)
    with Px4Sitl(speed=2.0) as sitl, UdpProxy(("127.0.0.1", port), up=faults) as proxy:
        stream = Streamer(motion, proxy.port)
        try:
            proc = fly(sitl, port, tmp_path, "--takeoff", "--duration", "16", "--sensor-pose",
                       behind_subject_pose(motion), clock="autopilot")
            code, out, err = finish(proc, 150)
        finally:
            stream.stop()
    assert code == 0, err
    assert "flight ended: filmed 16 s" in out
    for what in ("lost", "duplicated", "reordered", "garbage"):
        assert faults.counts[what] > 0, faults.counts
    assert "malformed" in out and "not newer" in out  # the receiver's counts, as fly prints them
    log = read_flight_log(tmp_path)
    assert not [s for s in log.steps if s["phase"] == "hold"]
    assert film_gaps(log.steps) < 0.5
    assert true_clearance(log.steps) >= 1.0
    assert np.all(np.isfinite(np.array([s["joints"] for s in log.steps])))


def test_a_mavlink_link_cut_for_3s_leaves_the_vehicle_to_px4s_failsafe(tmp_path, motion):
    """The MAVLink link through a proxy that drops everything, both ways, for 3 s while filming:
    PX4 leaves OFFBOARD by its own offboard-loss failsafe; dronecine stops commanding (the link
    lost, or the mode changed, whichever it learns first), never asks for OFFBOARD again, exits 1;
    the vehicle is in PX4's safe mode and was kept clear by truth."""
    from pymavlink import mavutil

    from .proxies import UdpProxy

    port = free_udp_port()
    with Px4Sitl(speed=2.0) as sitl:  # PX4's offboard-loss timeout is its own time; the cut is wall time
        upstream = ("127.0.0.1", int(sitl.api_url.rsplit(":", 1)[1]))
        with UdpProxy(upstream) as proxy:
            stream = Streamer(motion, port)
            try:
                proc = fly(sitl, port, tmp_path, "--takeoff", "--sensor-pose", behind_subject_pose(motion),
                           mavlink=f"udpout:127.0.0.1:{proxy.port}", clock="autopilot")
                wait_for_event(tmp_path, '"filming"', 120, proc)
                time.sleep(3.0)
                proxy.cut(3.0)
                cut_wall = time.monotonic()
                code, out, err = finish(proc, 60)
            finally:
                stream.stop()
            assert proxy.dropped_in_cut > 0
        gcs = mavutil.mavlink_connection(sitl.gcs_url, source_system=254, source_component=191, dialect="common")
        gcs.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
        gcs.close()
    assert code == 1, err
    log = read_flight_log(tmp_path)
    reason = log.end["reason"]
    assert "heartbeat lost" in reason or "the mode changed" in reason, reason
    sent = [s["sent_wall"] for s in log.steps if s.get("sent")]
    assert sent[-1] < cut_wall + 3.0 + 0.1  # nothing sent once the link was back
    after = [e["what"] for e in log.events][[e["what"] for e in log.events].index("filming"):]
    assert not [w for w in after if "OFFBOARD" in w]  # never asked for it again
    assert (hb.custom_mode >> 16) & 0xFF != 6, "PX4 is still in OFFBOARD"  # main mode 6: OFFBOARD
    assert true_clearance(log.steps) >= 1.0


def test_a_px4_battery_failsafe_takes_the_vehicle_and_dronecine_lets_it(tmp_path, motion):
    """PX4's own battery failsafe (SIH's simulated battery drained in 60 s, COM_LOW_BAT_ACT 3: hold,
    then return): dronecine tells it from a pilot's takeover, stops commanding at once, never asks
    for OFFBOARD again, and exits 1; PX4 takes the vehicle home."""
    from dronecine.live.flight import connect

    port = free_udp_port()
    with Px4Sitl(speed=2.0) as sitl:
        gcs = connect(sitl.gcs_url, 30.0, 2.0)
        try:
            for name, value in (("SIM_BAT_MIN_PCT", 5.0), ("SIM_BAT_DRAIN", 60.0), ("COM_LOW_BAT_ACT", 3)):
                assert gcs.param_set(name, value), name
        finally:
            gcs.close()
        stream = Streamer(motion, port)
        try:
            proc = fly(sitl, port, tmp_path, "--takeoff", "--sensor-pose", behind_subject_pose(motion),
                       clock="autopilot")
            code, out, err = finish(proc, 150)
        finally:
            stream.stop()
    assert code == 1, err
    log = read_flight_log(tmp_path)
    reason = log.end["reason"]
    assert reason.startswith("autopilot failsafe ("), reason
    assert "filming" in [e["what"] for e in log.events]  # it came while filming
    ended = next(e for e in log.events if e["what"] == reason)  # the first tick that saw PX4's mode
    assert not [s for s in log.steps if s.get("sent") and s["wall"] > ended["wall"]]  # nothing sent after it
    assert all(s["mode"] == "OFFBOARD" for s in log.steps if s["phase"] == "film")
    assert not [e for e in log.events if e["what"].startswith("mode ")]  # no safe mode asked for over PX4's


def sitl_couple():
    """60_01 + 61_01, the shared salsa couple, for 12 s; without ../shared the embedded clip danced
    by two, the partner 0.9 m in front of the lead facing it (as the bench's couple)."""
    from dronecine.motion import load_take
    from dronecine.skeleton import Take, make_take

    cmu = SHARED_CLIP.parent
    if (cmu / "61_01.amc").exists():
        take = load_take([cmu / "60_01.amc", cmu / "61_01.amc"])
    else:
        from dronecine.skeleton import Motion

        lead = load_motion(default_motion_path())
        f = facing(lead.joints[0])
        c = centroid(lead.joints[0])
        # the partner: the lead turned half round about a point 0.45 m in front of it
        pivot = c + 0.45 * np.array([f[0], f[1], 0.0]) / np.hypot(*f)
        mirrored = 2 * pivot[None, None, :] - lead.joints
        mirrored[..., 2] = lead.joints[..., 2]
        take = make_take([lead, Motion(lead.t, mirrored, lead.fps, name="partner")], name="05_02-duet")
    n = int(np.searchsorted(take.t, 12.0))
    return Take(take.t[:n], take.joints[:n], take.names, take.fps, take.name, take.sources)


def test_a_streamed_couple_is_filmed_on_px4_clear_of_both_by_ground_truth(tmp_path):
    """Two performers streamed as bodies 0 and 1 into the live path (the receiver tells them apart by
    id), PX4 SITL flying the paper's method filming the couple: setpoints at >= 20 Hz, OFFBOARD held,
    and by SIH's ground truth no joint of either dancer within 1 m of the vehicle, on the way to the
    start pose and while filming."""
    from dronecine.config import EpisodeConfig
    from dronecine.metrics import frame_metrics, summarize
    from dronecine.sitl_episode import run_px4_episode

    take = sitl_couple()
    cfg = EpisodeConfig(method="paper", vehicle="px4", px4_speed=2.0)
    rec = run_px4_episode(take, cfg, log_dir=str(tmp_path))
    log = read_flight_log(tmp_path)
    _, replayed, live = replay(log)
    assert live["setpoint_rate_hz"] >= 20.0 and live["offboard_fraction"] == 1.0
    film = [s for s in log.steps if s["phase"] == "film"]
    assert film and all(s.get("body_ids") == [1] for s in film)  # the partner arrived, by its id
    for k, who in enumerate(take.names):  # every step with truth, approach included, to each dancer
        d = [float(np.min(np.linalg.norm(np.array(s["subject"])[13 * k:13 * (k + 1)] - np.array(s["truth"][:3]),
                                         axis=1))) for s in log.steps if "truth" in s and s.get("subject")]
        assert d and min(d) >= 1.0, (who, min(d))
    assert rec.clearance_min >= 1.0
    s = summarize(rec, frame_metrics(rec, take))
    assert s.safety_breaches == 0 and np.isfinite(s.screen_error_ratio)
    assert replayed.performers == 2  # review replays it as the couple it was


class SignedStreamer(Streamer):
    """The performer's stream, signed with ``key``; every datagram kept, so that a replayer can
    send the capture again."""

    def __init__(self, motion, port: int, key: bytes) -> None:
        from dronecine.motion.live import Signer

        self.signer = Signer(key, "performers-sensor")
        self.capture: list[bytes] = []
        super().__init__(motion, port)

    def run(self) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        start = time.monotonic()
        k = 0
        while not self.stopped.is_set():
            now = time.monotonic()
            data = encode("udp", now, self.joints(now, start), signer=self.signer)
            sock.sendto(data, ("127.0.0.1", self.port))
            self.capture.append(data)
            self.sent += 1
            k += 1
            time.sleep(max(start + k / 30.0 - time.monotonic(), 0.0))
        sock.close()


def test_only_the_signed_stream_steers_an_injected_and_a_replayed_one_are_dropped(tmp_path, embedded_motion):
    """The performer's stream signed; a second process injecting well-formed, newer, unsigned
    frames of another clip (the embedded one reversed, 3 m aside) at 30 Hz to the same port; and a
    replay of the signed capture, 2 s late. Every injected and every replayed datagram is dropped and
    counted by its reason, and every pose the director saw is one the performer's sensor sent."""
    from dronecine.auth import generate_key, read_key
    from dronecine.motion.normalized import write_motion
    from dronecine.skeleton import Motion

    key_file = tmp_path / "stream.key"
    generate_key(key_file)
    key = read_key(key_file, "--key")
    other = Motion(embedded_motion.t, embedded_motion.joints[::-1] + [3.0, 0.0, 0.0], embedded_motion.fps,
                   name="intruder")
    write_motion(other, tmp_path / "intruder.npz")
    port = free_udp_port()
    log = tmp_path / "log"
    with Px4Sitl(speed=2.0) as sitl:
        signed = SignedStreamer(embedded_motion, port, key)
        injector = replayer = None
        stop_replay = threading.Event()
        replayed = [0]
        try:
            proc = fly(sitl, port, log, "--takeoff", "--duration", "16", "--skeleton-key", str(key_file),
                       "--sensor-pose", behind_subject_pose(embedded_motion), clock="autopilot")
            deadline = time.monotonic() + 30
            while not (log / "flight.jsonl").exists():  # the receiver listens before the log is begun
                assert time.monotonic() < deadline and proc.poll() is None, "fly did not start"
                time.sleep(0.1)
            injector = subprocess.Popen([sys.executable, "-m", "dronecine", "stream", str(tmp_path / "intruder.npz"),
                                         "--to", f"udp://127.0.0.1:{port}", "--loop", "--rate", "30"],
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

            def resend() -> None:
                with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                    k = 0
                    while not stop_replay.is_set():
                        if k < len(signed.capture) - 60:  # two seconds behind the performer's stream
                            s.sendto(signed.capture[k], ("127.0.0.1", port))
                            replayed[0] += 1
                            k += 1
                        time.sleep(1 / 30)
            replayer = threading.Thread(target=resend, daemon=True)
            replayer.start()
            wait_for_event(log, '"filming"', 120, proc)
            time.sleep(3.0)
            # both stop while fly still listens (8 s of its 16 are left): every datagram of theirs arrived
            stop_replay.set()
            replayer.join()
            injector.send_signal(signal.SIGINT)
            out_i, _ = injector.communicate(timeout=60)  # a loaded CI machine once took over 20 s to end it
            code, out, err = finish(proc, 90)
        finally:
            stop_replay.set()
            signed.stop()
            if injector is not None and injector.poll() is None:
                injector.kill()
                injector.wait()
    assert code == 0, err
    assert "unauthenticated" not in out  # a keyed stream is not announced as unauthenticated
    injected = int(out_i.split("sent ")[1].split(" ")[0])
    flight = read_flight_log(log)
    counts = flight.end["stream"]
    assert injected >= 150 and counts["unsigned"] == injected, (counts, injected)
    # every replayed datagram that arrived was dropped as replayed: a loaded loopback may lose one or
    # two before they arrive (365 of 366 counted in one run of 16 here), never turn one into a frame
    # the director saw — the frames accepted are at most the ones the performer's sensor sent
    assert replayed[0] >= 60 and replayed[0] - 2 <= counts["replayed"] <= replayed[0], (counts, replayed[0])
    assert counts["accepted"] <= signed.sent, (counts, signed.sent)
    assert counts["bad signature"] == 0 and counts["accepted"] >= 300
    _, _, live = replay(flight)
    dropped = live["stream_dropped"]
    assert dropped["unauthenticated"] == injected and dropped["replayed"] == counts["replayed"]
    # every pose the director saw was sent by the performer's sensor: none of the intruder's
    pose = [float(v) for v in behind_subject_pose(embedded_motion).split(",")]
    sent = embedded_motion.joints + np.array([pose[0], pose[1], pose[2]])
    for s in flight.steps[::25]:
        nearest = np.abs(sent - np.array(s["joints"])[None]).max(axis=(1, 2)).min()
        assert nearest < 1e-4, nearest


HOME = SIH_HOME


def truth_track(log) -> tuple[np.ndarray, np.ndarray]:
    """(wall clock, true position in the log's own local frame) of every step with ground truth."""
    steps = [s for s in log.steps if "truth" in s]
    return np.array([s["wall"] for s in steps]), np.array([s["truth"][:3] for s in steps])


def test_two_px4s_film_one_stream_and_keep_apart_by_ground_truth(tmp_path, embedded_motion):
    """``fly --mavlink A --mavlink B``: two SITL instances switched on 6 m apart (their own homes,
    so their own local origins), one skeleton stream for both. They take off one after the other,
    fly to start poses a quarter circle apart (drone 1 is 90 degrees round), film 15 s together and
    land. The crew frame is drone 0's: drone 1's origin sits in it 6 m west (y +6 m) as the homes
    given say; by SIH's ground truth, placed in that frame, the drones never come within 2.0 m of
    each other and no joint within 1.0 m of either, the approach and the take-off included."""
    motion = embedded_motion
    port = free_udp_port()
    with Px4Sitl(speed=1.0, home=HOME) as one, Px4Sitl(speed=1.0, home=home_east_of(-6.0)) as two:
        stream = Streamer(motion, port)
        try:
            cmd = [sys.executable, "-m", "dronecine", "fly", "--mavlink", one.api_url, "--mavlink", two.api_url,
                   "--skeleton", f"udp://127.0.0.1:{port}", "--log", str(tmp_path), "--timeout", "40",
                   "--takeoff", "--duration", "15", "--method", "paper",
                   "--sensor-pose", behind_subject_pose(motion)]
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            code, out, err = finish(proc, 240)
        finally:
            stream.stop()
    assert code == 0, err + out
    assert out.count("flight ended: filmed 15 s") == 2, out
    logs = [read_flight_log(tmp_path / f"drone_{k}") for k in (0, 1)]
    offset = np.array(logs[1].header["crew"]["origin_offset_m"])
    # the homes given, through the GPS origins: PX4 sets its origin at its first GPS fix, which SIH's
    # GPS noise puts up to about half a metre from the home (0.24 and 0.52 m measured). The truth
    # below is placed through the same origins, so the separation by truth carries no such error
    np.testing.assert_allclose(offset[:2], [0.0, 6.0], atol=1.0)
    assert [log.header["crew"]["drone"] for log in logs] == [0, 1]
    for log in logs:
        _, _, live = replay(log)
        assert live["truth_source"] == "ground truth" and live["setpoint_rate_hz"] >= 20.0
        assert live["offboard_fraction"] == 1.0 and live["filming_s"] >= 14.9
        assert true_clearance(log.steps) >= 1.0
    # drone 0 took off first, drone 1 once drone 0 was up
    took_off = [next(e["wall"] for e in log.events if e["what"].startswith("took off")) for log in logs]
    assert took_off[0] < took_off[1]
    # the separation by truth, drone 1's track moved into drone 0's frame, at drone 0's steps
    wall0, p0 = truth_track(logs[0])
    wall1, p1 = truth_track(logs[1])
    p1 = p1 + offset
    both = (wall0 >= wall1[0]) & (wall0 <= wall1[-1])
    p1_at = np.stack([np.interp(wall0[both], wall1, p1[:, i]) for i in range(3)], axis=1)
    separation = np.linalg.norm(p0[both] - p1_at, axis=1)
    assert both.sum() > 1000 and separation.min() >= 2.0, separation.min()
    # filming began together
    film0 = [s["wall"] for s in logs[0].steps if s["phase"] == "film"]
    film1 = [s["wall"] for s in logs[1].steps if s["phase"] == "film"]
    assert abs(film0[0] - film1[0]) < 0.5
    # review of the crew's logs: the programme and both cameras, judged by SIH's ground truth
    from dronecine.review import review_crew

    crew = review_crew(tmp_path, tmp_path / "review", video=False)
    assert crew["drones"] == 2 and crew["separation_min_m"] >= 2.0 and crew["clearance_min_m"] >= 1.0
    # the live editor cut in flight, at the camera's frames, on the cameras' monitors: never to a
    # camera its monitor called ineligible, and it filmed the 15 s
    cuts = programme_cuts(tmp_path)
    assert len(cuts) >= 14 * 10 and cuts[-1]["t"] - cuts[0]["t"] >= 14.5
    for before, now in zip(cuts, cuts[1:], strict=False):
        if now["live"] != before["live"]:
            error, framed, in_view = now["cameras"][now["live"]]
            assert framed and not in_view, now
    assert [d["truth_source"] for d in crew["per_drone"]] == ["ground truth"] * 2
    assert (tmp_path / "review" / "cut.csv").exists() and (tmp_path / "review" / "drone_1" / "trajectory.csv").exists()


def test_a_crews_drone_whose_link_is_cut_is_kept_clear_of_and_the_other_films_on(tmp_path, embedded_motion):
    """Two PX4s 6 m apart film one stream; drone 1's MAVLink link goes through a proxy that drops
    everything both ways for 3 s while filming. Drone 1 is left to PX4's offboard-loss failsafe
    and ends (its link lost, or its mode changed); drone 0 films its 15 s to the end, keeping
    clear of where drone 1 may be; by SIH's ground truth no drone came within 2.0 m of the other
    or 1.0 m of a joint, the cut included, and the run exits 1 (one drone did not finish)."""
    from .proxies import UdpProxy

    motion = embedded_motion
    port = free_udp_port()
    with Px4Sitl(speed=1.0, home=HOME) as one, Px4Sitl(speed=1.0, home=home_east_of(-6.0)) as two:
        upstream = ("127.0.0.1", int(two.api_url.rsplit(":", 1)[1]))
        with UdpProxy(upstream) as proxy:
            stream = Streamer(motion, port)
            try:
                cmd = [sys.executable, "-m", "dronecine", "fly", "--mavlink", one.api_url,
                       "--mavlink", f"udpout:127.0.0.1:{proxy.port}", "--skeleton", f"udp://127.0.0.1:{port}",
                       "--log", str(tmp_path), "--timeout", "40", "--takeoff", "--duration", "15",
                       "--method", "paper", "--sensor-pose", behind_subject_pose(motion)]
                proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                wait_for_event(tmp_path / "drone_1", '"filming"', 180, proc)
                time.sleep(4.0)
                proxy.cut(3.0)
                code, out, err = finish(proc, 120)
            finally:
                stream.stop()
            assert proxy.dropped_in_cut > 0
    assert code == 1, err + out
    assert out.count("flight ended: filmed 15 s") == 1, out  # drone 0's; drone 1 ended by the cut
    logs = [read_flight_log(tmp_path / f"drone_{k}") for k in (0, 1)]
    reason = logs[1].end["reason"]
    assert "heartbeat lost" in reason or "the mode changed" in reason, reason
    _, _, live0 = replay(logs[0])
    assert live0["filming_s"] >= 14.9 and live0["offboard_fraction"] == 1.0
    for log in logs:
        assert true_clearance(log.steps) >= 1.0
    offset = np.array(logs[1].header["crew"]["origin_offset_m"])
    wall0, p0 = truth_track(logs[0])
    wall1, p1 = truth_track(logs[1])
    p1 = p1 + offset
    both = (wall0 >= wall1[0]) & (wall0 <= wall1[-1])
    p1_at = np.stack([np.interp(wall0[both], wall1, p1[:, i]) for i in range(3)], axis=1)
    assert np.linalg.norm(p0[both] - p1_at, axis=1).min() >= 2.0
    # the live editor cut on: once drone 1's camera fell silent, the programme was camera 0's
    cuts = programme_cuts(tmp_path)
    silent = [c for c in cuts if c["cameras"][1] is None and c["wall"] > logs[1].steps[-1]["wall"]]
    assert silent and all(c["live"] == 0 for c in silent)
    assert cuts[-1]["wall"] >= logs[0].film_steps[-1]["wall"] - 1.0


def programme_cuts(folder) -> list[dict]:
    """The cut records of a crew's programme log (``DIR/programme.jsonl``)."""
    lines = (folder / "programme.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["kind"] == "header"
    return [json.loads(line) for line in lines[1:]]
