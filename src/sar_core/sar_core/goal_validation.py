"""Whether a goal position can be flown to: inside the region, in a free cell, reachable.

Pure (no rclpy). The strategic agent refuses a goal for which this raises, and the arbiter
applies the same check, so both nodes agree on every goal without talking about it. The
checks of the message itself (frame, NaN) are ``sar_ros.encoding.pose_refusal_reason``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError
from sar_core.grid import Cell
from sar_core.world import World


def goal_cell(world: World, reachable: npt.NDArray[np.bool_], position_m: npt.ArrayLike) -> Cell:
    """The cell of a goal position (ENU ``map``, metres), or ConfigError saying why not.

    Args:
        world: the mission world.
        reachable: bool [nx, ny, nz], the free cells reachable from take-off
            (``sar_core.reachability.reachable_mask`` with the agents' connectivity).
        position_m: (3,) goal position.

    Raises:
        ConfigError: the position is not finite, lies outside the region, inside an occupied
            cell (terrain or obstacle), or in a free cell that cannot be reached from take-off.
    """
    p = np.asarray(position_m, dtype=np.float64)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ConfigError("goal.position", p.tolist(), "finite x, y, z in metres (no NaN or inf)")
    if not world.grid.contains_position(p):
        c = world.config
        bounds = f"x in [0, {c.size_x_m}), y in [0, {c.size_y_m}), z in [0, {c.max_altitude_m}) m"
        raise ConfigError("goal.position", p.tolist(), "inside the region: " + bounds)
    cell = world.grid.cell_of(p)
    if world.occupied[cell]:
        raise ConfigError(
            "goal.position", p.tolist(), f"a free cell (cell {list(cell)} is inside terrain or an obstacle)"
        )
    if not reachable[cell]:
        raise ConfigError(
            "goal.position", p.tolist(),
            f"a cell reachable from take-off (cell {list(cell)} is free but enclosed by obstacles)",
        )
    return cell
