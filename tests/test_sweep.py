"""``dronecine sweep``: the grid, the cache (an interrupted sweep resumes), the Pareto fronts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dronecine.cli import main
from dronecine.errors import OptionError
from dronecine.sweep import pareto, parse_grid, parse_seeds, settings

from .conftest import EMBEDDED


def test_grid_and_seeds():
    assert parse_grid("period=0.25,0.5 alpha=0.6") == {"period": [0.25, 0.5], "alpha": [0.6]}
    assert parse_grid("safety.route_clearance=1.1,1.3") == {"safety.route_clearance": [1.1, 1.3]}
    assert settings({"a": [1.0, 2.0], "b": [3.0]}) == [{"a": 1.0, "b": 3.0}, {"a": 2.0, "b": 3.0}]
    assert parse_seeds("0-2") == [0, 1, 2] and parse_seeds("4,7") == [4, 7]
    # values as --set reads them: a word is a value (a method's search), numbers are floats
    assert parse_grid("search=exhaustive,gradient period=1") == {"search": ["exhaustive", "gradient"],
                                                                 "period": [1.0]}
    for bad in ("period", "period=", "1x=2", "", "safety.=1", "a.b.c=1"):
        with pytest.raises(OptionError, match="--grid"):
            parse_grid(bad)
    with pytest.raises(OptionError, match="--seeds"):
        parse_seeds("x")


def test_pareto_front():
    pts = np.array([[1.0, 5.0], [2.0, 2.0], [3.0, 3.0], [5.0, 1.0], [2.0, 2.0]])
    assert pareto(pts).tolist() == [True, True, False, True, True]


def test_sweep_caches_and_resumes(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", str(EMBEDDED / "05_02.amc"), "--grid", "alpha=0.3,0.9", "--vehicle", "point-mass",
            "--out", str(out)]
    assert main(args) == 0
    first = json.loads((out / "sweep.json").read_text())
    assert first["episodes"] == 2 and first["cached"] == 0 and (out / "pareto.png").stat().st_size > 0
    cached = sorted(p.name for p in (out / "cache").iterdir())
    assert len(cached) == 2
    (out / "cache" / cached[0]).unlink()  # as if interrupted after one episode
    assert main(args) == 0
    second = json.loads((out / "sweep.json").read_text())
    assert second["cached"] == 1
    assert second["rows"] == first["rows"]  # the cached and the re-flown episodes give the same table
    assert "Pareto" in capsys.readouterr().out
    fresh = tmp_path / "bad"
    for bad, why in (("nope=1", "--grid: planner.nope is not a setting of method paper"),
                     ("safety.nope=1", "--grid: safety.nope is not a setting of safety"),
                     ("period=a", "--grid: planner.period: expected a number, got 'a'"),
                     ("a.b=1", "--grid: a.b: unknown section 'a'"),
                     ("safety.route_clearance=0.5", "route_clearance must be 1..10"),
                     ("safety.approach_offset_weight=2", "approach_offset_weight must be 0..1"),
                     ("safety.reaction_s=-1", "reaction_s must be 0..10")):
        assert main(args[:2] + ["--grid", bad, "--out", str(fresh)]) == 2
        err = capsys.readouterr().err
        assert why in err and err.count("\n") == 1  # one line that says what is wrong
        assert not fresh.exists()  # and nothing flown


def test_a_safety_setting_reaches_the_guard():
    from dronecine.config import EpisodeConfig
    from dronecine.sweep import episode_config

    cfg = episode_config(EpisodeConfig(), "paper", 3, {"alpha": 0.3, "safety.route_clearance": 1.1})
    assert cfg.planner_options == {"alpha": 0.3} and cfg.seed == 3 and cfg.method == "paper"
    assert cfg.safety.route_clearance == 1.1 and cfg.safety.safe_distance == EpisodeConfig().safety.safe_distance
