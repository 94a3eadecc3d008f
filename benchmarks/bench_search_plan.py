"""Figures of search plans (no flight): division balance, planned distance and time, coverage of
the planned tracks, and their outage stretches, connectivity-aware against blind.

Run: scripts/in-workspace python benchmarks/bench_search_plan.py [--uavs 1 2 3] [--json PATH]

For each paper scenario (the whole 1 km x 1 km region as the area, the team taking off from the
scenario's take-off point, default sensor) and each team size: the plan of ``plan_search`` with
the link-loss rule (aware) and without it (blind: the same division and lanes, flown straight).
A planned track is the straight flight through the take-off and the waypoints
(``sar_search.track_through``): what the plan asks for, not what the agents fly, which
``sar-uav bench search`` measures. Columns:

* work: searchable columns the plan sets out to see; unsafe: searchable columns no station
  reaches within the link-loss timeout (aware only);
* balance: largest part's work over the mean part's;
* time: the longest UAV's planned flight time at the plan's speed, s; km: the team's distance;
* seen: share of the work that the planned tracks see;
* longest, over: the longest outage stretch of a planned track (s) and the stretches over the
  timeout, all UAVs;
* cpu: planning time, s of CPU.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from sar_core.radio_map import RadioConfig
from sar_core.radio_map_cache import cached_radio_map
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_search.link_rule import outage_stretches

from sar_search import SensorConfig, UavSpec, plan_search, seen_columns, track_through

SCENARIOS = ("900mhz-5pct", "1800mhz-15pct", "2100mhz-30pct")
TIMEOUT_S, SPEED_MPS = 5.0, 15.0


def figures(world, radio_map, scenario, n: int, aware: bool) -> dict:
    size = (world.config.size_x_m, world.config.size_y_m)
    area = [(0.0, 0.0), (size[0], 0.0), size, (0.0, size[1])]
    team = [UavSpec(tuple(scenario.world.takeoff_xy_m))] * n
    start = time.process_time()
    plan = plan_search(world, radio_map, area, SensorConfig(), team, rng=np.random.default_rng(0),
                       link_loss_timeout_s=TIMEOUT_S, speed_mps=SPEED_MPS, respect_outage=aware)
    cpu_s = time.process_time() - start
    c = world.grid.cell_size_m
    outage = radio_map.outage_mask()
    tracks = [track_through([plan.takeoff_cells[r], *w]) for r, w in enumerate(plan.waypoints)]
    lengths_m = [float(np.linalg.norm(np.diff(np.asarray(t, float), axis=0), axis=1).sum()) * c
                 for t in tracks]
    stretches = [s for t in tracks for s in outage_stretches(t, outage, c, SPEED_MPS)]
    seen = seen_columns(world, plan.sensor, [cell for t in tracks for cell in t])
    work = plan.work
    parts = np.array([(work & (plan.owner == r)).sum() for r in range(n)], dtype=float)
    return {
        "scenario": scenario.name, "uavs": n, "method": "aware" if aware else "blind",
        "searchable": int(plan.searchable.sum()), "work": int(work.sum()),
        "unsafe": int(plan.unsearchable_without_failsafe.sum()),
        "balance": round(float(parts.max() / parts.mean()), 3),
        "time_s": round(max(lengths_m) / SPEED_MPS, 1), "distance_km": round(sum(lengths_m) / 1000.0, 2),
        "seen_pct": round(100.0 * float((seen & work).sum()) / max(1, int(work.sum())), 2),
        "longest_outage_s": round(max((t for _, _, t in stretches), default=0.0), 2),
        "stretches_over": int(sum(t > TIMEOUT_S + 1e-9 for _, _, t in stretches)),
        "turns": [int(t) for t in plan.turns], "waypoints": [len(w) for w in plan.waypoints],
        "cpu_s": round(cpu_s, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--json", help="write the rows as JSON here")
    args = parser.parse_args()
    rows = []
    header = (f"{'scenario':<14} {'N':>2} {'method':<6} {'work':>5} {'unsafe':>6} {'balance':>7} "
              f"{'time s':>7} {'km':>6} {'seen %':>7} {'longest':>7} {'over':>4} {'cpu s':>6}")
    print(header)
    for name in args.scenarios:
        scenario = load_scenario(name)
        world = build_world(scenario.world)
        radio_map = cached_radio_map(world, scenario.section(RadioConfig, "radio.")).radio_map
        for n in args.uavs:
            for aware in (True, False):
                row = figures(world, radio_map, scenario, n, aware)
                rows.append(row)
                print(f"{row['scenario']:<14} {n:>2} {row['method']:<6} {row['work']:>5} {row['unsafe']:>6} "
                      f"{row['balance']:>7.3f} {row['time_s']:>7.1f} {row['distance_km']:>6.2f} "
                      f"{row['seen_pct']:>7.2f} {row['longest_outage_s']:>7.2f} {row['stretches_over']:>4} "
                      f"{row['cpu_s']:>6.2f}", flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump({"timeout_s": TIMEOUT_S, "speed_mps": SPEED_MPS, "rows": rows}, handle, indent=1)


if __name__ == "__main__":
    main()
