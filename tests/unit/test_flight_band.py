"""The AGL flight band (world.min_agl_m / max_agl_m) on flat ground and on a DEM, and its radio."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.los import has_line_of_sight
from sar_core.radio_map import RadioConfig, compute_radio_map
from sar_core.scenario import load_scenario
from sar_core.world import WorldConfig, build_world, world_hash

FLAT = dict(size_x_m=100.0, size_y_m=80.0, max_altitude_m=200.0, cell_size_m=10.0, terrain_relief_m=0.0,
            obstacle_density=0.2, obstacle_max_height_m=60.0, takeoff_xy_m=[5.0, 5.0], bs_xy_m=[55.0, 45.0])


def agl_of_centres_m(world) -> np.ndarray:  # noqa: ANN001
    nz = world.shape[2]
    return (np.arange(nz) + 0.5) * world.grid.cell_size_m - world.ground_height_m[:, :, None]


def assert_band(world, min_agl_m: float, max_agl_m: float) -> None:  # noqa: ANN001
    """Every flyable cell lies in the band; every cell in the band that is not solid is flyable."""
    agl = agl_of_centres_m(world)
    inside = (agl >= min_agl_m) & (agl <= max_agl_m)
    flyable = ~world.occupied
    assert flyable.any()
    assert np.all(inside[flyable])
    np.testing.assert_array_equal(flyable, inside & ~world.solid)
    k = world.takeoff_cell[2]
    assert inside[world.takeoff_cell] and not inside[world.takeoff_cell[0], world.takeoff_cell[1], k - 1]


def test_on_flat_ground_the_band_is_the_layers_between_30_and_120_m() -> None:
    world = build_world(WorldConfig(**FLAT))
    assert_band(world, 30.0, 120.0)
    assert world.takeoff_cell == (0, 0, 3)          # centre at 35 m, the band's lowest layer
    # Obstacles stay solid inside the band; the air outside it is not solid.
    assert world.solid[:, :, 0].all() == (world.obstacle_height_m > 5.0).all()
    assert not world.solid[:, :, 15:].any() and world.occupied[:, :, 15:].all()


def test_on_a_dem_every_flyable_cell_is_inside_the_band_of_its_own_column(tmp_path: Path) -> None:
    x = np.arange(20)[:, None] * 10.0
    ground = 400.0 * np.exp(-(((x - 100.0) / 40.0) ** 2)) + np.arange(12)[None, :] * 3.0  # a N-S ridge
    np.save(tmp_path / "ridge.npy", ground)
    config = WorldConfig(size_x_m=200.0, size_y_m=120.0, max_altitude_m=600.0, cell_size_m=10.0,
                         dem_path=str(tmp_path / "ridge.npy"), obstacle_density=0.15,
                         obstacle_max_height_m=50.0,
                         takeoff_xy_m=[5.0, 5.0], bs_xy_m=[195.0, 115.0], min_agl_m=30.0, max_agl_m=120.0)
    world = build_world(config)
    assert world.ground_height_m.max() - world.ground_height_m.min() > 300.0
    assert_band(world, 30.0, 120.0)
    per_column = (~world.occupied).sum(axis=2)
    assert per_column.max() <= 10 and np.count_nonzero(per_column) > 0.8 * per_column.size


def test_the_paper_scenarios_band_leaves_every_free_cell_flyable_and_the_hash_as_it_was() -> None:
    config = load_scenario("1800mhz-15pct").world
    assert (config.min_agl_m, config.max_agl_m) == (0.0, 100.0)
    world = build_world(config)
    np.testing.assert_array_equal(world.occupied, world.solid)
    # The band enters the hash only through the cells: a band that moves none keeps it ...
    wide = build_world(WorldConfig(**{**FLAT, "min_agl_m": 0.0, "max_agl_m": 500.0}))
    same = build_world(WorldConfig(**{**FLAT, "min_agl_m": 0.0, "max_agl_m": 300.0}))
    assert world_hash(wide) == world_hash(same)
    # ... and one that moves some changes it.
    assert world_hash(build_world(WorldConfig(**FLAT))) != world_hash(wide)


@pytest.mark.parametrize(("fields", "name"), [
    ({"min_agl_m": 50.0, "max_agl_m": 50.0}, "world.max_agl_m"),
    ({"min_agl_m": -1.0}, "world.min_agl_m"),
    ({"min_agl_m": 196.0, "max_agl_m": 300.0}, "world.takeoff_xy_m"),   # no layer below the ceiling
])
def test_a_bad_band_is_refused_naming_its_field(fields: dict, name: str) -> None:
    with pytest.raises(ConfigError, match=name.replace(".", r"\.")):
        build_world(WorldConfig(**{**FLAT, **fields}))


def test_rays_cross_the_air_outside_the_band_and_a_ridge_shadows_the_valley(tmp_path: Path) -> None:
    x = np.arange(30)[:, None] * 10.0 + np.zeros((1, 6))
    ground = np.where(np.abs(x - 150.0) < 15.0, 150.0, 0.0)        # a 150 m ridge across the middle
    np.save(tmp_path / "wall.npy", ground)
    common = dict(size_x_m=300.0, size_y_m=60.0, max_altitude_m=300.0, cell_size_m=10.0,
                  dem_path=str(tmp_path / "wall.npy"), obstacle_density=0.0, takeoff_xy_m=[15.0, 25.0],
                  bs_xy_m=[25.0, 25.0], bs_antenna_height_m=20.0)
    band = build_world(WorldConfig(**common))
    whole = build_world(WorldConfig(**common, min_agl_m=0.0, max_agl_m=1000.0))
    radio = RadioConfig(f_mhz=900.0, shadowing=False)
    on_band, on_whole = compute_radio_map(band, radio), compute_radio_map(whole, radio)
    # The band is a flight rule, not matter: the same rays, the same SNR wherever the air is.
    np.testing.assert_array_equal(on_band.los, on_whole.los)
    np.testing.assert_array_equal(on_band.snr_db, on_whole.snr_db)
    # At the band's floor (35 m AGL) the valley behind the ridge is shadowed, the near side is not.
    near, valley = (8, 2, 3), (25, 2, 3)
    assert not band.occupied[near] and not band.occupied[valley]
    assert on_band.los[near] and not on_band.los[valley]
    assert not has_line_of_sight(band.solid, 10.0, band.bs_position_m, band.grid.cell_center_m(valley))
    # Without the ridge the same cell sees the antenna: the ground, and only it, cast the shadow.
    np.save(tmp_path / "wall.npy", np.zeros_like(ground))
    flat = build_world(WorldConfig(**common))
    assert compute_radio_map(flat, radio).los[valley]


def test_the_geojson_holes_of_a_band_world_are_flyable_cells_only() -> None:
    from sar_tools.mission_geojson import flight_collection

    world = build_world(WorldConfig(**FLAT, origin_lat_deg=36.5, origin_lon_deg=-84.3, origin_alt_m=300.0))
    radio_map = compute_radio_map(world, RadioConfig(f_mhz=2600.0, tx_power_dbm=-10.0, shadowing=False))
    flown = [{"cell": list(c), "position_m": world.grid.cell_center_m(c).tolist(), "snr_db": 0.0,
              "map_snr_db": 0.0, "source": "strategic"} for c in [(0, 0, 3), (0, 0, 16)]]
    collection = flight_collection({"flown": flown}, world, radio_map)
    holes = {f["properties"]["layer_k"]: f["properties"]["cells"] for f in collection["features"]
             if f["properties"]["kind"] == "coverage_holes"}
    outage = radio_map.outage_mask()
    assert outage[:, :, 16].all()                 # the air above the band has an SNR, all of it low
    assert holes.get(16, 0) == 0                  # but it is no hole: nobody flies there
    assert holes[3] == int((outage & ~world.occupied)[:, :, 3].sum()) > 0
