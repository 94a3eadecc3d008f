"""GeoJSON output (RFC 7946): a flight's track against the report's flown cells, the coverage holes,
and `sar-uav world|mission --geojson` (refused at once for a world without an origin)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.geo import to_map
from sar_core.geojson import hole_features, require_origin
from sar_core.radio_map import RadioConfig, compute_radio_map
from sar_core.world import WorldConfig, build_world
from sar_tools.cli import main
from sar_tools.mission_geojson import flight_collection
from test_mission_report import report_for

# 1e-7 degree rounding: at most 0.56 cm per axis.
ROUND_TRIP_TOLERANCE_M = 0.01

GEO_SCENARIO = """/**:
  ros__parameters:
    world:
      seed: 4
      size_x_m: 200.0
      size_y_m: 200.0
      max_altitude_m: 50.0
      min_agl_m: 0.0
      cell_size_m: 10.0
      obstacle_density: 0.2
      takeoff_xy_m: [15.0, 15.0]
      bs_xy_m: [100.0, 100.0]
      origin_lat_deg: 36.5
      origin_lon_deg: -84.3
      origin_alt_m: 400.0
    radio:
      f_mhz: 1800.0
"""


def geo_world():  # noqa: ANN201
    return build_world(WorldConfig(size_x_m=60.0, size_y_m=40.0, max_altitude_m=20.0, cell_size_m=10.0,
                                   min_agl_m=0.0, takeoff_xy_m=[5.0, 5.0], bs_xy_m=[55.0, 35.0],
                                   obstacle_density=0.0,
                                   terrain_relief_m=0.0, origin_lat_deg=36.5, origin_lon_deg=-84.3,
                                   origin_alt_m=250.0))


def radio_map_of(world):  # noqa: ANN001, ANN201
    return compute_radio_map(world, RadioConfig(f_mhz=1800.0, shadowing=False, snr_threshold_db=10.0))


def by_kind(collection: dict, kind: str) -> list[dict]:
    return [f for f in collection["features"] if f["properties"]["kind"] == kind]


def ring_area_sign(ring: list[list[float]]) -> float:
    lon, lat = np.array(ring).T
    return float(np.sum(lon[:-1] * lat[1:] - lon[1:] * lat[:-1]))


def test_the_flight_geojson_maps_back_to_the_reports_flown_cells(tmp_path: Path) -> None:
    world = geo_world()
    cells = [[0, 0, 0], [0, 1, 0], [1, 1, 1], [2, 1, 1], [3, 1, 0], [3, 0, 0]]
    report = report_for(world, cells, [12.0, 4.0, None, 15.0, 9.5, 20.0])
    path = tmp_path / "flight.geojson"
    from sar_core.geojson import write_geojson

    write_geojson(path, flight_collection(report, world, radio_map_of(world)))
    collection = json.loads(path.read_text())
    assert collection["type"] == "FeatureCollection" and "crs" not in collection
    (track,) = by_kind(collection, "track")
    steps = by_kind(collection, "step")
    assert track["geometry"]["type"] == "LineString" and len(track["geometry"]["coordinates"]) == len(cells)
    assert track["properties"]["outcome"] == "arrived" and track["properties"]["steps"] == 5
    assert [s["properties"]["step"] for s in steps] == list(range(len(cells)))
    origin = world.config.origin
    for step, flown in zip(steps, report["flown"], strict=True):
        lon, lat = step["geometry"]["coordinates"]  # RFC 7946: longitude first
        assert -84.31 < lon < -84.29 and 36.49 < lat < 36.51
        x, y = to_map(origin, lon, lat)
        assert np.hypot(x - flown["position_m"][0], y - flown["position_m"][1]) < ROUND_TRIP_TOLERANCE_M
        assert step["properties"]["z_m"] == flown["position_m"][2]
        assert step["properties"]["alt_amsl_m"] == pytest.approx(250.0 + flown["position_m"][2])
        assert step["properties"]["cell"] == flown["cell"] and step["properties"]["snr_db"] == flown["snr_db"]
    assert track["geometry"]["coordinates"] == [s["geometry"]["coordinates"] for s in steps]
    # The holes of the two layers flown (0 and 1), and the sites.
    assert {f["properties"]["layer_k"] for f in by_kind(collection, "coverage_holes")} <= {0, 1}
    assert len(by_kind(collection, "base_station")) == len(by_kind(collection, "region")) == 1


def test_coverage_holes_cover_exactly_the_outage_cells_with_counter_clockwise_rings() -> None:
    world = geo_world()
    rng = np.random.default_rng(5)
    outage = rng.random(world.shape) < 0.4
    features = hole_features(world, outage, [0, 1])
    assert [f["properties"]["layer_k"] for f in features] == [0, 1]
    origin = world.config.origin
    for feature in features:
        k = feature["properties"]["layer_k"]
        assert feature["properties"]["cells"] == int(outage[:, :, k].sum())
        covered = np.zeros(world.shape[:2], dtype=int)
        for polygon in feature["geometry"]["coordinates"]:
            (ring,) = polygon
            assert ring[0] == ring[-1] and len(ring) == 5
            assert ring_area_sign(ring) > 0.0  # counter-clockwise (right-hand rule)
            x, y = to_map(origin, *np.array(ring).T)
            i0, i1 = (int(round(v / 10.0)) for v in (x.min(), x.max()))
            j0, j1 = (int(round(v / 10.0)) for v in (y.min(), y.max()))
            assert np.abs(x - np.round(x / 10.0) * 10.0).max() < ROUND_TRIP_TOLERANCE_M
            covered[i0:i1, j0:j1] += 1
        assert np.array_equal(covered, outage[:, :, k].astype(int))


def test_geojson_needs_a_geo_referenced_world() -> None:
    with pytest.raises(ConfigError, match=r"^world\.origin_lat_deg: got None; .*--geojson needs a geo-ref"):
        require_origin(WorldConfig(), "--geojson")


@pytest.mark.parametrize("command", ["world", "mission"])
def test_geojson_of_a_world_without_origin_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    out = tmp_path / "out.geojson"
    assert main([command, "--scenario", "900mhz-5pct", "--geojson", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "world.origin_lat_deg: got None" in err
    assert not out.exists()


def test_world_geojson_holds_the_holes_of_the_chosen_layer(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    scenario = tmp_path / "geo.yaml"
    scenario.write_text(GEO_SCENARIO)
    out = tmp_path / "holes.geojson"
    argv = ["world", "--scenario", str(scenario), "--altitude-m", "40", "--geojson", str(out), "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert str(out) in summary["written"]
    assert summary["origin"] == {"lat_deg": 36.5, "lon_deg": -84.3, "alt_m": 400.0}
    collection = json.loads(out.read_text())
    holes = by_kind(collection, "coverage_holes")
    from sar_core.scenario import load_scenario

    world = build_world(load_scenario(scenario).world)
    outage = compute_radio_map(world, load_scenario(scenario).section(RadioConfig, "radio.")).outage_mask()
    expected = int(outage[:, :, 4].sum())
    assert sum(f["properties"]["cells"] for f in holes) == expected
    assert all(f["properties"]["layer_k"] == 4 and f["properties"]["z_m"] == 45.0 for f in holes)
    (station,) = by_kind(collection, "base_station")
    x, y = to_map(world.config.origin, *station["geometry"]["coordinates"])
    assert np.hypot(x - 100.0, y - 100.0) < ROUND_TRIP_TOLERANCE_M
