"""Online retraining over real DDS: outage steps per flight, adaptive against frozen; prints figures.

Run: scripts/in-workspace python benchmarks/bench_online_retraining.py [--flights N] [--control]
         [--scenario S] [--goal-cell X Y Z] [--zone X_M Y_M RADIUS_M DB] [--bs-power-drop-db DB]
         [--flights-before N] [--change-at-step K] [--speed-factor F]

Two sequences of ``sar_tools.online_retraining`` (the four mission nodes as separate
processes, the same goal flown again and again from take-off, uav_sim's ``reset`` between
flights): the coverage agent with ``online.enabled`` true, then false. After
``--flights-before`` flights on the model's channel, the channel changes during the next
flight once the arbiter has flown ``--change-at-step`` steps (an interference zone by default,
or a base-station power drop), through uav_sim's parameters. ``--control`` flies the frozen
agent twice instead: the difference it shows is what fading alone gives (the test's margin
must not be reached there).

Printed per flight: outcome, steps, measured outage steps (uav_sim's link at each step,
fading included), outage cells entered on the noise-free changed channel (the radio model
after the change; for the flight with the change, from the change on), coverage moves and the
``coverage/policy_version`` at the goal and at the end; then the totals over the flights after
the change flight. The nodes run in a ROS domain of their own (``ROS_DOMAIN_ID``, unless set):
another run's /clock in the same domain would disturb the flights.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import rclpy
from sar_core.radio_map import RadioConfig, compute_radio_map
from sar_core.reachability import reachable_mask
from sar_core.scenario import list_scenarios, load_scenario
from sar_core.world import build_world
from sar_sim.uav_sim import ChannelChange
from sar_tools.mission import new_context
from sar_tools.online_retraining import (
    FlownFlight,
    Phase,
    RetrainingPlan,
    SequenceResult,
    changed_snr_map,
    fly_sequence,
    summary_rows,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="900mhz-5pct", choices=list_scenarios())
    parser.add_argument("--goal-cell", nargs=3, type=int, default=[30, 30, 3],
                        help="goal: the reachable cell nearest to this one (default 30 30 3)")
    parser.add_argument("--zone", nargs=4, type=float, default=[170.0, 170.0, 50.0, 40.0],
                        metavar=("X_M", "Y_M", "RADIUS_M", "DB"),
                        help="interference zone (default 170 170 50 40)")
    parser.add_argument("--bs-power-drop-db", type=float, default=0.0,
                        help="base-station power drop, dB (with --zone 0 0 0 0: the only change)")
    parser.add_argument("--flights", type=int, default=8,
                        help="flights from the change flight on (default 8)")
    parser.add_argument("--flights-before", type=int, default=0, help="flights before the change (default 0)")
    parser.add_argument("--change-at-step", type=int, default=5, help="step of the change flight (default 5)")
    parser.add_argument("--speed-factor", type=float, default=20.0)
    parser.add_argument("--control", action="store_true", help="fly the frozen agent twice")
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))

    scenario = load_scenario(args.scenario)
    world = build_world(scenario.world)
    radio = scenario.section(RadioConfig, "radio.")
    cells = np.argwhere(reachable_mask(world))
    goal = tuple(int(v) for v in cells[np.argmin(np.abs(cells - np.array(args.goal_cell)).sum(axis=1))])
    x_m, y_m, radius_m, zone_db = args.zone
    change = ChannelChange(args.bs_power_drop_db, (x_m, y_m), radius_m, zone_db)
    plan = RetrainingPlan(scenario, tuple(float(v) for v in world.grid.cell_center_m(goal)), change,
                          args.flights_before, args.flights, args.change_at_step, args.speed_factor)
    snr_after = changed_snr_map(compute_radio_map(world, radio).snr_db, world.grid, change)
    threshold_db = radio.snr_threshold_db
    print(f"{args.scenario}: goal cell {list(goal)} from take-off {list(world.takeoff_cell)}; {change} "
          f"at step {args.change_at_step} of flight {args.flights_before + 1}; speed factor "
          f"{args.speed_factor:g}; ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}")
    onlines = (False, False) if args.control else (True, False)
    results: list[SequenceResult] = []
    context = new_context()
    try:
        for n, online in enumerate(onlines):
            label = f"{'adaptive' if online else 'frozen'}{n}"
            results.append(fly_sequence(
                plan, online, f"/bench_retrain_{label}_{os.getpid()}",
                Path(tempfile.mkdtemp(prefix="retrain-")), context, flight_timeout_s=120.0,
                on_flight=progress(label, time.monotonic()),
            ))
    finally:
        rclpy.try_shutdown(context=context)
    for row in summary_rows(results, snr_after, threshold_db, args.change_at_step):
        print(row)
    for result in results:
        print(totals(result, snr_after, threshold_db))


def progress(label: str, t0: float) -> Callable[[FlownFlight], None]:
    def show(flight: FlownFlight) -> None:
        print(f"  {label} flight {flight.index + 1}: {flight.outage_steps} outage steps "
              f"({time.monotonic() - t0:.0f} s)", flush=True)
    return show


def totals(result: SequenceResult, snr_after: np.ndarray, threshold_db: float) -> str:
    """The totals over the flights after the change flight, the versions and the times."""
    after = result.flights_of(Phase.AFTER)
    outage = [f.outage_steps for f in after]
    model = [f.model_outage_cells(snr_after, threshold_db) for f in after]
    versions = f"{result.versions[0]} -> {result.versions[-1]}" if result.versions else "-"
    return (f"{'adaptive' if result.online else 'frozen':<8} {len(after)} flights after the change flight: "
            f"outage steps {sum(outage)} ({np.mean(outage):.1f} per flight), model outage cells {sum(model)} "
            f"({np.mean(model):.1f} per flight); policy version {versions} "
            f"({len(result.versions)} published), "
            f"{result.observations} link samples observed; start-up {result.startup_s:.1f} s, "
            f"wall {result.wall_s:.1f} s")

if __name__ == "__main__":
    main()
