"""The search's coverage as occupancy values, one per ground column (no rclpy).

``nav_msgs/OccupancyGrid`` holds int8 values in row-major order with x fastest
(``data[j * nx + i]``). The search publishes on ``search/coverage``:

* ``SEEN`` (0): searchable and seen from where a UAV flew;
* ``UNSEEN`` (100): searchable, not seen yet;
* ``NO_FAILSAFE`` (50): searchable, not seen yet, and not seeable without an outage stretch longer
  than the link-loss timeout (``SearchPlan.unsearchable_without_failsafe``);
* ``OUTSIDE`` (-1, "unknown"): outside the area, or no camera in the flight volume can see it.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

SEEN, UNSEEN, NO_FAILSAFE, OUTSIDE = 0, 100, 50, -1


def coverage_values(
    searchable: npt.NDArray[np.bool_], no_failsafe: npt.NDArray[np.bool_], seen: npt.NDArray[np.bool_]
) -> npt.NDArray[np.int8]:
    """int8 [nx * ny], x fastest, from the (nx, ny) masks."""
    values = np.full(searchable.shape, OUTSIDE, dtype=np.int8)
    values[searchable] = UNSEEN
    values[searchable & no_failsafe] = NO_FAILSAFE
    values[searchable & seen] = SEEN
    return values.T.ravel()


def coverage_masks(
    values: npt.ArrayLike, shape_xy: tuple[int, int]
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """(searchable, seen) (nx, ny) from ``coverage_values`` (the inverse a subscriber needs)."""
    grid = np.asarray(values, dtype=np.int8).reshape(shape_xy[1], shape_xy[0]).T
    return grid != OUTSIDE, grid == SEEN
