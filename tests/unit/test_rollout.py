"""Greedy rollouts: every outcome, the flight record and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from sar_core.actions import Action
from sar_core.errors import ConfigError
from sar_core.grid import Grid, GridConfig
from sar_core.rollout import FlightOutcome, greedy_rollout
from sar_core.transitions import build_transitions

GRID = Grid(GridConfig(size_x_m=50.0, size_y_m=10.0, max_altitude_m=10.0, cell_size_m=10.0))  # 5 x 1 x 1
NEXT, _ = build_transitions(GRID.shape)
FREE = np.zeros(5, dtype=bool)


def _always(action: Action):
    return lambda state: int(action)


def test_arrival_records_cells_steps_length_and_snr() -> None:
    snr = np.array([10.0, 9.0, 8.0, 7.0, 6.0], dtype=np.float32)
    record = greedy_rollout(_always(Action.PLUS_X), NEXT, FREE, 0, 3, 10, snr_db_flat=snr, grid=GRID)
    assert record.outcome is FlightOutcome.ARRIVED and record.arrived
    assert record.cells == [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)]
    assert record.steps == 3 and record.path_length_m == 30.0
    assert record.snr_db == [10.0, 9.0, 8.0, 7.0]


def test_entering_an_occupied_cell_is_a_crash() -> None:
    occupied = FREE.copy()
    occupied[2] = True
    record = greedy_rollout(_always(Action.PLUS_X), NEXT, occupied, 0, 4, 10, grid=GRID)
    assert record.outcome is FlightOutcome.CRASHED and record.cells[-1] == (2, 0, 0) and record.steps == 2


def test_an_off_grid_move_that_stays_put_is_a_loop() -> None:
    record = greedy_rollout(_always(Action.MINUS_X), NEXT, FREE, 0, 4, 10, grid=GRID)
    assert record.outcome is FlightOutcome.LOOPING and record.steps == 1 and record.path_length_m == 0.0


def test_coming_back_to_a_cell_is_a_loop() -> None:
    policy = np.array([Action.PLUS_X, Action.PLUS_X, Action.MINUS_X, Action.PLUS_X, Action.PLUS_X])
    record = greedy_rollout(policy.__getitem__, NEXT, FREE, 0, 4, 100, grid=GRID)
    assert record.outcome is FlightOutcome.LOOPING
    assert record.cells == [(0, 0, 0), (1, 0, 0), (2, 0, 0), (1, 0, 0)]


def test_the_step_cap_times_out() -> None:
    record = greedy_rollout(_always(Action.PLUS_X), NEXT, FREE, 0, 4, 2, grid=GRID)
    assert record.outcome is FlightOutcome.TIMED_OUT and record.steps == 2 and record.snr_db == []


def test_starting_in_the_goal_is_an_arrival_without_moves() -> None:
    record = greedy_rollout(_always(Action.PLUS_X), NEXT, FREE, 2, 2, 5, grid=GRID)
    assert record.outcome is FlightOutcome.ARRIVED and record.steps == 0 and record.cells == [(2, 0, 0)]


def test_the_default_grid_is_the_100_by_100_by_10_grid() -> None:
    next_state, _ = build_transitions((100, 100, 10))
    record = greedy_rollout(_always(Action.PLUS_Z), next_state, np.zeros(100_000, dtype=bool), 0, 3, 5)
    assert record.arrived and record.cells[-1] == (0, 0, 3) and record.path_length_m == 30.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"start": 5}, "start"),
        ({"goal": -1}, "goal"),
        ({"max_steps": -1}, "max_steps"),
        ({"snr_db_flat": np.zeros(4)}, "snr_db_flat"),
        ({"grid": Grid(GridConfig())}, "grid"),
        ({"choose_action": lambda s: 6}, "action"),
    ],
)
def test_bad_input_is_refused(kwargs: dict, field: str) -> None:
    args = {"choose_action": _always(Action.PLUS_X), "next_state": NEXT, "occupied_flat": FREE,
            "start": 0, "goal": 4, "max_steps": 10, "grid": GRID}
    args.update(kwargs)
    with pytest.raises(ConfigError, match=f"^{field}: got"):
        greedy_rollout(**args)


def test_starting_inside_an_obstacle_is_refused() -> None:
    occupied = FREE.copy()
    occupied[0] = True
    with pytest.raises(ConfigError, match="^start: got"):
        greedy_rollout(_always(Action.PLUS_X), NEXT, occupied, 0, 4, 10, grid=GRID)
