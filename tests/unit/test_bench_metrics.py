"""Bench metrics on hand-made flights (exact values) and the 95 % CI over seeds."""

from __future__ import annotations

import math

import pytest
from sar_core.errors import ConfigError
from sar_core.rollout import FlightOutcome, FlightRecord
from sar_tools.bench_metrics import (
    METRICS,
    ScoredFlight,
    flight_metrics,
    mean_ci95,
    outage_steps,
    summarize,
    t_quantile_975,
)

NAN = float("nan")
THRESHOLD_DB = 10.0


def record(outcome: FlightOutcome, snr_db: list[float], length_m: float) -> FlightRecord:
    cells = [(i, 0, 0) for i in range(len(snr_db))]
    return FlightRecord(
        cells=cells, outcome=outcome, steps=len(cells) - 1, path_length_m=length_m, snr_db=snr_db
    )


def flights() -> list[ScoredFlight]:
    return [
        # 4 moves, into 5 (outage), 20, 5 (outage), 20: 2 outage steps; A* 2 moves, 20 m.
        ScoredFlight(record(FlightOutcome.ARRIVED, [20.0, 5.0, 20.0, 5.0, 20.0], 40.0), 20.0, 2, 3),
        # 2 moves; the start (5 dB) does not count, the crash cell (NaN) neither: 1 outage step.
        ScoredFlight(record(FlightOutcome.CRASHED, [5.0, 5.0, NAN], 20.0), 10.0, 1, 1),
        # 1 move, covered.
        ScoredFlight(record(FlightOutcome.LOOPING, [20.0, 20.0], 10.0), 30.0, 3, 0),
        # 3 moves, covered; exactly at the threshold is covered.
        ScoredFlight(record(FlightOutcome.ARRIVED, [10.0, 10.0, 10.0, 10.0], 30.0), 30.0, 3, 0),
        # 0 moves (timed out at once).
        ScoredFlight(record(FlightOutcome.TIMED_OUT, [3.0], 0.0), 10.0, 1, 0),
    ]


def test_outage_steps_count_moves_into_outage_cells_only() -> None:
    counts = [outage_steps(f.record, THRESHOLD_DB) for f in flights()]
    assert counts == [2, 1, 0, 0, 0]


def test_outage_steps_needs_one_snr_per_cell() -> None:
    cells = [(0, 0, 0), (1, 0, 0)]
    bad = FlightRecord(cells=cells, outcome=FlightOutcome.ARRIVED, steps=1, path_length_m=10.0)
    with pytest.raises(ConfigError, match="record.snr_db"):
        outage_steps(bad, THRESHOLD_DB)


def test_flight_metrics_exact_values() -> None:
    m = flight_metrics(flights(), THRESHOLD_DB)
    assert m["arrival_pct"] == 40.0
    assert m["crash_pct"] == 20.0
    assert m["timeout_pct"] == 40.0  # looping and timed out
    assert m["outage_step_pct"] == pytest.approx(100.0 * 3 / 10)  # 3 outage moves of 4 + 2 + 1 + 3 + 0
    assert m["outage_flight_pct"] == 40.0
    assert m["outage_steps_mean"] == pytest.approx(3 / 5)
    assert m["path_length_m_mean"] == 35.0       # arrived: 40 and 30 m
    assert m["path_ratio_mean"] == pytest.approx((2.0 + 1.0) / 2)
    assert m["extra_steps_mean"] == pytest.approx((2 + 0) / 2)
    assert m["coverage_moves_mean"] == pytest.approx(4 / 5)
    assert set(m) == set(METRICS)


def test_flight_metrics_without_arrivals_has_no_path_figures() -> None:
    m = flight_metrics(flights()[1:3], THRESHOLD_DB)
    assert m["arrival_pct"] == 0.0
    assert m["path_ratio_mean"] is None and m["path_length_m_mean"] is None and m["extra_steps_mean"] is None


def test_flight_metrics_refuses_no_flights() -> None:
    with pytest.raises(ConfigError, match="flights"):
        flight_metrics([], THRESHOLD_DB)


@pytest.mark.parametrize(("dof", "expected"), [(1, 12.706), (2, 4.303), (10, 2.228), (30, 2.042)])
def test_t_quantile_table(dof: int, expected: float) -> None:
    assert t_quantile_975(dof) == expected


@pytest.mark.parametrize(("dof", "expected"), [(31, 2.0395), (60, 2.0003), (120, 1.9799), (10_000, 1.9602)])
def test_t_quantile_expansion_beyond_the_table(dof: int, expected: float) -> None:
    assert t_quantile_975(dof) == pytest.approx(expected, abs=2e-4)


@pytest.mark.parametrize("dof", [0, -1, 1.5, True])
def test_t_quantile_bad_dof(dof: object) -> None:
    with pytest.raises(ConfigError, match="dof"):
        t_quantile_975(dof)  # type: ignore[arg-type]


def test_mean_ci95_known_numbers() -> None:
    mean, half = mean_ci95([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert half == pytest.approx(4.303 / math.sqrt(3))  # sd 1, t(2) = 4.303


def test_mean_ci95_one_seed_and_missing_values() -> None:
    assert mean_ci95([5.0]) == (5.0, None)
    assert mean_ci95([]) == (None, None)
    assert mean_ci95([None, NAN]) == (None, None)
    mean, half = mean_ci95([None, 4.0, 6.0])
    assert mean == 5.0 and half == pytest.approx(12.706)  # sd sqrt(2), t(1) = 12.706, n = 2


def test_summarize_means_ci_and_per_seed() -> None:
    seed_a = flight_metrics(flights(), THRESHOLD_DB)
    seed_b = flight_metrics(flights()[:2], THRESHOLD_DB)
    entry = summarize([seed_a, seed_b], flights=7)
    assert entry["flights"] == 7 and entry["seeds"] == 2
    assert entry["arrival_pct"] == pytest.approx((40.0 + 50.0) / 2)
    assert entry["arrival_pct_ci95"] == pytest.approx(12.706 * math.sqrt(50.0) / math.sqrt(2))
    assert entry["per_seed"] == [seed_a, seed_b]
    for name in METRICS:
        assert name in entry and name + "_ci95" in entry


def test_summarize_refuses_no_seed() -> None:
    with pytest.raises(ConfigError, match="per_seed"):
        summarize([], flights=0)
