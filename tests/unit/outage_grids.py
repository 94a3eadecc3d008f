"""Random small grids of obstacles and outage cells for the brute-force checks of the outage
planners and guard, and a perfect strategic table to fly them with (no ROS). The draws come in a
fixed order (obstacles, then outage), so a test that seeds its generator gets the same grid
whichever helper draws it."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from sar_arbiter.steps_to_goal import moves_to_goal
from sar_core.transitions import cached_transitions

Cell = tuple[int, int, int]
Mask = npt.NDArray[np.bool_]


def random_grid(rng: np.random.Generator, shape: tuple[int, ...], occupied_p: float,
                outage_p: float) -> tuple[Mask, Mask]:
    """Occupied cells with probability ``occupied_p``; free cells in outage with ``outage_p``."""
    occupied = rng.random(shape) < occupied_p
    outage = (rng.random(shape) < outage_p) & ~occupied
    return occupied, outage


def random_corner_grid(rng: np.random.Generator, shape: tuple[int, int, int], occupied_p: float,
                       outage_p: float) -> tuple[Mask, Mask, Cell, Cell]:
    """``random_grid`` with the start at the origin and the goal at the far corner, both free."""
    occupied, outage = random_grid(rng, shape, occupied_p, outage_p)
    start, goal = (0, 0, 0), (shape[0] - 1, shape[1] - 1, shape[2] - 1)
    occupied[start] = occupied[goal] = False
    return occupied, outage, start, goal


def shortest_path_table(occupied: Mask, goal: Cell) -> npt.NDArray[np.float32]:
    """Q [S, 6] = -(1 + moves to the goal after the move): a perfect strategic (shortest-path) table."""
    next_state, off_grid = cached_transitions(occupied.shape, 6)  # type: ignore[arg-type]
    d = moves_to_goal(occupied, goal)
    return np.asarray(np.where(off_grid, -1000.0, -(1.0 + d[next_state])), dtype=np.float32)
