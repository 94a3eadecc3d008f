"""Exact number of moves from every free cell to a goal: the safe arbiter's ``distance_to_go``.

One breadth-first search from the goal over the agents' action set (``sar_core.transitions``;
moves are symmetric, so the distance from the goal equals the distance to it). The safe
rule of ``sar_arbiter.decision`` charges a coverage detour ``d[A2] - d[A1]`` extra steps with
it, instead of estimating from the strategic Q-row.
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt
from sar_core.actions import check_connectivity
from sar_core.errors import ConfigError
from sar_core.grid import Cell
from sar_core.transitions import cached_transitions

UNREACHED = -1


# nogil: the arbiter node builds a goal's fields on a worker thread while its executor goes on.
@numba.njit(cache=True, nogil=True)
def _bfs_moves(next_state, off_grid, blocked, goal):
    # Each state enters the queue at most once: the loop is bounded by the number of states.
    n_states, n_actions = next_state.shape
    moves = np.full(n_states, -1, dtype=np.int32)
    queue = np.empty(n_states, dtype=np.int64)
    moves[goal] = 0
    queue[0] = goal
    head, tail = 0, 1
    while head < tail:
        s = queue[head]
        head += 1
        for a in range(n_actions):
            s2 = next_state[s, a]
            if not off_grid[s, a] and not blocked[s2] and moves[s2] < 0:
                moves[s2] = moves[s] + 1
                queue[tail] = s2
                tail += 1
    return moves


def moves_to_goal(
    occupied: npt.NDArray[np.bool_], goal_cell: Cell, connectivity: int = 6
) -> npt.NDArray[np.float64]:
    """float64 [nx * ny * nz] (flat cell index): fewest moves from each cell to ``goal_cell``.

    ``inf`` for occupied cells and for free cells that cannot reach the goal.
    Raises ConfigError for a goal outside the grid or in an occupied cell.
    """
    if not (isinstance(occupied, np.ndarray) and occupied.dtype == np.bool_ and occupied.ndim == 3):
        raise ConfigError("occupied", getattr(occupied, "shape", type(occupied)), "a bool array [nx, ny, nz]")
    check_connectivity(connectivity)
    shape = occupied.shape
    goal = tuple(int(c) for c in goal_cell)
    if len(goal) != 3 or not all(0 <= c < n for c, n in zip(goal, shape, strict=True)):
        raise ConfigError("goal_cell", list(goal_cell), f"a cell inside the grid {list(shape)}")
    if occupied[goal]:
        raise ConfigError("goal_cell", list(goal), "a free cell")
    next_state, off_grid = cached_transitions(tuple(shape), connectivity)
    flat_goal = (goal[0] * shape[1] + goal[1]) * shape[2] + goal[2]
    moves = _bfs_moves(next_state, off_grid, np.ascontiguousarray(occupied).ravel(), flat_goal)
    return np.where(moves == UNREACHED, np.inf, moves.astype(np.float64))
