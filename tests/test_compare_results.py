"""``tools/compare_results.py``: the value-by-value check behind "identical before and after"."""

from __future__ import annotations

import copy
import importlib.util
import json
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "compare_results.py"
spec = importlib.util.spec_from_file_location("compare_results", TOOL)
assert spec is not None and spec.loader is not None
compare_results = importlib.util.module_from_spec(spec)
spec.loader.exec_module(compare_results)

RESULT = {"methods": {"paper": {"viewpoint_error_deg": 37.5, "clips": {"a": 1.0}, "breaches": 0}},
          "clips": [{"clip": "a", "method": "paper", "source": "/x/a.amc", "viewpoint_error_deg": 37.5,
                     "framed": True, "detection": None}],
          "offline_limit": {"viewpoint_error_deg": 19.2}, "config": {"seed": 0}}


def test_the_same_result_compares_equal_and_a_changed_value_does_not(tmp_path):
    n, differ, missing = compare_results.compare(RESULT, copy.deepcopy(RESULT))
    assert n == 7 and not differ and not missing
    changed = copy.deepcopy(RESULT)
    changed["clips"][0]["viewpoint_error_deg"] = 37.5000001
    n, differ, missing = compare_results.compare(RESULT, changed)
    assert differ == [("clips.a.paper.viewpoint_error_deg", 37.5, 37.5000001)] and not missing
    assert not compare_results.compare(RESULT, changed, tolerance=1e-6)[1]
    extra = copy.deepcopy(RESULT)
    extra["clips"].append({"clip": "b", "method": "paper", "viewpoint_error_deg": 1.0})
    assert compare_results.compare(RESULT, extra)[2] == ["clips.b.paper"]
    other_config = copy.deepcopy(RESULT)
    other_config["config"]["seed"] = 1  # settings are not results
    assert not compare_results.compare(RESULT, other_config)[1]
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(RESULT))
    b.write_text(json.dumps(changed))
    assert compare_results.main([str(a), str(a)]) == 0 and compare_results.main([str(a), str(b)]) == 1


def test_the_couples_table_is_compared_too():
    """A difference in a couple take's row, or the couples' pooled row, is a difference."""
    with_couples = copy.deepcopy(RESULT)
    with_couples["couples"] = {"methods": {"paper": {"viewpoint_error_deg": 29.8}},
                               "takes": [{"clip": "60_01", "method": "paper", "couple": True,
                                          "viewpoint_error_deg": 28.0}],
                               "offline_limit": {"viewpoint_error_deg": 18.2}}
    n, differ, missing = compare_results.compare(with_couples, copy.deepcopy(with_couples))
    assert n == 10 and not differ and not missing
    changed = copy.deepcopy(with_couples)
    changed["couples"]["takes"][0]["viewpoint_error_deg"] = 28.5
    changed["couples"]["methods"]["paper"]["viewpoint_error_deg"] = 29.9
    assert compare_results.compare(with_couples, changed)[1] == [
        ("couples.methods.paper.viewpoint_error_deg", 29.8, 29.9),
        ("couples.takes.60_01.paper.viewpoint_error_deg", 28.0, 28.5)]


def test_a_clip_prefix_compares_only_those_rows():
    two = copy.deepcopy(RESULT)
    two["clips"].append({"clip": "b", "method": "paper", "viewpoint_error_deg": 1.0})
    changed = copy.deepcopy(two)
    changed["clips"][1]["viewpoint_error_deg"] = 2.0  # only b differs
    changed["methods"]["paper"]["viewpoint_error_deg"] = 30.0  # and the pooled row
    n, differ, missing = compare_results.compare(two, changed, clips="a")
    assert n == 3 and not differ and not missing  # a's three numbers (framed, detection, error)
    assert compare_results.compare(two, changed, clips="b")[1] == [("clips.b.paper.viewpoint_error_deg", 1.0, 2.0)]


def test_evaluate_compare_gives_each_metric_s_difference_and_ratio_for_both_tables():
    """``evaluate --compare``: per method and metric ``ours - theirs`` and ``ours / theirs``, for the
    solo table and for the couples table (a method the other run lacks is left out)."""
    from dronecine.evaluate import compare_results as compare_runs

    def run(vehicle, screen, viewpoint, couple_screen):
        return {"config": {"vehicle": vehicle}, "clips": [],
                "methods": {"paper": {"screen_error_ratio": screen, "viewpoint_error_deg": viewpoint},
                            "fixed": {"screen_error_ratio": screen, "viewpoint_error_deg": viewpoint}},
                "couples": {"takes": [], "methods": {"paper": {"screen_error_ratio": couple_screen,
                                                               "viewpoint_error_deg": viewpoint}}}}

    sitl = run("px4", 0.036, 37.8, 0.040)
    sim = run("quadrotor", 0.030, 37.5, 0.032)
    del sim["methods"]["fixed"]
    out = compare_runs(sitl, sim)
    assert out["vehicle"] == "quadrotor" and set(out["per_method"]) == {"paper"}
    d = out["per_method"]["paper"]
    assert d["screen_error_ratio"]["ratio"] == pytest.approx(1.2)
    assert d["viewpoint_error_deg"]["difference"] == pytest.approx(0.3)
    assert out["couples"]["per_method"]["paper"]["screen_error_ratio"]["ratio"] == pytest.approx(1.25)
