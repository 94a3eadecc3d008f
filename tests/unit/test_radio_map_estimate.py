"""The SNR belief: model prediction corrected by measurements, with exact values on small grids."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_coverage.radio_map_estimate import RadioEstimateConfig, RadioMapEstimate

# L = one cell, cut at 2 cells; lambda = (2/6)^2 = 1/9.
CONFIG = RadioEstimateConfig(correlation_length_m=10.0, kernel_radius_sigmas=2.0, prior_std_db=6.0,
                             measurement_std_db=2.0)
LAM = 1.0 / 9.0


def line(n: int = 6, value: float = 0.0) -> np.ndarray:
    return np.full((n, 1, 1), value)


def test_starts_from_the_prediction() -> None:
    predicted = np.arange(24, dtype=np.float32).reshape(2, 3, 4)
    estimate = RadioMapEstimate(predicted, 10.0, CONFIG)
    assert np.array_equal(estimate.snr_db, predicted)
    assert estimate.samples == 0
    assert np.allclose(estimate.std_db(), 6.0)


def test_one_measurement_exact_values_along_a_line() -> None:
    estimate = RadioMapEstimate(line(6, 5.0), 10.0, CONFIG)
    update = estimate.observe((2, 0, 0), 14.0)  # residual +9 dB
    assert update.residual_db == 9.0
    assert update.box == (slice(0, 5), slice(0, 1), slice(0, 1))
    w1, w2 = math.exp(-0.5), math.exp(-2.0)
    expected = [5 + 9 * w2 / (w2 + LAM), 5 + 9 * w1 / (w1 + LAM), 5 + 9 / (1 + LAM),
                5 + 9 * w1 / (w1 + LAM), 5 + 9 * w2 / (w2 + LAM), 5.0]
    assert np.allclose(estimate.snr_db[:, 0, 0], expected, rtol=0, atol=1e-12)
    assert estimate.snr_db[2, 0, 0] == pytest.approx(13.1)  # 5 + 9 * 9/10
    assert estimate.std_db()[2, 0, 0] == pytest.approx(6.0 * math.sqrt(LAM / (1 + LAM)))
    assert estimate.std_db()[5, 0, 0] == pytest.approx(6.0)


def test_the_kernel_is_cut_at_the_radius_sphere() -> None:
    estimate = RadioMapEstimate(np.zeros((5, 5, 5)), 10.0, CONFIG)
    estimate.observe((2, 2, 2), 9.0)
    # (0, 2, 2) is 2 cells away (on the sphere): kept; (0, 0, 2) is 2.83 cells away: cut.
    w2 = math.exp(-2.0)
    assert estimate.snr_db[0, 2, 2] == pytest.approx(9 * w2 / (w2 + LAM))
    assert estimate.snr_db[0, 0, 2] == 0.0
    assert estimate.snr_db[1, 1, 2] == pytest.approx(9 * math.exp(-1.0) / (math.exp(-1.0) + LAM))


def test_repeated_samples_weigh_by_count_like_a_gaussian_posterior() -> None:
    estimate = RadioMapEstimate(line(5, 0.0), 10.0, CONFIG)
    for _ in range(4):
        estimate.observe((0, 0, 0), -8.0)
    assert estimate.snr_db[0, 0, 0] == pytest.approx(-8.0 * 4 / (4 + LAM))
    assert estimate.samples == 4


def test_two_sites_average_their_residuals() -> None:
    estimate = RadioMapEstimate(line(5, 0.0), 10.0, CONFIG)
    estimate.observe((1, 0, 0), 6.0)
    estimate.observe((3, 0, 0), -6.0)
    assert estimate.snr_db[2, 0, 0] == pytest.approx(0.0, abs=1e-12)
    w2 = math.exp(-2.0)
    assert estimate.snr_db[1, 0, 0] == pytest.approx((6.0 - 6.0 * w2) / (1 + w2 + LAM))


def test_measurements_agreeing_with_the_model_change_nothing() -> None:
    predicted = np.random.default_rng(0).normal(size=(4, 4, 3))
    estimate = RadioMapEstimate(predicted, 10.0, CONFIG)
    estimate.observe((1, 2, 0), float(predicted[1, 2, 0]))
    assert np.allclose(estimate.snr_db, predicted, rtol=0, atol=1e-12)


def test_cell_size_scales_the_kernel() -> None:
    # Same L = 10 m on 5 m cells: the neighbour is half a length scale away.
    estimate = RadioMapEstimate(line(9, 0.0), 5.0, CONFIG)
    update = estimate.observe((4, 0, 0), 9.0)
    assert update.box[0] == slice(0, 9)
    w = math.exp(-0.125)
    assert estimate.snr_db[5, 0, 0] == pytest.approx(9 * w / (w + LAM))


def test_forgetting_halves_old_weight() -> None:
    config = RadioEstimateConfig(correlation_length_m=10.0, kernel_radius_sigmas=1.0, prior_std_db=6.0,
                                 measurement_std_db=2.0, forgetting_factor=0.5)
    estimate = RadioMapEstimate(line(8, 0.0), 10.0, config)
    estimate.observe((0, 0, 0), 9.0)
    update = estimate.observe((7, 0, 0), 0.0)
    assert update.box[0] == slice(0, 8)  # forgetting touches every cell
    assert estimate.snr_db[0, 0, 0] == pytest.approx(9 * 0.5 / (0.5 + LAM))


def test_snr_view_is_read_only() -> None:
    estimate = RadioMapEstimate(line(), 10.0, CONFIG)
    with pytest.raises(ValueError):
        estimate.snr_db[0, 0, 0] = 1.0


@pytest.mark.parametrize(
    ("cell", "snr", "field"),
    [
        ((6, 0, 0), 1.0, "cell"),
        ((-1, 0, 0), 1.0, "cell"),
        ((0, 1, 0), 1.0, "cell"),
        ((0, 0), 1.0, "cell"),
        ((0.0, 0, 0), 1.0, "cell"),
        ((True, 0, 0), 1.0, "cell"),
        (5, 1.0, "cell"),
        ((0, 0, 0), math.nan, "snr_db"),
        ((0, 0, 0), math.inf, "snr_db"),
        ((0, 0, 0), "10", "snr_db"),
        ((0, 0, 0), None, "snr_db"),
        ((0, 0, 0), True, "snr_db"),
    ],
)
def test_bad_observations_are_refused(cell, snr, field) -> None:
    estimate = RadioMapEstimate(line(), 10.0, CONFIG)
    with pytest.raises(ConfigError) as info:
        estimate.observe(cell, snr)
    assert info.value.field == field
    assert estimate.samples == 0
    assert np.array_equal(estimate.snr_db, line())


@pytest.mark.parametrize(
    ("args", "field"),
    [
        ((np.zeros((3, 3)), 10.0), "predicted_snr_db"),
        ((np.full((2, 2, 2), math.nan), 10.0), "predicted_snr_db"),
        ((np.full((2, 2, 2), math.inf), 10.0), "predicted_snr_db"),
        ((np.zeros((2, 2, 2)), 0.0), "cell_size_m"),
        ((np.zeros((2, 2, 2)), math.nan), "cell_size_m"),
    ],
)
def test_bad_construction_is_refused(args, field) -> None:
    with pytest.raises(ConfigError) as info:
        RadioMapEstimate(*args, CONFIG)
    assert info.value.field == field


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"correlation_length_m": 0.0}, "radio_estimate.correlation_length_m"),
        ({"kernel_radius_sigmas": -1.0}, "radio_estimate.kernel_radius_sigmas"),
        ({"prior_std_db": math.nan}, "radio_estimate.prior_std_db"),
        ({"measurement_std_db": 0.0}, "radio_estimate.measurement_std_db"),
        ({"forgetting_factor": 0.0}, "radio_estimate.forgetting_factor"),
        ({"forgetting_factor": 1.5}, "radio_estimate.forgetting_factor"),
    ],
)
def test_bad_config_is_refused(kwargs, field) -> None:
    with pytest.raises(ConfigError) as info:
        RadioEstimateConfig(**kwargs)
    assert info.value.field == field


def test_solid_cells_stay_nan_and_cannot_be_observed() -> None:
    predicted = line(4, 1.0)
    predicted[3, 0, 0] = math.nan
    estimate = RadioMapEstimate(predicted, 10.0, CONFIG)
    estimate.observe((2, 0, 0), 10.0)
    assert math.isnan(estimate.snr_db[3, 0, 0])
    assert np.all(np.isfinite(estimate.snr_db[:3, 0, 0]))
    with pytest.raises(ConfigError, match="this one is solid") as info:
        estimate.observe((3, 0, 0), 1.0)
    assert info.value.field == "cell"
    assert estimate.samples == 1
