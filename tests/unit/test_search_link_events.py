"""The search's link bookkeeping: outage stretches and failsafe events, the target's notification."""

from __future__ import annotations

import numpy as np
import pytest
from sar_search.coverage_grid import NO_FAILSAFE, OUTSIDE, SEEN, UNSEEN, coverage_masks, coverage_values
from sar_search.notification import TargetWatch, place_target
from sar_search.outage import NS_PER_S, OutageCounter

THRESHOLD_DB = 0.0


def feed(counter: OutageCounter, snr_db: list[float], period_s: float = 1.0) -> list[bool]:
    return [counter.add(round(n * period_s * NS_PER_S), v) for n, v in enumerate(snr_db)]


def test_a_stretch_longer_than_the_timeout_is_one_failsafe_event() -> None:
    counter = OutageCounter(THRESHOLD_DB, link_loss_timeout_s=5.0)
    # 1 s samples: an outage from t=1 to the covered sample at t=8 lasts 7 s; one from 10 to 13, 3 s.
    covered = feed(counter, [3, -1, -1, -1, -1, -1, -1, -1, 2, 2, -4, -4, -4, 1])
    assert covered[0] and not covered[1] and covered[8]
    assert counter.failsafe_events == 1
    assert counter.longest_outage_s == pytest.approx(7.0)
    assert counter.outage_samples == 10 and not counter.in_outage


def test_a_stretch_of_exactly_the_timeout_is_no_event_and_stale_samples_pass_no_time() -> None:
    counter = OutageCounter(THRESHOLD_DB, link_loss_timeout_s=5.0)
    feed(counter, [1, -1, -1, -1, -1, -1, 1])       # 5.0 s: not longer than the timeout
    assert counter.failsafe_events == 0 and counter.longest_outage_s == pytest.approx(5.0)
    counter.add(0, -10.0)                            # an old stamp again: ignored
    assert counter.samples == 7 and not counter.in_outage


def test_an_open_stretch_counts_once_it_passes_the_timeout() -> None:
    counter = OutageCounter(THRESHOLD_DB, link_loss_timeout_s=2.0)
    feed(counter, [-1, -1, -1, -1, -1, -1])
    assert counter.in_outage and counter.failsafe_events == 1
    assert counter.longest_outage_s == pytest.approx(5.0)
    with pytest.raises(ValueError, match="link_loss_timeout_s"):
        OutageCounter(THRESHOLD_DB, link_loss_timeout_s=0.0)


def test_the_operator_is_told_at_once_in_coverage_and_else_on_the_first_covered_sample() -> None:
    seen = np.zeros((4, 4), dtype=bool)
    seen[2, 3] = True
    at_once = TargetWatch((2, 3))
    at_once.link(0, 10, in_coverage=True)
    assert at_once.detect(0, seen, 20) and at_once.notification_ns == 20 and not at_once.pending

    queued = TargetWatch((2, 3))
    queued.link(1, 10, in_coverage=False)
    assert not queued.detect(0, np.zeros((4, 4), dtype=bool), 15)    # not in view: nothing
    assert queued.detect(1, seen, 20) and queued.pending
    assert not queued.link(0, 30, in_coverage=True)                  # another UAV's link does not carry it
    assert not queued.link(1, 40, in_coverage=False)
    assert queued.link(1, 50, in_coverage=True) and queued.notification_ns == 50
    assert not queued.detect(0, seen, 60) and queued.detected_by == 1   # the first detection counts


def test_the_target_is_placed_on_a_searchable_column_from_the_seed() -> None:
    searchable = np.zeros((6, 5), dtype=bool)
    searchable[1:3, 2:4] = True
    draws = {place_target(searchable, np.random.default_rng(seed)) for seed in range(20)}
    assert draws <= {(i, j) for i in (1, 2) for j in (2, 3)} and len(draws) > 1
    same = [place_target(searchable, np.random.default_rng(3)) for _ in range(2)]
    assert same[0] == same[1]
    with pytest.raises(ValueError, match="no searchable column"):
        place_target(np.zeros((2, 2), dtype=bool), np.random.default_rng(0))


def test_coverage_values_are_x_fastest_and_round_trip() -> None:
    searchable = np.zeros((3, 2), dtype=bool)
    searchable[0, 0] = searchable[2, 1] = searchable[1, 1] = True
    no_failsafe = np.zeros_like(searchable)
    no_failsafe[1, 1] = True
    seen = np.zeros_like(searchable)
    seen[2, 1] = True
    values = coverage_values(searchable, no_failsafe, seen)
    assert values.tolist() == [UNSEEN, OUTSIDE, OUTSIDE, OUTSIDE, NO_FAILSAFE, SEEN]
    back_searchable, back_seen = coverage_masks(values, (3, 2))
    assert np.array_equal(back_searchable, searchable) and np.array_equal(back_seen, seen)
