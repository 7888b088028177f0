"""A crew from the command line (spec v4 section 10): ``film --drones``, ``evaluate --drones`` and
``stress --drones`` on the embedded clip with point-mass drones, checked against the invariants
(separation and clearance by truth, no other drone in the programme) and the files' own contents
(a cut.csv row per camera frame, each shot of the live cut at least the minimum unless forced)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from dronecine.cli import main

from .conftest import EMBEDDED
from .test_cli import assert_one_line_error, run

CREW_KEYS = ("cut_viewpoint_error_deg", "edit_viewpoint_error_deg", "best_camera_viewpoint_error_deg",
             "camera_viewpoint_error_deg", "separation_min_m", "crew_breaches", "drone_in_view_program_fraction",
             "drone_in_view_fraction", "shots", "shot_mean_s", "shot_min_s", "safety_breaches", "clearance_min_m")


def test_film_with_two_drones_writes_the_programme_and_every_camera(tmp_path, capsys):
    out = tmp_path / "crew"
    code, stdout, _ = run(["film", EMBEDDED / "05_02.amc", "--drones", "2", "--out", out, "--vehicle", "point-mass",
                           "--video-size", "160x90"], capsys)
    assert code == 0, stdout
    for name in ("program.mp4", "edit.mp4", "multiview.mp4", "cut.csv", "crew_topview.png", "metrics.json",
                 "report.html", "drone_0/footage.mp4", "drone_1/footage.mp4", "drone_0/trajectory.csv",
                 "drone_1/trajectory.csv", "drone_1/report.html"):
        assert (out / name).stat().st_size > 0, name
    from dronecine.render.video import probe

    summary = json.loads((out / "metrics.json").read_text())["summary"]
    assert all(k in summary for k in CREW_KEYS)
    rows = list(csv.DictReader((out / "cut.csv").open()))
    assert len(rows) == summary["frames"]
    assert probe(out / "program.mp4")[0] == len(rows) and probe(out / "multiview.mp4")[1:] == (160, 44)
    live = np.array([int(r["live_camera"]) for r in rows])
    assert set(live) <= {0, 1}
    # the programme's own figures, from its rows: the cut's error is the live camera's at each frame
    assert np.mean([float(r["live_viewpoint_error_deg"]) for r in rows]) == pytest.approx(
        summary["cut_viewpoint_error_deg"], abs=1e-3)
    assert summary["separation_min_m"] >= 2.0 and summary["clearance_min_m"] >= 1.0
    assert summary["crew_breaches"] == 0 and summary["safety_breaches"] == 0
    # every shot a cut ended lasted 2 s (60 frames), or its camera was no longer eligible; every
    # cut went to an eligible camera
    edges = np.flatnonzero(np.diff(live)) + 1
    starts = np.concatenate([[0], edges])
    for s, e in zip(starts[:-1], edges, strict=True):
        left = int(rows[e][f"camera_{live[e - 1]}_eligible"]) == 0
        assert e - s >= 60 or left
        assert int(rows[e][f"camera_{live[e]}_eligible"]) == 1


def test_evaluate_with_a_crew_prints_both_tables_and_writes_the_crew(tmp_path, capsys):
    path = tmp_path / "r.json"
    code, stdout, _ = run(["evaluate", EMBEDDED / "05_02.amc", "--method", "paper", "--drones", "2",
                           "--vehicle", "point-mass", "--json", path], capsys)
    assert code == 0
    assert "A crew of 2" in stdout and "Table I" in stdout
    result = json.loads(path.read_text())
    crew = result["crew"]
    assert crew["drones"] == 2 and list(crew["methods"]) == ["paper"]
    (take,) = crew["takes"]
    assert (take["take"], take["method"]) == ("05_02", "paper")
    assert all(k in take for k in CREW_KEYS) and len(take["camera_viewpoint_error_deg"]) == 2
    # the best camera at every frame is no worse than any one camera, the edit no worse than the cut
    assert take["best_camera_viewpoint_error_deg"] <= min(take["camera_viewpoint_error_deg"]) + 1e-9
    assert take["edit_viewpoint_error_deg"] <= take["cut_viewpoint_error_deg"] + 1e-9
    assert result["methods"]["paper"]["clips"] == 1  # the single drone's rows as before


def test_stress_with_a_crew_checks_the_separation(tmp_path, capsys):
    path = tmp_path / "s.json"
    code, stdout, _ = run(["stress", "--drones", "2", "--episodes", "4", "--method", "paper", "--json", path], capsys)
    assert code == 0, stdout
    result = json.loads(path.read_text())
    assert result["drones"] == 2 and result["separation_min_m"] >= 2.0
    assert "separation" in result["violations"] and not any(result["violations"].values())
    assert "separation" in stdout


@pytest.mark.parametrize("args, fragment", [
    (["film", "--drones", "4"], "a crew has 1 to 3 drones, got 4"),
    (["evaluate", str(EMBEDDED / "05_02.amc"), "--drones", "2", "--vehicle", "px4"], "a crew flies simulated"),
    (["stress", "--drones", "0"], "--drones: must be at least 1, got 0"),
])
def test_a_bad_crew_is_one_line(args, fragment, capsys):
    try:
        code = main(args)
    except SystemExit as e:  # argparse's own check of a value
        code = e.code
    _, err = capsys.readouterr()
    assert_one_line_error(code, err, fragment)


def test_sweep_with_a_crew_pools_the_crews_and_reads_them_back_from_the_cache(tmp_path, capsys):
    args = ["sweep", EMBEDDED / "05_02.amc", "--drones", "2", "--grid", "crew_half_view_deg=43",
            "--vehicle", "point-mass", "--out", tmp_path]
    code, stdout, _ = run(args, capsys)
    assert code == 0 and "(0 of 1 crews from the cache)" in stdout
    first = json.loads((tmp_path / "sweep.json").read_text())
    (row,) = first["rows"]
    assert first["drones"] == 2 and row["separation_min_m"] >= 2.0 and row["takes"] == 1
    code, stdout, _ = run(args, capsys)
    assert code == 0 and "(1 of 1 crews from the cache)" in stdout
    assert json.loads((tmp_path / "sweep.json").read_text())["rows"] == first["rows"]


def test_bench_times_a_crew_against_one_drone_in_the_same_run(embedded_motion):
    """``dronecine bench``'s crew figure (its numbers are the bench's): every size flown, each
    ratio the crew's step time over the single drone's of the same run."""
    from dronecine.bench import crew_step_times
    from dronecine.skeleton import Motion

    m = embedded_motion
    short = Motion(t=m.t[:480], joints=m.joints[:480], fps=m.fps, name=m.name)
    row = crew_step_times(short, ("point-mass",))["point-mass"]
    assert set(row) == {"1", "2", "3"}
    for n in ("2", "3"):
        assert row[n]["x_one_drone"] == pytest.approx(row[n]["us_per_step"] / row["1"]["us_per_step"])
        assert row[n]["us_per_step"] > 0.0


def test_the_loops_parts_add_up_to_its_step(embedded_motion):
    """``bench``'s loop cost (issue 31): each part exclusive of the others, so that, the metrics
    aside, they add up to the timed step; every part is measured for one drone and for two, and
    the wrappers are gone after it (the same episode flown again is the same, value for value)."""
    from dataclasses import replace as with_

    from dronecine.config import EpisodeConfig
    from dronecine.director import Director
    from dronecine.episode import run_episode
    from dronecine.loop_cost import PARTS, loop_cost
    from dronecine.skeleton import Motion

    m = embedded_motion
    short = Motion(t=m.t[:360], joints=m.joints[:360], fps=m.fps, name=m.name)
    step = Director.step
    for drones in (1, 2):
        r = loop_cost(short, "point-mass", drones)
        parts = [r[f"{p}_us_per_step"] for p in PARTS]
        assert min(p for name, p in zip(PARTS, parts, strict=True) if name != "monitor") > 0.0
        assert (r["monitor_us_per_step"] > 0.0) == (drones > 1)  # an editor's monitors: a crew's only
        assert sum(parts[:-1]) == pytest.approx(r["timed_step_us"], rel=1e-9)  # metrics: after the episode
    assert Director.step is step
    cfg = with_(EpisodeConfig(), vehicle="point-mass")
    a, b = run_episode(short, cfg), run_episode(short, cfg)
    np.testing.assert_array_equal(a.position, b.position)
