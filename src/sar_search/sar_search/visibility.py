"""What a downward camera sees: search stations, footprints and line of sight to the ground.

* **Target point** of a column: the centre of its lowest free cell, where a person on the
  ground (or on a roof) would be. A column solid up to the ceiling has none.
* **Footprint**: a nadir camera at height ``h`` above the surface of a column sees it when the
  horizontal distance is at most ``h * tan(fov / 2)`` (a disc whose diameter is the swath across
  the track, so that it does not depend on the heading) and ``h`` is at most
  ``sensor.max_height_agl_m`` (above that a person spans too few pixels to be detected).
* **Line of sight**: the segment from the camera cell's centre to the target point crosses no
  solid cell (``sar_core.los``, the exact 3-D DDA of the radio model).
* **Station** of a column: the cell from which the plans search it, the free cell of the column
  at ``height_agl_m`` above its terrain (the lowest free one above that when an obstacle stands
  taller, the ceiling cell when the terrain is too high), kept only when the UAVs can reach it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from sar_core.errors import ConfigError
from sar_core.los import los_segments
from sar_core.world import World

NO_STATION = -1


@dataclass(frozen=True)
class SensorConfig:
    """A downward (nadir) camera used to search.

    The defaults are the thermal camera of the DJI Matrice 30T, a quadcopter that SAR teams fly:
    640 x 512 px, 61 deg diagonal FOV, hence 2 atan(tan(30.5 deg) * 640 / 819.6) = 49.4 deg
    horizontal FOV (DJI, "Matrice 30 Series Specs", Thermal Camera). At 50 m above ground its
    swath is 46 m and a pixel 7 cm, so a person (about 0.5 m across) spans 7 pixels, and still
    3.5 at 100 m: about the 1.5 line pairs that Johnson's criteria ask for detection.

    Attributes:
        fov_deg: horizontal field of view across the track, degrees in (0, 170).
        height_agl_m: search height above the ground (or roof) below, m > 0.
        overlap: share of the swath that neighbouring lanes overlap, in [0, 0.9].
        max_height_agl_m: highest camera height above a column at which it is still seen, m;
            None = twice ``height_agl_m``.
    """

    fov_deg: float = 49.4
    height_agl_m: float = 50.0
    overlap: float = 0.2
    max_height_agl_m: float | None = None

    def __post_init__(self) -> None:
        checks = (
            ("fov_deg", self.fov_deg, 0.0, 170.0, "a number of degrees in (0, 170)"),
            ("height_agl_m", self.height_agl_m, 0.0, 10000.0, "a number of metres in (0, 10000]"),
        )
        for name, value, lo, hi, accepted in checks:
            if not _real(value) or not lo < value <= hi:
                raise ConfigError(f"sensor.{name}", value, accepted)
        if not _real(self.overlap) or not 0.0 <= self.overlap <= 0.9:
            raise ConfigError("sensor.overlap", self.overlap, "a share in [0, 0.9]")
        top = self.max_height_agl_m
        if top is not None and (not _real(top) or top < self.height_agl_m):
            raise ConfigError("sensor.max_height_agl_m", top,
                              f"a number of metres >= sensor.height_agl_m ({self.height_agl_m}), or None")

    @property
    def half_width_m(self) -> float:
        """Footprint radius at the search height: half the swath, m."""
        return self.height_agl_m * math.tan(math.radians(self.fov_deg) / 2.0)

    @property
    def lane_spacing_m(self) -> float:
        """Distance between neighbouring lanes: the swath less the overlap, m."""
        return 2.0 * self.half_width_m * (1.0 - self.overlap)

    @property
    def top_m(self) -> float:
        """Highest camera height above a column at which the column is seen, m."""
        return 2.0 * self.height_agl_m if self.max_height_agl_m is None else float(self.max_height_agl_m)


def _real(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def solid(world: World) -> npt.NDArray[np.bool_]:
    """bool [nx, ny, nz]: terrain and obstacles, what blocks a view (the air outside the flight
    band, which ``occupied`` also holds where the world has a band, does not)."""
    return np.asarray(getattr(world, "solid", world.occupied), dtype=bool)


def lowest_free_k(world: World) -> npt.NDArray[np.int64]:
    """int [nx, ny]: index of the lowest non-solid cell of each column, -1 where it is solid to the top."""
    free = ~solid(world)
    k = np.argmax(free, axis=2)
    return np.where(free.any(axis=2), k, -1)


def surface_m(world: World) -> npt.NDArray[np.float64]:
    """float [nx, ny]: height of the top of the solid part of each column (terrain or roof), m."""
    obstacle = world.obstacle_height_m if world.obstacle_height_m is not None else 0.0
    return np.asarray(world.ground_height_m + obstacle, dtype=np.float64)


def station_k(
    world: World, sensor: SensorConfig, reachable: npt.NDArray[np.bool_],
    outage: npt.NDArray[np.bool_] | None = None, max_climb_m: float = 20.0,
) -> npt.NDArray[np.int32]:
    """int32 [nx, ny]: the station cell's k of every column, NO_STATION where it has none.

    ``reachable`` is bool [nx, ny, nz], the cells the team can fly to. With ``outage`` (bool
    [nx, ny, nz]) a column whose cell at the search height is in a coverage hole takes the
    lowest covered cell at most ``max_climb_m`` above it that still sees the column (camera
    at most ``sensor.top_m`` above its surface): a wider footprint, and the link kept. The
    climb is bounded because every climb is flown twice, up and down again.
    """
    nz = world.shape[2]
    c = world.grid.cell_size_m
    surface = surface_m(world)
    # The search height is kept above the terrain, not above each roof: flying over an obstacle
    # lower than the search height needs no climb, and its roof is still seen from nearer.
    terrain = np.asarray(world.ground_height_m, dtype=np.float64)
    wanted = np.clip(np.floor((terrain + sensor.height_agl_m) / c).astype(np.int64), 0, nz - 1)
    ks = np.arange(nz)[None, None, :]
    # Columns are solid from the bottom up, so no free cell lies below a solid wanted cell.
    ok = reachable & (ks >= wanted[:, :, None])
    k = np.where(ok.any(axis=2), np.argmax(ok, axis=2), NO_STATION)
    if outage is not None:
        height = (ks + 0.5) * c - surface[:, :, None]
        covered = ok & ~outage & (height <= sensor.top_m) & (ks <= k[:, :, None] + max_climb_m / c)
        k = np.where(covered.any(axis=2), np.argmax(covered, axis=2), k)
    return k.astype(np.int32)


@functools.lru_cache(maxsize=4)
def _ground_of(world: World) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    # Worlds are immutable and hash by identity, so their ground is computed once per world.
    return lowest_free_k(world), surface_m(world), np.ascontiguousarray(solid(world))


def seen_from(
    world: World, sensor: SensorConfig, cells: npt.ArrayLike, chunk: int = 200_000,
) -> npt.NDArray[np.bool_]:
    """bool [nx, ny]: columns seen from at least one camera cell of ``cells`` [n, 3].

    Vectorised over (camera, column) pairs within the widest footprint; rays go in chunks of
    ``chunk`` pairs so that memory stays bounded.
    """
    nx, ny, _ = world.shape
    seen = np.zeros((nx, ny), dtype=bool)
    cams = np.unique(np.asarray(cells, dtype=np.int64).reshape(-1, 3), axis=0)
    if cams.size == 0:
        return seen
    c = world.grid.cell_size_m
    tan_half = math.tan(math.radians(sensor.fov_deg) / 2.0)
    reach = int(math.ceil(sensor.top_m * tan_half / c))
    di, dj = np.meshgrid(np.arange(-reach, reach + 1), np.arange(-reach, reach + 1), indexing="ij")
    offsets = np.stack([di.ravel(), dj.ravel()], axis=1)
    offsets = offsets[np.hypot(offsets[:, 0], offsets[:, 1]) * c <= sensor.top_m * tan_half + 1e-9]
    k_low, surface, blocking = _ground_of(world)
    per_chunk = max(1, chunk // len(offsets))
    for start in range(0, len(cams), per_chunk):
        cam = cams[start:start + per_chunk]
        ti = (cam[:, None, 0] + offsets[None, :, 0]).ravel()
        tj = (cam[:, None, 1] + offsets[None, :, 1]).ravel()
        src = np.repeat(cam, len(offsets), axis=0)
        inside = (ti >= 0) & (ti < nx) & (tj >= 0) & (tj < ny)
        ti, tj, src = ti[inside], tj[inside], src[inside]
        keep = (k_low[ti, tj] >= 0) & ~seen[ti, tj]
        ti, tj, src = ti[keep], tj[keep], src[keep]
        cam_z = (src[:, 2] + 0.5) * c
        height = cam_z - surface[ti, tj]
        dist = np.hypot(ti - src[:, 0], tj - src[:, 1]) * c
        keep = (height > 0.0) & (height <= sensor.top_m) & (dist <= height * tan_half + 1e-9)
        ti, tj, src = ti[keep], tj[keep], src[keep]
        if ti.size == 0:
            continue
        starts = (src + 0.5) * c
        ends = (np.stack([ti, tj, k_low[ti, tj]], axis=1) + 0.5) * c
        clear = los_segments(blocking, c, starts, ends)
        seen[ti[clear], tj[clear]] = True
    return seen


def seen_columns(
    world: World, sensor: SensorConfig, track_cells: Sequence[tuple[int, int, int]],
) -> npt.NDArray[np.bool_]:
    """bool [nx, ny]: columns seen from the cells a UAV actually flew (footprint and line of sight)."""
    cells = np.asarray(list(track_cells), dtype=np.int64).reshape(-1, 3)
    bad = (cells < 0).any(axis=1) | (cells >= np.asarray(world.shape)).any(axis=1)
    if bad.any():
        raise ConfigError("track_cells", cells[bad][0].tolist(),
                          f"cells (i, j, k) inside the grid {list(world.shape)}")
    return seen_from(world, sensor, cells)
