"""Correlated log-normal shadowing: unit variance, zero mean, exponential correlation, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.shadowing import correlated_unit_field, shadowing_db

SHAPE = (100, 100, 10)


def fields(n: int, decorrelation_m: float = 50.0) -> list[np.ndarray]:
    return [correlated_unit_field(SHAPE, 10.0, decorrelation_m, np.random.default_rng(s)) for s in range(n)]


def test_mean_zero_and_unit_std():
    sample = np.stack(fields(8))
    assert abs(sample.mean()) < 0.1
    assert sample.std() == pytest.approx(1.0, abs=0.05)
    # The variance across seeds at one cell is 1 as well (not only the spatial spread).
    assert sample[:, 40, 60, 5].std() == pytest.approx(1.0, abs=0.4)


@pytest.mark.parametrize("lag_cells", [1, 5, 10])
def test_correlation_follows_exp_minus_d_over_dcor(lag_cells):
    sample = fields(6)
    rho = np.mean([np.corrcoef(f[:-lag_cells].ravel(), f[lag_cells:].ravel())[0, 1] for f in sample])
    # Finite-region estimates are biased low by a few hundredths (the sample mean is removed).
    assert rho == pytest.approx(math.exp(-lag_cells * 10.0 / 50.0), abs=0.08)


def test_zero_decorrelation_is_white():
    f = correlated_unit_field(SHAPE, 10.0, 0.0, np.random.default_rng(1))
    assert abs(np.corrcoef(f[:-1].ravel(), f[1:].ravel())[0, 1]) < 0.02


def test_deterministic_for_a_seed():
    a = correlated_unit_field(SHAPE, 10.0, 50.0, np.random.default_rng(7))
    b = correlated_unit_field(SHAPE, 10.0, 50.0, np.random.default_rng(7))
    c = correlated_unit_field(SHAPE, 10.0, 50.0, np.random.default_rng(8))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_scaled_by_sigma():
    unit = np.array([-1.0, 0.5])
    assert shadowing_db(unit, np.array([4.0, 6.0])) == pytest.approx([-4.0, 3.0])


@pytest.mark.parametrize(
    "shape, cell_m, dcor_m, field",
    [((10, 10), 10.0, 50.0, "shape"), ((10, 10, 0), 10.0, 50.0, "shape"),
     ((10, 10, 5), -1.0, 50.0, "cell_size_m"), ((10, 10, 5), 10.0, -5.0, "shadowing_decorrelation_m"),
     ((10, 10, 5), 10.0, float("nan"), "shadowing_decorrelation_m")],
)
def test_bad_input(shape, cell_m, dcor_m, field):
    with pytest.raises(ConfigError, match=field):
        correlated_unit_field(shape, cell_m, dcor_m, np.random.default_rng(0))
