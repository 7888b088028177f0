"""``dronecine.tracking``: the delay that lines a command up with the flight, and the flown-against-
plan figures of a real episode."""

from __future__ import annotations

import numpy as np
import pytest

from dronecine.tracking import best_delay, plan_lag

DELAYS = np.round(np.arange(-0.5, 1.51, 0.02), 2)


@pytest.mark.parametrize("late", [0.3, -0.2, 0.0])
def test_the_best_delay_is_how_late_the_flight_is(late):
    """A flight ``late`` seconds behind a sine command (negative: ahead), the command undefined
    before its first plan at 0.5 s: the delay found is ``late`` and nothing is left."""
    t = np.arange(0.0, 10.0, 1.0 / 30.0)

    def command(x):
        return np.where(x < 0.5, np.nan, 20.0 * np.sin(x))

    sel = t >= 1.0
    d, gap = best_delay(t[sel], 20.0 * np.sin(t[sel] - late), command, DELAYS)
    assert d == pytest.approx(late) and gap == pytest.approx(0.0, abs=1e-9)


def test_predictive_flies_its_plan_without_lag(embedded_motion):
    """Closed loop on the embedded clip (the default protocol): predictive's flight is no more than
    0.2 s behind its own plan state (issue 20), and both are scored by the same metric."""
    r = plan_lag(embedded_motion, "predictive")
    assert abs(r["lag_s"]) <= 0.2
    assert 0.0 < r["plan_error_deg"] < 90.0 and 0.0 < r["flown_error_deg"] < 90.0
    assert r["frames"] > 100
