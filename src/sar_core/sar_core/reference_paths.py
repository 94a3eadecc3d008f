"""Exact reference planners on the agents' grid and action set: the optima for tests and benchmarks.

* ``shortest_path``: fewest metres through free cells (with 6-connectivity every move is
  one cell, so this is the fewest moves); with a ``motion``, the least flight time instead
  (``sar_core.motion``: a climb or descent slower than cruise costs more).
* ``min_outage_path``: fewest *entered* outage cells first, then fewest metres (or least
  time, with a ``motion``). The start cell is not counted (the UAV is already there
  whatever path it takes); the goal cell is.

Both run one Dijkstra search over the flat cell indices in a numba kernel, with a
lexicographic cost (outage count, length). Off-grid moves do not exist here: a path only
steps between neighbouring free cells inside the region.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np
import numpy.typing as npt

from sar_core.actions import check_connectivity
from sar_core.errors import ConfigError
from sar_core.grid import Cell
from sar_core.motion import MotionConfig, move_costs
from sar_core.transitions import cached_transitions

_NO_PARENT = -1


@numba.njit(cache=True)
def _heap_push(keys_a, keys_b, items, size, ka, kb, item):
    i = size
    keys_a[i], keys_b[i], items[i] = ka, kb, item
    while i > 0:
        parent = (i - 1) // 2
        if keys_a[parent] < keys_a[i] or (keys_a[parent] == keys_a[i] and keys_b[parent] <= keys_b[i]):
            break
        keys_a[i], keys_a[parent] = keys_a[parent], keys_a[i]
        keys_b[i], keys_b[parent] = keys_b[parent], keys_b[i]
        items[i], items[parent] = items[parent], items[i]
        i = parent
    return size + 1


@numba.njit(cache=True)
def _heap_pop(keys_a, keys_b, items, size):
    ka, kb, item = keys_a[0], keys_b[0], items[0]
    size -= 1
    keys_a[0], keys_b[0], items[0] = keys_a[size], keys_b[size], items[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        right = left + 1
        if right < size and (
            keys_a[right] < keys_a[left] or (keys_a[right] == keys_a[left] and keys_b[right] < keys_b[left])
        ):
            child = right
        if keys_a[i] < keys_a[child] or (keys_a[i] == keys_a[child] and keys_b[i] <= keys_b[child]):
            break
        keys_a[i], keys_a[child] = keys_a[child], keys_a[i]
        keys_b[i], keys_b[child] = keys_b[child], keys_b[i]
        items[i], items[child] = items[child], items[i]
        i = child
    return ka, kb, item, size


@numba.njit(cache=True)
def _dijkstra(next_state, off_grid, blocked, entry_cost, step_length, start, goal, parent):
    """Lexicographic Dijkstra from ``start``; fills ``parent``, returns True if ``goal`` was reached.

    Cost of a path: (sum of entry_cost of entered cells, sum of step lengths).
    """
    n_states, n_actions = next_state.shape
    best_a = np.full(n_states, np.iinfo(np.int64).max, dtype=np.int64)
    best_b = np.full(n_states, np.inf)
    done = np.zeros(n_states, dtype=np.bool_)
    capacity = n_states * n_actions + 1  # every push follows a strict improvement of one edge
    keys_a = np.empty(capacity, dtype=np.int64)
    keys_b = np.empty(capacity, dtype=np.float64)
    items = np.empty(capacity, dtype=np.int32)
    best_a[start], best_b[start] = 0, 0.0
    size = _heap_push(keys_a, keys_b, items, 0, 0, 0.0, start)
    while size > 0:
        ka, kb, s, size = _heap_pop(keys_a, keys_b, items, size)
        if done[s]:
            continue
        done[s] = True
        if s == goal:
            return True
        for a in range(n_actions):
            if off_grid[s, a]:
                continue
            s2 = next_state[s, a]
            if blocked[s2] or done[s2]:
                continue
            na = ka + entry_cost[s2]
            nb = kb + step_length[a]
            if na < best_a[s2] or (na == best_a[s2] and nb < best_b[s2]):
                best_a[s2], best_b[s2] = na, nb
                parent[s2] = s
                size = _heap_push(keys_a, keys_b, items, size, na, nb, s2)
    return False


def _check_cell(name: str, cell: Sequence[int], shape: tuple[int, int, int], occupied: np.ndarray) -> Cell:
    if len(cell) != 3 or not all(0 <= int(c) < n and int(c) == c for c, n in zip(cell, shape, strict=True)):
        raise ConfigError(name, tuple(cell), f"a cell (i, j, k) inside the grid {shape}")
    c = (int(cell[0]), int(cell[1]), int(cell[2]))
    if occupied[c]:
        raise ConfigError(name, c, "a free (not occupied) cell")
    return c


def _search(
    occupied: npt.NDArray[np.bool_], entry_cost_grid: npt.NDArray[np.int64] | None,
    start: Sequence[int], goal: Sequence[int], connectivity: int, motion: MotionConfig | None,
) -> list[Cell] | None:
    if not (isinstance(occupied, np.ndarray) and occupied.dtype == np.bool_ and occupied.ndim == 3):
        raise ConfigError("occupied", getattr(occupied, "shape", type(occupied)), "a bool array [nx, ny, nz]")
    check_connectivity(connectivity)
    shape = occupied.shape
    s_cell = _check_cell("start", start, shape, occupied)
    g_cell = _check_cell("goal", goal, shape, occupied)
    next_state, off_grid = cached_transitions(tuple(shape), connectivity)
    n_states = next_state.shape[0]
    entry = np.zeros(n_states, dtype=np.int64) if entry_cost_grid is None else entry_cost_grid.ravel()
    # Move costs in horizontal cell moves: the move lengths exactly when nothing is slowed.
    step_length = move_costs(connectivity, motion)
    nx, ny, nz = shape
    s = (s_cell[0] * ny + s_cell[1]) * nz + s_cell[2]
    g = (g_cell[0] * ny + g_cell[1]) * nz + g_cell[2]
    parent = np.full(n_states, _NO_PARENT, dtype=np.int64)
    if not _dijkstra(next_state, off_grid, occupied.ravel(), entry, step_length, s, g, parent):
        return None
    flat = [g]
    while flat[-1] != s:
        flat.append(int(parent[flat[-1]]))
    cells = np.unravel_index(np.array(flat[::-1]), shape)
    return [(int(i), int(j), int(k)) for i, j, k in zip(*cells, strict=True)]


def shortest_path(
    occupied: npt.NDArray[np.bool_], start: Sequence[int], goal: Sequence[int], connectivity: int = 6,
    motion: MotionConfig | None = None,
) -> list[Cell] | None:
    """A shortest path of free cells from ``start`` to ``goal`` (both included), or None if unreachable.

    With ``motion`` the path of least flight time (climb and descent limits); None = the
    fewest metres. Raises ConfigError if ``start`` or ``goal`` lies outside the grid or in an
    occupied cell.
    """
    return _search(occupied, None, start, goal, connectivity, motion)


def min_outage_path(
    occupied: npt.NDArray[np.bool_], outage: npt.NDArray[np.bool_],
    start: Sequence[int], goal: Sequence[int], connectivity: int = 6, motion: MotionConfig | None = None,
) -> list[Cell] | None:
    """The path entering the fewest outage cells, and among those a shortest (or, with ``motion``,
    fastest) one; None if unreachable.

    ``outage`` is bool [nx, ny, nz] (True = SNR below threshold). The start cell does not
    count; every later cell of the path, the goal included, does.
    """
    shape = getattr(occupied, "shape", None)
    if not (isinstance(outage, np.ndarray) and outage.dtype == np.bool_ and outage.shape == shape):
        raise ConfigError("outage", getattr(outage, "shape", type(outage)), f"a bool array of shape {shape}")
    return _search(occupied, outage.astype(np.int64), start, goal, connectivity, motion)


def path_length_m(path: Sequence[Sequence[int]], cell_size_m: float) -> float:
    """Length of a cell path through the cell centres, metres."""
    if len(path) < 2:
        return 0.0
    steps = np.diff(np.asarray(path, dtype=float), axis=0)
    return float(np.linalg.norm(steps, axis=1).sum() * cell_size_m)


def outage_count(path: Sequence[Sequence[int]], outage: npt.NDArray[np.bool_]) -> int:
    """Number of outage cells entered along ``path`` (the start cell not counted)."""
    return int(sum(bool(outage[tuple(c)]) for c in path[1:]))


@numba.njit(cache=True)
def _component(next_state, off_grid, blocked, start):
    # Breadth-first flood fill; each state enters the queue at most once.
    n_states, n_actions = next_state.shape
    reached = np.zeros(n_states, dtype=np.bool_)
    queue = np.empty(n_states, dtype=np.int64)
    reached[start] = True
    queue[0] = start
    head, tail = 0, 1
    while head < tail:
        s = queue[head]
        head += 1
        for a in range(n_actions):
            s2 = next_state[s, a]
            if not off_grid[s, a] and not blocked[s2] and not reached[s2]:
                reached[s2] = True
                queue[tail] = s2
                tail += 1
    return reached


def free_component(
    occupied: npt.NDArray[np.bool_], cell: Sequence[int], connectivity: int = 6
) -> npt.NDArray[np.bool_]:
    """bool [nx, ny, nz]: the free cells connected to the free ``cell`` by moves of the action set.

    Moves are symmetric, so this is both "reachable from" and "can reach" ``cell``.
    """
    if not (isinstance(occupied, np.ndarray) and occupied.dtype == np.bool_ and occupied.ndim == 3):
        raise ConfigError("occupied", getattr(occupied, "shape", type(occupied)), "a bool array [nx, ny, nz]")
    check_connectivity(connectivity)
    c = _check_cell("cell", cell, occupied.shape, occupied)
    next_state, off_grid = cached_transitions(tuple(occupied.shape), connectivity)
    nx, ny, nz = occupied.shape
    start = (c[0] * ny + c[1]) * nz + c[2]
    reached = _component(next_state, off_grid, np.ascontiguousarray(occupied).ravel(), start)
    return reached.reshape(occupied.shape)
