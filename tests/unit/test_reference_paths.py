"""Exact reference planners against brute force on hand-built and random small grids."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.reference_paths import (
    free_component,
    min_outage_path,
    outage_count,
    path_length_m,
    shortest_path,
)

AXIS = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]


def _neighbours(cell, occupied):
    for d in AXIS:
        n = tuple(c + e for c, e in zip(cell, d, strict=True))
        if all(0 <= v < s for v, s in zip(n, occupied.shape, strict=True)) and not occupied[n]:
            yield n


def _bfs_distance(occupied, start, goal):
    """Independent brute-force BFS: the fewest axis moves, or None."""
    seen = {start: 0}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        if cell == goal:
            return seen[cell]
        for n in _neighbours(cell, occupied):
            if n not in seen:
                seen[n] = seen[cell] + 1
                queue.append(n)
    return None


def _best_by_enumeration(occupied, outage, start, goal):
    """min over every simple path of (outage cells entered, moves), by exhaustive search."""
    best = None

    def walk(cell, visited, n_out, n_moves):
        nonlocal best
        if best is not None and (n_out, n_moves) >= best:
            return
        if cell == goal:
            best = (n_out, n_moves)
            return
        for n in _neighbours(cell, occupied):
            if n not in visited:
                visited.add(n)
                walk(n, visited, n_out + int(outage[n]), n_moves + 1)
                visited.remove(n)

    walk(start, {start}, 0, 0)
    return best


def _assert_valid(path, occupied, start, goal):
    assert path[0] == start and path[-1] == goal
    for a, b in zip(path, path[1:], strict=False):
        assert sum(abs(x - y) for x, y in zip(a, b, strict=True)) == 1
        assert not occupied[b]


def test_shortest_path_goes_around_a_wall() -> None:
    occupied = np.zeros((5, 5, 1), dtype=bool)
    occupied[2, 0:4, 0] = True  # a wall with a gap at y = 4
    path = shortest_path(occupied, (0, 0, 0), (4, 0, 0))
    _assert_valid(path, occupied, (0, 0, 0), (4, 0, 0))
    assert len(path) - 1 == 4 + 2 * 4
    assert path_length_m(path, 10.0) == 120.0


def test_shortest_path_matches_brute_force_bfs_on_random_grids() -> None:
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(40):
        occupied = rng.random((6, 5, 3)) < 0.35
        free = np.argwhere(~occupied)
        start, goal = (tuple(int(v) for v in free[i]) for i in rng.choice(len(free), 2, replace=False))
        path = shortest_path(occupied, start, goal)
        expected = _bfs_distance(occupied, start, goal)
        if expected is None:
            assert path is None
            continue
        compared += 1
        _assert_valid(path, occupied, start, goal)
        assert len(path) - 1 == expected
    assert compared >= 15


def test_26_connected_shortest_path_takes_the_diagonal() -> None:
    occupied = np.zeros((3, 3, 3), dtype=bool)
    path = shortest_path(occupied, (0, 0, 0), (2, 2, 2), connectivity=26)
    assert path == [(0, 0, 0), (1, 1, 1), (2, 2, 2)]
    assert path_length_m(path, 10.0) == pytest.approx(20.0 * np.sqrt(3.0))


def test_min_outage_prefers_fewer_outage_cells_then_the_shorter_path() -> None:
    occupied = np.zeros((5, 3, 1), dtype=bool)
    outage = np.zeros((5, 3, 1), dtype=bool)
    outage[1:4, 1, 0] = True  # the straight row y = 1 crosses three outage cells
    outage[2, 0, 0] = True  # the row y = 0 crosses one; the row y = 2 none
    start, goal = (0, 1, 0), (4, 1, 0)
    assert shortest_path(occupied, start, goal) == [(i, 1, 0) for i in range(5)]
    path = min_outage_path(occupied, outage, start, goal)
    assert outage_count(path, outage) == 0
    assert len(path) - 1 == 6  # around through y = 2: one up, four across, one down
    assert all(c[1] >= 1 for c in path)
    outage[2, 2, 0] = True  # now both detours cost one outage cell: same length, either is optimal
    path = min_outage_path(occupied, outage, start, goal)
    assert outage_count(path, outage) == 1 and len(path) - 1 == 6


def test_min_outage_counts_the_goal_but_not_the_start() -> None:
    occupied = np.zeros((3, 1, 1), dtype=bool)
    outage = np.ones((3, 1, 1), dtype=bool)
    path = min_outage_path(occupied, outage, (0, 0, 0), (2, 0, 0))
    assert path == [(0, 0, 0), (1, 0, 0), (2, 0, 0)] and outage_count(path, outage) == 2


def test_min_outage_matches_exhaustive_search_on_random_tiny_grids() -> None:
    rng = np.random.default_rng(1)
    compared = 0
    for _ in range(30):
        occupied = rng.random((3, 3, 2)) < 0.2
        outage = rng.random((3, 3, 2)) < 0.5
        free = np.argwhere(~occupied)
        start, goal = (tuple(int(v) for v in free[i]) for i in rng.choice(len(free), 2, replace=False))
        expected = _best_by_enumeration(occupied, outage, start, goal)
        path = min_outage_path(occupied, outage, start, goal)
        if expected is None:
            assert path is None
            continue
        compared += 1
        _assert_valid(path, occupied, start, goal)
        assert (outage_count(path, outage), len(path) - 1) == expected
    assert compared >= 15


def test_unreachable_goal_gives_none() -> None:
    occupied = np.zeros((3, 3, 1), dtype=bool)
    occupied[1, :, 0] = True
    assert shortest_path(occupied, (0, 0, 0), (2, 2, 0)) is None
    assert min_outage_path(occupied, np.zeros_like(occupied), (0, 0, 0), (2, 2, 0)) is None
    component = free_component(occupied, (0, 0, 0))
    assert component[0].all() and not component[1:].any()


def test_start_equal_to_goal_is_a_one_cell_path() -> None:
    assert shortest_path(np.zeros((2, 2, 2), dtype=bool), (1, 1, 1), (1, 1, 1)) == [(1, 1, 1)]


@pytest.mark.parametrize(
    ("start", "goal", "field"),
    [((0, 0, 0), (3, 0, 0), "goal"), ((0, 0, 0), (1, 1, 0), "goal"), ((-1, 0, 0), (0, 0, 0), "start"),
     ((0, 0), (0, 0, 0), "start"), ((1, 1, 0), (0, 0, 0), "start")],
)
def test_bad_endpoints_are_refused(start, goal, field) -> None:
    occupied = np.zeros((3, 3, 1), dtype=bool)
    occupied[1, 1, 0] = True
    with pytest.raises(ConfigError, match=f"^{field}: got"):
        shortest_path(occupied, start, goal)


def test_bad_maps_are_refused() -> None:
    with pytest.raises(ConfigError, match="^occupied: got"):
        shortest_path(np.zeros((3, 3)), (0, 0, 0), (1, 1, 0))
    with pytest.raises(ConfigError, match="^outage: got"):
        wrong_shape = np.zeros((3, 3, 2), dtype=bool)
        min_outage_path(np.zeros((3, 3, 1), dtype=bool), wrong_shape, (0, 0, 0), (1, 1, 0))
    with pytest.raises(ConfigError, match="^connectivity: got"):
        shortest_path(np.zeros((3, 3, 1), dtype=bool), (0, 0, 0), (1, 1, 0), connectivity=8)
