"""The min-longest-outage reference (sar_core.longest_outage_path) against brute force on small grids."""

from __future__ import annotations

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.longest_outage_path import longest_run_cells, min_longest_outage_path
from sar_core.reference_paths import min_outage_path

MOVES = np.array([(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)])


def brute_force(occupied: np.ndarray, outage: np.ndarray, start, goal, max_moves: int) -> tuple[int, int]:
    """(longest run, moves) minimised over every walk of at most ``max_moves`` moves.

    A frontier of (cell, run so far, longest so far) after each number of moves: walks, not
    only simple paths, so that a step out of an outage region and back counts too.
    """
    best: tuple[int, int] | None = None
    frontier = {(tuple(start), 0, 0)}
    for moves in range(1, max_moves + 1):
        nxt = set()
        for cell, run, longest in frontier:
            for d in MOVES:
                c = tuple(int(v) for v in np.add(cell, d))
                if not all(0 <= v < n for v, n in zip(c, occupied.shape, strict=True)) or occupied[c]:
                    continue
                r = run + 1 if outage[c] else 0
                state = (c, r, max(longest, r))
                nxt.add(state)
                if c == tuple(goal) and (best is None or (state[2], moves) < best):
                    best = (state[2], moves)
        frontier = nxt
    assert best is not None
    return best


@pytest.mark.parametrize("seed", range(8))
def test_the_reference_is_the_brute_force_optimum_of_random_small_grids(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = (4, 3, 2)
    occupied = rng.random(shape) < 0.15
    outage = (rng.random(shape) < 0.55) & ~occupied
    start, goal = (0, 0, 0), (3, 2, 1)
    occupied[start] = occupied[goal] = False
    result = min_longest_outage_path(occupied, outage, start, goal)
    if result is None:
        pytest.skip("goal cut off by this draw")
    moves = len(result.cells) - 1
    assert moves <= 10
    assert brute_force(occupied, outage, start, goal, max_moves=10) == (result.longest_run_cells, moves)
    assert result.longest_run_cells == longest_run_cells(result.cells, outage)
    steps = np.abs(np.diff(np.array(result.cells), axis=0)).sum(axis=1)
    assert (steps == 1).all() and not any(occupied[c] for c in result.cells)


def test_a_step_out_of_the_outage_and_back_breaks_a_run() -> None:
    # A corridor of 5 outage cells along x at y = 0, one covered side cell at y = 1 halfway.
    occupied = np.ones((7, 2, 1), dtype=bool)
    occupied[:, 0, 0] = False
    occupied[3, 1, 0] = False
    outage = np.zeros_like(occupied)
    outage[1:6, 0, 0] = True
    result = min_longest_outage_path(occupied, outage, (0, 0, 0), (6, 0, 0))
    assert result is not None
    assert result.longest_run_cells == 3      # 1,2,3 | side cell | 3,4,5: not 5 in a row
    assert (3, 1, 0) in result.cells and len(result.cells) - 1 == 8


def test_bad_outage_grid_is_refused() -> None:
    with pytest.raises(ConfigError, match="outage"):
        min_longest_outage_path(np.zeros((2, 2, 1), bool), np.zeros((2, 1, 1), bool), (0, 0, 0), (1, 1, 0))


def test_a_given_fewest_outage_path_gives_the_same_optimum() -> None:
    rng = np.random.default_rng(3)
    occupied = np.zeros((6, 5, 2), dtype=bool)
    outage = rng.random(occupied.shape) < 0.6
    fewest = min_outage_path(occupied, outage, (0, 0, 0), (5, 4, 1))
    own = min_longest_outage_path(occupied, outage, (0, 0, 0), (5, 4, 1))
    given = min_longest_outage_path(occupied, outage, (0, 0, 0), (5, 4, 1), fewest)
    assert own == given
