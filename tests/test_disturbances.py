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
