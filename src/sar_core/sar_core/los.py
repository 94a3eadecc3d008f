"""Line of sight from geometry: does the straight ray from the base-station antenna reach a point?

The ray is traversed cell by cell with an exact 3-D DDA (Amanatides & Woo, 1987): every cell
whose interior the segment crosses is visited once, in order. The ray is blocked if any visited
cell is solid, except the first (the antenna's own cell) and the last (the cell of the point
itself, whose own solidity is not an obstruction of the path to it). Outside the grid volume:

* below z = 0 counts as solid (under the region's datum);
* above the ceiling a column counts as solid if its top cell is solid, because obstacles and
  terrain that fill the top layer reach above the maximum altitude (world model contract).

Inputs are plain arrays: ``occupied`` bool [nx, ny, nz], the cell size in metres, and ENU
positions in metres with the origin at the south-west ground corner (see ``sar_core.grid``).

The numba kernels are in ``sar_core._los_kernels``, imported on the first call (numba is a
heavy import that most importers of this module never need).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError


def _check(occupied: npt.ArrayLike, cell_size_m: float, position_m: npt.ArrayLike, name: str):
    occ = np.ascontiguousarray(occupied, dtype=np.bool_)
    if occ.ndim != 3 or 0 in occ.shape:
        raise ConfigError("occupied", list(occ.shape), "a non-empty bool array [nx, ny, nz]")
    if not (math.isfinite(cell_size_m) and cell_size_m > 0):
        raise ConfigError("cell_size_m", cell_size_m, "a finite number > 0")
    p = np.asarray(position_m, dtype=np.float64)
    nx, ny, _ = occ.shape
    if (
        p.shape != (3,) or not np.all(np.isfinite(p))
        or not (0.0 <= p[0] < nx * cell_size_m and 0.0 <= p[1] < ny * cell_size_m)
    ):
        raise ConfigError(
            name, p.tolist(),
            f"finite [x, y, z] with x in [0, {nx * cell_size_m}) and y in [0, {ny * cell_size_m}) metres",
        )
    return occ, p


def los_map(
    occupied: npt.ArrayLike, cell_size_m: float, bs_position_m: npt.ArrayLike
) -> npt.NDArray[np.bool_]:
    """LoS from the antenna at ``bs_position_m`` to the centre of every cell, bool [nx, ny, nz].

    Solid cells are False. The antenna may be above the grid ceiling.
    """
    from sar_core import _los_kernels

    occ, bs = _check(occupied, cell_size_m, bs_position_m, "bs_position_m")
    return _los_kernels._los_grid(occ, float(cell_size_m), float(bs[0]), float(bs[1]), float(bs[2]))


def has_line_of_sight(
    occupied: npt.ArrayLike, cell_size_m: float, start_m: npt.ArrayLike, end_m: npt.ArrayLike
) -> bool:
    """True if the segment from ``start_m`` to ``end_m`` crosses no solid cell (end cells excluded)."""
    from sar_core import _los_kernels

    occ, a = _check(occupied, cell_size_m, start_m, "start_m")
    _, b = _check(occ, cell_size_m, end_m, "end_m")
    return bool(_los_kernels._segment_clear(occ, float(cell_size_m), a[0], a[1], a[2], b[0], b[1], b[2]))


def los_points(
    occupied: npt.ArrayLike, cell_size_m: float, bs_position_m: npt.ArrayLike, points_m: npt.ArrayLike
) -> npt.NDArray[np.bool_]:
    """LoS from the antenna to each point [n, 3] (inside the grid's horizontal extent), bool [n].

    The same ray walk as ``los_map`` (the point's own cell does not count); a ray whose two ends
    both lie above the highest solid cell is clear without walking it.
    """
    from sar_core import _los_kernels

    occ, bs = _check(occupied, cell_size_m, bs_position_m, "bs_position_m")
    pts = np.ascontiguousarray(points_m, dtype=np.float64).reshape(-1, 3)
    solid_k = np.flatnonzero(occ.any(axis=(0, 1)))
    top_m = (solid_k[-1] + 1) * float(cell_size_m) if solid_k.size else -1.0
    return _los_kernels._los_points(
        occ, float(cell_size_m), float(bs[0]), float(bs[1]), float(bs[2]), pts, float(top_m)
    )


# Below this many segments the threads of a parallel loop cost more than the rays (~15 ms a call).
PARALLEL_MIN_SEGMENTS = 200_000


def los_segments(
    occupied: npt.ArrayLike, cell_size_m: float, starts_m: npt.ArrayLike, ends_m: npt.ArrayLike
) -> npt.NDArray[np.bool_]:
    """``has_line_of_sight`` of many segments at once: starts and ends [n, 3] in metres, bool [n].

    Every end must lie inside the grid's horizontal extent (not checked per point, for speed:
    the caller builds them from cell indices).
    """
    from sar_core import _los_kernels

    occ = np.ascontiguousarray(occupied, dtype=np.bool_)
    a = np.ascontiguousarray(starts_m, dtype=np.float64).reshape(-1, 3)
    b = np.ascontiguousarray(ends_m, dtype=np.float64).reshape(-1, 3)
    if a.shape != b.shape:
        raise ConfigError("ends_m", list(b.shape), f"an array of the starts' shape {list(a.shape)}")
    if not (math.isfinite(cell_size_m) and cell_size_m > 0):
        raise ConfigError("cell_size_m", cell_size_m, "a finite number > 0")
    parallel = len(a) >= PARALLEL_MIN_SEGMENTS
    walk = _los_kernels._los_segments if parallel else _los_kernels._los_segments_serial
    return walk(occ, float(cell_size_m), a, b)
