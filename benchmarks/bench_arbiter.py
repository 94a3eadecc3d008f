"""Flights of the two agents combined by the arbiter, against the exact references; prints figures.

Run: scripts/in-workspace python benchmarks/bench_arbiter.py [--destinations N] [--scenarios A B ...]
         [--sections flights penalties budgets adaptive] [--penalties P ...] [--budgets B ...]

Every flight is ``sar_arbiter.combined_rollout`` from the take-off cell, with the node's step
cap and revisit window (``mission.*`` defaults), as ``sar-uav bench paper`` flies them; the
strategic table (tuned defaults) is trained per destination. Scores use the scenario's true
radio map, on which the coverage tables are trained too (the belief = the truth).

``flights``: per scenario, N random reachable destinations (seeded), these methods:

* strategic: the strategic agent alone;
* paper: Algorithm 3 as printed (``arbiter.mode: paper``, no guard) with the band table;
* safe, band table: the safe rule with the paper's goal-agnostic coverage table
  (Algorithm 2, ``coverage.goal_conditioned: false``, rewards +1 / -1);
* safe, goal table: the safe rule with the goal-conditioned coverage table (the defaults);
* goal table alone: the goal table's own greedy flight (what the arbiter could follow);
* min-outage and A*: the exact optima (``sar_core.reference_paths``).

Columns: arrivals, crashes, outage cells entered per flight, outage step % (outage moves over
all moves, pooled, as the bench's ``outage_step_pct``), mean path / A* over the arrived flights,
mean coverage moves (the arbiter took the coverage action), and the goal tables' training time.

``penalties``: the trade-off of ``coverage.outage_penalty``: outage step % and path ratio of the
goal table alone and of the safe rule with it, per penalty, scaled by the flight's length
(``outage_penalty_reference_steps``, the default) and constant (reference 0: in steps).

``budgets``: the same for ``arbiter.detour_budget_steps`` at the default penalty.

``adaptive``: a channel change (an interference zone of ``--zone-db`` dB over a cylinder of
``--zone-radius-m`` around the middle of take-off and base station, the ``sim.interference_*``
model of ``sar_sim``) after the tables were trained. The same destinations are flown ``--rounds`` times by
a frozen agent (no measurements) and by an adaptive one, which feeds every flown cell's
measured SNR (post-change truth + N(0, 2 dB)) to ``observe`` and runs ``refresh`` after each
flight; ``set_goal`` trains each flight's table on the current belief. Printed: outage steps
per flight by the post-change truth, per round, and the min-outage optimum after the change.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from sar_arbiter.combined_rollout import combined_rollout
from sar_arbiter.decision import ArbiterConfig
from sar_arbiter.mission_tracker import MissionConfig
from sar_core.grid import Cell
from sar_core.qlearning import greedy_policy
from sar_core.radio_map import RadioConfig, compute_radio_map
from sar_core.reachability import sample_destinations
from sar_core.reference_paths import min_outage_path, outage_count, shortest_path
from sar_core.rollout import FlightOutcome, FlightRecord, greedy_rollout
from sar_core.scenario import load_scenario
from sar_core.world import World, build_world
from sar_coverage.coverage_agent import CoverageAgent, CoverageConfig
from sar_planner.strategic_agent import StrategicAgent, StrategicConfig
from sar_sim.uav_sim import ChannelChange, apply_channel_change

SCENARIOS = ("900mhz-5pct", "1800mhz-15pct", "2100mhz-30pct")
SECTIONS = ("flights", "penalties", "budgets", "adaptive")
# The goal-agnostic band table (Algorithm 2) and the safe rule's setting for it.
BAND = CoverageConfig(goal_conditioned=False)
BAND_ARBITER = ArbiterConfig(detour_choice="cheapest")
MEASUREMENT_STD_DB = 2.0


@dataclasses.dataclass
class Scene:
    """One scenario's world, truth and agents."""

    name: str
    world: World
    snr_db: np.ndarray
    outage: np.ndarray
    threshold_db: float
    strategic: StrategicAgent
    goals: list[Cell]
    mission: MissionConfig
    radio_map: object

    def strategic_q(self, goal: Cell) -> np.ndarray:
        return self.strategic.train(goal).q


@dataclasses.dataclass
class Tally:
    """Flights of one method."""

    outcomes: list[str] = dataclasses.field(default_factory=list)
    outage: list[int] = dataclasses.field(default_factory=list)
    moves: list[int] = dataclasses.field(default_factory=list)
    ratios: list[float] = dataclasses.field(default_factory=list)
    coverage_moves: list[int] = dataclasses.field(default_factory=list)
    seconds: list[float] = dataclasses.field(default_factory=list)

    def add(self, record: FlightRecord, outage: np.ndarray, astar_steps: int,
            coverage_moves: int = 0) -> None:
        self.outcomes.append(record.outcome.value)
        self.outage.append(outage_count(record.cells, outage))
        self.moves.append(record.steps)
        if record.outcome is FlightOutcome.ARRIVED and astar_steps > 0:
            self.ratios.append(record.steps / astar_steps)
        self.coverage_moves.append(coverage_moves)

    def row(self, label: str) -> str:
        n = len(self.outcomes)
        arrived = self.outcomes.count("arrived")
        crashed = self.outcomes.count("crashed")
        pct = 100.0 * sum(self.outage) / max(sum(self.moves), 1)
        ratio = f"{np.mean(self.ratios):6.3f}" if self.ratios else "     -"
        train = ""
        if self.seconds:
            train = f"  goal table {np.mean(self.seconds):.2f} s (max {np.max(self.seconds):.2f})"
        return (f"  {label:<22} arrived {arrived:>3}/{n}  crashed {crashed:>2}  outage cells "
                f"{np.mean(self.outage):5.2f}  outage steps {pct:5.2f} %  path/A* {ratio}  "
                f"coverage moves {np.mean(self.coverage_moves):5.1f}{train}")


def load_scene(name: str, destinations: int) -> Scene:
    scenario = load_scenario(name)
    world = build_world(scenario.world)
    radio = scenario.section(RadioConfig, "radio.")
    radio_map = compute_radio_map(world, radio)
    goals = sample_destinations(world, destinations, np.random.default_rng(0), distinct=True)
    return Scene(
        name, world, radio_map.snr_db, radio_map.outage_mask(), radio.snr_threshold_db,
        StrategicAgent.from_world(world, StrategicConfig()), goals,
        scenario.section(MissionConfig, "mission."), radio_map,
    )


def arbitrated(scene: Scene, goal: Cell, coverage_q: np.ndarray | None, arbiter: ArbiterConfig,
               guard: bool = True) -> tuple[FlightRecord, int]:
    flight = combined_rollout(
        scene.strategic_q(goal), coverage_q, scene.world.occupied, scene.world.takeoff_cell, goal,
        arbiter, scene.mission.max_steps, revisit_window_steps=scene.mission.revisit_window_steps,
        guard=guard, cell_size_m=scene.world.grid.cell_size_m,
    )
    return flight.record, flight.coverage_moves


def alone(agent: CoverageAgent, goal: Cell, max_steps: int, start: Cell | None = None) -> FlightRecord:
    """The coverage table's own greedy flight (ties broken once, seeded)."""
    pi = greedy_policy(agent.q_table, np.random.default_rng(0))
    first = agent.takeoff_cell if start is None else start
    return greedy_rollout(
        pi.__getitem__, agent.next_state, agent.occupied_flat, agent.grid.flat_index(first),
        agent.grid.flat_index(goal), max_steps, grid=agent.grid,
    )


def timed_goal(agent: CoverageAgent, goal: Cell, tally: Tally) -> np.ndarray:
    t0 = time.perf_counter()
    agent.set_goal(goal)
    tally.seconds.append(time.perf_counter() - t0)
    return agent.q_table


def flights_section(scene: Scene) -> None:
    band = CoverageAgent.from_world(scene.world, scene.radio_map, BAND)
    band.train()
    goal_agent = CoverageAgent.from_world(scene.world, scene.radio_map, CoverageConfig())
    safe, paper = ArbiterConfig(), ArbiterConfig(mode="paper")
    tallies = {k: Tally() for k in ("strategic", "paper", "safe, band table", "safe, goal table",
                                    "goal table alone", "min-outage", "A*")}
    for goal in scene.goals:
        astar = shortest_path(scene.world.occupied, scene.world.takeoff_cell, goal)
        best = min_outage_path(scene.world.occupied, scene.outage, scene.world.takeoff_cell, goal)
        n = len(astar) - 1
        for label, cells in (("A*", astar), ("min-outage", best)):
            record = FlightRecord(cells, FlightOutcome.ARRIVED, len(cells) - 1, 0.0)
            tallies[label].add(record, scene.outage, n)
        tallies["strategic"].add(arbitrated(scene, goal, None, safe)[0], scene.outage, n)
        tallies["paper"].add(*_with(arbitrated(scene, goal, band.q_table, paper, guard=False), scene, n))
        band_flight = arbitrated(scene, goal, band.q_table, BAND_ARBITER)
        tallies["safe, band table"].add(*_with(band_flight, scene, n))
        q = timed_goal(goal_agent, goal, tallies["safe, goal table"])
        tallies["safe, goal table"].add(*_with(arbitrated(scene, goal, q, safe), scene, n))
        tallies["goal table alone"].add(alone(goal_agent, goal, scene.mission.max_steps), scene.outage, n)
    for label, tally in tallies.items():
        print(tally.row(label))


def _with(result: tuple[FlightRecord, int], scene: Scene, n: int) -> tuple:
    record, coverage_moves = result
    return record, scene.outage, n, coverage_moves


def sweep_section(scene: Scene, variants: list[tuple[str, CoverageConfig, ArbiterConfig]]) -> None:
    astar = [len(shortest_path(scene.world.occupied, scene.world.takeoff_cell, g)) - 1 for g in scene.goals]
    for label, coverage, arbiter in variants:
        agent = CoverageAgent.from_world(scene.world, scene.radio_map, coverage)
        lone, combined = Tally(), Tally()
        for goal, n in zip(scene.goals, astar, strict=True):
            q = timed_goal(agent, goal, combined)
            lone.add(alone(agent, goal, scene.mission.max_steps), scene.outage, n)
            combined.add(*_with(arbitrated(scene, goal, q, arbiter), scene, n))
        print(f"  {label}")
        print("  " + lone.row("goal table alone"))
        print("  " + combined.row("safe, goal table"))


def adaptive_section(scene: Scene, zone_radius_m: float, zone_db: float, rounds: int) -> None:
    world = scene.world
    mid = 0.5 * (world.grid.cell_center_m(world.takeoff_cell)[:2] + world.bs_position_m[:2])
    change = ChannelChange(interference_xy_m=(float(mid[0]), float(mid[1])),
                           interference_radius_m=zone_radius_m, interference_db=zone_db)
    centres = world.grid.centers_m()
    after = apply_channel_change(scene.snr_db, scene.snr_db, centres, change)[0]
    with np.errstate(invalid="ignore"):
        outage_after = (after < scene.threshold_db) & ~world.occupied
    print(f"  zone: {zone_db:g} dB within {zone_radius_m:g} m of ({mid[0]:.0f}, {mid[1]:.0f}) m; "
          f"outage share of the free cells {np.mean(scene.outage[~world.occupied]):.1%} -> "
          f"{np.mean(outage_after[~world.occupied]):.1%}")
    optimum = [outage_count(min_outage_path(world.occupied, outage_after, world.takeoff_cell, g),
                            outage_after) for g in scene.goals]
    rng = np.random.default_rng(7)
    agents = {"frozen": CoverageAgent.from_world(world, scene.radio_map, CoverageConfig()),
              "adaptive": CoverageAgent.from_world(world, scene.radio_map, CoverageConfig())}
    for label, agent in agents.items():
        for r in range(rounds):
            lone, combined, backups = [], [], 0
            for goal in scene.goals:
                agent.set_goal(goal)
                record, _ = arbitrated(scene, goal, agent.q_table, ArbiterConfig())
                combined.append(outage_count(record.cells, outage_after))
                lone.append(outage_count(alone(agent, goal, scene.mission.max_steps).cells, outage_after))
                if label == "adaptive":
                    for cell in record.cells:
                        agent.observe(cell, float(after[cell] + MEASUREMENT_STD_DB * rng.standard_normal()))
                    while agent.pending:
                        backups += agent.refresh(budget_s=1.0).backups
            note = f", refresh backups {backups}" if label == "adaptive" else ""
            print(f"  {label:<8} round {r + 1}: outage cells per flight: safe, goal table "
                  f"{np.mean(combined):5.2f}; goal table alone {np.mean(lone):5.2f}{note}")
    print(f"  min-outage optimum after the change: {np.mean(optimum):5.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--destinations", type=int, default=30, help="destinations per scenario (default 30)")
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
    parser.add_argument("--sections", nargs="+", default=["flights"], choices=SECTIONS)
    parser.add_argument("--penalties", nargs="+", type=float, default=[0.5, 1.0, 1.5, 2.0, 4.0],
                        help="'penalties' section: -coverage.outage_penalty values at the default reference")
    parser.add_argument("--constant-penalties", nargs="+", type=float, default=[1.0, 1.25, 1.5, 2.0, 8.0],
                        help="'penalties' section: the same with no scaling (reference 0)")
    parser.add_argument("--budgets", nargs="+", type=int, default=[0, 10, 20, 40, 1000],
                        help="detour budgets (steps) of the 'budgets' section")
    parser.add_argument("--zone-radius-m", type=float, default=150.0)
    parser.add_argument("--zone-db", type=float, default=20.0)
    parser.add_argument("--rounds", type=int, default=2,
                        help="adaptive section: rounds over the destinations")
    args = parser.parse_args()
    for name in args.scenarios:
        scene = load_scene(name, args.destinations)
        share = np.mean(scene.outage[~scene.world.occupied])
        print(f"{name}: {share:.1%} of the free cells in outage; {len(scene.goals)} destinations")
        if "flights" in args.sections:
            flights_section(scene)
        if "penalties" in args.sections:
            reference = CoverageConfig().outage_penalty_reference_steps
            runs = [(p, reference) for p in args.penalties] + [(p, 0.0) for p in args.constant_penalties]
            sweep_section(scene, [
                (f"outage_penalty -{p:g}, reference {r:g} steps",
                 CoverageConfig(outage_penalty=-p, outage_penalty_reference_steps=r), ArbiterConfig())
                for p, r in runs
            ])
        if "budgets" in args.sections:
            sweep_section(scene, [(f"detour_budget_steps {b}", CoverageConfig(),
                                   ArbiterConfig(detour_budget_steps=b)) for b in args.budgets])
        if "adaptive" in args.sections:
            adaptive_section(scene, args.zone_radius_m, args.zone_db, args.rounds)


if __name__ == "__main__":
    main()
