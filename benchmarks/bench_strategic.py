"""Quality and training time of the Strategic Planning Agent on the three paper scenarios.

Usage: scripts/in-workspace python benchmarks/bench_strategic.py [--destinations N] [--scenarios A B ...]
           [--random-starts K] [--single-table-episodes M] [--quick]

For every scenario it draws N reachable destinations (seeded), trains one goal-conditioned
table per destination on demand and flies greedily from the take-off cell, then compares the
flown length with the exact shortest path (``sar_core.reference_paths``). Rows:
  * tuned              the project defaults (StrategicConfig());
  * tuned gamma 0.5    the same with the paper's myopic discount;
  * paper              alpha 0.8, gamma 0.5, Q = 0, every episode from take-off (StrategicConfig.paper());
  * paper gamma 0.9 / 0.99   the paper's set-up with a longer horizon: is gamma the culprit?
  * paper single table the paper's literal scheme: ONE position-only table trained over random
                       destinations (a new one every episode), then asked to fly to each test destination.
Columns: arrival / crash / loop / time-out shares of the flights, the mean and worst ratio of
flown length to the A* optimum over arrived flights, and the training time per destination
(after a warm-up that loads the compiled kernels). ``--random-starts K`` adds, for the tuned
row, K extra flights per destination from random reachable cells (how well the table serves
a UAV pushed off its path, e.g. by the coverage agent).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np
from sar_core.qlearning import run_episodes
from sar_core.reachability import reachable_mask, sample_destinations
from sar_core.reference_paths import path_length_m, shortest_path
from sar_core.rollout import FlightOutcome
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_planner.strategic_agent import StrategicAgent, StrategicConfig

SCENARIOS = ("900mhz-5pct", "1800mhz-15pct", "2100mhz-30pct")
OUTCOMES = (FlightOutcome.ARRIVED, FlightOutcome.CRASHED, FlightOutcome.LOOPING, FlightOutcome.TIMED_OUT)


def _row(label: str, outcomes: Counter, ratios: list[float], times_s: list[float], note: str = "") -> str:
    n = sum(outcomes.values())
    shares = " ".join(f"{100.0 * outcomes[o] / n:>6.1f}" for o in OUTCOMES)
    ratio = f"{np.mean(ratios):>7.4f} {np.max(ratios):>7.3f}" if ratios else f"{'-':>7} {'-':>7}"
    timing = f"{np.mean(times_s):>7.3f} {np.max(times_s):>7.3f}" if times_s else f"{'-':>7} {'-':>7}"
    return f"  {label:<22} {n:>5} {shares} {ratio} {timing}{note}"


def _optima(world, goals) -> list[float]:
    cell_m = world.grid.cell_size_m
    return [path_length_m(shortest_path(world.occupied, world.takeoff_cell, g), cell_m) for g in goals]


def evaluate(label: str, world, goals, optima, config: StrategicConfig, random_starts: int, rng) -> list[str]:
    agent = StrategicAgent.from_world(world, config)
    outcomes, ratios, times_s = Counter(), [], []
    off_path = Counter()
    reachable = np.flatnonzero(reachable_mask(world).ravel())
    for goal, optimum in zip(goals, optima, strict=True):
        result = agent.train(goal)
        times_s.append(result.train_time_s)
        record = agent.fly(goal)
        outcomes[record.outcome] += 1
        if record.arrived:
            ratios.append(record.path_length_m / optimum)
        for start in rng.choice(reachable, random_starts):
            off_path[agent.fly(goal, world.grid.cell_of_index(int(start))).outcome] += 1
        agent.forget()  # one table per destination, as on demand; keep memory flat
    lines = [_row(label, outcomes, ratios, times_s)]
    if random_starts:
        lines.append(_row("  from random starts", off_path, [], []))
    return lines


def single_table(label: str, world, goals, optima, config: StrategicConfig, episodes: int, rng) -> str:
    """The paper's literal scheme: one table, a random destination every episode, from take-off."""
    agent = StrategicAgent.from_world(world, config)
    q = np.zeros(agent.next_state.shape, dtype=np.float32)
    t0 = time.perf_counter()
    start = np.array([agent.takeoff_state], dtype=np.int32)
    for e, goal in enumerate(sample_destinations(world, episodes, rng)):
        goal_state = np.array([agent.grid.flat_index(goal)], dtype=np.int32)
        run_episodes(q, agent.next_state, agent.reward_table(goal), agent.terminal, start, goal_state,
                     config.arrival_reward, config, episode_offset=e, seed=(config.seed + e) % 2**32)
    train_s = time.perf_counter() - t0
    outcomes, ratios = Counter(), []
    for goal, optimum in zip(goals, optima, strict=True):
        agent.set_table(goal, q)
        record = agent.fly(goal)
        outcomes[record.outcome] += 1
        if record.arrived:
            ratios.append(record.path_length_m / optimum)
    return _row(label, outcomes, ratios, [train_s], f"   (one table, {episodes} episodes)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--destinations", type=int, default=100)
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--random-starts", type=int, default=0)
    parser.add_argument("--single-table-episodes", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=2024, help="seed of the destination draw")
    parser.add_argument("--quick", action="store_true", help="tuned and paper rows only")
    args = parser.parse_args()
    rows: list[tuple[str, StrategicConfig]] = [("tuned", StrategicConfig())]
    if not args.quick:
        rows.append(("tuned gamma 0.5", StrategicConfig(gamma=0.5)))
    rows.append(("paper", StrategicConfig.paper()))
    if not args.quick:
        rows += [("paper gamma 0.9", StrategicConfig.paper(gamma=0.9)),
                 ("paper gamma 0.99", StrategicConfig.paper(gamma=0.99))]
    header = (f"  {'config':<22} {'n':>5} {'arr%':>6} {'crash%':>6} {'loop%':>6} {'tout%':>6}"
              f" {'len/A*':>7} {'worst':>7} {'train_s':>7} {'max_s':>7}")
    for name in args.scenarios:
        world = build_world(load_scenario(name).world)
        rng = np.random.default_rng(args.seed)
        goals = sample_destinations(world, args.destinations, rng)
        optima = _optima(world, goals)
        StrategicAgent.from_world(world, StrategicConfig(episodes=10)).train(goals[0])  # warm-up
        print(f"{name}: density {world.config.obstacle_density:.0%}, {world.occupied.mean():.1%} of cells"
              f" solid, take-off {world.takeoff_cell}, {len(goals)} destinations")
        print(header, flush=True)
        for label, config in rows:
            starts = args.random_starts if label == "tuned" else 0
            print("\n".join(evaluate(label, world, goals, optima, config, starts, rng)), flush=True)
        if not args.quick and args.single_table_episodes > 0:
            episodes, paper = args.single_table_episodes, StrategicConfig.paper()
            print(single_table("paper single table", world, goals, optima, paper, episodes, rng))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
