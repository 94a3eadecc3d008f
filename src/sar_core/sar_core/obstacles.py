"""Obstacle columns (trees, buildings, rock): which ground columns carry one, and how tall.

The rule, exact so that tests and users can count on it: of the ``nx * ny`` ground
columns, ``n = floor(density * nx * ny + 0.5)`` carry an obstacle (capped at the number of
columns that may carry one: all except the protected take-off and base-station columns).
The columns are the first ``n`` of one seeded random permutation of the candidates, and
each candidate's height is drawn in that order before the cut, so that with the same seed a
higher density adds obstacles to those of a lower one and never moves them.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt


def obstacle_count(density: float, n_columns: int, n_candidates: int) -> int:
    """Number of obstacle columns for ``density`` of ``n_columns``, at most ``n_candidates``."""
    return min(int(np.floor(density * n_columns + 0.5)), n_candidates)


def place_obstacles(
    shape_xy: tuple[int, int],
    density: float,
    min_height_m: float,
    max_height_m: float,
    protected: Iterable[tuple[int, int]],
    rng: np.random.Generator,
) -> npt.NDArray[np.float64]:
    """Heights of obstacle columns above the ground, float64 [nx, ny]; 0 where there is none.

    Args:
        shape_xy: (nx, ny) number of ground columns.
        density: fraction of the ``nx * ny`` columns carrying an obstacle, in [0, 1].
        min_height_m, max_height_m: obstacle heights are uniform in this range, metres,
            0 < min <= max.
        protected: (i, j) columns that never carry an obstacle (take-off, base station).
        rng: the obstacle generator (consumed).
    """
    nx, ny = shape_xy
    blocked = np.zeros(nx * ny, dtype=bool)
    for i, j in protected:
        blocked[i * ny + j] = True
    candidates = np.flatnonzero(~blocked)
    order = rng.permutation(candidates)
    heights = rng.uniform(min_height_m, max_height_m, size=order.size)
    n = obstacle_count(density, nx * ny, order.size)
    height_m = np.zeros(nx * ny)
    height_m[order[:n]] = heights[:n]
    return height_m.reshape(nx, ny)
