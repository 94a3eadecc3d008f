"""The corridor of a flight: the cells within a horizontal margin of the line from start to goal.

A goal's table only has to be right where the flight can go. Restricting the table's MDP to
a corridor around the straight line from the start cell to the goal makes its training cost
grow with the flight's length times the margin instead of with the whole region (at 25 km^2
the strategic table of a 5 km flight trains over a fifth of the cells). The agents treat a
move out of the corridor as they treat a move into an obstacle (a wall), so every update
stays Eq. 1 on the restricted MDP; a UAV pushed out of the corridor is re-planned from where
it is (``sar_planner.goal_planner``), with a corridor from there.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError
from sar_core.grid import Cell


def corridor_mask(
    shape: tuple[int, int, int], start: Cell, goal: Cell, margin_cells: float
) -> npt.NDArray[np.bool_]:
    """bool [nx, ny, nz]: True for the columns whose centre is at most ``margin_cells`` cells
    (horizontally) from the segment between the columns of ``start`` and ``goal``; every
    height of such a column is inside. ``margin_cells`` must be a finite number >= 0."""
    if not (np.isfinite(margin_cells) and margin_cells >= 0.0):
        raise ConfigError("margin_cells", margin_cells, "a finite number of cells >= 0")
    nx, ny, nz = shape
    a = np.asarray(start[:2], dtype=np.float64)
    b = np.asarray(goal[:2], dtype=np.float64)
    i, j = np.meshgrid(np.arange(nx, dtype=np.float64), np.arange(ny, dtype=np.float64), indexing="ij")
    d = b - a
    length2 = float(d @ d)
    # Parameter of the nearest point of the segment, clamped to its ends.
    along = (i - a[0]) * d[0] + (j - a[1]) * d[1]
    t = np.zeros_like(i) if length2 == 0.0 else np.clip(along / length2, 0.0, 1.0)
    dist2 = (i - a[0] - t * d[0]) ** 2 + (j - a[1] - t * d[1]) ** 2
    columns = dist2 <= margin_cells * margin_cells
    return np.repeat(columns[:, :, None], nz, axis=2)
