"""sar_ros.clock_restart.StaleRun: a pose stream that started again, seen in the stamps themselves."""

from __future__ import annotations

import pytest
from sar_ros.clock_restart import StaleRun, StampOrder

S = 1_000_000_000


def test_a_run_of_increasing_poses_far_behind_is_a_restarted_stream() -> None:
    run = StaleRun(length=3)
    newest = 15 * S
    assert run.restarted(100_000_000, newest) is None
    assert run.restarted(200_000_000, newest) is None
    assert run.restarted(300_000_000, newest) == pytest.approx(14.7)


@pytest.mark.parametrize("stamps", [
    [15 * S - 1, 15 * S - 2, 15 * S - 3, 15 * S - 4],         # reordered or repeated: close behind
    [1 * S, 1 * S, 1 * S, 1 * S],                              # one old pose replayed again and again
    [3 * S, 2 * S, 1 * S, 0],                                  # old poses, going further back
])
def test_duplicates_and_reordered_or_replayed_poses_are_no_restart(stamps: list[int]) -> None:
    run = StaleRun(length=3)
    assert [run.restarted(s, 15 * S) for s in stamps] == [None] * len(stamps)


def test_a_pose_taken_in_between_starts_the_run_again() -> None:
    run = StaleRun(length=3)
    run.restarted(100_000_000, 15 * S)
    run.restarted(200_000_000, 15 * S)
    run.clear()                                  # the node took a new pose meanwhile
    assert run.restarted(300_000_000, 15 * S) is None


def test_stamp_order_refuses_stale_poses_and_starts_again_on_a_restarted_stream() -> None:
    order = StampOrder()
    assert order.take(10 * S) and order.take(11 * S)
    assert order.restart_of(11 * S) is None and not order.take(11 * S)     # repeated
    assert order.restart_of(10 * S) is None and not order.take(10 * S)     # reordered
    backs = [order.restart_of(stamp) for stamp in (1, 2, 3, 4, 5)]         # a stream from 0 again
    assert backs[:4] == [None] * 4 and backs[4] == pytest.approx(11.0)
    order.reset()                                                          # the node starts again
    assert order.take(5) and order.newest_ns == 5
