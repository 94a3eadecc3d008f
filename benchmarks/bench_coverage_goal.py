"""Training time of the goal-conditioned coverage table (``CoverageAgent.set_goal``); prints figures.

Run: scripts/in-workspace python benchmarks/bench_coverage_goal.py [--destinations N] [--scenarios A ...]

Per paper scenario (the default 100 x 100 x 10 grid, the scenario's density and band), N random
reachable destinations (seeded) from take-off; the belief is the scenario's radio map. Printed:

* ``set_goal`` wall time: mean, median, 95th percentile and worst (the first call, which loads
  numba's cached kernels, is made before timing starts);
* its parts: the Q-learning episodes (updates) and the sweeping polish (backups per state of
  the goal's component);
* the polish in the classic order (largest Bellman error first) from the same Q-learning
  result, for comparison with the value order the goal tables use (``sweeping``): backups
  per state and wall time, checked to reach the same table.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from sar_core.radio_map import RadioConfig, compute_radio_map
from sar_core.reachability import sample_destinations
from sar_core.reference_paths import free_component
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_coverage.coverage_agent import CoverageAgent, CoverageConfig

from sar_coverage import sweeping

SCENARIOS = ("900mhz-5pct", "1800mhz-15pct", "2100mhz-30pct")


def error_order_polish(agent: CoverageAgent, goal: tuple[int, int, int]) -> tuple[int, float, np.ndarray]:
    """Re-run the goal table's polish in the classic order: (backups, seconds, table)."""
    config = dataclasses.replace(agent.config, polish="none")
    twin = CoverageAgent(agent.occupied, agent.takeoff_cell, agent.estimate.predicted_db,
                         agent.snr_threshold_db, config, agent.estimate.config, agent.grid.cell_size_m)
    twin.set_goal(goal)
    q = np.array(twin.q_table)
    queued = free_component(agent.occupied, goal, config.connectivity).ravel()
    queued[agent.grid.flat_index(goal)] = False
    t0 = time.perf_counter()
    backups, _ = sweeping.sweep(
        q, twin.next_state, twin.reward_table(), twin.terminal_table(), twin.discount,
        config.online_tolerance, twin._pred_ptr, twin._pred_pair, queued, np.int64(2**62), False,
    )
    return int(backups), time.perf_counter() - t0, q


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--destinations", type=int, default=100,
                        help="destinations per scenario (default 100)")
    parser.add_argument("--compare", type=int, default=10,
                        help="destinations also polished in the classic order (default 10)")
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
    args = parser.parse_args()
    for name in args.scenarios:
        scenario = load_scenario(name)
        world = build_world(scenario.world)
        radio_map = compute_radio_map(world, scenario.section(RadioConfig, "radio."))
        agent = CoverageAgent.from_world(world, radio_map, CoverageConfig())
        goals = sample_destinations(world, args.destinations, np.random.default_rng(0), distinct=True)
        agent.set_goal(goals[0])  # warm-up: numba's cache load
        component = int(agent._reachable.sum())
        seconds, q_s, updates, backups = [], [], [], []
        for goal in goals:
            t0 = time.perf_counter()
            training = agent.set_goal(goal)
            seconds.append(time.perf_counter() - t0)
            q_s.append(training.q_learning_s)
            updates.append(training.stats.updates)
            backups.append(training.polish_backups / component)
        s = np.array(seconds)
        print(f"{name}: {component} states in the take-off component, {len(goals)} destinations")
        print(f"  set_goal: mean {s.mean():.2f} s, median {np.median(s):.2f} s, "
              f"p95 {np.percentile(s, 95):.2f} s, max {s.max():.2f} s; Q-learning {np.mean(q_s):.3f} s "
              f"({np.mean(updates) / 1e3:.0f} k updates); "
              f"polish {np.mean(backups):.1f} backups per state (max {np.max(backups):.1f})")
        value_b, error_b, value_t, error_t = [], [], [], []
        for goal in goals[:args.compare]:
            training = agent.set_goal(goal)
            b, t, q = error_order_polish(agent, goal)
            reach = agent._reachable.copy()
            reach[agent.grid.flat_index(goal)] = False
            same = np.allclose(q[reach].max(axis=1), agent.q_table[reach].max(axis=1), atol=1e-3)
            if not same:
                raise SystemExit(f"{name} {goal}: the two orders reached different tables")
            value_b.append(training.polish_backups / component)
            value_t.append(training.polish_s)
            error_b.append(b / component)
            error_t.append(t)
        if value_b:
            print(f"  polish order over {len(value_b)} destinations (same tables): value order "
                  f"{np.mean(value_b):.1f} backups per state, {np.mean(value_t):.2f} s; error order "
                  f"{np.mean(error_b):.1f} backups per state, {np.mean(error_t):.2f} s")


if __name__ == "__main__":
    main()
