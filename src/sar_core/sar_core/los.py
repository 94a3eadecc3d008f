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
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError


@numba.njit(cache=True)
def _blocked(occ: npt.NDArray[np.bool_], i: int, j: int, k: int) -> bool:
    nz = occ.shape[2]
    if k < 0:
        return True
    if k >= nz:
        return occ[i, j, nz - 1]
    return occ[i, j, k]


@numba.njit(cache=True)
def _segment_clear(
    occ: npt.NDArray[np.bool_], cell: float,
    x0: float, y0: float, z0: float, x1: float, y1: float, z1: float,
) -> bool:
    nx, ny = occ.shape[0], occ.shape[1]
    p0 = (x0 / cell, y0 / cell, z0 / cell)
    p1 = (x1 / cell, y1 / cell, z1 / cell)
    idx = np.empty(3, np.int64)
    remaining = np.empty(3, np.int64)
    step = np.empty(3, np.int64)
    t_max = np.empty(3, np.float64)
    t_delta = np.empty(3, np.float64)
    for a in range(3):
        start = int(math.floor(p0[a]))
        end = int(math.floor(p1[a]))
        d = p1[a] - p0[a]
        idx[a] = start
        remaining[a] = abs(end - start)
        if end > start:
            step[a] = 1
            t_max[a] = (start + 1.0 - p0[a]) / d
            t_delta[a] = 1.0 / d
        elif end < start:
            step[a] = -1
            t_max[a] = (p0[a] - start) / -d
            t_delta[a] = -1.0 / d
        else:
            step[a] = 0
            t_max[a] = np.inf
            t_delta[a] = np.inf
    total = remaining[0] + remaining[1] + remaining[2]
    for n in range(total):
        # Advance along the axis whose next cell boundary the ray meets first; an axis
        # that has reached the end cell's index never steps again, so the walk ends there.
        axis = -1
        best = np.inf
        for a in range(3):
            if remaining[a] > 0 and (axis < 0 or t_max[a] < best):
                axis = a
                best = t_max[a]
        idx[axis] += step[axis]
        t_max[axis] += t_delta[axis]
        remaining[axis] -= 1
        if n == total - 1:
            break  # the end cell itself
        i = min(max(idx[0], 0), nx - 1)
        j = min(max(idx[1], 0), ny - 1)
        if _blocked(occ, i, j, idx[2]):
            return False
    return True


@numba.njit(cache=True, parallel=True)
def _los_grid(
    occ: npt.NDArray[np.bool_], cell: float, bx: float, by: float, bz: float
) -> npt.NDArray[np.bool_]:
    nx, ny, nz = occ.shape
    out = np.zeros((nx, ny, nz), np.bool_)
    for i in numba.prange(nx):
        for j in range(ny):
            for k in range(nz):
                if occ[i, j, k]:
                    continue
                out[i, j, k] = _segment_clear(
                    occ, cell, bx, by, bz, (i + 0.5) * cell, (j + 0.5) * cell, (k + 0.5) * cell
                )
    return out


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
    occ, bs = _check(occupied, cell_size_m, bs_position_m, "bs_position_m")
    return _los_grid(occ, float(cell_size_m), float(bs[0]), float(bs[1]), float(bs[2]))


def has_line_of_sight(
    occupied: npt.ArrayLike, cell_size_m: float, start_m: npt.ArrayLike, end_m: npt.ArrayLike
) -> bool:
    """True if the segment from ``start_m`` to ``end_m`` crosses no solid cell (end cells excluded)."""
    occ, a = _check(occupied, cell_size_m, start_m, "start_m")
    _, b = _check(occ, cell_size_m, end_m, "end_m")
    return bool(_segment_clear(occ, float(cell_size_m), a[0], a[1], a[2], b[0], b[1], b[2]))


@numba.njit(cache=True, parallel=True)
def _los_points(
    occ: npt.NDArray[np.bool_], cell: float, bx: float, by: float, bz: float,
    points: npt.NDArray[np.float64], top_m: float,
) -> npt.NDArray[np.bool_]:
    out = np.empty(points.shape[0], np.bool_)
    for n in numba.prange(points.shape[0]):
        px, py, pz = points[n, 0], points[n, 1], points[n, 2]
        # A straight segment whose two ends lie above every solid cell stays above them.
        if min(bz, pz) > top_m:
            out[n] = True
        else:
            out[n] = _segment_clear(occ, cell, bx, by, bz, px, py, pz)
    return out


def los_points(
    occupied: npt.ArrayLike, cell_size_m: float, bs_position_m: npt.ArrayLike, points_m: npt.ArrayLike
) -> npt.NDArray[np.bool_]:
    """LoS from the antenna to each point [n, 3] (inside the grid's horizontal extent), bool [n].

    The same ray walk as ``los_map`` (the point's own cell does not count); a ray whose two ends
    both lie above the highest solid cell is clear without walking it.
    """
    occ, bs = _check(occupied, cell_size_m, bs_position_m, "bs_position_m")
    pts = np.ascontiguousarray(points_m, dtype=np.float64).reshape(-1, 3)
    solid_k = np.flatnonzero(occ.any(axis=(0, 1)))
    top_m = (solid_k[-1] + 1) * float(cell_size_m) if solid_k.size else -1.0
    return _los_points(occ, float(cell_size_m), float(bs[0]), float(bs[1]), float(bs[2]), pts, float(top_m))


@numba.njit(cache=True, parallel=True)
def _los_segments(
    occ: npt.NDArray[np.bool_], cell: float, starts: npt.NDArray[np.float64], ends: npt.NDArray[np.float64],
) -> npt.NDArray[np.bool_]:
    out = np.empty(starts.shape[0], np.bool_)
    for n in numba.prange(starts.shape[0]):
        out[n] = _segment_clear(
            occ, cell, starts[n, 0], starts[n, 1], starts[n, 2], ends[n, 0], ends[n, 1], ends[n, 2]
        )
    return out


@numba.njit(cache=True)
def _los_segments_serial(
    occ: npt.NDArray[np.bool_], cell: float, starts: npt.NDArray[np.float64], ends: npt.NDArray[np.float64],
) -> npt.NDArray[np.bool_]:
    out = np.empty(starts.shape[0], np.bool_)
    for n in range(starts.shape[0]):
        out[n] = _segment_clear(
            occ, cell, starts[n, 0], starts[n, 1], starts[n, 2], ends[n, 0], ends[n, 1], ends[n, 2]
        )
    return out


# Below this many segments the threads of a parallel loop cost more than the rays (~15 ms a call).
PARALLEL_MIN_SEGMENTS = 200_000


def los_segments(
    occupied: npt.ArrayLike, cell_size_m: float, starts_m: npt.ArrayLike, ends_m: npt.ArrayLike
) -> npt.NDArray[np.bool_]:
    """``has_line_of_sight`` of many segments at once: starts and ends [n, 3] in metres, bool [n].

    Every end must lie inside the grid's horizontal extent (not checked per point, for speed:
    the caller builds them from cell indices).
    """
    occ = np.ascontiguousarray(occupied, dtype=np.bool_)
    a = np.ascontiguousarray(starts_m, dtype=np.float64).reshape(-1, 3)
    b = np.ascontiguousarray(ends_m, dtype=np.float64).reshape(-1, 3)
    if a.shape != b.shape:
        raise ConfigError("ends_m", list(b.shape), f"an array of the starts' shape {list(a.shape)}")
    if not (math.isfinite(cell_size_m) and cell_size_m > 0):
        raise ConfigError("cell_size_m", cell_size_m, "a finite number > 0")
    walk = _los_segments if len(a) >= PARALLEL_MIN_SEGMENTS else _los_segments_serial
    return walk(occ, float(cell_size_m), a, b)
