"""Which 5 km x 5 km crop of matplotlib's Jacksboro DEM has the most relief: the ridge-5km scenario.

Every window of whole DEM pixels that covers 5 km x 5 km (at the DEM's centre latitude) is
scored by its relief, max - min elevation over its pixels; windows whose edges lie within
one pixel of the DEM's border are left out, so that the world's columns sample inside it.
Prints the best window, its south-west corner (the world's origin) and its lowest ground
(the origin's altitude, rounded down to the metre), then builds the world of
config/ridge-5km.yaml and prints its figures.

    scripts/in-workspace python benchmarks/ridge_crop.py
"""

from __future__ import annotations

import math
import time

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from sar_core.dem import load_geo_raster
from sar_core.scenario import load_scenario
from sar_core.world import build_world

DEM = "matplotlib:jacksboro_fault_dem.npz"
SIZE_M = 5000.0
METRES_PER_DEG_LAT = 111_000.0  # window sizing only; the world is built through pyproj


def main() -> None:
    raster = load_geo_raster(DEM)
    a, _, c, _, e, f = raster.transform
    rows, cols = raster.values.shape
    lat_mid = f + e * rows / 2
    rows_w = math.ceil(SIZE_M / (abs(e) * METRES_PER_DEG_LAT)) + 1
    cols_w = math.ceil(SIZE_M / (a * METRES_PER_DEG_LAT * math.cos(math.radians(lat_mid)))) + 1
    z = raster.values[1:-1, 1:-1]  # one pixel of margin on every side
    hi = sliding_window_view(sliding_window_view(z, cols_w, axis=1).max(-1), rows_w, axis=0).max(-1)
    lo = sliding_window_view(sliding_window_view(z, cols_w, axis=1).min(-1), rows_w, axis=0).min(-1)
    relief = hi - lo
    r0, c0 = np.unravel_index(int(np.argmax(relief)), relief.shape)
    r0, c0 = int(r0) + 1, int(c0) + 1
    print(f"DEM {rows} x {cols} pixels, window {rows_w} x {cols_w} pixels; "
          f"relief of the windows: median {np.median(relief):.0f} m, max {relief.max():.0f} m")
    south_lat = f + e * (r0 + rows_w)
    west_lon = c + a * c0
    print(f"best window rows {r0}..{r0 + rows_w - 1}, cols {c0}..{c0 + cols_w - 1}: "
          f"{lo.flat[np.argmax(relief)]:.0f} .. {hi.flat[np.argmax(relief)]:.0f} m AMSL")
    print(f"south-west corner (pixel edge): lat {south_lat:.5f}, lon {west_lon:.5f}")
    scenario = load_scenario("ridge-5km")
    t0 = time.perf_counter()
    world = build_world(scenario.world)
    build_s = time.perf_counter() - t0
    ground = world.ground_height_m
    free = ~world.occupied
    print(f"ridge-5km: grid {world.shape} ({world.grid.n_cells / 1e6:.2f} M cells), "
          f"built in {build_s:.2f} s; "
          f"ground {ground.min():.1f} .. {ground.max():.1f} m above z = 0 "
          f"(+{scenario.world.origin_alt_m} m AMSL), flyable {free.sum() / 1e6:.2f} M cells "
          f"({free.mean():.1%}); take-off {world.takeoff_cell}, base station {world.bs_position_m.round(1)}")


if __name__ == "__main__":
    main()
