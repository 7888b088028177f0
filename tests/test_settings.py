"""Every setting reachable one way (``--set SECTION.NAME=V``, ``--config FILE.toml``): the parser,
the checks, and that a setting reaches what it sets and every result records it."""

from __future__ import annotations

import json
from dataclasses import fields

import pytest

from dronecine.cli import main
from dronecine.compose import make_planner
from dronecine.config import EpisodeConfig, SafetyConfig
from dronecine.errors import OptionError
from dronecine.planners import PLANNERS
from dronecine.settings import SECTIONS, apply_settings, collect, parse_assignment, parse_value, read_config_file

from .conftest import EMBEDDED


@pytest.mark.parametrize("text,value", [
    ("3", 3), ("0.25", 0.25), ("-1.5", -1.5), (".5", 0.5), ("1e-3", 1e-3), ("true", True), ("false", False),
    ("land", "land"), ('"land"', "land"), ("[640, 360]", [640, 360]),
])
def test_values_are_read_as_toml_reads_them(text, value):
    v = parse_value(text)
    assert v == value and type(v) is type(value)


def test_the_file_first_then_each_set_in_order(tmp_path):
    f = tmp_path / "shot.toml"
    f.write_text("[safety]\nsafe_distance = 2.0\nmargin = 0.7\n\n[planner]\nperiod = 0.25\n")
    sources: dict[str, str] = {}
    s = collect(f, ["safety.safe_distance=3", "safety.safe_distance=3.5"], sources=sources)
    assert s == {"safety.margin": 0.7, "planner.period": 0.25, "safety.safe_distance": 3.5}
    assert sources["safety.margin"] == f"--config {f}"
    assert sources["safety.safe_distance"] == "--set safety.safe_distance=3.5"


@pytest.mark.parametrize("key,value,get", [
    ("safety.safe_distance", 3, lambda c: c.safety.safe_distance),
    ("airframe.max_accel_xy", 6, lambda c: c.airframe.max_accel_xy),
    ("circle.radius", 3.5, lambda c: c.circle.radius),
    ("framing.enabled", False, lambda c: c.framing.enabled),
    ("wind.mean_speed", 0.5, lambda c: c.disturbances.wind.mean_speed),
    ("estimate.sigma_horizontal", 1.2, lambda c: c.disturbances.estimate.sigma_horizontal),
    ("subject_sensor.delay_s", 0.2, lambda c: c.subject_sensor.delay_s),
    ("episode.seed", 7, lambda c: c.seed),
    ("planner.period", 0.25, lambda c: c.planner_options["period"]),
])
def test_a_setting_reaches_its_field_and_nothing_else(key, value, get):
    cfg = apply_settings(EpisodeConfig(), {key: value})
    assert get(cfg) == value
    # every other field as it was
    default = EpisodeConfig().to_dict()
    changed = cfg.to_dict()
    section, name = key.split(".")
    diffs = [k for k in default if default[k] != changed[k]]
    assert len(diffs) == 1, diffs


def test_every_section_names_a_dataclass_of_the_configuration():
    cfg = EpisodeConfig()
    for name, section in SECTIONS.items():
        obj = section.get(cfg)
        assert fields(obj), name
        assert section.put(cfg, obj) == cfg


@pytest.mark.parametrize("item,fragment", [
    ("safety.safe_distance=-1", "safety.safe_distance must be 0..100, got -1.0"),
    ("safety.route_clearance=0.3", "safety.route_clearance must be 1..10, got 0.3"),
    ("airframe.max_speed_xy=0", "airframe.max_speed_xy must be 0.01..50, got 0.0"),
    ("circle.radius=abc", "circle.radius: expected a number, got 'abc'"),
    ("framing.enabled=3", "framing.enabled: expected true or false, got 3"),
    ("episode.seed=1.5", "episode.seed: expected a whole number, got 1.5"),
    ("safety.nope=1", "safety.nope is not a setting of safety (known: approach_offset_weight"),
    ("bogus.x=1", "bogus.x: unknown section 'bogus'"),
    ("gimbal.pitch_min_deg=40", "gimbal.pitch_min_deg must be below gimbal.pitch_max_deg (30), got 40"),
    ("subject_sensor.drop_fraction=1", "subject_sensor.drop_fraction must be 0..0.99, got 1.0"),
])
def test_a_bad_setting_names_the_setting_the_value_and_the_range(item, fragment):
    sources: dict[str, str] = {}
    with pytest.raises(OptionError) as e:
        apply_settings(EpisodeConfig(), collect(None, [item], sources=sources), sources=sources)
    assert str(e.value).startswith(f"--set {item}: ")
    assert fragment in str(e.value)


@pytest.mark.parametrize("item", ["safety", "safety=3", "safety.=3", ".x=1", "safety.safe_distance="])
def test_a_malformed_assignment_is_refused(item):
    with pytest.raises(OptionError, match="expected SECTION.NAME=VALUE"):
        parse_assignment(item)


def test_a_live_flight_refuses_the_simulations_settings():
    with pytest.raises(OptionError, match="wind.mean_speed is a simulation setting"):
        apply_settings(EpisodeConfig(), {"wind.mean_speed": 1.0}, simulation=False)
    with pytest.raises(OptionError, match="episode.sim_dt is a simulation setting"):
        apply_settings(EpisodeConfig(), {"episode.sim_dt": 0.01}, simulation=False)
    cfg = apply_settings(EpisodeConfig(), {"safety.safe_distance": 3.0}, simulation=False)
    assert cfg.safety.safe_distance == 3.0
    assert "disturbances" not in cfg.flight_dict() and "sim_dt" not in cfg.flight_dict()
    assert cfg.flight_dict()["safety"]["safe_distance"] == 3.0


def test_a_config_file_that_is_not_toml_or_not_tables(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[safety\nsafe_distance = 3\n")
    with pytest.raises(OptionError, match="not valid TOML"):
        read_config_file(bad)
    flat = tmp_path / "flat.toml"
    flat.write_text("safe_distance = 3\n")
    with pytest.raises(OptionError, match="outside a \\[section\\] table"):
        read_config_file(flat)
    with pytest.raises(OptionError, match="cannot read it"):
        read_config_file(tmp_path / "missing.toml")


@pytest.mark.parametrize("method", PLANNERS.names)
def test_the_planner_period_reaches_every_method_that_has_one(method):
    if method == "fixed":
        with pytest.raises(OptionError, match="method fixed has no settings"):
            make_planner(method, options={"period": 0.25})
        return
    planner = make_planner(method, options={"period": 0.2})
    assert planner.period == pytest.approx(0.2)
    with pytest.raises(OptionError, match=f"planner.nope is not a setting of method {method}"):
        make_planner(method, options={"nope": 1})
    with pytest.raises(OptionError, match="planner.period must be"):
        make_planner(method, options={"period": -1.0})


def run(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_film_flies_the_settings_and_metrics_json_records_every_one(tmp_path, capsys):
    f = tmp_path / "shot.toml"
    f.write_text("[planner]\nperiod = 0.25\n\n[safety]\nmargin = 0.7\n")
    out = tmp_path / "film"
    code, _, err = run(["film", EMBEDDED / "05_02.amc", "--vehicle", "point-mass", "--no-video", "--out", out,
                        "--config", f, "--set", "safety.safe_distance=3"], capsys)
    assert code == 0, err
    m = json.loads((out / "metrics.json").read_text())
    assert m["config"]["safety"] == {**SafetyConfig().__dict__, "safe_distance": 3.0, "margin": 0.7}
    assert m["config"]["planner_options"] == {"period": 0.25}
    # the plans came every 0.25 s (the paper's planner, default 0.5 s)
    t = [p["t"] for p in m["plans"]]
    assert t[1] - t[0] == pytest.approx(0.25)
    # the guard flew the wider disc: no commanded position within 3 m of a joint
    assert m["summary"]["setpoint_clearance_min_m"] >= 3.0 - 1e-6


@pytest.mark.parametrize("args,fragment", [
    (["film", "--set", "safety.safe_distance=-1"], "dronecine: --set safety.safe_distance=-1: "
                                                   "safety.safe_distance must be 0..100, got -1.0"),
    (["evaluate", "X", "--set", "planner.period=0"], "planner.period must be"),
    (["evaluate", "X", "--set", "planner.nope=1"], "planner.nope is not a setting of method paper"),
    (["stress", "--safety", "route_clearance=0.3"], "--safety route_clearance=0.3: safety.route_clearance "
                                                    "must be 1..10, got 0.3"),
    (["sweep", "X", "--grid", "safety.margin=-1,1"], "--grid: safety.margin must be 0..100, got -1.0"),
    (["fly", "--mavlink", "udpout:127.0.0.1:9", "--skeleton", "udp://127.0.0.1:0", "--set", "wind.mean_speed=1"],
     "wind.mean_speed is a simulation setting"),
    (["fly", "--mavlink", "udpout:127.0.0.1:9", "--skeleton", "udp://127.0.0.1:0", "--set",
      "flight.approach_speed=-1"], "flight.approach_speed must be"),
    (["fly", "--mavlink", "udpout:127.0.0.1:9", "--skeleton", "udp://127.0.0.1:0", "--set",
      "flight.nope=1"], "flight.nope is not a setting of flight"),
])
def test_a_bad_setting_fails_in_one_line_before_anything_is_flown(tmp_path, monkeypatch, capsys, args, fragment):
    monkeypatch.chdir(tmp_path)
    code, _, err = run([a if a != "X" else str(EMBEDDED / "05_02.amc") for a in args], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert fragment in err, err
    assert not list(tmp_path.iterdir())  # nothing written (film's out/, sweep's cache)


def test_a_flight_refuses_exactly_the_settings_its_log_leaves_out():
    """What only a simulation needs is declared once (config.SIMULATION_ONLY_FIELDS): a live flight
    refuses a setting exactly when the field it sets is one the flight log's config leaves out."""
    from dronecine.settings import EPISODE, EPISODE_FIELDS

    cfg = EpisodeConfig()
    logged = set(cfg.flight_dict())
    owner = {"wind": "disturbances", "estimate": "disturbances"}
    cases = [(f"{name}.{fields(section.get(cfg))[0].name}", owner.get(name, name),
              getattr(section.get(cfg), fields(section.get(cfg))[0].name)) for name, section in SECTIONS.items()]
    cases += [(f"{EPISODE}.{name}", name, getattr(cfg, name)) for name in EPISODE_FIELDS]
    for key, field_name, value in cases:
        try:
            apply_settings(cfg, {key: value}, simulation=False)
            refused = False
        except OptionError:
            refused = True
        assert refused == (field_name not in logged), key
