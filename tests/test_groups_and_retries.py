"""What the records say of a take of three and of an SITL episode flown twice (issue 32, item 4).

A take of three performers is a "group" in the figures (not a "couple"), each performer in a suit of
its own and the group's centre in a colour no suit has; an SITL episode that failed once and was
flown again says so, and why, in its result row and under the table.
"""

from __future__ import annotations

import colorsys
from dataclasses import replace

import matplotlib
import numpy as np
import pytest

from dronecine.config import DISTURBANCE_CHOICES, EpisodeConfig
from dronecine.episode import run_episode
from dronecine.metrics import frame_metrics, pool, summarize
from dronecine.skeleton import make_take

from .test_couple import still, t_pose

matplotlib.use("Agg")


def _three():
    return make_take([still(t_pose((0.0, y)), name=f"p{k}") for k, y in enumerate((-1.2, 0.0, 1.2))])


def _figure_of(draw, *args):
    """The matplotlib figure a figure function drew (instead of saving it)."""
    import dronecine.render.figures as figures

    kept = []
    saved = figures.save_figure
    figures.save_figure = lambda fig, path: kept.append(fig)
    try:
        draw(*args)
    finally:
        figures.save_figure = saved
    return kept[0]


def test_a_take_of_three_is_a_group_with_a_colour_each(tmp_path):
    from matplotlib.colors import to_rgb

    from dronecine.render.figures import quality_map, top_view

    take = _three()
    rec = run_episode(take, EpisodeConfig(vehicle="point-mass", disturbances=DISTURBANCE_CHOICES["off"]))
    fm = frame_metrics(rec, take)
    assert fm.couple and fm.performer_centroids.shape[1] == 3
    fig = _figure_of(top_view, rec, fm, tmp_path / "top.png")
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "group centroid" in labels and not any("couple" in s for s in labels)
    assert "filming the group" in ax.get_title()
    colours = {line.get_label(): to_rgb(line.get_color()) for line in ax.get_lines()}
    marks = [colours[k] for k in ("lead", "performer 2", "performer 3", "group centroid")]
    hues = [360 * colorsys.rgb_to_hsv(*c)[0] for c in marks]
    gaps = [min(abs(a - b), 360 - abs(a - b)) for i, a in enumerate(hues) for b in hues[i + 1:]]
    assert min(gaps) > 15, hues  # the third performer is not drawn in the centroid's green any more
    title = _figure_of(quality_map, rec, fm, tmp_path / "map.png").axes[0].get_title()
    assert "of the group" in title


def test_suits_are_distinct_hues_for_any_number_of_performers():
    import cv2

    from dronecine.camera.renderer import CENTRE_MARK_BGR, suit

    hues = [int(cv2.cvtColor(np.uint8([[suit(k)]]), cv2.COLOR_BGR2HSV)[0, 0, 0]) for k in range(8)]
    gaps = [min(abs(a - b), 180 - abs(a - b)) for i, a in enumerate(hues) for b in hues[i + 1:]]
    assert min(gaps) >= 6, hues  # OpenCV hue units (of 180)
    mark = int(cv2.cvtColor(np.uint8([[CENTRE_MARK_BGR]]), cv2.COLOR_BGR2HSV)[0, 0, 0])
    assert min(min(abs(mark - h), 180 - abs(mark - h)) for h in hues) >= 6  # nor is the centre's mark


def test_an_sitl_episode_flown_again_says_so_and_why(monkeypatch, capsys):
    """``run_clip`` on PX4 whose first flight fails: the second one's recording carries the first
    failure's reason into the summary, its JSON row, the pooled count and the printed table."""
    import dronecine.sitl_episode as sitl
    from dronecine.evaluate import evaluate_motions

    motion = still(t_pose(), duration=2.0, name="still")
    calm = EpisodeConfig(vehicle="point-mass", disturbances=DISTURBANCE_CHOICES["off"])
    attempts = []

    def flaky(motion, cfg, progress=None):
        attempts.append(cfg.method)
        if len(attempts) == 1:
            raise sitl.EpisodeFailed("still: the live loop kept up for 10 of 60 camera frames")
        return run_episode(motion, replace(cfg, vehicle="point-mass"))

    monkeypatch.setattr(sitl, "run_px4_episode", flaky)
    rec = sitl.run_clip(motion, replace(calm, vehicle="px4"))
    assert len(attempts) == 2 and rec.retried == ("still: the live loop kept up for 10 of 60 camera frames",)
    s = summarize(rec, frame_metrics(rec, motion))
    assert s.retries == 1 and s.to_dict()["retry_reasons"] == list(rec.retried)
    assert pool([s, s]).retries == 2 and "retry_reasons" not in pool([s]).to_dict()
    clean = summarize(run_episode(motion, calm), frame_metrics(run_episode(motion, calm), motion))
    assert clean.retries == 0 and "retry_reasons" not in clean.to_dict()

    from dronecine.report import print_table

    attempts.clear()
    result = evaluate_motions([motion], ["fixed"], replace(calm, vehicle="px4"))
    assert result["clips"][0]["retries"] == 1 and result["methods"]["fixed"]["retries"] == 1
    capsys.readouterr()
    print_table(result)
    out = capsys.readouterr().out
    assert "flown again" in out and "kept up for 10 of 60" in out


@pytest.mark.parametrize("k", [2, 3])
def test_the_word_for_the_filmed_performers(k):
    from dronecine.render.figures import group_word

    assert group_word(k) == ("couple" if k == 2 else "group")
