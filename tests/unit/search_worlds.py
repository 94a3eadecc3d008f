"""Hand-made flat worlds and helpers for the search-planning unit tests (no ROS)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sar_core.grid import Grid
from sar_core.world import World, WorldConfig

from sar_search import SensorConfig

CELL_M = 10.0
# Footprint radius 25 m at the station (k = 2, centre 25 m above the ground), lanes 40 m apart.
SENSOR = SensorConfig(fov_deg=90.0, height_agl_m=20.0, overlap=0.0)


def flat_world(
    nx: int = 40, ny: int = 30, nz: int = 6, walls: dict[tuple[int, int], int] | None = None,
) -> World:
    """A flat world of ``nx`` x ``ny`` columns; ``walls`` maps a column to its solid height in cells."""
    occupied = np.zeros((nx, ny, nz), dtype=bool)
    obstacle = np.zeros((nx, ny))
    for (i, j), k in (walls or {}).items():
        occupied[i, j, :k] = True
        obstacle[i, j] = k * CELL_M
    config = WorldConfig(size_x_m=CELL_M * nx, size_y_m=CELL_M * ny, max_altitude_m=CELL_M * nz,
                         cell_size_m=CELL_M, takeoff_xy_m=[5.0, 5.0], bs_xy_m=[5.0, 5.0])
    return World(config=config, grid=Grid(config.grid_config), ground_height_m=np.zeros((nx, ny)),
                 occupied=occupied, takeoff_cell=(0, 0, 0), bs_position_m=np.array([5.0, 5.0, 60.0]),
                 obstacle_height_m=obstacle)


@dataclass
class HandRadio:
    """A radio map stand-in: only the outage mask, which is all the planner reads."""

    mask: np.ndarray

    def outage_mask(self) -> np.ndarray:
        return self.mask
