"""Flights of the two agents combined by the arbiter's rules, against the exact references; prints figures.

Run: scripts/in-workspace python benchmarks/bench_arbiter.py [--destinations N]

Per paper scenario: N random reachable destinations from take-off; per destination the
strategic table (tuned defaults) and the scenario band's coverage table (tuned defaults) are
trained, then flown greedily under four rules (the safe rules are given the blocked moves,
the previous action and the last 20 cells flown as ``revisits``):

* strategic: the strategic agent alone;
* paper: ``decide`` in paper mode (Algorithm 3 as printed);
* safe: safe mode with the exact distance-to-go (a BFS from the goal) and the outage mask
  of the coverage agent's belief;
* safe-q: safe mode without distance-to-go (extra steps estimated from the strategic row).

A flight stops on arrival, a crash, a hold or after 3 x (shortest path) + 50 moves. Printed
per rule: arrivals, crashes, mean path length over the shortest path (arrived flights), and
mean outage cells entered per arrived flight, next to the exact minimum-outage path's.
"""

from __future__ import annotations

import argparse
from collections import deque

import numpy as np
from sar_arbiter.decision import ArbiterConfig, decide
from sar_core.radio_map import RadioConfig, compute_radio_map
from sar_core.reachability import sample_destinations
from sar_core.reference_paths import min_outage_path, outage_count
from sar_core.scenario import load_scenario
from sar_core.transitions import cached_transitions
from sar_core.world import build_world
from sar_coverage.coverage_agent import CoverageAgent, CoverageConfig
from sar_planner.strategic_agent import StrategicAgent, StrategicConfig

SCENARIOS = ("900mhz-5pct", "1800mhz-15pct", "2100mhz-30pct")
RULES = ("strategic", "paper", "safe", "safe-q")
RECENT_CELLS = 20  # the safe rules' "revisits": the last cells flown


def moves_to(goal: int, next_state: np.ndarray, blocked: np.ndarray) -> np.ndarray:
    """Fewest moves from every state to ``goal`` over unblocked moves (inf if none); moves are symmetric."""
    dist = np.full(next_state.shape[0], np.inf)
    dist[goal] = 0.0
    frontier = np.array([goal])
    step = 0
    while frontier.size:
        step += 1
        nbrs = next_state[frontier][~blocked[frontier]]
        nbrs = np.unique(nbrs[np.isinf(dist[nbrs])])
        dist[nbrs] = step
        frontier = nbrs
    return dist


def fly(rule: str, start: int, goal: int, q_s: np.ndarray, coverage: CoverageAgent, dist: np.ndarray,
        outage_flat: np.ndarray, cap: int) -> tuple[str, int, int]:
    """(outcome, moves, outage cells entered) of one flight."""
    # The physics: the grid moves without the coverage agent's "blocked = stay" rule, so that
    # a move into a solid cell is a crash.
    physical_next, _ = cached_transitions(coverage.shape, coverage.config.connectivity)
    config = ArbiterConfig(mode="paper" if rule == "paper" else "safe")
    q_c = coverage.q_table
    covered = coverage.covered.ravel()
    s, previous, extra, entered = start, None, 0, 0
    recent: deque[int] = deque([start], maxlen=RECENT_CELLS)
    for moves in range(1, cap + 1):
        if rule == "strategic":
            action = int(np.argmax(q_s[s]))
        else:
            nxt = coverage.next_state[s]
            decision = decide(
                q_s[s], q_c[s], config, blocked=coverage.blocked[s], previous_action=previous,
                outage_next=~covered[nxt], revisits=np.isin(nxt, recent),
                distance_to_go=dist[nxt] if rule == "safe" else None, extra_steps_used=extra,
            )
            if decision.hold:
                return "hold", moves - 1, entered
            action, extra = int(decision.action), extra + decision.extra_steps
        s = int(physical_next[s, action])
        if coverage.occupied_flat[s]:
            return "crashed", moves, entered
        entered += int(outage_flat[s])
        previous = action
        recent.append(s)
        if s == goal:
            return "arrived", moves, entered
    return "capped", cap, entered


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--destinations", type=int, default=30, help="destinations per scenario (default 30)")
    args = parser.parse_args()
    for name in SCENARIOS:
        scenario = load_scenario(name)
        world = build_world(scenario.world)
        radio = scenario.section(RadioConfig, "radio.")
        radio_map = compute_radio_map(world, radio)
        coverage = CoverageAgent.from_world(world, radio_map, CoverageConfig())
        coverage.train()
        strategic = StrategicAgent.from_world(world, StrategicConfig())
        outage = radio_map.outage_mask()
        outage_flat = outage.ravel()
        start = coverage.grid.flat_index(world.takeoff_cell)
        goals = sample_destinations(world, args.destinations, np.random.default_rng(0), distinct=True)
        results: dict[str, list[tuple[str, int, int]]] = {rule: [] for rule in RULES}
        shortest, best_outage = [], []
        for goal_cell in goals:
            goal = coverage.grid.flat_index(goal_cell)
            q_s = strategic.train(goal_cell).q
            dist = moves_to(goal, coverage.next_state, coverage.blocked)
            shortest.append(dist[start])
            best = min_outage_path(world.occupied, outage, world.takeoff_cell, goal_cell)
            best_outage.append(outage_count(best, outage))
            cap = int(3 * dist[start] + 50)
            for rule in RULES:
                results[rule].append(fly(rule, start, goal, q_s, coverage, dist, outage_flat, cap))
        print(f"{name}: {radio.f_mhz:g} MHz, {radio_map.outage_share():.1%} of the free cells in outage; "
              f"{len(goals)} destinations; min-outage paths enter {np.mean(best_outage):.2f} outage cells")
        for rule in RULES:
            rows = results[rule]
            arrived = [(m, e, d) for (o, m, e), d in zip(rows, shortest, strict=True) if o == "arrived"]
            outcomes = {o: sum(r[0] == o for r in rows) for o in ("arrived", "crashed", "hold", "capped")}
            ratio = np.mean([m / d for m, _, d in arrived]) if arrived else float("nan")
            entered = np.mean([e for _, e, _ in arrived]) if arrived else float("nan")
            print(f"  {rule:<9} arrived {outcomes['arrived']:>3}/{len(rows)}  "
                  f"crashed {outcomes['crashed']:>2}  held {outcomes['hold']:>2}  "
                  f"capped {outcomes['capped']:>2}  path / shortest {ratio:5.3f}  "
                  f"outage cells entered {entered:5.2f}")


if __name__ == "__main__":
    main()
