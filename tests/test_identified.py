"""The identified closed loop (``dronecine identify``, ``--vehicle identified:FILE``).

The fit is checked on flights whose answer is known: the manoeuvres flown by a model with chosen
parameters, fitted back. The vehicle is checked against what its structure implies by hand (no
motion before the delay, the rate limit, the step's settling), and flown through a closed-loop
episode on the embedded clip.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from dronecine.config import DisturbanceConfig, EpisodeConfig, EstimateErrorConfig, WindConfig
from dronecine.episode import run_episode
from dronecine.errors import InputError
from dronecine.identify import MANOEUVRES, Flight, fit, reference
from dronecine.records import Setpoint
from dronecine.vehicles.identified import AxisLoop, ClosedLoopModel, IdentifiedVehicle, YawLoop

CALM = DisturbanceConfig(WindConfig(enabled=False), EstimateErrorConfig(enabled=False))
# a loop of PX4 SIH's order (the fit's answer is these numbers)
KNOWN = ClosedLoopModel(0.06, AxisLoop(0.9, 2.2, 0.12, 7.0, 12.0, 0.4), AxisLoop(1.1, 4.5, 0.08, 4.9, 3.0, 2.0),
                        YawLoop(2.6, 0.9, 0.15, math.radians(150.0)))


def flown_by(model: ClosedLoopModel, rate_hz: float = 50.0) -> Flight:
    """The manoeuvres' setpoints at ``rate_hz`` flown by ``model`` as a simulated vehicle in still
    air (a flight recorded as ``identify`` records one)."""
    t = np.arange(0.0, MANOEUVRES[-1].end + 1e-9, 1.0 / rate_hz)
    p0 = np.array([0.0, 0.0, 2.2])
    refs = [reference(float(x)) for x in t]
    vehicle = IdentifiedVehicle(model, CALM, float(t[-1]) + 1.0, dt=0.01)
    vehicle.reset(p0, 0.0)
    pos, vel, yaw = [], [], []
    for x, (dp, v, a, dyaw, rate) in zip(t, refs, strict=True):
        s = vehicle.truth()
        pos.append(s.position)
        vel.append(s.velocity)
        yaw.append(s.yaw)
        sp = Setpoint(p0 + dp, v, a, dyaw, rate)
        while vehicle.t < x + 1.0 / rate_hz - 1e-9:
            vehicle.step(sp, 0.01)
    return Flight(t, np.array([p0 + r[0] for r in refs]), np.array([r[1] for r in refs]),
                  np.array([r[2] for r in refs]), np.array([r[3] for r in refs]), np.array([r[4] for r in refs]),
                  np.array(pos), np.array(vel), np.array(yaw))


def test_the_fit_finds_the_loop_that_flew_the_manoeuvres():
    flight = flown_by(KNOWN)
    model = fit(flight, {"MPC_XY_VEL_MAX": 12.0, "MPC_Z_VEL_MAX_UP": 3.0, "MPC_XY_VEL_I_ACC": 0.4,
                         "MPC_Z_VEL_I_ACC": 2.0})
    # to the replay's step (a least-squares delay used to stay at its 0.05 s start: 0.0502 here)
    assert model.delay_s == pytest.approx(KNOWN.delay_s, abs=0.005)
    for got, want in ((model.xy, KNOWN.xy), (model.z, KNOWN.z)):
        assert got.kp == pytest.approx(want.kp, rel=0.1)
        assert got.kv == pytest.approx(want.kv, rel=0.1)
        assert got.tau_s == pytest.approx(want.tau_s, abs=0.03)
    assert model.xy.accel_max == pytest.approx(KNOWN.xy.accel_max, rel=0.1)  # the 6 m step reaches it
    assert model.yaw.kp == pytest.approx(KNOWN.yaw.kp, rel=0.1)
    assert model.yaw.ff == pytest.approx(KNOWN.yaw.ff, abs=0.1)
    assert model.yaw.rate_max == pytest.approx(KNOWN.yaw.rate_max, rel=0.05)  # the 170 deg turn reaches it
    q = model.source["fit"]
    # the replay steps apart from the vehicle (its own clock and delay line): near, not equal
    assert q["position_rms_m"] < 0.08 and q["yaw_rms_deg"] < 1.0
    assert [s["name"] for s in q["segments"]] == [s.name for s in MANOEUVRES]


def test_the_vehicle_waits_out_the_delay_then_settles_on_a_step():
    v = IdentifiedVehicle(KNOWN, CALM, 20.0, dt=0.01)
    v.reset(np.array([0.0, 0.0, 2.2]), 0.0)
    step = Setpoint(np.array([2.0, 0.0, 2.2]))
    xs = []
    for _ in range(1500):
        v.step(step, 0.01)
        xs.append(v.truth().position[0])
    xs = np.array(xs)
    k_delay = int(round(KNOWN.delay_s / 0.01))
    assert np.all(xs[:k_delay] == 0.0)  # nothing moves before the setpoint arrives
    assert xs[k_delay + 5] > 0.0
    assert xs[-1] == pytest.approx(2.0, abs=0.01)  # the velocity loop's integral takes out the drag
    # a PD loop of these gains is damped: it never goes more than 10 % past the step
    assert xs.max() < 2.2


def test_a_large_turn_is_flown_at_the_rate_limit():
    v = IdentifiedVehicle(KNOWN, CALM, 10.0, dt=0.01)
    v.reset(np.array([0.0, 0.0, 2.2]), 0.0)
    turn = Setpoint(np.array([0.0, 0.0, 2.2]), yaw=math.radians(170.0))
    yaws = []
    for _ in range(300):
        v.step(turn, 0.01)
        yaws.append(v.truth().yaw)
    rates = np.diff(np.unwrap(yaws)) / 0.01
    assert rates.max() <= KNOWN.yaw.rate_max + 1e-9
    assert rates.max() > 0.95 * KNOWN.yaw.rate_max  # the limit is reached, not a slow gain
    assert yaws[-1] == pytest.approx(math.radians(170.0), abs=math.radians(1.0))


def test_a_model_file_round_trips_and_a_bad_one_is_one_line(tmp_path):
    path = tmp_path / "model.json"
    KNOWN.save(path)
    assert ClosedLoopModel.load(path) == KNOWN
    data = json.loads(path.read_text())
    data["xy"]["kv"] = -1.0
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match="xy.kv must be a finite number >= 0"):
        ClosedLoopModel.load(path)
    path.write_text('{"format": "something else"}')
    with pytest.raises(InputError, match="not a dronecine closed-loop model"):
        ClosedLoopModel.load(path)
    for bad, message in ((tmp_path / "missing.json", "no such model file"), (path, "not a dronecine")):
        proc = subprocess.run([sys.executable, "-m", "dronecine", "evaluate", "--vehicle", f"identified:{bad}",
                               "--method", "paper", str(tmp_path)], capture_output=True, text=True)
        assert proc.returncode == 2
        assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


def test_an_episode_flown_by_the_identified_vehicle(embedded_motion, tmp_path):
    """The model in the file is what flies: the same loop with a slow heading (no rate
    feed-forward, 0.8 s lag, 60 deg/s) trails the aim's heading much further, and both episodes
    stay finite and clear of the dancer."""
    from dataclasses import replace

    gaps = []
    for name, model in (("known", KNOWN), ("slow", replace(KNOWN, yaw=YawLoop(1.0, 0.0, 0.8, math.radians(60.0))))):
        path = tmp_path / f"{name}.json"
        model.save(path)
        rec = run_episode(embedded_motion, EpisodeConfig(vehicle=f"identified:{path}", method="paper"))
        assert rec.finite and np.isfinite(rec.position).all()
        assert rec.clearance_min >= 1.0
        gaps.append(float(np.mean(np.degrees(np.abs(np.angle(np.exp(1j * (rec.yaw_cmd - rec.yaw))))))))
    assert 0.5 < gaps[0] < 15.0
    assert gaps[1] > 2.0 * gaps[0]


def test_a_parameter_profile_is_for_an_autopilot_only(tmp_path):
    from dronecine.motion import default_motion_path

    clip = str(default_motion_path())
    for argv, message in ((["evaluate", clip, "--autopilot-params", "filming"], "is for an autopilot"),
                          (["evaluate", clip, "--vehicle", "px4", "--autopilot-params", "racing"], "invalid choice"),
                          (["identify", "--out", str(tmp_path / "no" / "model.json")], "its folder does not exist")):
        proc = subprocess.run([sys.executable, "-m", "dronecine", *argv], capture_output=True, text=True)
        assert proc.returncode == 2, proc.stderr
        assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_a_failed_sitl_episode_is_flown_once_more_then_reported(monkeypatch, capsys, embedded_motion):
    """SITL is not deterministic: an episode that did not film (ended early, fell behind, refused
    its take-off) is flown again on a fresh instance, with a note; a second failure is the error."""
    from dronecine import sitl_episode as sitl

    calls: list[int] = []

    def flaky(motion, cfg, progress=None):
        calls.append(1)
        if len(calls) < 2:
            raise sitl.EpisodeFailed("05_02: the PX4 SITL flight ended early: autopilot-failsafe")
        return run_episode(motion, replace(cfg, vehicle="point-mass", disturbances=CALM))

    monkeypatch.setattr(sitl, "run_px4_episode", flaky)
    cfg = EpisodeConfig(vehicle="px4")
    rec = sitl.run_clip(embedded_motion, cfg)
    assert len(calls) == 2 and rec.retried == ("05_02: the PX4 SITL flight ended early: autopilot-failsafe",)
    assert "flying it again on a fresh instance" in capsys.readouterr().err

    def broken(motion, cfg, progress=None):
        calls.append(1)
        raise sitl.EpisodeFailed("05_02: the live loop kept up for 10 of 232 camera frames")

    calls.clear()
    monkeypatch.setattr(sitl, "run_px4_episode", broken)
    with pytest.raises(sitl.EpisodeFailed, match="kept up"):
        sitl.run_clip(embedded_motion, cfg)
    assert len(calls) == sitl.RETRIES + 1
