"""Which free cells a UAV can reach from take-off, and sampling of reachable destinations.

Reachability is a flood fill over free cells from the take-off cell. With connectivity 6
the UAV moves along the axes only (the six actions of the planners); with 26 it may also
move diagonally, to any free neighbour sharing a face, an edge or a corner (no check that
the cells beside a diagonal move are free).
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError
from sar_core.grid import Cell
from sar_core.world import World

CONNECTIVITIES = (6, 26)


def neighbour_offsets(connectivity: int) -> npt.NDArray[np.int64]:
    """The (di, dj, dk) steps of a connectivity, int64 [connectivity, 3]."""
    if connectivity not in CONNECTIVITIES:
        raise ConfigError("connectivity", connectivity, "6 (faces) or 26 (faces, edges, corners)")
    steps = np.array(
        [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1) if (a, b, c) != (0, 0, 0)],
        dtype=np.int64,
    )
    if connectivity == 6:
        steps = steps[np.abs(steps).sum(axis=1) == 1]
    return steps


@numba.njit(cache=True)
def _flood_fill(free: np.ndarray, start: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    # Breadth-first search with an array queue: every cell enters it at most once, so the
    # loop runs at most nx * ny * nz times.
    nx, ny, nz = free.shape
    reached = np.zeros(free.shape, dtype=np.bool_)
    queue = np.empty((nx * ny * nz, 3), dtype=np.int64)
    reached[start[0], start[1], start[2]] = True
    queue[0] = start
    head, tail = 0, 1
    while head < tail:
        i, j, k = queue[head]
        head += 1
        for n in range(offsets.shape[0]):
            a, b, c = i + offsets[n, 0], j + offsets[n, 1], k + offsets[n, 2]
            if 0 <= a < nx and 0 <= b < ny and 0 <= c < nz and free[a, b, c] and not reached[a, b, c]:
                reached[a, b, c] = True
                queue[tail, 0], queue[tail, 1], queue[tail, 2] = a, b, c
                tail += 1
    return reached


def reachable_mask(world: World, connectivity: int = 6) -> npt.NDArray[np.bool_]:
    """bool [nx, ny, nz]: True for every free cell reachable from the take-off cell."""
    offsets = neighbour_offsets(connectivity)
    free = np.ascontiguousarray(~world.occupied)
    return _flood_fill(free, np.asarray(world.takeoff_cell, dtype=np.int64), offsets)


def is_reachable(
    world: World, cell: Cell, connectivity: int = 6, reachable: npt.NDArray[np.bool_] | None = None
) -> bool:
    """True if ``cell`` is a free cell reachable from take-off; False outside the grid.

    Pass a precomputed ``reachable`` mask (of the same connectivity) to avoid a flood fill per call.
    """
    if not world.grid.contains_cell(cell):
        return False
    mask = reachable_mask(world, connectivity) if reachable is None else reachable
    return bool(mask[tuple(int(c) for c in cell)])


def sample_destinations(
    world: World,
    n: int,
    rng: np.random.Generator,
    min_distance_m: float = 0.0,
    connectivity: int = 6,
    distinct: bool = False,
    reachable: npt.NDArray[np.bool_] | None = None,
) -> list[Cell]:
    """``n`` destination cells drawn uniformly from the reachable free cells.

    The take-off cell is never returned, nor any cell whose centre is closer than
    ``min_distance_m`` to the take-off cell's centre.

    Args:
        n: number of destinations, >= 0.
        rng: the generator that draws them.
        min_distance_m: least straight-line distance from take-off, metres, >= 0.
        connectivity: 6 or 26, as for ``reachable_mask``.
        distinct: draw without replacement (then ``n`` must not exceed the candidates).
        reachable: a precomputed ``reachable_mask`` to reuse.

    Raises:
        ConfigError: bad ``n``/``min_distance_m``, or no (or too few) candidate cells.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ConfigError("n", n, "a whole number >= 0")
    if not (np.isfinite(min_distance_m) and min_distance_m >= 0.0):
        raise ConfigError("min_distance_m", min_distance_m, "a finite number >= 0")
    mask = np.array(reachable_mask(world, connectivity) if reachable is None else reachable)
    mask[world.takeoff_cell] = False
    takeoff_m = world.grid.cell_center_m(world.takeoff_cell)
    distance_m = np.linalg.norm(world.grid.centers_m() - takeoff_m, axis=-1)
    mask &= distance_m >= min_distance_m
    candidates = np.flatnonzero(mask)
    if candidates.size == 0:
        reach = np.array(reachable_mask(world, connectivity) if reachable is None else reachable)
        reach[world.takeoff_cell] = False
        if not reach.any():
            raise ConfigError("world", "no free cell reachable from take-off", "a world with one or more")
        raise ConfigError(
            "min_distance_m", min_distance_m,
            f"at most {float(distance_m[reach].max()):.1f} m, the farthest reachable free cell from take-off",
        )
    if distinct and n > candidates.size:
        raise ConfigError("n", n, f"at most {candidates.size} distinct reachable destinations")
    picks = rng.choice(candidates, size=n, replace=not distinct)
    return [world.grid.cell_of_index(int(index)) for index in picks]
