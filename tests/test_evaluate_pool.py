"""``evaluate`` on worker processes (issue 31): a take's methods as one task, the largest first, the
offline limits in the same pool, and the true quality maps kept for a take's next method. The
result is the serial run's, value for value and row for row."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dronecine.config import EpisodeConfig
from dronecine.evaluate import evaluate_motions
from dronecine.skeleton import Motion, make_take
from dronecine.viewpoint import kept_quality_maps


@pytest.fixture(scope="module")
def takes(embedded_motion):
    """Two solo clips (the embedded clip's first 3 s and next 2.5 s) and a couple of the first with
    a partner 2.5 m to its side, mirrored."""
    m = embedded_motion
    a = Motion(t=m.t[:360], joints=m.joints[:360], fps=m.fps, name="first")
    b = Motion(t=m.t[:300], joints=m.joints[360:660], fps=m.fps, name="second")
    partner = replace(a, joints=a.joints * np.array([1.0, -1.0, 1.0]) + np.array([0.0, 2.5, 0.0]), name="mirror")
    return [a, b, make_take([a, partner], "couple")]


def test_the_pool_is_the_serial_run_row_for_row(takes):
    cfg = EpisodeConfig(vehicle="point-mass")
    seen: list[str] = []
    serial = evaluate_motions(takes, ["paper", "fixed"], cfg, workers=1)
    pooled = evaluate_motions(takes, ["paper", "fixed"], cfg, workers=2,
                              on_done=lambda row: seen.append(f"{row['clip']} {row['method']}"))
    assert pooled == serial  # every metric of every row, in the serial run's order, the offline limits too
    assert [r["clip"] for r in pooled["clips"]] == ["first", "first", "second", "second", "couple", "couple"]
    assert len(pooled["couples"]["takes"]) == 3  # paper, paper-lead, fixed on the couple
    assert sorted(seen) == sorted(f"{r['clip']} {r['method']}" for r in pooled["clips"] + pooled["couples"]["takes"])


def test_the_true_maps_are_kept_for_the_same_values_only(takes):
    a = takes[0]
    times = np.arange(0.0, 2.9, 1.0 / 30.0)
    cfg = EpisodeConfig()
    first = kept_quality_maps(times, a.t, a.joints, cfg.circle, cfg.quality)
    assert kept_quality_maps(times, a.t, a.joints.copy(), cfg.circle, cfg.quality) is first  # the same values: kept
    assert not first.active.flags.writeable  # shared, so read-only
    moved = a.joints + np.array([0.0, 0.0, 1e-9])
    assert kept_quality_maps(times, a.t, moved, cfg.circle, cfg.quality) is not first  # another take's
    assert kept_quality_maps(times[:-1], a.t, a.joints, cfg.circle, cfg.quality) is not first  # other frames
