"""Exact reference: the path whose longest continuous outage is shortest, and among those the shortest.

An autopilot's link-loss failsafe (``sar_core.link_failsafe``) triggers on the longest run of
consecutive outage samples, not on their number: ten outage cells spread over a flight cost
nothing, eight in a row (5.3 s at 15 m/s) trigger a 5 s ``FS_GCS_TIMEOUT``. This planner
minimises, lexicographically,

1. the longest run of consecutive *entered* outage cells (the start cell not counted, the goal
   cell counted, as ``reference_paths.outage_count``), then
2. the number of moves.

State and search
    The state is (cell, r): r = the outage cells entered in a row so far (0 in a covered
    cell). A move into an outage cell makes r + 1, into a covered cell r = 0. For a bound L,
    a breadth-first search over the states with r <= L finds the fewest moves to the goal
    under that bound, or that none exists; the least feasible L is found by galloping up from
    1 (1, 2, 4, ...) and bisection, below the longest run of the fewest-outage path
    (``min_outage_path``, feasible by construction; a path without outage is returned as it
    is). The search runs over walks,
    not only simple paths: stepping out of an outage region into a covered cell and back in
    breaks a run, and may be the optimum.

Only 6-connectivity (every move one cell, so that moves are the length and a run of n cells
lasts n moves' flight time). Pure numpy + a numba kernel; no rclpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError
from sar_core.grid import Cell
from sar_core.reference_paths import min_outage_path
from sar_core.transitions import cached_transitions

CONNECTIVITY = 6


@numba.njit(cache=True)
def _bounded_bfs(next_state, off_grid, blocked, outage, start, goal, bound, parent):
    """BFS over states s * (bound + 1) + r from (start, 0); returns the goal state reached first, or -1."""
    n_cells, n_actions = next_state.shape
    width = bound + 1
    queue = np.empty(n_cells * width, dtype=np.int64)
    seen = np.zeros(n_cells * width, dtype=np.bool_)
    first = start * width
    seen[first] = True
    parent[first] = -1
    queue[0] = first
    head, tail = 0, 1
    while head < tail:
        state = queue[head]
        head += 1
        s = state // width
        r = state - s * width
        if s == goal:
            return state
        for a in range(n_actions):
            if off_grid[s, a]:
                continue
            s2 = next_state[s, a]
            if blocked[s2]:
                continue
            r2 = r + 1 if outage[s2] else 0
            if r2 > bound:
                continue
            state2 = s2 * width + r2
            if not seen[state2]:
                seen[state2] = True
                parent[state2] = state
                queue[tail] = state2
                tail += 1
    return -1


@dataclass(frozen=True)
class LongestOutagePath:
    """The optimum: its cells (start and goal included) and its longest run of outage cells."""

    cells: list[Cell]
    longest_run_cells: int


def longest_run_cells(path: Sequence[Sequence[int]], outage: npt.NDArray[np.bool_]) -> int:
    """The longest run of consecutive outage cells entered along ``path`` (start not counted)."""
    best = run = 0
    for c in path[1:]:
        run = run + 1 if outage[tuple(c)] else 0
        best = max(best, run)
    return best


def min_longest_outage_path(
    occupied: npt.NDArray[np.bool_], outage: npt.NDArray[np.bool_],
    start: Sequence[int], goal: Sequence[int], fewest: Sequence[Cell] | None = None,
) -> LongestOutagePath | None:
    """The path of the module docstring from ``start`` to ``goal``; None if the goal is unreachable.

    ``outage`` is bool [nx, ny, nz] (True = below the outage threshold). ``fewest`` is the
    ``min_outage_path`` of the same query when the caller has it already (it bounds the search;
    computed here otherwise). Raises ConfigError for a start or goal outside the grid or in an
    occupied cell (as ``min_outage_path``).
    """
    shape = getattr(occupied, "shape", None)
    if not (isinstance(outage, np.ndarray) and outage.dtype == np.bool_ and outage.shape == shape):
        raise ConfigError("outage", getattr(outage, "shape", type(outage)), f"a bool array of shape {shape}")
    if fewest is None:
        fewest = min_outage_path(occupied, outage, start, goal, CONNECTIVITY)
        if fewest is None:
            return None
    fewest = [tuple(int(v) for v in c) for c in fewest]  # type: ignore[misc]
    next_state, off_grid = cached_transitions(tuple(shape), CONNECTIVITY)
    nx, ny, nz = shape
    flat = [(int(c[0]) * ny + int(c[1])) * nz + int(c[2]) for c in (start, goal)]
    blocked = np.ascontiguousarray(occupied).ravel()
    flags = np.ascontiguousarray(outage).ravel()

    def search(bound: int) -> list[Cell] | None:
        parent = np.empty(next_state.shape[0] * (bound + 1), dtype=np.int64)
        state = _bounded_bfs(next_state, off_grid, blocked, flags, flat[0], flat[1], bound, parent)
        if state < 0:
            return None
        states = [int(state)]
        while parent[states[-1]] >= 0:
            states.append(int(parent[states[-1]]))
        cells = np.unravel_index(np.array(states[::-1]) // (bound + 1), shape)
        return [(int(i), int(j), int(k)) for i, j, k in zip(*cells, strict=True)]

    hi = longest_run_cells(fewest, outage)
    if hi == 0:
        return LongestOutagePath(list(fewest), 0)  # no outage at all: the shortest such path
    # Every path enters an outage cell (the fewest-outage one does), so no bound below 1 is
    # feasible. The optimum is usually a run of 1-3 cells and a search costs its bound + 1 layers
    # of the grid: gallop up from 1 (1, 2, 4, ...) before bisecting, instead of starting at hi.
    lo, best, bound = 1, None, 1
    while bound < hi:
        best = search(bound)
        if best is not None:
            hi = bound
            break
        lo, bound = bound + 1, 2 * bound
    if best is None:
        best = search(hi)
    while lo < hi:
        mid = (lo + hi) // 2
        found = search(mid)
        if found is None:
            lo = mid + 1
        else:
            hi, best = mid, found
    assert best is not None  # hi is always feasible
    return LongestOutagePath(best, longest_run_cells(best, outage))
