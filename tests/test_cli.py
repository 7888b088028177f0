"""The command line: outputs, and bad input as one line with exit status 2 and nothing written."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from dronecine.cli import main
from dronecine.motion import load_motion

from .conftest import CMU, EMBEDDED, need


def run(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, err, *fragments):
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("dronecine: ")
    assert not lines[0].startswith("dronecine: dronecine"), lines[0]  # the program is named once
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], (f, lines[0])


def test_convert_csv_and_npz(tmp_path, capsys):
    for suffix in (".csv", ".npz"):
        out = tmp_path / ("m" + suffix)
        code, stdout, _ = run(["convert", need(EMBEDDED / "05_02.amc"), out], capsys)
        assert code == 0 and "1123 frames" in stdout
        np.testing.assert_array_equal(load_motion(out).joints, load_motion(EMBEDDED / "05_02.amc").joints)


@pytest.fixture
def clip_dir(tmp_path):
    d = tmp_path / "clips"
    d.mkdir()
    shutil.copy(need(EMBEDDED / "05.asf"), d / "05.asf")
    shutil.copy(EMBEDDED / "05_02.amc", d / "05_02.amc")
    return d


def _bad_amc(d, name, edit):
    lines = (EMBEDDED / "05_02.amc").read_text().splitlines()
    lines = edit(lines)
    p = d / name
    p.write_text("\n".join(lines) + "\n")
    return p


BAD_AMC = {
    "truncated": (lambda ls: ls[:100], "incomplete"),
    "non-numeric": (lambda ls: ls[:5] + ["lowerback 1 x 3"] + ls[6:], "non-numeric value for bone 'lowerback'"),
    "unknown bone": (lambda ls: ls[:5] + ["wing 1 2 3"] + ls[6:], "unknown bone 'wing'"),
    "nan": (lambda ls: ls[:5] + ["lowerback 1 nan 3"] + ls[6:], "non-finite value"),
    "empty": (lambda ls: [""], "empty"),
}


@pytest.mark.parametrize("kind", BAD_AMC)
@pytest.mark.parametrize("command", ["convert", "evaluate", "film"])
def test_bad_amc_is_one_line_exit_2_nothing_written(tmp_path, clip_dir, capsys, kind, command):
    edit, message = BAD_AMC[kind]
    bad = _bad_amc(clip_dir, "05_01.amc", edit)
    out = tmp_path / "out"
    args = {
        "convert": ["convert", bad, out / "m.csv"],
        "evaluate": ["evaluate", clip_dir, "--method", "fixed", "--vehicle", "point-mass", "--json", out / "r.json"],
        "film": ["film", bad, "--out", out / "film"],
    }[command]
    code, _, err = run(args, capsys)
    assert_one_line_error(code, err, "05_01.amc", message)
    assert not out.exists() or not any(out.rglob("*"))


def test_missing_file_missing_skeleton_unknown_format(tmp_path, capsys):
    code, _, err = run(["convert", tmp_path / "nope.amc", tmp_path / "o.csv"], capsys)
    assert_one_line_error(code, err, "nope.amc", "no such file")
    lone = tmp_path / "09_01.amc"
    shutil.copy(EMBEDDED / "05_02.amc", lone)
    code, _, err = run(["convert", lone, tmp_path / "o.csv"], capsys)
    assert_one_line_error(code, err, "09_01.amc", "no skeleton file 09.asf", "--skeleton")
    code, _, _ = run(["convert", lone, tmp_path / "o.csv", "--skeleton", EMBEDDED / "05.asf"], capsys)
    assert code == 0
    odd = tmp_path / "motion.xyz"
    odd.write_text("1 2 3\n")
    code, _, err = run(["convert", odd, tmp_path / "o2.csv"], capsys)
    assert_one_line_error(code, err, "motion.xyz", "unknown motion format")
    code, _, err = run(["convert", tmp_path, tmp_path / "o3.csv"], capsys)
    assert_one_line_error(code, err, "is a directory")
    assert not (tmp_path / "o2.csv").exists() and not (tmp_path / "o3.csv").exists()


@pytest.mark.parametrize("args,fragment", [
    (["evaluate", "X", "--method", "teleport"], "invalid choice: 'teleport'"),
    (["evaluate", "X", "--seed", "-1"], "must not be negative"),
    (["evaluate", "X", "--workers", "0"], "must be at least 1"),
    (["evaluate", "X", "--seed", "abc"], "expected a whole number"),
    (["film", "--instant", "nan"], "must be a time"),
    (["convert", "a.amc", "b.txt"], "OUT must end in .csv or .npz"),
    (["flyy"], "invalid choice: 'flyy'"),
])
def test_bad_options(capsys, args, fragment):
    code, _, err = run(args, capsys)
    assert_one_line_error(code, err, fragment)


@pytest.mark.parametrize("args,fragment", [
    (["--bogus"], "dronecine: the following arguments are required: command"),
    (["info", "X", "--bogus"], "dronecine: unrecognized arguments: --bogus"),
    (["fly", "--bogus"], "dronecine: fly: the following arguments are required"),
    (["evaluate"], "dronecine: evaluate: the following arguments are required: PATH"),
])
def test_the_program_is_named_once(capsys, args, fragment):
    code, _, err = run(args, capsys)
    assert_one_line_error(code, err)
    assert err.strip().startswith(fragment), err


FLY = ["fly", "--mavlink", "udpout:127.0.0.1:9", "--skeleton", "udp://127.0.0.1:0"]


@pytest.mark.parametrize("text,pose", [
    ("-1,2,0,0", (-1.0, 2.0, 0.0, 0.0)),
    ("-0.3719,-3.9024,0,0", (-0.3719, -3.9024, 0.0, 0.0)),
    ("-.5,2e-1,-1E1,-90", (-0.5, 0.2, -10.0, -90.0)),
])
def test_a_negative_sensor_pose_is_a_value(text, pose):
    """README: ``--sensor-pose X,Y,Z,YAW``; a sensor at negative X is written with a leading minus."""
    from dronecine.cli import build_parser
    from dronecine.live.devices import SensorPose

    args = build_parser().parse_args([*FLY, "--sensor-pose", text])
    assert args.sensor_pose == text
    assert SensorPose.parse(args.sensor_pose) == SensorPose(*pose)


@pytest.mark.parametrize("args,fragment", [
    ([*FLY, "--sensor-pose", "-1,2,0"], "--sensor-pose '-1,2,0': expected X,Y,Z,YAW"),
    ([*FLY, "--sensor-latency", "-0.5"], "--sensor-latency: must be a time >= 0"),
    ([*FLY, "--geofence", "-8"], "--geofence: must be > 0"),
    (["film", "--instant", "-1"], "--instant: must be a time >= 0"),
    (["evaluate", "X", "--px4-speed", "-3"], "--px4-speed: must be > 0"),
])
def test_a_negative_value_reaches_its_option_check(capsys, args, fragment):
    """A value that starts with a minus is that option's value, refused by its own check, never
    taken for an unknown option ("expected one argument")."""
    code, _, err = run(args, capsys)
    assert_one_line_error(code, err, fragment)
    assert "expected one argument" not in err


def test_evaluate_json_and_determinism(tmp_path, clip_dir, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    base = ["evaluate", clip_dir, "--method", "paper", "--method", "follow-me", "--vehicle", "point-mass"]
    assert run(base + ["--json", a], capsys)[0] == 0
    assert run(base + ["--json", b, "--workers", "2"], capsys)[0] == 0
    assert a.read_bytes() == b.read_bytes()  # same seed -> identical JSON, serial or parallel
    r = json.loads(a.read_text())
    assert set(r["methods"]) == {"paper", "follow-me"}
    for key in ("screen_error_ratio", "viewpoint_error_deg", "quality_ratio", "lost_fraction", "jerk_sq",
                "min_distance_m"):
        assert key in r["methods"]["paper"] and key in r["clips"][0]
    assert r["config"]["airframe"]["max_speed_xy"] == 4.0 and r["config"]["seed"] == 0
    assert r["config"]["disturbances"]["wind"]["mean_speed"] == 2.0
    assert {c["clip"] for c in r["clips"]} == {"05_02"}


def test_film_writes_everything(tmp_path, capsys):
    out = tmp_path / "film"
    code, stdout, _ = run(["film", EMBEDDED / "05_02.amc", "--out", out, "--vehicle", "point-mass"], capsys)
    assert code == 0
    for name in ("metrics.json", "trajectory.csv", "topview.png", "quality_curves.png", "quality_map.png",
                 "error_distributions.png", "safety.png"):
        assert (out / name).stat().st_size > 0
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "x", "y", "z"] and "optimal_viewpoints_deg" in header
    rows = (out / "trajectory.csv").read_text().splitlines()[1:]
    assert len(rows) == json.loads((out / "metrics.json").read_text())["summary"]["frames"]
    assert (out / "topview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_module_entry_point():
    r = subprocess.run([sys.executable, "-m", "dronecine", "evaluate"], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_info_and_compare(capsys):
    code, out, _ = run(["info", need(CMU.parent / "bvh" / "05_03.bvh"), "--compare", CMU / "05_03.amc"], capsys)
    assert code == 0
    assert "434" in out and "spine_base" in out and "11.91" in out


@pytest.mark.parametrize("path", ["bvh/05_03.bvh", "c3d/85_02.c3d", "kinect/Ges02_balancinghands.csv"])
def test_every_format_runs_through_film_and_evaluate_without_flags(tmp_path, capsys, path):
    src = need(CMU.parent / path)
    code, out, err = run(["evaluate", src, "--method", "paper", "--vehicle", "point-mass",
                          "--json", tmp_path / "r.json"], capsys)
    assert code == 0, err
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["clips"][0]["lost_fraction"] < 0.05
    code, _, err = run(["film", src, "--vehicle", "point-mass", "--no-video", "--out", tmp_path / "f"], capsys)
    assert code == 0, err
    assert (tmp_path / "f" / "report.html").exists()


def test_stress_runs_reports_and_writes_json(tmp_path, capsys):
    out = tmp_path / "s.json"
    code, stdout, _ = run(["stress", "--episodes", "2", "--json", out], capsys)
    assert code == 0, stdout
    r = json.loads(out.read_text())
    assert r["episodes"] == 2 and set(r["violations"]) == {"non-finite", "envelope", "setpoint-clearance",
                                                           "clearance", "not-reacquired"}
    assert "invariant" in stdout and "minimum true clearance" in stdout
    seed = r["cases"][0]["seed"]
    code, _, _ = run(["stress", "--replay", str(seed)], capsys)
    assert code == 0


@pytest.mark.parametrize("args,fragment", [
    (["stress", "--episodes", "0"], "must be at least 1"),
    (["stress", "--vehicle", "blimp"], "unknown vehicle 'blimp'"),
    (["evaluate", "X", "--profile", "lidar"], "invalid choice: 'lidar'"),
    (["stress", "--safety", "nope"], "--safety: expected SECTION.NAME=VALUE"),
    (["stress", "--safety", "nope=1"], "--safety nope=1: safety.nope is not a setting of safety"),
    (["stress", "--safety", "reaction_s=x"], "--safety reaction_s=x: safety.reaction_s: expected a number, got 'x'"),
    (["stress", "--safety", "route_clearance=0.3"], "safety.route_clearance must be 1..10, got 0.3"),
])
def test_bad_stress_and_profile_options(capsys, args, fragment):
    code, _, err = run(args, capsys)
    assert_one_line_error(code, err, fragment)


def test_stress_flies_the_safety_settings_it_is_given(tmp_path, capsys):
    """``--safety`` reaches every episode's guard and the JSON; the table's title names it."""
    from dronecine.config import AirframeLimits, EpisodeConfig, SafetyConfig
    from dronecine.stress import StressCase, case_config

    out = tmp_path / "stress.json"
    code, stdout, _ = run(["stress", "--episodes", "1", "--safety", "approach_offset_weight=0", "--safety",
                           "route_clearance=1.4", "--json", str(out)], capsys)
    assert code == 0, stdout
    r = json.loads(out.read_text())
    assert r["safety"] == {**SafetyConfig().__dict__, "approach_offset_weight": 0.0, "route_clearance": 1.4}
    assert "safety.approach_offset_weight=0, safety.route_clearance=1.4" in " ".join(stdout.split())
    case = StressCase(seed=1, clip=0, start_s=0.0, method="paper", wind_mps=0.0, drift_sigma_m=0.5, dropout=0.0,
                      delay_s=0.0)
    base = EpisodeConfig(safety=SafetyConfig(route_clearance=1.4), airframe=AirframeLimits(max_accel_xy=6.0))
    cfg = case_config(case, "point-mass", base)
    assert cfg.safety.route_clearance == 1.4 and cfg.airframe.max_accel_xy == 6.0  # every setting but the draws
    assert cfg.disturbances.wind.mean_speed == 0.0 and cfg.disturbances.estimate.sigma_horizontal == 0.5
    assert r["settings"] == {"safety.approach_offset_weight": 0, "safety.route_clearance": 1.4}


def test_disturbances_option_reaches_the_episode(tmp_path):
    out = tmp_path / "calm.json"
    args = ["evaluate", str(EMBEDDED / "05_02.amc"), "--method", "fixed", "--vehicle", "point-mass", "--json", str(out)]
    assert main([*args, "--disturbances", "off"]) == 0
    cfg = json.loads(out.read_text())["config"]["disturbances"]
    assert cfg["wind"]["enabled"] is False and cfg["estimate"]["enabled"] is False
    assert main([*args, "--disturbances", "no-wind"]) == 0
    cfg = json.loads(out.read_text())["config"]["disturbances"]
    assert cfg["wind"]["enabled"] is False and cfg["estimate"]["enabled"] is True
    assert main(["evaluate", str(EMBEDDED / "05_02.amc"), "--vehicle", "px4", "--disturbances", "off"]) == 2


def test_evaluate_compare_prints_both_vehicles_and_their_differences(tmp_path, capsys):
    """``--compare VEHICLE``: the same clips, methods and seed flown on a second vehicle, its table
    kept beside the first, with the difference and ratio per method and metric — each table the
    one a run on that vehicle alone gives."""
    import json

    from dronecine.motion import default_motion_path, load_motion
    from dronecine.motion.normalized import write_motion
    from dronecine.skeleton import Motion

    m = load_motion(default_motion_path())
    write_motion(Motion(m.t[:600], m.joints[:600], m.fps, name="short"), tmp_path / "short.npz")
    out, alone = tmp_path / "c.json", tmp_path / "a.json"
    assert main(["evaluate", str(tmp_path / "short.npz"), "--method", "fixed", "--vehicle", "point-mass",
                 "--compare", "quadrotor", "--json", str(out)]) == 0
    assert "point-mass against quadrotor" in capsys.readouterr().out
    assert main(["evaluate", str(tmp_path / "short.npz"), "--method", "fixed", "--json", str(alone)]) == 0
    r, q = json.loads(out.read_text()), json.loads(alone.read_text())
    assert r["compare"]["vehicle"] == "quadrotor" and r["compare"]["methods"] == q["methods"]
    d = r["compare"]["per_method"]["fixed"]["viewpoint_error_deg"]["difference"]
    assert d == r["methods"]["fixed"]["viewpoint_error_deg"] - q["methods"]["fixed"]["viewpoint_error_deg"]
    assert main(["evaluate", str(tmp_path / "short.npz"), "--compare", "quadrotor"]) == 2  # the same vehicle
