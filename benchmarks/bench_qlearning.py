"""Speed of the Q-learning engine: compiled (numba) against the same algorithm in plain Python.

Usage: scripts/in-workspace python benchmarks/bench_qlearning.py [--scenario NAME] [--repeats N]

Workload: the Strategic Planning Agent's MDP on the scenario's real world (default grid,
100 x 100 x 10 cells, 6 actions) for a far destination, in two regimes:
  * paper:  Q = 0, every episode from the take-off cell, epsilon 1 -> 0.05 (heavy exploration,
            zero-initialised rows full of ties);
  * tuned:  the strategic defaults (heuristic Q, exploring starts, epsilon 0.1 -> 0).
For each it prints the compiled engine's Q-updates per second (best of --repeats runs after
a warm-up), the plain-Python figures on a prefix of the same episodes, and the ratios:
  * plain Python / NumPy: ``sar_core.qlearning.plain_python_run_episodes``, a Python loop over
    the engine's NumPy arrays (the reference the tests check bit-identity against);
  * plain Python / lists: the same loop on stdlib lists and an ``array('f')``, the fastest
    plain-Python form found (defined below), as a stronger baseline.
Both plain-Python runs are checked to leave the same Q-table as the engine.

Times are CPU time of this process (``time.process_time``): updates per second of one core,
which other processes competing for the cores inflate far less than wall time.
"""

from __future__ import annotations

import argparse
import time
from array import array

import numpy as np
from sar_core.qlearning import (
    EpisodeStats,
    QLearningConfig,
    _BlockStream,
    _index_py,
    epsilon_at,
    plain_python_run_episodes,
    run_episodes,
)
from sar_core.reference_paths import free_component
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_planner.strategic_agent import StrategicAgent, StrategicConfig

PLAIN_UPDATES = 150_000  # updates given to each plain-Python run (a few seconds)


def to_lists(q, next_state, reward, terminal):
    """The tables as stdlib containers: Q as a flat float32 array('f'), the rest as nested lists."""
    return array("f", q.ravel().tobytes()), next_state.tolist(), reward.tolist(), terminal.tolist()


def lists_run_episodes(qf, nxt, rew, term, n_actions, start_states, goal_states, goal_reward, config):
    """The engine's algorithm on the ``to_lists`` containers; same stream, same result. Returns updates."""
    stream = _BlockStream(config.seed)
    alpha, gamma, total = float(config.alpha), float(config.gamma), 0
    for e in range(len(start_states)):
        eps = epsilon_at(config.epsilon_start, config.epsilon_floor, config.epsilon_decay, e)
        s, goal, t = int(start_states[e]), int(goal_states[e]), 0
        while t < config.max_steps:
            base = s * n_actions
            u = stream.uniform() if eps > 0.0 else 1.0
            if u < eps:
                a = _index_py(u / eps, n_actions)
            else:
                row = qf[base:base + n_actions]
                best = max(row)
                tied = [b for b in range(n_actions) if row[b] == best]
                a = tied[0] if len(tied) == 1 else tied[_index_py(stream.uniform(), len(tied))]
            s2 = nxt[s][a]
            t += 1
            if s2 == goal:
                r, done = float(goal_reward), True
            else:
                r, done = rew[s][a], term[s][a]
            target = r if done else r + gamma * max(qf[s2 * n_actions:(s2 + 1) * n_actions])
            qf[base + a] = qf[base + a] + alpha * (target - qf[base + a])
            if done:
                break
            s = s2
        total += t
    return total


def _prefix(stats: EpisodeStats, budget: int) -> int:
    """Number of leading episodes whose updates add up to at most ``budget`` (at least 1)."""
    return max(1, int(np.searchsorted(np.cumsum(stats.steps), budget, side="right")))


def bench(label: str, agent: StrategicAgent, goal, q0, starts, config: QLearningConfig, repeats: int) -> None:
    reward = agent.reward_table(goal)
    goals = np.full(starts.shape, agent.grid.flat_index(goal), dtype=np.int32)
    args = (agent.next_state, reward, agent.terminal)
    run_episodes(q0.copy(), *args, starts[:2], goals[:2], config.arrival_reward, config)  # compile or load
    best = 0.0
    for _ in range(repeats):
        q = q0.copy()
        t0 = time.process_time()
        stats = run_episodes(q, *args, starts, goals, config.arrival_reward, config)
        best = max(best, stats.updates / (time.process_time() - t0))
    n = _prefix(stats, PLAIN_UPDATES)
    q_fast = q0.copy()
    fast = run_episodes(q_fast, *args, starts[:n], goals[:n], config.arrival_reward, config)
    q_np = q0.copy()
    t0 = time.process_time()
    plain = plain_python_run_episodes(q_np, *args, starts[:n], goals[:n], config.arrival_reward, config)
    numpy_rate = plain.updates / (time.process_time() - t0)
    tables = to_lists(q0, *args)  # conversion not timed: only the loop is
    t0 = time.process_time()
    lists_updates = lists_run_episodes(
        *tables, q0.shape[1], starts[:n], goals[:n], config.arrival_reward, config
    )
    lists_rate = lists_updates / (time.process_time() - t0)
    q_lists = np.frombuffer(tables[0], dtype=np.float32).reshape(q0.shape)
    same = np.array_equal(q_fast, q_np) and np.array_equal(q_fast, q_lists) and fast.updates == plain.updates
    print(
        f"{label:<7} {stats.updates:>11,d} {best / 1e6:>9.1f}"
        f" {numpy_rate / 1e6:>12.3f} {best / numpy_rate:>7.0f}x"
        f" {lists_rate / 1e6:>12.3f} {best / lists_rate:>7.0f}x   {'yes' if same else 'NO'}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="2100mhz-30pct")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=100_000)
    args = parser.parse_args()
    world = build_world(load_scenario(args.scenario).world)
    agent = StrategicAgent.from_world(world)
    goal = max(
        (c for c in np.argwhere(~world.occupied).tolist()),
        key=lambda c: abs(c[0] - world.takeoff_cell[0]) + abs(c[1] - world.takeoff_cell[1]) - 5 * c[2],
    )
    goal = tuple(int(v) for v in goal)
    rng = np.random.default_rng(0)
    free = np.flatnonzero(free_component(world.occupied, goal).ravel())
    n_states, n_actions = agent.next_state.shape
    print(
        f"scenario {args.scenario}: grid {world.shape} = {n_states:,d} states x {n_actions} actions, "
        f"Q-table float32 {n_states * n_actions * 4 / 1e6:.2f} MB, goal {goal}, {args.episodes:,d} episodes"
    )
    print(f"{'regime':<7} {'updates':>11} {'numba M/s':>9} {'py/numpy M/s':>12} {'ratio':>8}"
          f" {'py/lists M/s':>12} {'ratio':>8}   same Q")
    paper = StrategicConfig.paper(episodes=args.episodes)
    takeoff = np.full(args.episodes, agent.takeoff_state, dtype=np.int32)
    bench("paper", agent, goal, np.zeros((n_states, n_actions), np.float32), takeoff, paper, args.repeats)
    tuned = StrategicConfig(episodes=args.episodes)
    starts = np.where(rng.random(args.episodes) < tuned.takeoff_start_fraction, agent.takeoff_state,
                      rng.choice(free, args.episodes)).astype(np.int32)
    q0 = agent.heuristic_q(goal)
    bench("tuned", agent, goal, q0, starts, tuned, args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
