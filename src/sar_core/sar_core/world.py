"""The mission world: terrain, obstacle columns, take-off cell and base-station site on the grid.

Frame: ENU ``map`` (REP 103), metres, origin at the south-west ground corner of the region,
z = 0 at the lowest point of the terrain. A cell is solid (``occupied``) when its centre lies
below the terrain surface or below the top of an obstacle column standing on it (``solid``).

Flight band: a free cell is flyable when its centre lies between ``min_agl_m`` and
``max_agl_m`` above the ground of its column (and below the ceiling ``max_altitude_m``).
``occupied`` is what the planners, the rollouts and the sim's references avoid: solid, or
outside the band. The grid stays absolute (z above the datum) and the band is a mask on it,
so positions, rays and altitudes keep one meaning everywhere; docs/world.md gives the memory
cost of that choice. The radio's rays cross ``solid`` only: the air outside the band is air.

``build_world`` is a pure function of ``WorldConfig``: the same config gives a bit-identical
world (see ``world_hash``). The seed feeds two independent child generators
(``np.random.SeedSequence(seed).spawn(2)``), one for the terrain and one for the obstacles,
so that changing the obstacle density or heights leaves the terrain as it was.

A world may be geo-referenced (``origin_lat_deg``, ``origin_lon_deg``, ``origin_alt_m``, all
three or none): see ``sar_core.geo``. Unset, these fields are left out of ``world_hash``, so a
world without them keeps the hash it had before they existed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from sar_core.dem import geo_ground_m, is_geographic_dem, relative_ground_m
from sar_core.errors import ConfigError
from sar_core.grid import Cell, Grid, GridConfig
from sar_core.obstacles import place_obstacles
from sar_core.params import spec, to_flat
from sar_core.terrain import fractal_heightmap

if TYPE_CHECKING:
    from sar_core.geo import GeoOrigin

PREFIX = "world."
SEED_MAX = 2**32 - 1
ORIGIN_FIELDS = ("origin_lat_deg", "origin_lon_deg", "origin_alt_m")
BAND_KEYS = (PREFIX + "min_agl_m", PREFIX + "max_agl_m")


@dataclass(frozen=True)
class WorldConfig(GridConfig):
    """Everything that defines a world; the grid fields (size, altitude, cell) come from GridConfig.

    All fields are ROS parameters ``world.<name>``.
    """

    seed: int = spec(
        1, "Seed of the terrain and obstacle generators (independent child streams)",
        min_value=0, max_value=SEED_MAX,
    )
    terrain_relief_m: float = spec(
        20.0, "Max - min height of the fractal terrain (0 = flat); unused with a DEM", "m",
        min_value=0.0, max_value=10000.0,
    )
    terrain_roughness: float = spec(
        0.3, "Roughness of the fractal terrain: 0 smooth hills .. 1 jagged (1 - Hurst exponent)",
        min_value=0.0, max_value=1.0,
    )
    dem_path: str = spec(
        "", "Elevation grid: .npy [x, y] or ESRI .asc stretched onto the region, or a GeoTIFF (.tif) "
        "or matplotlib .npz (matplotlib:NAME for its sample data) resampled through the origin; "
        "empty = fractal terrain",
    )
    obstacle_density: float = spec(
        0.15, "Fraction of the ground columns (nx * ny) that carry an obstacle column",
        min_value=0.0, max_value=0.6,
    )
    obstacle_min_height_m: float = spec(
        10.0, "Lowest obstacle column above the ground", "m",
        min_value=0.0, min_exclusive=True, max_value=10000.0,
    )
    obstacle_max_height_m: float = spec(
        130.0, "Tallest obstacle column above the ground; above max_altitude_m it cannot be overflown", "m",
        min_value=0.0, min_exclusive=True, max_value=10000.0,
    )
    takeoff_xy_m: list[float] = spec(
        [50.0, 50.0], "Take-off point (x east, y north); its column carries no obstacle", "m",
        min_value=0.0, length=2,
    )
    bs_xy_m: list[float] = spec(
        [500.0, 500.0], "Base-station site (x east, y north); its column carries no obstacle", "m",
        min_value=0.0, length=2,
    )
    bs_antenna_height_m: float = spec(
        60.0, "Base-station antenna height above the ground at its site", "m",
        min_value=0.0, min_exclusive=True, max_value=1000.0,
    )
    origin_lat_deg: float | None = spec(
        None, "WGS84 latitude of the map origin (the region's south-west ground corner); "
        "unset = a world without geographic position", "deg",
        min_value=-90.0, max_value=90.0, optional_kind="float",
    )
    origin_lon_deg: float | None = spec(
        None, "WGS84 longitude of the map origin (the region's south-west ground corner)", "deg",
        min_value=-180.0, max_value=180.0, optional_kind="float",
    )
    origin_alt_m: float | None = spec(
        None, "Altitude above mean sea level of z = 0 (with a geographic DEM: at most its lowest "
        "ground in the region)", "m",
        min_value=-500.0, max_value=9000.0, optional_kind="float",
    )
    bs_lat_deg: float | None = spec(
        None, "WGS84 latitude of the base-station site, instead of bs_xy_m (needs the origin)", "deg",
        min_value=-90.0, max_value=90.0, optional_kind="float",
    )
    bs_lon_deg: float | None = spec(
        None, "WGS84 longitude of the base-station site, instead of bs_xy_m (needs the origin)", "deg",
        min_value=-180.0, max_value=180.0, optional_kind="float",
    )
    min_agl_m: float = spec(
        30.0, "Floor of the flight band above the local ground (terrain, not obstacles)", "m",
        min_value=0.0, max_value=10000.0,
    )
    max_agl_m: float = spec(
        120.0, "Top of the flight band above the local ground (EASA open category: 120 m)", "m",
        min_value=0.0, min_exclusive=True, max_value=10000.0,
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check_type(f, getattr(self, f.name))
        super().__post_init__()
        if self.obstacle_min_height_m > self.obstacle_max_height_m:
            raise ConfigError(
                PREFIX + "obstacle_max_height_m", self.obstacle_max_height_m,
                f"a number >= world.obstacle_min_height_m ({self.obstacle_min_height_m} m)",
            )
        if self.max_agl_m <= self.min_agl_m:
            raise ConfigError(
                PREFIX + "max_agl_m", self.max_agl_m, f"a number > world.min_agl_m ({self.min_agl_m} m)",
            )
        self._check_geo_fields()
        for name in ("takeoff_xy_m", "bs_xy_m"):
            x, y = getattr(self, name)
            if name == "bs_xy_m" and self.bs_lat_deg is not None:
                x, y = self.bs_site_xy_m
                name, shown = "bs_lat_deg", [self.bs_lat_deg, self.bs_lon_deg]
            else:
                object.__setattr__(self, name, [float(x), float(y)])
                shown = [float(x), float(y)]
            if not (0.0 <= x < self.size_x_m and 0.0 <= y < self.size_y_m):
                raise ConfigError(
                    PREFIX + name, shown,
                    f"x in [0, {self.size_x_m}) and y in [0, {self.size_y_m}) metres (inside the region)"
                    + (f"; this site is at ({x:.1f}, {y:.1f}) m" if name == "bs_lat_deg" else ""),
                )

    def _check_geo_fields(self) -> None:
        """The origin is all three fields or none; the site is one form; a geographic DEM needs the origin."""
        given = [name for name in ORIGIN_FIELDS if getattr(self, name) is not None]
        if given and len(given) < len(ORIGIN_FIELDS):
            missing = next(name for name in ORIGIN_FIELDS if name not in given)
            raise ConfigError(
                PREFIX + missing, None,
                "a finite number: world.origin_lat_deg, world.origin_lon_deg and world.origin_alt_m "
                f"are given together or not at all (given: {', '.join(PREFIX + n for n in given)})",
            )
        site = {"bs_lat_deg": self.bs_lat_deg, "bs_lon_deg": self.bs_lon_deg}
        if any(v is not None for v in site.values()):
            missing = [PREFIX + n for n, v in site.items() if v is None]
            if missing:
                raise ConfigError(missing[0], None, "a number: world.bs_lat_deg and world.bs_lon_deg "
                                  "are given together")
            if not given:
                raise ConfigError(PREFIX + "bs_lat_deg", self.bs_lat_deg,
                                  "unset in a world without world.origin_lat_deg/lon_deg/alt_m")
            if self.bs_xy_m != _default_of(WorldConfig, "bs_xy_m"):
                raise ConfigError(PREFIX + "bs_xy_m", self.bs_xy_m,
                                  "left out when world.bs_lat_deg/bs_lon_deg give the site (one form only)")
        if self.dem_path and is_geographic_dem(self.dem_path) and not given:
            raise ConfigError(PREFIX + "origin_lat_deg", None,
                              f"a latitude in [-90, 90] with origin_lon_deg and origin_alt_m: the DEM "
                              f"{self.dem_path!r} has geographic coordinates, so the world needs its origin")

    @property
    def origin(self) -> GeoOrigin | None:
        """The geographic origin of the map frame, or None for a world without one."""
        if self.origin_lat_deg is None:
            return None
        from sar_core.geo import GeoOrigin

        return GeoOrigin(self.origin_lat_deg, self.origin_lon_deg, self.origin_alt_m)  # type: ignore[arg-type]

    @property
    def bs_site_xy_m(self) -> list[float]:
        """The base-station site (x, y) in metres: bs_xy_m, or bs_lat_deg/bs_lon_deg through the origin."""
        origin = self.origin
        if self.bs_lat_deg is None or origin is None:
            return list(self.bs_xy_m)
        from sar_core.geo import to_map

        x, y = to_map(origin, self.bs_lon_deg, self.bs_lat_deg)
        return [float(x), float(y)]

    @property
    def grid_config(self) -> GridConfig:
        """The grid part of this config, as a plain GridConfig."""
        return GridConfig(**{f.name: getattr(self, f.name) for f in dataclasses.fields(GridConfig)})


def _default_of(cls: type, name: str) -> object:
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    return f.default if f.default is not dataclasses.MISSING else f.default_factory()


def _check_type(f: dataclasses.Field, value: object) -> None:
    """Refuse values of the wrong kind (text for a number, a fractional seed, ...)."""
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    name = PREFIX + f.name
    if f.metadata.get("optional"):
        if value is not None and not _is_real(value):
            raise ConfigError(name, value, "a finite number, or left out (unset)")
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(name, value, "a text (file path), empty for none")
    elif isinstance(default, bool) or isinstance(value, bool):
        raise ConfigError(name, value, "a number, not true/false")
    elif isinstance(default, int):
        if not isinstance(value, int):
            raise ConfigError(name, value, f"a whole number in [0, {SEED_MAX}]")
    elif isinstance(default, list):
        if not isinstance(value, (list, tuple)) or not all(_is_real(v) for v in value):
            raise ConfigError(name, value, f"a list of {len(default)} finite numbers")
    elif not _is_real(value):
        raise ConfigError(name, value, "a finite number")


def _is_real(value: object) -> bool:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        # An integer beyond the float range is not a usable coordinate.
        return False


@dataclass(frozen=True, eq=False)
class World:
    """A built world. Arrays are read-only; copy one to change it.

    Attributes:
        config: the config it was built from.
        grid: index arithmetic of its grid.
        ground_height_m: float64 [nx, ny], terrain surface height above z = 0 at each column centre, m.
        occupied: bool [nx, ny, nz], True = not flyable: solid, or outside the flight band.
        takeoff_cell: lowest flyable cell in the take-off column (the band's floor there).
        bs_position_m: float64 (3,), ENU position of the base-station antenna, m (may lie above
            the flyable ceiling when the ground there is high).
        obstacle_height_m: float64 [nx, ny], obstacle column height above the ground, 0 where
            there is none; None for a world assembled by hand.
        solid_mask: bool [nx, ny, nz], True = terrain or obstacle; None when it equals
            ``occupied`` (a world assembled by hand). Read it through ``solid``.
    """

    config: WorldConfig
    grid: Grid
    ground_height_m: npt.NDArray[np.float64]
    occupied: npt.NDArray[np.bool_]
    takeoff_cell: Cell
    bs_position_m: npt.NDArray[np.float64]
    obstacle_height_m: npt.NDArray[np.float64] | None = None
    solid_mask: npt.NDArray[np.bool_] | None = None

    @property
    def solid(self) -> npt.NDArray[np.bool_]:
        """bool [nx, ny, nz]: terrain and obstacles, what blocks a ray and what a UAV crashes into."""
        return self.occupied if self.solid_mask is None else self.solid_mask

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.grid.shape

    def is_free(self, cell: Cell) -> bool:
        """True if ``cell`` is inside the grid and not solid."""
        return self.grid.contains_cell(cell) and not bool(self.occupied[tuple(int(c) for c in cell)])


def column_of(grid: Grid, xy_m: list[float]) -> tuple[int, int]:
    """The (i, j) ground column holding a horizontal position."""
    i, j, _ = grid.cell_of((xy_m[0], xy_m[1], 0.0))
    return i, j


def solid_below(grid: Grid, top_m: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """bool [nx, ny, nz]: cells whose centre lies below the per-column height ``top_m`` [nx, ny]."""
    nz = grid.shape[2]
    centres_z_m = (np.arange(nz) + 0.5) * grid.cell_size_m
    return centres_z_m[None, None, :] < top_m[:, :, None]


def in_band(
    grid: Grid, ground_m: npt.NDArray[np.float64], min_agl_m: float, max_agl_m: float,
) -> npt.NDArray[np.bool_]:
    """bool [nx, ny, nz]: cells whose centre lies in [ground + min_agl_m, ground + max_agl_m]."""
    nz = grid.shape[2]
    agl_m = (np.arange(nz) + 0.5) * grid.cell_size_m - ground_m[:, :, None]
    return (agl_m >= min_agl_m) & (agl_m <= max_agl_m)


def build_world(config: WorldConfig) -> World:
    """Build the world of ``config``: deterministic and bit-identical for the same config.

    Raises ConfigError for an unusable DEM or when the flight band at the take-off point
    leaves no free cell below the ceiling.
    """
    grid = Grid(config.grid_config)
    nx, ny, _ = grid.shape
    terrain_seed, obstacle_seed = np.random.SeedSequence(config.seed).spawn(2)
    if config.dem_path and is_geographic_dem(config.dem_path):
        ground_m = geo_ground_m(config.dem_path, grid, config.origin)  # type: ignore[arg-type]
    elif config.dem_path:
        ground_m = relative_ground_m(config.dem_path, (nx, ny))
    else:
        ground_m = fractal_heightmap(
            (nx, ny), config.terrain_relief_m, config.terrain_roughness,
            np.random.default_rng(terrain_seed),
        )
    takeoff_ij = column_of(grid, config.takeoff_xy_m)
    bs_xy_m = config.bs_site_xy_m
    bs_ij = column_of(grid, bs_xy_m)
    obstacle_m = place_obstacles(
        (nx, ny), config.obstacle_density, config.obstacle_min_height_m,
        config.obstacle_max_height_m, (takeoff_ij, bs_ij), np.random.default_rng(obstacle_seed),
    )
    solid = solid_below(grid, ground_m + obstacle_m)
    occupied = solid | ~in_band(grid, ground_m, config.min_agl_m, config.max_agl_m)
    free_k = np.flatnonzero(~occupied[takeoff_ij])
    if free_k.size == 0:
        raise ConfigError(
            PREFIX + "takeoff_xy_m", config.takeoff_xy_m,
            f"a point whose ground + world.min_agl_m lies below world.max_altitude_m "
            f"({config.max_altitude_m} m); the ground there is {ground_m[takeoff_ij]:.1f} m",
        )
    bs_position_m = np.array([*bs_xy_m, ground_m[bs_ij] + config.bs_antenna_height_m])
    for array in (ground_m, occupied, solid, obstacle_m, bs_position_m):
        array.setflags(write=False)
    return World(
        config=config,
        grid=grid,
        ground_height_m=ground_m,
        occupied=occupied,
        takeoff_cell=(takeoff_ij[0], takeoff_ij[1], int(free_k[0])),
        bs_position_m=bs_position_m,
        obstacle_height_m=obstacle_m,
        solid_mask=solid,
    )


def world_hash(world: World) -> str:
    """sha256 hex digest of the world's config and of every array, bit for bit.

    Optional fields left unset are not part of it, so adding one keeps every existing hash.
    The band fields act only through ``occupied`` and ``takeoff_cell``, both hashed, so they are
    left out too: a band that leaves every cell as it was (the paper scenarios' 0-100 m) keeps
    the world's hash, its stored Q-tables and its cached radio maps. ``solid`` follows from the
    hashed ground and obstacle arrays.
    """
    digest = hashlib.sha256()
    flat = {
        key: value for key, value in to_flat(world.config, PREFIX).items()
        if value is not None and key not in BAND_KEYS
    }
    digest.update(json.dumps(flat, sort_keys=True).encode())
    digest.update(json.dumps([int(c) for c in world.takeoff_cell]).encode())
    arrays = {
        "ground_height_m": world.ground_height_m,
        "occupied": world.occupied,
        "bs_position_m": world.bs_position_m,
        "obstacle_height_m": world.obstacle_height_m,
    }
    for name, array in arrays.items():
        digest.update(name.encode())
        if array is not None:
            contiguous = np.ascontiguousarray(array)
            digest.update(f"{contiguous.dtype.str}{contiguous.shape}".encode())
            digest.update(contiguous.tobytes())
    return digest.hexdigest()
