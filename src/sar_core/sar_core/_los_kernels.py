"""The numba kernels of ``sar_core.los``: the DDA ray walk and its grid, point and segment loops.

Private: call them through ``sar_core.los``, which checks the inputs. They live in a module of
their own because importing numba costs about 0.4 CPU-s per process, and many importers of
``sar_core.los`` (through ``radio_map`` and ``network_map``: the simulator node, the
``sar-uav`` command line) never walk a ray; ``sar_core.los`` imports this module on its first
call. The kernels call one another, so they stay together here.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt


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
