"""The 3D cell grid of the mission region, in the ENU ``map`` frame (REP 103).

The origin is the south-west ground corner of the region: x points east, y north, z up,
all in metres. Cell ``(i, j, k)`` spans ``[i*c, (i+1)*c) x [j*c, (j+1)*c) x [k*c, (k+1)*c)``
for the cell size ``c``; its centre is the representative point used by every model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError
from sar_core.params import check_fields, spec

Cell = tuple[int, int, int]


@dataclass(frozen=True)
class GridConfig:
    """Size and resolution of the mission region."""

    size_x_m: float = spec(
        1000.0, "East-west extent of the region", "m",
        min_value=0.0, min_exclusive=True, max_value=100000.0,
    )
    size_y_m: float = spec(
        1000.0, "North-south extent of the region", "m",
        min_value=0.0, min_exclusive=True, max_value=100000.0,
    )
    max_altitude_m: float = spec(
        100.0, "Ceiling of the flyable volume above the region's datum (z = 0)", "m",
        min_value=0.0, min_exclusive=True, max_value=10000.0,
    )
    cell_size_m: float = spec(
        10.0, "Edge length of one cubic grid cell", "m",
        min_value=0.0, min_exclusive=True, max_value=1000.0,
    )

    def __post_init__(self) -> None:
        check_fields(self, "world.")
        for name in ("size_x_m", "size_y_m", "max_altitude_m"):
            cells = getattr(self, name) / self.cell_size_m
            if abs(cells - round(cells)) > 1e-9 or round(cells) < 1:
                raise ConfigError(
                    f"world.{name}", getattr(self, name),
                    f"a positive whole multiple of world.cell_size_m ({self.cell_size_m} m)",
                )


@dataclass(frozen=True)
class Grid:
    """Index arithmetic of a ``GridConfig``: shapes, cell centres, metres <-> cells."""

    config: GridConfig

    @property
    def cell_size_m(self) -> float:
        return self.config.cell_size_m

    @property
    def shape(self) -> tuple[int, int, int]:
        """(nx, ny, nz): number of cells along x (east), y (north) and z (up)."""
        c = self.config.cell_size_m
        return (
            round(self.config.size_x_m / c),
            round(self.config.size_y_m / c),
            round(self.config.max_altitude_m / c),
        )

    @property
    def n_cells(self) -> int:
        nx, ny, nz = self.shape
        return nx * ny * nz

    def contains_cell(self, cell: Cell) -> bool:
        return all(0 <= int(c) < n for c, n in zip(cell, self.shape, strict=True))

    def contains_position(self, position_m: npt.ArrayLike) -> bool:
        """True if a finite ENU position lies inside the region's volume."""
        p = np.asarray(position_m, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            return False
        hi = (self.config.size_x_m, self.config.size_y_m, self.config.max_altitude_m)
        return bool(all(0.0 <= p[d] < hi[d] for d in range(3)))

    def cell_center_m(self, cell: Cell) -> npt.NDArray[np.float64]:
        """ENU position of the centre of ``cell``, metres."""
        return (np.asarray(cell, dtype=float) + 0.5) * self.cell_size_m

    def cell_of(self, position_m: npt.ArrayLike) -> Cell:
        """The cell that holds an ENU position. Raises ConfigError outside the region."""
        p = np.asarray(position_m, dtype=float)
        if not self.contains_position(p):
            hi = (self.config.size_x_m, self.config.size_y_m, self.config.max_altitude_m)
            raise ConfigError(
                "position_m", p.tolist(),
                f"finite x in [0, {hi[0]}), y in [0, {hi[1]}), z in [0, {hi[2]}) metres",
            )
        i, j, k = (int(math.floor(v / self.cell_size_m)) for v in p)
        nx, ny, nz = self.shape
        return (min(i, nx - 1), min(j, ny - 1), min(k, nz - 1))

    def flat_index(self, cell: Cell) -> int:
        """Row-major (C order) index of ``cell`` into a flattened [nx, ny, nz] array."""
        nx, ny, nz = self.shape
        i, j, k = cell
        return (int(i) * ny + int(j)) * nz + int(k)

    def cell_of_index(self, index: int) -> Cell:
        nx, ny, nz = self.shape
        i, rest = divmod(int(index), ny * nz)
        j, k = divmod(rest, nz)
        return (i, j, k)

    def centers_m(self) -> npt.NDArray[np.float64]:
        """Cell centres as an array of shape [nx, ny, nz, 3], metres."""
        nx, ny, nz = self.shape
        c = self.cell_size_m
        x = (np.arange(nx) + 0.5) * c
        y = (np.arange(ny) + 0.5) * c
        z = (np.arange(nz) + 0.5) * c
        return np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1)
