"""Time the full radio map of the default 100 x 100 x 10 grid and print the calibrated outage shares.

Run: scripts/in-workspace python benchmarks/bench_radio_map.py [--repeats N]

The first call includes numba's JIT compilation of the LoS kernel (or loading it from the
on-disk cache when an earlier run compiled it); the warm figure is the median of the repeats.
The outage share is the share of flyable (free, reachable from take-off) cells whose SNR is
below the threshold, for each paper scenario, with the scenario's radio section and with
shadowing switched off.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

from sar_core.radio_map import RadioConfig, compute_radio_map, flyable_mask
from sar_core.scenario import load_scenario
from sar_core.world import WorldConfig, build_world

SCENARIOS = ("900mhz-5pct", "1800mhz-15pct", "2100mhz-30pct")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10, help="warm repetitions (default 10)")
    args = parser.parse_args()

    world = build_world(WorldConfig())
    radio = RadioConfig()
    start = time.perf_counter()
    compute_radio_map(world, radio)
    first_s = time.perf_counter() - start
    warm = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        compute_radio_map(world, radio)
        warm.append(time.perf_counter() - start)
    nx, ny, nz = world.grid.shape
    print(f"radio map {nx}x{ny}x{nz} ({radio.model}, {radio.f_mhz:g} MHz, shadowing on):")
    print(f"  first call (JIT compile or cache load): {first_s:.3f} s")
    print(f"  warm, median of {args.repeats}: {statistics.median(warm):.3f} s (min {min(warm):.3f} s)")

    print("outage share of flyable cells (SNR < threshold):")
    for name in SCENARIOS:
        scenario = load_scenario(name)
        world = build_world(scenario.world)
        radio = scenario.section(RadioConfig, "radio.")
        flyable = flyable_mask(world)
        shares = {
            label: compute_radio_map(world, dataclasses.replace(radio, **change)).outage_share(flyable)
            for label, change in (
                ("default", {}),
                ("no shadowing", {"shadowing": False}),
                ("paper mode", {"model": "cost231-hata-clamped"}),
            )
        }
        figures = ", ".join(f"{label} {100 * share:.1f} %" for label, share in shares.items())
        print(f"  {name} ({radio.model}, threshold {radio.snr_threshold_db:g} dB): {figures}")


if __name__ == "__main__":
    main()
