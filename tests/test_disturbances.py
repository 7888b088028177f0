"""Wind and estimate-error processes: seeded, stationary, with the spec's statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dronecine.config import EstimateErrorConfig, WindConfig
from dronecine.vehicles.disturbances import DrydenWind, PositionEstimateError, dryden_series, gauss_markov


def test_gauss_markov_statistics():
    rng = np.random.default_rng(0)
    x = gauss_markov(200_000, 0.1, 0.7, 10.0, rng, dims=1)[:, 0]
    assert x.std() == pytest.approx(0.7, rel=0.08)
    lag = int(10.0 / 0.1)
    rho = np.corrcoef(x[:-lag], x[lag:])[0, 1]
    assert rho == pytest.approx(math.exp(-1), abs=0.06)  # correlation time 10 s


def test_dryden_turbulence_intensity():
    cfg = WindConfig()
    g = dryden_series(400_000, 0.01, cfg, np.random.default_rng(1))
    assert g[:, 0].std() == pytest.approx(cfg.sigma_horizontal, rel=0.15)
    assert g[:, 2].std() == pytest.approx(cfg.sigma_vertical, rel=0.15)


def test_wind_mean_and_reproducibility():
    w1 = DrydenWind(WindConfig(), 60.0, 0.01, np.random.default_rng(5))
    w2 = DrydenWind(WindConfig(), 60.0, 0.01, np.random.default_rng(5))
    np.testing.assert_array_equal(w1.series, w2.series)
    mean = w1.series.mean(axis=0)
    assert math.hypot(mean[0], mean[1]) == pytest.approx(2.0, abs=0.3)
    calm = DrydenWind(WindConfig(enabled=False), 5.0, 0.01, np.random.default_rng(5))
    assert not calm.series.any()


def test_estimate_error_magnitude():
    # 20 000 s is 1000 correlation times: the sample std of a Gauss-Markov process is then within
    # about 1.6 % (one standard error) of sigma, so 6 % rejects a wrong sigma (e.g. 0.75 for 0.7)
    e = PositionEstimateError(EstimateErrorConfig(gps_rate=10.0), 20_000.0, 0.1, np.random.default_rng(2))
    pos = e._pos
    for axis, sigma in ((0, 0.7), (1, 0.7), (2, 0.3)):
        assert pos[:, axis].std() == pytest.approx(math.hypot(sigma, 0.05), rel=0.06)
    assert np.degrees(e._heading).std() == pytest.approx(2.0, rel=0.06)


def test_a_crews_drift_is_mostly_shared_and_each_drones_stays_the_specs():
    """Drone k's drift is 0.9 x drone 0's + sqrt(1 - 0.81) x its own: its size stays the spec's
    (0.7 m horizontally), its correlation with drone 0's is 0.9, and the drones' relative error is
    0.7 sqrt(2 (1 - 0.9)) = 0.31 m per axis; the fast error and the heading stay its own. Over
    1000 correlation times the sample figures are within a few per cent."""
    cfg = EstimateErrorConfig(gps_rate=10.0)
    lead = PositionEstimateError(cfg, 20_000.0, 0.1, np.random.default_rng(2))
    own = PositionEstimateError(cfg, 20_000.0, 0.1, np.random.default_rng(3))
    crew = own.shared_with(lead, 0.9)
    x0, x1 = lead._pos[:, 0], crew._pos[:, 0]
    assert x1.std() == pytest.approx(math.hypot(0.7, 0.05), rel=0.06)
    assert np.corrcoef(x0, x1)[0, 1] == pytest.approx(0.9 * 0.7**2 / (0.7**2 + 0.05**2), abs=0.03)
    assert (x1 - x0).std() == pytest.approx(math.hypot(0.7 * math.sqrt(0.2), 0.05 * math.sqrt(2)), rel=0.08)
    np.testing.assert_array_equal(crew._heading, own._heading)
    np.testing.assert_array_equal(crew._fast_pos, own._fast_pos)
    # no correlation: the drone's own error, value for value
    np.testing.assert_array_equal(own.shared_with(lead, 0.0)._pos, own._pos)
