"""World model: config validation, determinism, terrain solids, obstacle columns, take-off and BS."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.params import from_flat
from sar_core.world import World, WorldConfig, build_world, world_hash

SMALL = dict(size_x_m=200.0, size_y_m=200.0, max_altitude_m=50.0, cell_size_m=10.0, min_agl_m=0.0,
             takeoff_xy_m=[15.0, 15.0], bs_xy_m=[100.0, 100.0])


def arrays_of(world: World) -> list[np.ndarray]:
    return [world.ground_height_m, world.occupied, world.obstacle_height_m, world.bs_position_m]


def test_default_world_has_the_paper_region_and_contract_fields() -> None:
    world = build_world(WorldConfig())
    assert world.shape == (100, 100, 10)
    assert world.occupied.dtype == np.bool_ and world.occupied.shape == (100, 100, 10)
    assert world.ground_height_m.dtype == np.float64 and world.ground_height_m.shape == (100, 100)
    assert world.bs_position_m.shape == (3,)
    assert world.bs_position_m[:2].tolist() == [500.0, 500.0]
    assert world.bs_position_m[2] == world.ground_height_m[50, 50] + 60.0
    assert world.takeoff_cell[:2] == (5, 5)


def test_same_config_gives_a_bit_identical_world() -> None:
    first, second = build_world(WorldConfig(seed=7)), build_world(WorldConfig(seed=7))
    for a, b in zip(arrays_of(first), arrays_of(second), strict=True):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    assert first.takeoff_cell == second.takeoff_cell
    assert world_hash(first) == world_hash(second)
    assert len(world_hash(first)) == 64


def test_different_seed_gives_a_different_world() -> None:
    first, second = build_world(WorldConfig(seed=1)), build_world(WorldConfig(seed=2))
    assert not np.array_equal(first.ground_height_m, second.ground_height_m)
    assert not np.array_equal(first.occupied, second.occupied)
    assert world_hash(first) != world_hash(second)


def test_hash_covers_the_config() -> None:
    first = build_world(WorldConfig(**SMALL))
    # Same arrays, another antenna height: the world differs, so must the hash.
    second = build_world(WorldConfig(**{**SMALL, "bs_antenna_height_m": 61.0}))
    assert world_hash(first) != world_hash(second)


def test_density_change_keeps_the_terrain_and_only_adds_obstacles() -> None:
    low = build_world(WorldConfig(seed=3, obstacle_density=0.05))
    high = build_world(WorldConfig(seed=3, obstacle_density=0.30))
    assert low.ground_height_m.tobytes() == high.ground_height_m.tobytes()
    low_columns = low.obstacle_height_m > 0
    assert np.all(high.obstacle_height_m[low_columns] == low.obstacle_height_m[low_columns])


@pytest.mark.parametrize("density", [0.0, 0.05, 0.15, 0.3, 0.6])
def test_obstacle_column_count_follows_the_documented_rule(density: float) -> None:
    world = build_world(WorldConfig(obstacle_density=density))
    assert np.count_nonzero(world.obstacle_height_m) == math.floor(density * 100 * 100 + 0.5)


def test_obstacle_count_is_rounded_half_up_on_a_small_grid() -> None:
    # 20 x 20 = 400 columns: 0.05 * 400 = 20 exactly; 0.0513 * 400 = 20.52 -> 21.
    for density, count in ((0.05, 20), (0.0513, 21)):
        world = build_world(WorldConfig(**SMALL, obstacle_density=density))
        assert np.count_nonzero(world.obstacle_height_m) == count


def test_obstacle_heights_lie_in_range_and_some_overtop_the_ceiling() -> None:
    world = build_world(WorldConfig(obstacle_density=0.15))
    heights = world.obstacle_height_m[world.obstacle_height_m > 0]
    assert heights.min() >= 10.0 and heights.max() <= 130.0
    tops = world.ground_height_m + world.obstacle_height_m
    full_columns = np.all(world.occupied, axis=2)
    assert np.count_nonzero(tops >= 100.0) > 0
    # A column whose top reaches the ceiling is solid all the way up: it cannot be overflown.
    assert np.array_equal(full_columns, tops > 95.0)


def test_takeoff_and_base_station_columns_stay_free_at_the_highest_density() -> None:
    config = WorldConfig(obstacle_density=0.6, takeoff_xy_m=[55.0, 45.0], bs_xy_m=[505.0, 495.0])
    world = build_world(config)
    assert world.obstacle_height_m[5, 4] == 0.0 and world.obstacle_height_m[50, 49] == 0.0
    i, j, k = world.takeoff_cell
    assert (i, j) == (5, 4)
    assert not world.occupied[i, j, k]
    assert np.all(world.occupied[i, j, :k])
    assert not np.any(world.occupied[i, j, k:])


def test_cells_below_the_terrain_surface_are_solid_and_the_rest_free() -> None:
    world = build_world(WorldConfig(**SMALL, obstacle_density=0.0, terrain_relief_m=35.0))
    nx, ny, nz = world.shape
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                assert world.occupied[i, j, k] == ((k + 0.5) * 10.0 < world.ground_height_m[i, j])
    assert world.occupied.any() and not world.occupied.all()


def test_fractal_relief_is_max_minus_min_and_zero_is_flat() -> None:
    world = build_world(WorldConfig(terrain_relief_m=35.0))
    assert world.ground_height_m.min() == 0.0
    assert world.ground_height_m.max() == pytest.approx(35.0, abs=1e-9)
    flat = build_world(WorldConfig(terrain_relief_m=0.0, obstacle_density=0.0, min_agl_m=0.0))
    assert np.all(flat.ground_height_m == 0.0)
    assert not flat.occupied.any()
    assert flat.takeoff_cell == (5, 5, 0)


def test_roughness_makes_the_surface_more_jagged() -> None:
    def mean_slope(roughness: float) -> float:
        ground = build_world(WorldConfig(terrain_roughness=roughness, obstacle_density=0.0)).ground_height_m
        return float(np.abs(np.diff(ground, axis=0)).mean())

    assert mean_slope(1.0) > 2.0 * mean_slope(0.0)


def test_world_arrays_are_read_only() -> None:
    world = build_world(WorldConfig(**SMALL))
    with pytest.raises(ValueError):
        world.occupied[0, 0, 0] = True
    with pytest.raises(ValueError):
        world.ground_height_m[0, 0] = 1.0


def test_is_free_checks_bounds_and_solids() -> None:
    world = build_world(WorldConfig(**SMALL))
    assert world.is_free(world.takeoff_cell)
    assert not world.is_free((-1, 0, 0))
    assert not world.is_free((20, 0, 0))
    solid = tuple(int(c) for c in np.argwhere(world.occupied)[0])
    assert not world.is_free(solid)


def test_world_config_fields_are_world_parameters() -> None:
    names = {f.name for f in dataclasses.fields(WorldConfig)}
    assert {"size_x_m", "size_y_m", "max_altitude_m", "cell_size_m", "seed", "obstacle_density",
            "takeoff_xy_m", "bs_xy_m", "bs_antenna_height_m", "dem_path"} <= names
    config = from_flat(WorldConfig, {"world.cell_size_m": 20, "world.seed": 4}, "world.")
    assert config.cell_size_m == 20.0 and config.seed == 4
    assert config.grid_config.cell_size_m == 20.0
    assert build_world(config).shape == (50, 50, 5)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"cell_size_m": -10.0}, "world.cell_size_m: got -10.0; accepted: a finite number in (0.0, 1000.0]"),
        ({"obstacle_density": 0.61},
         "world.obstacle_density: got 0.61; accepted: a finite number in [0.0, 0.6]"),
        ({"obstacle_density": -0.01},
         "world.obstacle_density: got -0.01; accepted: a finite number in [0.0, 0.6]"),
        ({"obstacle_density": math.nan}, "world.obstacle_density: got nan; accepted: a finite number"),
        ({"terrain_relief_m": math.inf}, "world.terrain_relief_m: got inf; accepted: a finite number"),
        ({"bs_xy_m": [1000.0, 500.0]},
         "world.bs_xy_m: got [1000.0, 500.0]; accepted: x in [0, 1000.0) and y in [0, 1000.0) metres"),
        ({"bs_xy_m": [500.0, -1.0]}, "world.bs_xy_m: got [500.0, -1.0]; accepted: a list of 2 values, each"),
        ({"bs_xy_m": [500.0]}, "world.bs_xy_m: got [500.0]; accepted: a list of 2 values"),
        ({"takeoff_xy_m": [50.0, 1200.0]},
         "world.takeoff_xy_m: got [50.0, 1200.0]; accepted: x in [0, 1000.0)"),
        ({"takeoff_xy_m": [50.0, math.nan]},
         "world.takeoff_xy_m: got [50.0, nan]; accepted: a list of 2 finite"),
        ({"seed": 1.5}, "world.seed: got 1.5; accepted: a whole number in [0, 4294967295]"),
        ({"seed": -1}, "world.seed: got -1; accepted: a finite number in [0, 4294967295]"),
        ({"obstacle_density": "0.1"}, "world.obstacle_density: got '0.1'; accepted: a finite number"),
        ({"obstacle_density": True}, "world.obstacle_density: got True; accepted: a number, not true/false"),
        ({"dem_path": 3}, "world.dem_path: got 3; accepted: a text (file path)"),
        ({"terrain_roughness": 1.5},
         "world.terrain_roughness: got 1.5; accepted: a finite number in [0.0, 1.0]"),
        ({"bs_antenna_height_m": 0.0},
         "world.bs_antenna_height_m: got 0.0; accepted: a finite number in (0.0"),
        ({"obstacle_min_height_m": 50.0, "obstacle_max_height_m": 40.0},
         "world.obstacle_max_height_m: got 40.0; accepted: a number >= world.obstacle_min_height_m (50.0 m)"),
        ({"size_x_m": 1005.0}, "world.size_x_m: got 1005.0; accepted: a positive whole multiple"),
    ],
)
def test_bad_world_config_names_field_value_and_range(overrides: dict, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        WorldConfig(**overrides)
    assert str(caught.value).startswith(message)


def test_unknown_world_key_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"^world\.obstacle_densty: got 0\.1; accepted: one of world\."):
        from_flat(WorldConfig, {"world.obstacle_densty": 0.1}, "world.")


def test_terrain_above_the_ceiling_at_takeoff_is_refused(tmp_path) -> None:
    dem = tmp_path / "peak.npy"
    np.save(dem, np.array([[500.0, 0.0], [0.0, 0.0]]))
    config = WorldConfig(size_x_m=20.0, size_y_m=20.0, max_altitude_m=30.0, cell_size_m=10.0,
                         takeoff_xy_m=[5.0, 5.0], bs_xy_m=[15.0, 15.0], dem_path=str(dem))
    with pytest.raises(ConfigError, match=r"^world\.takeoff_xy_m: got \[5\.0, 5\.0\]; accepted: a point"):
        build_world(config)


def test_world_config_refuses_a_list_integer_beyond_the_float_range() -> None:
    """from_flat (and WorldConfig) must raise ConfigError, not OverflowError (world.py _is_real)."""
    from sar_core.errors import ConfigError
    from sar_core.params import from_flat
    from sar_core.world import WorldConfig

    with pytest.raises(ConfigError, match="^world.takeoff_xy_m: "):
        from_flat(WorldConfig, {"world.takeoff_xy_m": [10**400, 1.0]}, "world.")
