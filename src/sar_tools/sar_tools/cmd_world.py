"""``sar-uav world``: build a scenario's world, summarise, draw (``--png``) or export (``--export``)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from sar_core.errors import ConfigError
from sar_core.radio_map import BANDS_MHZ, RadioConfig, RadioMap, compute_radio_map
from sar_core.reachability import reachable_mask
from sar_core.scenario import Scenario, list_scenarios, load_scenario
from sar_core.world import World, build_world, world_hash
from sar_core.world_io import export_npz

# Without --altitude-m the coverage maps show the layer at this fraction of the ceiling
# (50 m of the paper's 100 m).
DEFAULT_ALTITUDE_SHARE = 0.5


def register(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "world",
        help="build a scenario's world; summarise, draw (--png) or export (--export) it",
        description=(
            "Build the world of a scenario (terrain, obstacle columns, take-off, base station), "
            "compute its radio map in each band (900, 1800, 2100, 2600 MHz) and print a summary: "
            "obstacle density achieved, share of free cells reachable from take-off, and the share "
            "of flyable (reachable free) cells in outage per band."
        ),
        epilog="scenarios found: " + (", ".join(list_scenarios()) or "none"),
    )
    parser.add_argument("--scenario", required=True, metavar="NAME",
                        help="scenario name (a config/<NAME>.yaml) or the path of a scenario file")
    parser.add_argument("--png", metavar="PATH",
                        help="write a figure: 3D terrain and obstacles, and the coverage map of each band")
    parser.add_argument("--export", metavar="PATH",
                        help="write the world and the scenario band's radio map to a .npz archive")
    parser.add_argument("--altitude-m", type=float, default=None, metavar="A",
                        help="altitude of the coverage maps: the layer of cells holding A metres "
                             "(default: half of world.max_altitude_m, 50 m in the paper scenarios)")
    parser.add_argument("--geojson", metavar="PATH",
                        help="write the coverage holes of the scenario band in the --altitude-m layer, the "
                             "region, base station and take-off as GeoJSON (a world with world.origin_*)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(func=run)
    return parser


def altitude_layer(world: World, altitude_m: float) -> int:
    """Index of the horizontal cell layer that holds ``altitude_m``."""
    ceiling_m = world.grid.config.max_altitude_m
    if not (np.isfinite(altitude_m) and 0.0 <= altitude_m < ceiling_m):
        raise ConfigError("--altitude-m", altitude_m, f"a height in [0, {ceiling_m:g}) metres")
    return int(altitude_m // world.grid.cell_size_m)


def band_maps(world: World, radio: RadioConfig) -> dict[float, RadioMap]:
    """The radio map of ``world`` in every band, the other settings as in ``radio``."""
    return {f_mhz: compute_radio_map(world, dataclasses.replace(radio, f_mhz=f_mhz)) for f_mhz in BANDS_MHZ}


def summarise(scenario: Scenario, world: World, reachable: np.ndarray, maps: dict[float, RadioMap],
              radio: RadioConfig, layer_k: int, build_s: float) -> dict[str, Any]:
    """The facts that ``--json`` prints (plain JSON types)."""
    nx, ny, nz = world.shape
    free = ~world.occupied
    n_obstacles = int(np.count_nonzero(world.obstacle_height_m))
    free_in_layer = int(free[:, :, layer_k].sum())
    bands = []
    for f_mhz, radio_map in maps.items():
        outage = radio_map.outage_mask()
        bands.append({
            "f_mhz": f_mhz,
            "scenario_band": f_mhz == radio.f_mhz,
            "outage_share_flyable": radio_map.outage_share(reachable),
            "outage_share_layer": (
                # Flyable cells only: the air outside the flight band has an SNR too.
                float((outage & free)[:, :, layer_k].sum() / free_in_layer) if free_in_layer else 0.0
            ),
        })
    config = world.config
    return {
        "scenario": scenario.name,
        "path": str(scenario.path),
        "shape": [nx, ny, nz],
        "cell_size_m": world.grid.cell_size_m,
        "terrain": config.dem_path or "fractal",
        "ground_relief_m": float(world.ground_height_m.max() - world.ground_height_m.min()),
        "obstacle_density_target": config.obstacle_density,
        "obstacle_columns": n_obstacles,
        "obstacle_density_achieved": n_obstacles / (nx * ny),
        "solid_share": float(world.solid.mean()),
        "free_cells": int(free.sum()),
        "reachable_share": float(reachable.sum() / free.sum()),
        "takeoff_cell": [int(c) for c in world.takeoff_cell],
        "takeoff_position_m": world.grid.cell_center_m(world.takeoff_cell).tolist(),
        "bs_position_m": world.bs_position_m.tolist(),
        "origin": None if config.origin is None else {
            "lat_deg": config.origin.lat_deg, "lon_deg": config.origin.lon_deg, "alt_m": config.origin.alt_m,
        },
        "world_hash": world_hash(world),
        "build_s": build_s,
        "radio_model": radio.model,
        "snr_threshold_db": radio.snr_threshold_db,
        "coverage_altitude_m": (layer_k + 0.5) * world.grid.cell_size_m,
        "bands": bands,
    }


def print_summary(summary: dict[str, Any]) -> None:
    nx, ny, nz = summary["shape"]
    c = summary["cell_size_m"]
    print(f"world {summary['scenario']} ({summary['path']})")
    print(f"  grid         {nx} x {ny} x {nz} cells of {c:g} m ({nx * c:g} x {ny * c:g} x {nz * c:g} m)")
    print(f"  terrain      {summary['terrain']}, relief {summary['ground_relief_m']:.1f} m")
    print(f"  obstacles    {summary['obstacle_columns']} columns = "
          f"{summary['obstacle_density_achieved']:.2%} of the ground columns "
          f"(target {summary['obstacle_density_target']:.2%})")
    print(f"  solid cells  {summary['solid_share']:.1%}; reachable from take-off: "
          f"{summary['reachable_share']:.2%} of {summary['free_cells']} free cells")
    take = ", ".join(f"{v:g}" for v in summary["takeoff_position_m"])
    print(f"  take-off     cell {tuple(summary['takeoff_cell'])} centred at ({take}) m")
    bs = ", ".join(f"{v:.1f}" for v in summary["bs_position_m"])
    print(f"  base station antenna at ({bs}) m")
    if summary["origin"] is not None:
        origin = summary["origin"]
        print(f"  origin       {origin['lat_deg']:.6f} N, {origin['lon_deg']:.6f} E (WGS84); "
              f"z = 0 at {origin['alt_m']:g} m AMSL")
    print(f"  hash         {summary['world_hash']} (built in {summary['build_s'] * 1000:.0f} ms)")
    print(f"  coverage     model {summary['radio_model']}, outage = SNR < {summary['snr_threshold_db']:g} dB")
    print(f"    band       flyable cells in outage   cells at {summary['coverage_altitude_m']:g} m in outage")
    for band in summary["bands"]:
        mark = "  <- scenario band" if band["scenario_band"] else ""
        print(f"    {band['f_mhz']:>5g} MHz  {band['outage_share_flyable']:>23.2%}   "
              f"{band['outage_share_layer']:>27.2%}{mark}")


def _write(path: str, writer: Callable[[], None]) -> None:
    from sar_tools.cli import UserError

    try:
        writer()
    except OSError as error:
        raise UserError(f"cannot write {path}: {error.strerror or error}") from error


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    if args.geojson:
        # Imported here: pyproj takes half a second to load, and only --geojson needs it.
        from sar_core import geojson

        geojson.require_origin(scenario.world, "--geojson")
    radio = scenario.section(RadioConfig, "radio.")
    start_s = time.perf_counter()
    world = build_world(scenario.world)
    build_s = time.perf_counter() - start_s
    altitude_m = args.altitude_m
    if altitude_m is None:
        altitude_m = DEFAULT_ALTITUDE_SHARE * world.grid.config.max_altitude_m
    layer_k = altitude_layer(world, altitude_m)
    reachable = reachable_mask(world)
    maps = band_maps(world, radio)
    summary = summarise(scenario, world, reachable, maps, radio, layer_k, build_s)
    written: list[str] = []
    if args.export:
        _write(args.export, lambda: export_npz(args.export, world, maps[radio.f_mhz], radio))
        written.append(args.export)
    if args.png:
        from sar_tools.plot_world import render_world_png

        title = (f"{scenario.name}: {summary['obstacle_density_achieved']:.0%} obstacle columns, "
                 f"base station at ({', '.join(f'{v:.0f}' for v in world.bs_position_m)}) m, "
                 f"world {summary['world_hash'][:12]}")
        _write(args.png, lambda: render_world_png(
            args.png, world, maps, layer_k, reachable, title, radio.f_mhz))
        written.append(args.png)
    if args.geojson:
        collection = geojson.feature_collection([
            *geojson.site_features(world),
            *geojson.hole_features(world, maps[radio.f_mhz].outage_mask() & ~world.occupied, [layer_k]),
        ])
        _write(args.geojson, lambda: geojson.write_geojson(args.geojson, collection))
        written.append(args.geojson)
    if args.json:
        print(json.dumps({**summary, "written": written}, indent=2))
    else:
        print_summary(summary)
        for path in written:
            print(f"wrote {path}")
    return 0
