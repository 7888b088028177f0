"""The MAVLink side without an autopilot: frames, modes, URLs, the wire format of a setpoint
(decoded by pymavlink from a real UDP datagram), the flight log, and the CLI's bad input."""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys

import numpy as np
import pytest

from dronecine.config import EpisodeConfig, FlightConfig
from dronecine.errors import InputError, OptionError
from dronecine.geometry import geodetic_to_ned, ned_to_geodetic, quaternion_yaw
from dronecine.live.devices import SensorPose
from dronecine.live.flavours import ARDUPILOT, PX4
from dronecine.live.flightlog import FlightLogWriter, StepRecord, read_flight_log
from dronecine.live.mavlink import MavlinkAutopilot
from dronecine.live.mavlink_connection import parse_mavlink_url

os.environ.setdefault("MAVLINK20", "1")


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_geodetic_projection_against_hand_values_and_round_trip():
    origin = (47.397742, 8.545594)  # PX4's default SITL home
    # one arc-minute of latitude north is 6371 km * pi / 10800 = 1853.25 m, and no east
    n, e = geodetic_to_ned(origin[0] + 1 / 60, origin[1], origin)
    assert n == pytest.approx(6_371_000 * math.pi / 10800, rel=1e-6) and abs(e) < 1e-6
    # east: the parallel's radius is R cos(lat)
    n, e = geodetic_to_ned(origin[0], origin[1] + 1e-3, origin)
    assert e == pytest.approx(6_371_000 * math.cos(math.radians(origin[0])) * math.radians(1e-3), rel=1e-6)
    for north, east in ((3.0, -4.0), (-120.0, 55.5), (0.0, 0.0)):
        lat, lon = ned_to_geodetic(north, east, origin)
        assert geodetic_to_ned(lat, lon, origin) == pytest.approx((north, east), abs=1e-6)


def test_quaternion_yaw_of_a_pure_heading():
    for yaw in (0.0, 0.5, -2.0, 3.0):
        q = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        assert quaternion_yaw(q) == pytest.approx(yaw)


def test_px4_and_ardupilot_mode_names():
    assert PX4.mode_name(6 << 16) == "OFFBOARD"
    assert PX4.mode_name((4 << 16) | (3 << 24)) == "AUTO.LOITER"
    assert PX4.mode_name((4 << 16) | (8 << 24)) == "AUTO.FOLLOW_TARGET"
    assert PX4.mode_name((4 << 16) | (6 << 24)) == "AUTO.LAND"
    assert ARDUPILOT.mode_name(4) == "GUIDED" and ARDUPILOT.mode_name(17) == "BRAKE"
    assert ARDUPILOT.control_mode == "GUIDED" and PX4.control_mode == "OFFBOARD"


@pytest.mark.parametrize("url", ["udpin:127.0.0.1:14540", "udpout:10.0.0.2:14580", "tcp:localhost:5760",
                                 "/dev/ttyACM0", "/dev/ttyUSB0,921600"])
def test_mavlink_urls_accepted(url):
    device, opts = parse_mavlink_url(url)
    assert device.split(",")[0] == url.split(",")[0]
    if "," in url:
        assert opts == {"baud": 921600}


@pytest.mark.parametrize("url", ["udp://127.0.0.1:14540", "udpin:127.0.0.1", "udpin:127.0.0.1:99999", "foo", ""])
def test_malformed_mavlink_urls_named(url):
    with pytest.raises(OptionError, match="--mavlink"):
        parse_mavlink_url(url)


def test_setpoint_on_the_wire_is_ned():
    """A setpoint in the world frame (Z up, y west) goes out as NED: x the same, y and z negated,
    heading clockwise from north; decoded by pymavlink from the datagram itself."""
    from pymavlink import mavutil

    port = free_udp_port()
    rx = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="common")
    ap = MavlinkAutopilot(f"udpout:127.0.0.1:{port}")
    try:
        ap.send_setpoint(np.array([1.0, 2.0, 3.0]), np.array([0.5, -0.25, 1.0]), math.radians(30), math.radians(10))
        msg = rx.recv_match(type="SET_POSITION_TARGET_LOCAL_NED", blocking=True, timeout=3)
        assert msg is not None
        assert (msg.x, msg.y, msg.z) == pytest.approx((1.0, -2.0, -3.0))
        assert (msg.vx, msg.vy, msg.vz) == pytest.approx((0.5, 0.25, -1.0))
        assert msg.yaw == pytest.approx(math.radians(-30), abs=1e-6)
        assert msg.yaw_rate == pytest.approx(math.radians(-10), abs=1e-6)
        assert msg.coordinate_frame == mavutil.mavlink.MAV_FRAME_LOCAL_NED
        # position, velocity, yaw and yaw rate used; acceleration ignored
        assert msg.type_mask == 0b000111000000
        # with an acceleration, it is used too (as NED), and no bit says "force"
        ap.send_setpoint(np.array([1.0, 2.0, 3.0]), np.zeros(3), 0.0, 0.0, np.array([0.5, 1.5, -2.0]))
        msg = rx.recv_match(type="SET_POSITION_TARGET_LOCAL_NED", blocking=True, timeout=3)
        assert msg is not None
        assert (msg.afx, msg.afy, msg.afz) == pytest.approx((0.5, -1.5, 2.0))
        assert msg.type_mask == 0
        hb = rx.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
        assert hb is not None and hb.type == mavutil.mavlink.MAV_TYPE_GCS
    finally:
        ap.close()
        rx.close()


def test_no_heartbeat_is_an_option_error():
    ap = MavlinkAutopilot(f"udpin:127.0.0.1:{free_udp_port()}")
    try:
        with pytest.raises(OptionError, match="no autopilot HEARTBEAT within 0.3 s"):
            ap.wait_heartbeat(0.3)
    finally:
        ap.close()


class FakeAutopilots:
    """Autopilots of the given system ids in one process, each sending from its own socket to one
    port (as PX4 SITL instances 10 and above send their API link to 14549): a HEARTBEAT in its own
    mode and a LOCAL_POSITION_NED ``x`` = its system id, at 20 Hz; and the COMMAND_LONGs each
    receives, by the target system they name."""

    def __init__(self, port: int, modes: dict[int, int],
                 origins: dict[int, tuple[float, float, float]] | None = None) -> None:
        import threading

        from pymavlink import mavutil

        self.links = {sid: mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=sid,
                                                      source_component=1, dialect="common") for sid in modes}
        self.modes = modes
        self.origins = origins or {}  # GPS_GLOBAL_ORIGIN (lat, lon deg, alt m) of those that send one
        self.commands: dict[int, list[int]] = {sid: [] for sid in modes}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        k = 0
        while not self._stop.is_set():
            for sid, link in self.links.items():
                M = link.mav
                if k % 10 == 0:
                    M.heartbeat_send(2, 12, 1, self.modes[sid], 4)  # quadrotor, PX4, custom mode, active
                M.local_position_ned_send(k * 50, float(sid), 0.0, -2.0, 0.0, 0.0, 0.0)
                if sid in self.origins:
                    lat, lon, alt = self.origins[sid]
                    M.gps_global_origin_send(round(lat * 1e7), round(lon * 1e7), round(alt * 1e3), k * 50_000)
                while (msg := link.recv_match(blocking=False)) is not None:
                    if msg.get_type() == "COMMAND_LONG":
                        self.commands[sid].append(int(msg.target_system))
            k += 1
            self._stop.wait(0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        for link in self.links.values():
            link.close()


def test_two_autopilots_on_one_link_are_told_apart_by_system_id():
    """One connection, two autopilots (system ids 1 and 2, in OFFBOARD and AUTO.LOITER): each
    MavlinkAutopilot reports its own mode and estimate, a command names its own system, and one
    bound to neither waits for a heartbeat of its own in vain."""
    from dronecine.live.mavlink_connection import MavlinkConnection

    port = free_udp_port()
    link = MavlinkConnection(f"udpin:127.0.0.1:{port}")
    fakes = FakeAutopilots(port, {1: 6 << 16, 2: (4 << 16) | (3 << 24)})
    try:
        one, two = MavlinkAutopilot.on(link, 1), MavlinkAutopilot.on(link, 2)
        one.wait_heartbeat(5.0)
        two.wait_heartbeat(5.0)
        assert one.wait_for(lambda: one.estimate() is not None and two.estimate() is not None, 5.0)
        assert (one.mode, two.mode) == ("OFFBOARD", "AUTO.LOITER")
        assert one.estimate().position[0] == 1.0 and two.estimate().position[0] == 2.0  # x north: world x
        two.command(two.M.MAV_CMD_REQUEST_MESSAGE, 242, timeout=0.3)  # no ack comes: the fake only listens
        # a udpin link writes to every address it heard from: the command names system 2 (MAVLink's
        # routing rule: an autopilot acts on what targets its own id)
        assert fakes.commands[2] and set(fakes.commands[1] + fakes.commands[2]) == {2}
        with pytest.raises(OptionError, match="no autopilot of system id 3 HEARTBEAT"):
            MavlinkAutopilot.on(link, 3).wait_heartbeat(0.3)
    finally:
        fakes.close()
        link.close()


def _step_record(rng: np.random.Generator, with_command: bool) -> StepRecord:
    """A step with every field set, values on the log's 4-decimal grid (so the round trip is exact)."""
    from dronecine.config import Intrinsics
    from dronecine.live.flightlog import Sent
    from dronecine.records import CameraMeasurement, Command, PlanRecord, Setpoint, VehicleState

    def r(*shape: int) -> np.ndarray:
        return np.round(rng.normal(0.0, 2.0, shape), 4)

    t = 1.25
    own = VehicleState(t, r(3), r(3), 0.5)
    truth = VehicleState(t, r(3), r(3), -0.25)
    camera = CameraMeasurement(t, r(2), Intrinsics(), 0.04, -0.3, r(3), 3.5, 120.0)
    command = None
    if with_command:
        command = Command(t, Setpoint(r(3), r(3), r(3), 1.5, -0.5), -0.2, 1.4, PlanRecord(t, r(3), {"goal_deg": 12.5}),
                          r(3), True, 2.75, True, 0.125)
    return StepRecord(t=t, wall=100.5, phase="film" if with_command else "hold", mode="OFFBOARD", joints=r(13, 3),
                      frame_t=1.2, frame_received=1.21, frame_received_wall=99.9, own=own, age=0.04,
                      sent=Sent(r(3), r(3), 1.5, -0.5), sent_wall=100.51, pitch=-0.3, truth=truth,
                      subject=r(13, 3), camera=camera if with_command else None, command=command)


def _assert_same(a, b) -> None:
    import dataclasses

    if dataclasses.is_dataclass(a):
        assert type(a) is type(b)
        for f in dataclasses.fields(a):
            _assert_same(getattr(a, f.name), getattr(b, f.name))
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    elif isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _assert_same(a[k], b[k])
    else:
        assert a == b, (a, b)


def test_flight_log_round_trip_and_errors(tmp_path):
    """Every field of a step record is read back as written (the typed writer and reader agree)."""
    rng = np.random.default_rng(3)
    steps = [_step_record(rng, True), _step_record(rng, False)]
    w = FlightLogWriter(tmp_path, {"config": EpisodeConfig().to_dict(), "method": "paper"})
    for s in steps:
        w.step(s)
    w.event(0.03, 1.01, "stream stale: holding")
    w.end(0.04, "filmed 0.04 s")
    log = read_flight_log(tmp_path)
    assert log.header["method"] == "paper" and len(log.steps) == 2
    for written, read in zip(steps, [StepRecord.from_json(s) for s in log.steps], strict=True):
        _assert_same(written, read)
    assert [s.t for s in log.film_records()] == [1.25]  # the step with a command
    assert log.events[0]["what"] == "stream stale: holding" and log.end["reason"] == "filmed 0.04 s"
    assert EpisodeConfig.from_dict(log.header["config"]) == EpisodeConfig()
    bad = tmp_path / "bad.jsonl"
    lines = (tmp_path / "flight.jsonl").read_text().splitlines()
    bad.write_text("\n".join([lines[0], "{not json", *lines[1:]]) + "\n")
    with pytest.raises(InputError, match=r"bad.jsonl:2: not a JSON record"):
        read_flight_log(bad)
    # a flight cut short: the last line half written is ignored, the end record is missing
    cut = tmp_path / "cut.jsonl"
    cut.write_text("\n".join(lines[:2]) + '\n{"kind":"st')
    assert read_flight_log(cut).end is None


def test_sensor_pose_and_flight_options():
    p = SensorPose.parse("1,2,0,90")
    assert p.apply(np.array([[1.0, 0.0, 0.5]])) == pytest.approx(np.array([[1.0, 3.0, 0.5]]))
    for text in ("1,2,3", "a,b,c,d", "1,2,3,nan"):
        with pytest.raises(OptionError, match="--sensor-pose"):
            SensorPose.parse(text)
    with pytest.raises(ValueError, match="flight.control_hz must be 20..1000, got 10"):
        FlightConfig(control_hz=10)
    with pytest.raises(ValueError, match="flight.on_lost must be one of hold, land, rtl, got 'panic'"):
        FlightConfig(on_lost="panic")  # type: ignore[arg-type]


def _cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dronecine", *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("args, message", [
    (["--mavlink", "udp:nowhere", "--skeleton", "udp://127.0.0.1:0"], "--mavlink 'udp:nowhere'"),
    (["--mavlink", "udpin:127.0.0.1:1", "--skeleton", "tcp://127.0.0.1:5"], "expected udp://HOST:PORT"),
    (["--mavlink", "udpin:127.0.0.1:1", "--skeleton", "udp://127.0.0.1:0", "--sensor-pose", "1,2"],
     "--sensor-pose"),
    ([*["--mavlink", "udpin:127.0.0.1:1"] * 4, "--skeleton", "udp://127.0.0.1:0"],
     "--mavlink given 4 times: a crew has 1 to 3 drones"),
    ([*["--mavlink", "udpin:127.0.0.1:1"] * 2, "--skeleton", "udp://127.0.0.1:0", "--video", "x.mp4"],
     "--video feeds one drone's vision detector"),
])
def test_fly_bad_options_one_line_exit_2(args, message):
    r = _cli("fly", *args)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_fly_port_in_use_and_no_heartbeat_one_line_exit_2():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        r = _cli("fly", "--mavlink", f"udpin:127.0.0.1:{port}", "--skeleton", "udp://127.0.0.1:0")
        assert r.returncode == 2 and "Address already in use" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
    r = _cli("fly", "--mavlink", f"udpin:127.0.0.1:{free_udp_port()}", "--skeleton", "udp://127.0.0.1:0",
             "--timeout", "1")
    assert r.returncode == 2 and "no autopilot HEARTBEAT within 1 s" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_the_flight_settings_have_one_default_and_one_way_in(tmp_path):
    """``flight.first_frame_timeout_s`` is the setting ``--timeout`` gives: from a TOML file or
    ``--set`` it is the wait for the heartbeat too (the flag kept a default of its own beside the
    setting's, and the connection waited the flag's 10 s whatever the file said)."""
    toml = tmp_path / "flight.toml"
    toml.write_text("[flight]\nfirst_frame_timeout_s = 0.4\n")
    for extra in (["--config", str(toml)], ["--set", "flight.first_frame_timeout_s=0.4"]):
        r = _cli("fly", "--mavlink", f"udpin:127.0.0.1:{free_udp_port()}", "--skeleton", "udp://127.0.0.1:0", *extra)
        assert r.returncode == 2 and "no autopilot HEARTBEAT within 0.4 s" in r.stderr, r.stderr
    r = _cli("fly", "--mavlink", f"udpin:127.0.0.1:{free_udp_port()}", "--skeleton", "udp://127.0.0.1:0",
             "--timeout", "0.6", "--set", "flight.first_frame_timeout_s=0.4")
    assert "within 0.4 s" in r.stderr, r.stderr  # --set overrides the flag, as for every setting


def test_review_of_a_log_without_filming_is_one_line(tmp_path):
    w = FlightLogWriter(tmp_path, {"config": EpisodeConfig().to_dict()})
    w.end(0.0, "no valid skeleton frame within 10 s")
    r = _cli("review", str(tmp_path))
    assert r.returncode == 2 and "0 filming steps" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    config = EpisodeConfig().to_dict()
    config["safety"]["route_clearance"] = 0.2  # a routing circle inside the disc it routes round
    bad = tmp_path / "bad"
    FlightLogWriter(bad, {"config": config}).end(0.0, "filmed")
    r = _cli("review", str(bad))
    assert r.returncode == 2 and "header: config: safety.route_clearance must be 1..10, got 0.2" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


class StandIn:
    """The parts of :class:`MavlinkAutopilot` a LiveWorld uses while filming, with the vehicle
    wherever the test puts it (the fence is dronecine's logic, not the autopilot's)."""

    url, speed, flavour = "stand-in", None, PX4

    def __init__(self, position: np.ndarray) -> None:
        from types import SimpleNamespace

        self.position = np.array(position, dtype=float)
        self.state = SimpleNamespace(armed=True, gimbal=False)
        self.mode = "OFFBOARD"
        self.sent: list[np.ndarray] = []

    @property
    def in_control_mode(self) -> bool:
        return self.mode == "OFFBOARD"

    def heartbeat_age(self) -> float:
        return 0.0

    def failsafe(self, since: float = 0.0) -> str | None:
        return None

    def estimate(self):
        from dronecine.records import VehicleState

        return VehicleState(0.0, self.position.copy(), np.zeros(3), 0.0)

    def truth(self):
        return None

    def send_setpoint(self, position, velocity, yaw, yaw_rate=0.0, acceleration=None) -> None:
        self.sent.append(np.array(position, dtype=float))

    def set_mode(self, name: str) -> bool:
        self.mode = name
        return True


def _send_frame(rx, joints: np.ndarray) -> None:
    """One JSON-lines skeleton datagram to ``rx``, stamped now; returns once it was accepted."""
    import time

    from dronecine.motion.live import encode

    n = rx.counts["accepted"]
    host, port = rx.url.removeprefix("udp://").rsplit(":", 1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(encode("udp", time.monotonic(), joints), (host, int(port)))
    deadline = time.monotonic() + 2.0
    while rx.counts["accepted"] == n and time.monotonic() < deadline:
        time.sleep(0.005)


def test_geofence_clamps_setpoints_and_a_vehicle_outside_holds():
    """A setpoint outside --geofence (around where filming began) or above --max-alt goes out
    clamped onto it; a vehicle more than 0.5 m outside it ends the flight holding (AUTO.LOITER)."""
    from dronecine.live.world import LiveWorld
    from dronecine.motion.live import SkeletonReceiver

    ap = StandIn(np.array([0.0, 0.0, 2.0]))
    rx = SkeletonReceiver(f"udp://127.0.0.1:{free_udp_port()}")
    try:
        world = LiveWorld(ap, rx, EpisodeConfig(), FlightConfig(geofence_m=2.0, max_alt_m=3.0))  # type: ignore[arg-type]
        world.link.fence_center = np.array([1.0, 0.0])
        world.commanding, world.phase = True, "film"
        sent, _ = world.link.send(np.array([5.0, 3.0, 4.0]), np.array([1.0, 1.0, 1.0]), 0.0)
        # onto the circle of 2 m round (1, 0), towards the asked-for point; under the ceiling
        np.testing.assert_allclose(ap.sent[-1], [1.0 + 2.0 * 0.8, 2.0 * 0.6, 3.0])
        assert sent.velocity[:2].tolist() == [0.0, 0.0] and world.link.clamped == 1
        world.link.send(np.array([1.5, 0.5, 2.0]), np.zeros(3), 0.0)
        np.testing.assert_allclose(ap.sent[-1], [1.5, 0.5, 2.0])  # inside: untouched
        from dronecine.motion import default_motion_path, load_motion

        joints = load_motion(default_motion_path()).joints[0]
        _send_frame(rx, joints)
        assert world.observe() is not None  # the vehicle inside: filming goes on
        ap.position = np.array([1.0, 2.6, 2.0])  # 2.6 m out: more than the fence + 0.5 m
        _send_frame(rx, joints)
        assert world.observe() is None
        assert world.end_reason == "the vehicle is outside the geofence: holding"
        assert ap.mode == "AUTO.LOITER" and not world.commanding
    finally:
        rx.close()


def test_a_live_pose_is_as_old_as_its_arrival_and_the_sensors_latency():
    """The observation's joints_age: the time since the frame arrived plus the calibrated
    --sensor-latency (a constant delay the sender's stamps cannot show)."""
    import time

    from dronecine.live.world import LiveWorld
    from dronecine.motion import default_motion_path, load_motion
    from dronecine.motion.live import SkeletonReceiver

    joints = load_motion(default_motion_path()).joints[0]
    ages = {}
    for latency in (0.0, 0.12):
        rx = SkeletonReceiver(f"udp://127.0.0.1:{free_udp_port()}")
        try:
            world = LiveWorld(StandIn(np.array([0.0, 0.0, 2.0])), rx, EpisodeConfig(),  # type: ignore[arg-type]
                              FlightConfig(sensor_latency_s=latency))
            world.commanding, world.phase = True, "film"
            _send_frame(rx, joints)
            time.sleep(0.05)  # the pose waits 50 ms before it is observed
            obs = world.observe()
            assert obs is not None
            ages[latency] = obs.joints_age
        finally:
            rx.close()
    assert 0.05 <= ages[0.0] < 0.5
    assert 0.17 <= ages[0.12] < 0.62


def test_sensor_latency_out_of_range_is_one_line():
    with pytest.raises(ValueError, match="flight.sensor_latency_s must be 0..5, got -0.1"):
        FlightConfig(sensor_latency_s=-0.1)
    r = _cli("fly", "--mavlink", "udpout:127.0.0.1:9", "--skeleton", "udp://127.0.0.1:0", "--sensor-latency", "6")
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0
    assert "--sensor-latency: flight.sensor_latency_s must be 0..5, got 6.0" in r.stderr


def test_sitl_bad_instance_one_line_exit_2():
    r = _cli("sitl", "--instance", "150")
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0
    assert "--instance must be 0..99, got 150" in r.stderr
    r = _cli("sitl", "--east", "2km")
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0
    assert "--east: expected metres, got '2km'" in r.stderr
