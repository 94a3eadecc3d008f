"""What the coverage agent learns, how long it trains, and how fast it adapts online; prints figures.

Run: scripts/in-workspace python benchmarks/bench_coverage.py [--starts N] [--samples N]

Per paper scenario (its band) and per configuration (tuned defaults; the paper's alpha 0.8,
gamma 0.5 from take-off without the sweep polish):

* training time: Q-learning episodes and the prioritized-sweeping polish (wall time);
* greedy -> covered: share of the reachable free cells whose greedy action enters a
  covered cell, next to the largest possible share (cells with at least one covered neighbour);
* escape: from N random reachable outage cells, a greedy coverage-only flight (step cap 200):
  share that reaches a covered cell, and its mean steps against the BFS optimum;
* outage of coverage-only flights: N random reachable starts, 100 greedy steps each, share of
  the steps spent in outage (a random walk of the same length for comparison).

Online adaptation (tuned defaults): the agent's prior is the radio map WITHOUT shadowing
(the model knows the mean path loss, not the shadowing), the truth is the scenario's map WITH
shadowing; the agent observes noisy measurements (``radio_map.measure``: fading and noise) at
the ``--samples`` cells of a flight of straight legs from take-off. Printed: the share of cells
whose covered/outage belief matches the truth, before and after, in the visited cells, in the
unvisited cells within 50 m of the flight and in all reachable cells; for the default kernel
rule and for a point rule (each measurement corrects its own cell only); the observe time per
sample and the refresh work until the table has converged (backups, wall time, 20 ms slices).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections import deque

import numpy as np
from sar_core.qlearning import greedy_policy
from sar_core.radio_map import RadioConfig, compute_radio_map, flyable_mask, measure
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_coverage.coverage_agent import CoverageAgent, CoverageConfig
from sar_coverage.radio_map_estimate import RadioEstimateConfig

SCENARIOS = ("900mhz-5pct", "1800mhz-15pct", "2100mhz-30pct")


def distance_to_coverage(agent: CoverageAgent) -> np.ndarray:
    """BFS steps from every state to the nearest covered free cell (inf if none), over unblocked moves."""
    covered = agent.covered.ravel() & ~agent.occupied_flat
    dist = np.full(covered.size, np.inf)
    queue = deque(np.flatnonzero(covered).tolist())
    dist[covered] = 0
    # Moves are symmetric: a BFS outwards from the covered cells over the same moves.
    while queue:
        t = queue.popleft()
        for a in range(agent.next_state.shape[1]):
            if agent.blocked[t, a]:
                continue
            s = int(agent.next_state[t, a])
            if dist[s] == np.inf:
                dist[s] = dist[t] + 1
                queue.append(s)
    return dist


def evaluate(
    agent: CoverageAgent, starts: np.ndarray, outage_starts: np.ndarray, rng: np.random.Generator
) -> dict:
    pi = greedy_policy(agent.q_table, np.random.default_rng(0))
    covered = agent.covered.ravel()
    states = np.arange(pi.size)
    reach = agent._reachable
    enters = covered[agent.next_state[states, pi]] & ~agent.blocked[states, pi]
    possible = (covered[agent.next_state] & ~agent.blocked).any(axis=1)
    dist = distance_to_coverage(agent)
    escaped, steps, optimal = 0, [], []
    for s0 in outage_starts:
        s = int(s0)
        for t in range(1, 201):
            s = int(agent.next_state[s, pi[s]])
            if covered[s]:
                escaped += 1
                steps.append(t)
                optimal.append(dist[s0])
                break
    in_outage, random_outage = [], []
    for s0 in starts:
        s, r = int(s0), int(s0)
        for _ in range(100):
            s = int(agent.next_state[s, pi[s]])
            r = int(agent.next_state[r, rng.integers(agent.next_state.shape[1])])
            in_outage.append(not covered[s])
            random_outage.append(not covered[r])
    return {
        "greedy_covered": float(enters[reach].mean()),
        "possible": float(possible[reach].mean()),
        "escaped": escaped / max(len(outage_starts), 1),
        "escape_steps": float(np.mean(steps)) if steps else float("nan"),
        "escape_optimal": float(np.mean(optimal)) if optimal else float("nan"),
        "flight_outage": float(np.mean(in_outage)),
        "random_outage": float(np.mean(random_outage)),
    }


def online(world, radio: RadioConfig, samples: int, rng: np.random.Generator) -> dict:
    truth = compute_radio_map(world, radio)
    prior = compute_radio_map(world, dataclasses.replace(radio, shadowing=False))
    true_covered = truth.snr_db >= radio.snr_threshold_db
    # The flight: straight legs (keep the direction with probability 0.9 while it is free).
    probe = CoverageAgent.from_world(world, prior, CoverageConfig())
    s = probe.grid.flat_index(world.takeoff_cell)
    action = 0
    path = []
    for _ in range(samples):
        if probe.blocked[s, action] or rng.random() > 0.9:
            action = int(rng.choice(np.flatnonzero(~probe.blocked[s])))
        s = int(probe.next_state[s, action])
        path.append(probe.grid.cell_of_index(s))
    readings = [measure(truth, probe.grid.cell_center_m(cell), rng)[0] for cell in path]
    visited = np.zeros(probe.shape, dtype=bool)
    visited[tuple(np.array(path).T)] = True
    near = np.zeros_like(visited)
    r = 5  # cells: 50 m around the flight
    for i, j, k in np.argwhere(visited):
        near[max(i - r, 0):i + r + 1, max(j - r, 0):j + r + 1, max(k - r, 0):k + r + 1] = True
    reach = probe._reachable.reshape(probe.shape)
    zones = {"visited": visited & reach, "near": near & ~visited & reach, "all": reach}
    out = {"visited_cells": int(zones["visited"].sum()), "near_cells": int(zones["near"].sum())}
    for label, estimate in (("kernel", None), ("point", RadioEstimateConfig(correlation_length_m=1.0,
                                                                          kernel_radius_sigmas=1.0))):
        agent = CoverageAgent.from_world(world, prior, CoverageConfig(), estimate)
        agent.train()
        right = agent.covered == true_covered
        out[f"{label}_before"] = {z: float(right[m].mean()) for z, m in zones.items()}
        t0 = time.perf_counter()
        for cell, snr in zip(path, readings, strict=True):
            agent.observe(cell, snr)
        out[f"{label}_observe_ms"] = 1e3 * (time.perf_counter() - t0) / samples
        right = agent.covered == true_covered
        out[f"{label}_after"] = {z: float(right[m].mean()) for z, m in zones.items()}
        backups, refresh_s, slices = 0, 0.0, 0
        while agent.pending:
            t0 = time.perf_counter()
            backups += agent.refresh(budget_s=0.02).backups
            refresh_s += time.perf_counter() - t0
            slices += 1
        out[f"{label}_refresh"] = (backups, refresh_s, slices)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=200, help="flight starts per evaluation (default 200)")
    parser.add_argument("--samples", type=int, default=2000, help="online measurements (default 2000)")
    args = parser.parse_args()
    print(f"{'scenario':<15} {'config':<6} {'train s':>13} {'greedy->cov':>11} {'escape':>16} "
          f"{'flight outage':>14}")
    for name in SCENARIOS:
        scenario = load_scenario(name)
        world = build_world(scenario.world)
        radio = scenario.section(RadioConfig, "radio.")
        radio_map = compute_radio_map(world, radio)
        print(f"{name}: {radio.f_mhz:g} MHz, {radio_map.outage_share(flyable_mask(world)):.1%} of the "
              f"flyable cells in outage (SNR < {radio.snr_threshold_db:g} dB)")
        rng = np.random.default_rng(1)
        for label, config in (("tuned", CoverageConfig()), ("paper", CoverageConfig.paper())):
            agent = CoverageAgent.from_world(world, radio_map, config)
            training = agent.train()
            reach = np.flatnonzero(agent._reachable)
            outage = reach[~agent.covered.ravel()[reach]]
            starts = rng.choice(reach, args.starts)
            outage_starts = rng.choice(outage, min(args.starts, outage.size), replace=False)
            e = evaluate(agent, starts, outage_starts, rng)
            print(f"{name:<15} {label:<6} {training.q_learning_s:>5.2f} + {training.polish_s:>4.2f} "
                  f"{e['greedy_covered']:>6.1%}/{e['possible']:.0%} "
                  f"{e['escaped']:>5.0%} {e['escape_steps']:>4.1f}/{e['escape_optimal']:>4.1f} st "
                  f"{e['flight_outage']:>6.1%} (rw {e['random_outage']:.0%})")
        o = online(world, radio, args.samples, np.random.default_rng(2))
        print(f"  online, {args.samples} samples along a flight ({o['visited_cells']} cells visited, "
              f"{o['near_cells']} unvisited within 50 m): belief right (visited / near / all reachable)")
        for label in ("kernel", "point"):
            b, a = o[f"{label}_before"], o[f"{label}_after"]
            backups, refresh_s, slices = o[f"{label}_refresh"]
            print(f"    {label:<6} {b['visited']:.1%} / {b['near']:.1%} / {b['all']:.1%} -> "
                  f"{a['visited']:.1%} / {a['near']:.1%} / {a['all']:.1%}; observe "
                  f"{o[f'{label}_observe_ms']:.2f} ms/sample; refresh to convergence {backups} backups, "
                  f"{refresh_s:.3f} s in {slices} slice(s) of <= 20 ms")

if __name__ == "__main__":
    main()
