"""The nodes' flight logic without ROS: plan (with re-planning), coverage agent, arbiter, tracker.

The UAV moves to the next cell at once and "measures" the radio model's SNR; everything else is
the code the three nodes run (``goal_planner``, ``CoverageAgent``, ``FlightArbiter``), so these
flights are what the DDS missions fly, minus timing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from sar_arbiter.decision import ArbiterConfig
from sar_arbiter.flight_arbiter import FlightArbiter
from sar_arbiter.mission_tracker import MissionConfig, Outcome
from sar_core.grid import Cell
from sar_core.radio_map import RadioConfig, compute_radio_map
from sar_core.reachability import reachable_mask
from sar_core.reference_paths import shortest_path
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_coverage.coverage_agent import CoverageAgent, CoverageConfig
from sar_planner.goal_planner import PlanFlights, plan_arrives, train_plan
from sar_planner.strategic_agent import StrategicConfig
from sar_tools.mission import default_goal_cell

SCENARIOS = ("900mhz-5pct", "1800mhz-15pct", "2100mhz-30pct")


@dataclass
class Flight:
    outcome: Outcome
    cells: list[Cell]
    outage_steps: int
    replans: int
    detour_steps: int


def fly_offline(name: str, mode: str = "safe", goal_table: bool = True) -> tuple[Flight, int, int]:
    """The default mission of scenario ``name``; also returns A* moves and strategic-alone outage."""
    scenario = load_scenario(name)
    world = build_world(scenario.world)
    radio = scenario.section(RadioConfig, "radio.")
    radio_map = compute_radio_map(world, radio)
    goal = default_goal_cell(world, reachable_mask(world))
    config = StrategicConfig()
    coverage = CoverageAgent.from_world(world, radio_map, CoverageConfig(goal_conditioned=goal_table))
    coverage.train()
    coverage.set_goal(goal)
    flights = PlanFlights(world, config)
    plan = train_plan(world, config, goal)
    alone = flights.flight(plan, world.takeoff_cell)
    alone_outage = sum(1 for c in alone.cells if radio_map.snr_db[c] < radio.snr_threshold_db)

    arbiter = FlightArbiter(world, 6, ArbiterConfig(mode=mode), MissionConfig(), radio.snr_threshold_db)
    arbiter.start(goal)
    cell, stamp, replanned, last = world.takeoff_cell, 0, set(), None
    while not arbiter.tracker.observe(cell, stamp).final:
        if cell != last:
            last = cell
            if cell not in replanned and not plan_arrives(flights.flight(plan, cell)):
                replanned.add(cell)
                plan = train_plan(world, config, goal, cell)
        state = world.grid.flat_index(cell)
        move = arbiter.choose(cell, plan.q[state], coverage.q_row(cell), int(plan.policy[state]),
                              coverage.greedy_action(cell))
        arbiter.tracker.record_link(stamp, float(radio_map.snr_db[cell]))
        if arbiter.record(stamp, cell, move).final:
            break
        cell, stamp = move.next_cell, stamp + 1
    tracker = arbiter.tracker
    optimum = len(shortest_path(world.occupied, world.takeoff_cell, goal)) - 1
    flight = Flight(tracker.outcome, tracker.flown_cells, tracker.outage_steps, len(replanned),
                    arbiter.extra_steps_used)
    assert not any(world.occupied[c] for c in flight.cells)
    return flight, optimum, alone_outage


@pytest.mark.parametrize("name", SCENARIOS)
def test_safe_mode_default_mission_arrives_within_the_detour_budget(name: str) -> None:
    flight, optimum, _ = fly_offline(name)
    assert flight.outcome is Outcome.ARRIVED
    moves = len(flight.cells) - 1
    steps = np.diff(np.asarray(flight.cells), axis=0)
    assert np.all(np.abs(steps).sum(axis=1) == 1)             # one axis move per step, no jumps
    budget = ArbiterConfig().detour_budget_steps
    assert flight.detour_steps <= budget
    # Detours are charged exactly (moves to goal); the rest is the strategic table's own slack
    # (its target: within 5 % of A*) and the moves spent where a re-plan was needed.
    assert optimum <= moves <= optimum + budget + math.ceil(0.05 * optimum) + 2 * flight.replans


@pytest.mark.parametrize(("goal_table", "outcome"), [(True, Outcome.ARRIVED), (False, Outcome.TIMED_OUT)])
def test_paper_mode_arrives_only_with_a_coverage_agent_that_knows_the_goal(
    goal_table: bool, outcome: Outcome
) -> None:
    # Algorithm 3 compares Q-values of two tables with different reward scales: the strategic
    # Q-values (about +100) exceed the coverage ones (goal table: minus the cost to go; band
    # table: about +-10), so "Q1 > Q2" hands every disagreement to the coverage agent. With the
    # goal table that agent flies to the goal; with the paper's band table it does not know the
    # goal, and the step cap ends the flight. The guard keeps both out of obstacles.
    flight, _, _ = fly_offline("900mhz-5pct", mode="paper", goal_table=goal_table)
    assert flight.outcome is outcome
    if outcome is Outcome.TIMED_OUT:
        assert len(flight.cells) == MissionConfig().max_steps     # one cell per decided move


def test_a_replan_anchored_where_the_plan_fails_arrives_from_there() -> None:
    world = build_world(load_scenario("2100mhz-30pct").world)
    config = StrategicConfig()
    goal = default_goal_cell(world, reachable_mask(world))
    plan = train_plan(world, config, goal)
    flights = PlanFlights(world, config)
    assert plan.anchor is None and plan_arrives(flights.flight(plan, world.takeoff_cell))
    # Cells far from the take-off flight, where the table was rarely trained; some do not arrive.
    candidates = np.argwhere(reachable_mask(world))[::97]
    failing = [tuple(int(v) for v in c) for c in candidates
               if not plan_arrives(flights.flight(plan, tuple(int(v) for v in c)))]
    assert failing, "every sampled cell arrives: nothing to re-plan (test needs a poorer table)"
    for cell in failing[:3]:
        replan = train_plan(world, config, goal, cell)
        assert replan.anchor == cell and replan.source == "trained"
        assert plan_arrives(flights.flight(replan, cell))


def test_the_store_keeps_the_take_off_table_of_a_goal(tmp_path) -> None:  # noqa: ANN001
    world = build_world(load_scenario("900mhz-5pct").world)
    config = StrategicConfig()
    goal = default_goal_cell(world, reachable_mask(world))
    first = train_plan(world, config, goal, store_dir=str(tmp_path))
    second = train_plan(world, config, goal, store_dir=str(tmp_path))
    assert first.source == "trained: no stored table" and first.saved
    assert second.source == "loaded" and second.store_message == ""
    assert np.array_equal(first.q, second.q) and np.array_equal(first.policy, second.policy)
    anchored = train_plan(world, config, goal, world.takeoff_cell, store_dir=str(tmp_path))
    assert anchored.source == "trained" and not anchored.saved     # re-plans are not stored
