"""Time the world build and the reachability flood fill of each paper scenario, and print their figures.

Run: scripts/in-workspace python benchmarks/bench_world.py [--repeats N]

For each scenario: build time (median of the repeats), obstacle columns and the density they
achieve, share of solid cells, share of free cells reachable from take-off (6- and 26-connected)
and the time of the 6-connected flood fill (its first call includes numba's JIT compilation or
the load of its on-disk cache).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from sar_core.reachability import reachable_mask
from sar_core.scenario import load_scenario
from sar_core.world import build_world, world_hash

SCENARIOS = ("900mhz-5pct", "1800mhz-15pct", "2100mhz-30pct")


def median_time_s(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10, help="repetitions per timing (default 10)")
    args = parser.parse_args()

    start = time.perf_counter()
    reachable_mask(build_world(load_scenario(SCENARIOS[0]).world))
    first_s = time.perf_counter() - start
    print(f"first flood fill (JIT compile or cache load, with one build): {first_s:.3f} s")
    print(f"{'scenario':15} {'build':>8} {'columns':>8} {'density':>8} {'solid':>7} "
          f"{'reach 6':>8} {'reach 26':>9} {'fill 6':>8}  hash")
    for name in SCENARIOS:
        config = load_scenario(name).world
        build_s = median_time_s(lambda config=config: build_world(config), args.repeats)
        world = build_world(config)
        nx, ny, _ = world.shape
        free = ~world.occupied
        columns = int(np.count_nonzero(world.obstacle_height_m))
        reach6 = reachable_mask(world, 6).sum() / free.sum()
        reach26 = reachable_mask(world, 26).sum() / free.sum()
        fill_s = median_time_s(lambda world=world: reachable_mask(world), args.repeats)
        print(f"{name:15} {build_s * 1000:6.1f}ms {columns:8d} {columns / (nx * ny):8.2%} "
              f"{world.occupied.mean():7.2%} {reach6:8.3%} {reach26:9.3%} {fill_s * 1000:6.1f}ms  "
              f"{world_hash(world)[:16]}")


if __name__ == "__main__":
    main()
