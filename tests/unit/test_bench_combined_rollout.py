"""The combined (strategic + coverage through the arbiter) flight of ``sar_arbiter.combined_rollout``.

A 5 x 3 x 1 grid of 10 m cells; flat index of (i, j, 0) is 3 * i + j. Actions: 0 +x, 1 -x,
2 +y, 3 -y, 4 +z, 5 -z.
"""

from __future__ import annotations

import numpy as np
import pytest
from sar_arbiter.combined_rollout import combined_rollout
from sar_arbiter.decision import ArbiterConfig
from sar_core.errors import ConfigError
from sar_core.rollout import FlightOutcome

SHAPE = (5, 3, 1)
PAPER = ArbiterConfig(mode="paper")
SAFE = ArbiterConfig(mode="safe", coverage_margin=0.5, detour_budget_steps=4)
PX, MX, PY, MY = 0, 1, 2, 3


def flat(i: int, j: int) -> int:
    return 3 * i + j


def table(best: dict[int, int], default: int = PX) -> np.ndarray:
    """Q [15, 6]: 1 for the chosen action of each state (``default`` elsewhere), 0 otherwise."""
    q = np.zeros((15, 6), dtype=np.float32)
    for s in range(15):
        q[s, best.get(s, default)] = 1.0
    return q


def free() -> np.ndarray:
    return np.zeros(SHAPE, dtype=bool)


def test_paper_mode_follows_agreeing_agents_to_the_goal() -> None:
    flight = combined_rollout(table({}), table({}), free(), (0, 1, 0), (4, 1, 0), PAPER, 20,
                              snr_db=np.arange(15, dtype=np.float32).reshape(SHAPE))
    r = flight.record
    assert r.outcome is FlightOutcome.ARRIVED
    assert r.cells == [(0, 1, 0), (1, 1, 0), (2, 1, 0), (3, 1, 0), (4, 1, 0)]
    assert r.steps == 4 and r.path_length_m == 40.0
    assert r.snr_db == [1.0, 4.0, 7.0, 10.0, 13.0]
    assert flight.sources == ("agree",) * 4 and flight.coverage_moves == 0


def test_paper_mode_takes_the_coverage_action_when_q1_beats_q2() -> None:
    # In (0, 1) the coverage agent wants +y; Q_s(S, +y) = 0.5 > Q_c(S, +x) = 0: take +y.
    strategic = table({})
    strategic[flat(0, 1), PY] = 0.5
    strategic[flat(0, 2), PX] = 1.0
    coverage = table({flat(0, 1): PY})
    flight = combined_rollout(strategic, coverage, free(), (0, 1, 0), (4, 2, 0), PAPER, 20)
    assert flight.record.cells[:2] == [(0, 1, 0), (0, 2, 0)]
    assert flight.sources[0] == "coverage"
    assert flight.record.outcome is FlightOutcome.ARRIVED and flight.record.steps == 5


def test_paper_mode_without_guard_crashes_into_an_obstacle() -> None:
    occupied = free()
    occupied[2, 1, 0] = True
    flight = combined_rollout(table({}), None, occupied, (0, 1, 0), (4, 1, 0), PAPER, 20, guard=False)
    assert flight.record.outcome is FlightOutcome.CRASHED
    assert flight.record.cells[-1] == (2, 1, 0) and flight.record.steps == 2


def test_guard_replaces_a_blocked_choice_with_the_best_allowed_strategic_move() -> None:
    occupied = free()
    occupied[2, 1, 0] = True
    strategic = table({})
    strategic[flat(1, 1), PY] = 0.5  # the best allowed move in (1, 1)
    strategic[flat(1, 2), PX] = 1.0
    flight = combined_rollout(strategic, None, occupied, (0, 1, 0), (4, 2, 0), PAPER, 20, guard=True)
    assert flight.record.cells[:3] == [(0, 1, 0), (1, 1, 0), (1, 2, 0)]
    assert flight.record.outcome is FlightOutcome.ARRIVED


def test_a_cycle_of_a_deterministic_rule_is_looping() -> None:
    strategic = table({flat(1, 1): MX})  # +x in (0, 1), -x in (1, 1): A-B-A
    flight = combined_rollout(strategic, None, free(), (0, 1, 0), (4, 1, 0), PAPER, 100)
    assert flight.record.outcome is FlightOutcome.LOOPING
    assert flight.record.cells == [(0, 1, 0), (1, 1, 0), (0, 1, 0)]


def test_an_off_grid_move_stays_put_and_then_loops() -> None:
    strategic = table({flat(0, 1): MX})
    flight = combined_rollout(strategic, None, free(), (0, 1, 0), (4, 1, 0), PAPER, 100, guard=False)
    assert flight.record.cells == [(0, 1, 0), (0, 1, 0)]
    assert flight.record.outcome is FlightOutcome.LOOPING


def test_step_cap_times_out_and_start_on_goal_arrives() -> None:
    capped = combined_rollout(table({}), None, free(), (0, 1, 0), (4, 1, 0), PAPER, 2)
    assert capped.record.outcome is FlightOutcome.TIMED_OUT and capped.record.steps == 2
    home = combined_rollout(table({}), None, free(), (2, 2, 0), (2, 2, 0), PAPER, 0)
    assert home.record.outcome is FlightOutcome.ARRIVED and home.record.steps == 0


def test_safe_mode_never_flies_into_an_obstacle_and_arrives() -> None:
    occupied = free()
    occupied[2, 1, 0] = True
    # A strategic table that insists on +x everywhere: safe mode must go around.
    strategic = table({})
    strategic[:, PY] = 0.5
    strategic[:, MY] = 0.5
    flight = combined_rollout(strategic, table({}), occupied, (0, 1, 0), (4, 1, 0), SAFE, 50)
    assert flight.record.outcome is FlightOutcome.ARRIVED
    assert (2, 1, 0) not in flight.record.cells


def test_safe_mode_detour_is_charged_to_the_budget() -> None:
    # Strategic: +x, and towards j = 1 in the last column. Coverage: +y in (1, 1) with a
    # large gain, +x elsewhere.
    strategic = table({flat(4, 0): PY, flat(4, 2): MY})
    coverage = table({})
    coverage[flat(1, 1)] = [0.0, 0.0, 5.0, 0.0, 0.0, 0.0]
    flight = combined_rollout(strategic, coverage, free(), (0, 1, 0), (4, 1, 0), SAFE, 50)
    assert flight.record.outcome is FlightOutcome.ARRIVED
    assert flight.sources[1] == "coverage" and flight.record.cells[2] == (1, 2, 0)
    assert flight.detour_steps == 2  # one step away from the goal line and one back
    assert flight.record.steps == 4 + flight.detour_steps


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"strategic_q": np.zeros((14, 6), np.float32)}, "strategic_q"),
        ({"coverage_q": np.zeros((15, 5), np.float32)}, "coverage_q"),
        ({"occupied": np.zeros(SHAPE, dtype=int)}, "occupied"),
        ({"start_cell": (5, 0, 0)}, "start_cell"),
        ({"goal_cell": (0, 0)}, "goal_cell"),
        ({"max_steps": -1}, "max_steps"),
        ({"max_steps": 2.5}, "max_steps"),
        ({"revisit_window_steps": -1}, "revisit_window_steps"),
        ({"snr_db": np.zeros((5, 3), np.float32)}, "snr_db"),
        ({"outage_belief": np.zeros((5, 3, 2), bool)}, "outage_belief"),
    ],
)
def test_bad_input_is_refused(kwargs: dict, field: str) -> None:
    args = {"strategic_q": table({}), "coverage_q": table({}), "occupied": free(), "start_cell": (0, 1, 0),
            "goal_cell": (4, 1, 0), "config": PAPER, "max_steps": 10}
    args.update(kwargs)
    config, max_steps = args.pop("config"), args.pop("max_steps")
    positional = [args.pop(k) for k in ("strategic_q", "coverage_q", "occupied", "start_cell", "goal_cell")]
    with pytest.raises(ConfigError, match=field):
        combined_rollout(*positional, config, max_steps, **args)


def test_an_occupied_start_is_refused() -> None:
    occupied = free()
    occupied[0, 1, 0] = True
    with pytest.raises(ConfigError, match="start_cell"):
        combined_rollout(table({}), None, occupied, (0, 1, 0), (4, 1, 0), PAPER, 10)
