"""The outage-run guard (``sar_arbiter.outage_run_guard``): no run longer than the failsafe allows.

The world: a 12 x 3 x 1 strip of 10 m cells, take-off (0, 1, 0), goal (11, 1, 0). Every cell of
x = 1 .. 9 is in outage except (5, 0, 0). The shortest path (11 moves, along y = 1) enters a run
of 9 outage cells: 6 s at 15 m/s, over the 5 s timeout (7 cells = 4.67 s is the longest run
that stays within it). Through the covered (5, 0, 0) a 13-move path has runs of 5 and 4 cells.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from outage_grids import random_grid, shortest_path_table
from sar_arbiter.combined_rollout import combined_rollout
from sar_arbiter.decision import ArbiterConfig, Source
from sar_arbiter.flight_arbiter import FlightArbiter
from sar_arbiter.mission_tracker import MissionConfig, Outcome
from sar_arbiter.outage_run_guard import (
    UNREACHED,
    OutageRunGuard,
    flight_guard,
    move_units,
    run_limit_units,
)
from sar_arbiter.steps_to_goal import moves_to_goal
from sar_core.actions import action_deltas
from sar_core.errors import ConfigError
from sar_core.grid import Grid
from sar_core.link_failsafe import LinkLossConfig, outage_runs_s
from sar_core.longest_outage_path import longest_run_cells
from sar_core.motion import MotionConfig
from sar_core.world import World, WorldConfig

SHAPE = (12, 3, 1)
START, GOAL = (0, 1, 0), (11, 1, 0)
STEP_S = 10.0 / 15.0          # one move at the paper's 15 m/s
THRESHOLD_DB = 10.0
SAFE = ArbiterConfig()        # the defaults: safe mode, the guard on


def strip_outage() -> np.ndarray:
    outage = np.zeros(SHAPE, dtype=bool)
    outage[1:10, :, :] = True
    outage[5, 0, 0] = False
    return outage


def strip_world() -> World:
    config = WorldConfig(size_x_m=120.0, size_y_m=30.0, max_altitude_m=10.0, cell_size_m=10.0,
                         takeoff_xy_m=[5.0, 15.0], bs_xy_m=[115.0, 25.0], obstacle_density=0.0,
                         terrain_relief_m=0.0)
    return World(config=config, grid=Grid(config.grid_config), ground_height_m=np.zeros(SHAPE[:2]),
                 occupied=np.zeros(SHAPE, dtype=bool), takeoff_cell=START,
                 bs_position_m=np.array([115.0, 25.0, 60.0]))


def paper_guard(outage: np.ndarray, limit: float = 7) -> OutageRunGuard:
    return OutageRunGuard(np.zeros(SHAPE, dtype=bool), outage, 6, np.ones(6), limit)


def fly(run_guard: OutageRunGuard | None, coverage: bool, config: ArbiterConfig = SAFE):
    occupied = np.zeros(SHAPE, dtype=bool)
    q = shortest_path_table(occupied, GOAL)
    flight = combined_rollout(q, q if coverage else None, occupied, START, GOAL, config, 100,
                              run_guard=run_guard)
    assert flight.record.outcome.value == "arrived"
    return flight


# --- the limit and the units ---------------------------------------------------------------

def test_the_limit_is_the_timeout_less_the_margin_in_level_moves() -> None:
    assert run_limit_units(5.0, 0.0, STEP_S) == pytest.approx(7.5)
    assert run_limit_units(5.0, 0.5, STEP_S) == pytest.approx(6.75)   # 4.5 s
    assert run_limit_units(4.0, 0.0, 0.5) == 8.0
    assert run_limit_units(0.3, 0.5, STEP_S) == 0.0                   # no run at all
    with pytest.raises(ConfigError, match="arbiter.outage_run_margin_s"):
        run_limit_units(5.0, -1.0, STEP_S)
    with pytest.raises(ConfigError, match="sim.link_loss_timeout_s"):
        run_limit_units(float("nan"), 0.0, STEP_S)


def test_slow_climbs_and_descents_count_their_flight_time_exactly() -> None:
    assert move_units(6, None).tolist() == [1, 1, 1, 1, 1, 1]
    # Matrice 30T: a 10 m climb at 6 m/s lasts 2.5 level moves, a descent at 5 m/s 3.
    assert move_units(6, MotionConfig()).tolist() == [1, 1, 1, 1, 2.5, 3]


def test_one_speed_gives_whole_moves_and_the_m30t_every_sum_of_its_move_times() -> None:
    # 7.5 units of a 5 s timeout: runs of 0 .. 7 moves with one speed (7 moves = 4.67 s), and
    # with the M30T's climbs and descents every sum of 1, 2.5 and 3 up to 7.5 (three climbs: 5 s).
    # The states are (first move, the rest): with one speed state r is a run of r moves.
    outage = strip_outage()
    paper = paper_guard(outage, 7.5).ladder
    assert (paper.entry + paper.inner).tolist() == list(range(8)) and paper.exit_ok.all()
    m30t = flight_guard(np.zeros(SHAPE, dtype=bool), outage, 6, SAFE, LinkLossConfig(), 10.0)
    assert m30t is not None and m30t.limit == pytest.approx(7.5)
    runs = np.unique(m30t.ladder.entry + m30t.ladder.inner)
    assert runs.tolist() == [0, 1, 2, 2.5, 3, 3.5, 4, 4.5, 5, 5.5, 6, 6.5, 7, 7.5]


def test_a_run_of_climbs_is_counted_in_seconds_not_in_rounded_moves() -> None:
    # A shaft: up two layers in outage (2.5 units each at 6 m/s), two level moves in outage, then
    # covered at the goal: 7 units = 4.67 s, within a 5 s timeout. Rounded up to whole moves
    # (3 + 3 + 1 + 1 = 8 > 7) the only way would look unsafe.
    shape = (4, 1, 3)
    occupied = np.ones(shape, dtype=bool)
    path = [(0, 0, 0), (0, 0, 1), (0, 0, 2), (1, 0, 2), (2, 0, 2), (3, 0, 2)]
    for c in path:
        occupied[c] = False
    outage = np.zeros(shape, dtype=bool)
    for c in path[1:5]:
        outage[c] = True
    m30t = LinkLossConfig()
    guard = flight_guard(occupied, outage, 6, SAFE, m30t, 10.0)
    assert guard is not None
    plan = guard.plan(path[-1], moves_to_goal(occupied, path[-1]))
    assert plan.safe_from(guard.flat(path[0]), 0) == 5
    assert plan.safe_from(guard.flat(path[1]), 2.5) == 4 and plan.safe_from(guard.flat(path[3]), 6.0) == 2
    # A measured run between rungs counts as the rung above: 6.2 as 6.5 (+ 1 = 7.5, within), 6.7 as 7.
    on_x1 = guard.flat(path[3])
    assert plan.safe_from(on_x1, 6.2) == 2 and plan.safe_from(on_x1, 6.7) == UNREACHED
    runs = outage_runs_s([outage[c] for c in path[1:]], STEP_S, m30t.link_loss_timeout_s,
                         moves=[2.5, 2.5, 1, 1, 1])
    assert runs.longest_outage_s == pytest.approx(7 * STEP_S) and runs.failsafe_events == 0


def test_bad_guard_inputs_are_refused_naming_the_field() -> None:
    with pytest.raises(ConfigError, match="outage"):
        OutageRunGuard(np.zeros(SHAPE, dtype=bool), np.zeros((2, 2, 2), dtype=bool), 6, np.ones(6), 7)
    with pytest.raises(ConfigError, match="units"):
        OutageRunGuard(np.zeros(SHAPE, dtype=bool), strip_outage(), 6, np.zeros(6), 7)
    with pytest.raises(ConfigError, match="limit_units"):
        OutageRunGuard(np.zeros(SHAPE, dtype=bool), strip_outage(), 6, np.ones(6), -1)


def test_no_guard_in_paper_mode_or_when_switched_off() -> None:
    occupied, outage = np.zeros(SHAPE, dtype=bool), strip_outage()
    link = LinkLossConfig.uniform()
    assert flight_guard(occupied, outage, 6, ArbiterConfig(mode="paper"), link, 10.0) is None
    assert flight_guard(occupied, outage, 6, ArbiterConfig(outage_run_guard=False), link, 10.0) is None
    assert flight_guard(occupied, None, 6, SAFE, link, 10.0) is None
    assert flight_guard(occupied, outage, 6, SAFE, LinkLossConfig(), 10.0).limit == pytest.approx(7.5)


# --- the distance field ----------------------------------------------------------------------

def brute_force_safe_moves(occupied: np.ndarray, outage: np.ndarray, start, goal, limit: float,
                           units: list[float]) -> int:
    """Forward BFS over (cell, run, its first move) in plain Python: fewest moves with every run
    <= limit counted by its entered cells and by the moves out of them (-1: none)."""
    deltas = [tuple(int(v) for v in d) for d in action_deltas(6)]
    seen = {(tuple(start), 0, 0)}
    queue = deque([(tuple(start), 0, 0, 0)])
    while queue:
        cell, run, entry, moves = queue.popleft()
        if cell == tuple(goal):
            return moves
        for d, u in zip(deltas, units, strict=True):
            nxt = tuple(c + e for c, e in zip(cell, d, strict=True))
            if not all(0 <= c < n for c, n in zip(nxt, occupied.shape, strict=True)) or occupied[nxt]:
                continue
            if outage[nxt]:
                r, e = run + u, (entry if run > 0 else u)
            elif run > 0 and run - entry + u > limit:
                continue   # the run left by this move lasts longer than the limit
            else:
                r, e = 0, 0
            if r <= limit and (nxt, r, e) not in seen:
                seen.add((nxt, r, e))
                queue.append((nxt, r, e, moves + 1))
    return -1


@pytest.mark.parametrize("units", [[1] * 6, [1, 1, 1, 1, 3, 3], [1, 1, 1, 1, 2.5, 3]],
                         ids=["uniform", "slow-vertical", "m30t"])
def test_safe_moves_match_a_brute_force_search_on_random_grids(units: list[float]) -> None:
    rng = np.random.default_rng(13)
    for _ in range(30):
        shape = tuple(int(n) for n in rng.integers(2, 6, size=3))
        occupied, outage = random_grid(rng, shape, 0.2, 0.6)
        free = np.argwhere(~occupied)
        if len(free) < 2:
            continue
        start, goal = (tuple(int(v) for v in free[i]) for i in rng.choice(len(free), 2, replace=False))
        limit = float(rng.choice([0, 1, 2, 2.5, 3.5, 4, 5.5]))
        guard = OutageRunGuard(occupied, outage, 6, np.array(units, dtype=float), limit)
        plan = guard.plan(goal, moves_to_goal(occupied, goal))
        expected = brute_force_safe_moves(occupied, outage, start, goal, limit, units)
        assert plan.safe_from(guard.flat(start), 0) == expected


# --- flights ----------------------------------------------------------------------------------

@pytest.mark.parametrize(("coverage", "budget", "moves", "charged"), [
    (False, 20, 13, 0),     # the strategic agent's own moves may not make the run limit costlier
    (True, 0, 13, 0),       # the agents' plan with no detour steps left: the shortest safe plan
    (True, 20, 15, 2),      # their plan goes on while its cost fits: into (6, 1, 0), 2 steps
], ids=["strategic-only", "agents-agree-no-budget", "agents-agree"])
def test_without_the_guard_the_shortest_path_flies_a_run_over_the_timeout_and_with_it_none(
    coverage: bool, budget: int, moves: int, charged: int,
) -> None:
    outage = strip_outage()
    config = ArbiterConfig(detour_budget_steps=budget)
    unguarded = fly(None, coverage, config).record.cells
    assert longest_run_cells(unguarded, outage) == 9
    assert outage_runs_s([outage[c] for c in unguarded[1:]], STEP_S).failsafe_events == 1
    guarded = fly(paper_guard(outage), coverage, config)
    cells = guarded.record.cells
    assert longest_run_cells(cells, outage) <= 7
    assert outage_runs_s([outage[c] for c in cells[1:]], STEP_S).failsafe_events == 0
    assert (guarded.record.steps, guarded.detour_steps) == (moves, charged)
    assert (5, 0, 0) in cells and Source.OUTAGE_GUARD.value in guarded.sources


def test_without_any_safe_path_the_guard_stays_out_of_the_flight() -> None:
    # A limit of 3 moves: every path enters at least 4 outage cells in a row (x = 1 .. 4).
    outage = strip_outage()
    assert fly(paper_guard(outage, limit=3), False).record.cells == fly(None, False).record.cells


def test_where_the_shortest_path_is_safe_the_guard_changes_nothing() -> None:
    outage = np.zeros(SHAPE, dtype=bool)
    outage[2:5, :, :] = True               # a 3-cell hole: within the limit
    assert fly(paper_guard(outage), True).record.cells == fly(None, True).record.cells


def fly_node_side(fa: FlightArbiter, outage: np.ndarray) -> tuple[list, list]:
    """The started flight of ``fa`` flown to its end on a perfect table, each step measured as
    believed: (the cells, each decision's source)."""
    q = shortest_path_table(fa.world.occupied, GOAL)
    cell, stamp, cells, sources = START, 0, [START], []
    while fa.tracker.outcome is Outcome.FLYING:
        state = fa.world.grid.flat_index(cell)
        move = fa.choose(cell, q[state], q[state])
        fa.record(stamp, cell, move)
        fa.tracker.record_link(stamp, 0.0 if outage[cell] else 20.0)   # measured as believed
        sources.append(move.decision.source)
        stamp += 1
        cell = move.next_cell
        cells.append(cell)
        fa.tracker.observe(cell, stamp)
    return cells, sources


def test_the_node_side_arbiter_flies_the_guarded_flight_and_follows_the_measured_run() -> None:
    world, outage = strip_world(), strip_outage()
    fa = FlightArbiter(world, 6, SAFE, MissionConfig(), THRESHOLD_DB, outage, LinkLossConfig.uniform())
    fa.start(GOAL)
    cells, sources = fly_node_side(fa, outage)
    assert fa.tracker.outcome is Outcome.ARRIVED
    assert cells == fly(paper_guard(outage), True).record.cells
    assert Source.OUTAGE_GUARD in sources

    # The run so far counts a step by its measured link when a sample is attached, else by the
    # belief: (5, 0, 0) is believed covered; measured in outage, it lengthens the run.
    fa.start(GOAL)
    fa.tracker.record_decision(100, (4, 0, 0), 0, "agree")
    fa.tracker.record_decision(101, (5, 0, 0), 0, "agree")
    assert fa.run_units((6, 0, 0)) == 1
    fa.tracker.record_link(101, 0.0)
    assert fa.run_units((6, 0, 0)) == 2


def test_goal_fields_built_aside_change_no_flight_and_start_the_same_flight() -> None:
    # The node builds a goal's fields on a worker thread while the current flight goes on.
    world, outage = strip_world(), strip_outage()
    fa = FlightArbiter(world, 6, SAFE, MissionConfig(), THRESHOLD_DB, outage, LinkLossConfig.uniform())
    fa.start(GOAL)
    fa.tracker.record_decision(100, (4, 0, 0), 0, "agree")
    fa.tracker.record_decision(101, (5, 0, 0), 0, "agree")
    before = (fa.tracker.goal_cell, list(fa.tracker.steps), fa.run_state((6, 0, 0)))
    other_goal = (11, 0, 0)
    fields = fa.goal_fields(other_goal)
    assert (fa.tracker.goal_cell, list(fa.tracker.steps), fa.run_state((6, 0, 0))) == before
    assert fields.goal_cell == other_goal and fields.run_plan is not None
    np.testing.assert_array_equal(fields.moves_to_goal, moves_to_goal(world.occupied, other_goal))

    fa.start(GOAL, fa.goal_fields(GOAL))
    aside = fly_node_side(fa, outage)
    fa.start(GOAL)
    assert fly_node_side(fa, outage) == aside and fa.tracker.outcome is Outcome.ARRIVED
    with pytest.raises(ConfigError, match="fields"):
        fa.start(GOAL, fields)


def test_a_measured_outage_longer_than_the_flown_run_turns_the_node_side_arbiter_back() -> None:
    # At (1, 1, 0), one move into the hole, the flown run is 1 unit and the shortest path goes on
    # (+x). Hovering there 4.5 s in outage (the agents late on a loaded machine) is 6.75 units
    # measured, the guard's rung of 7: every move deeper would pass the limit, so the guard flies
    # back to covered (0, 1, 0).
    world, outage = strip_world(), strip_outage()
    q = shortest_path_table(world.occupied, GOAL)
    fa = FlightArbiter(world, 6, SAFE, MissionConfig(), THRESHOLD_DB, outage, LinkLossConfig.uniform())
    fa.start(GOAL)
    fa.record_link(0, 0.0)                   # before the first setpoint: only the time reference
    first = fa.choose(START, q[world.grid.flat_index(START)], q[world.grid.flat_index(START)])
    fa.record(0, START, first)
    cell = first.next_cell
    assert cell == (1, 1, 0)
    row = q[world.grid.flat_index(cell)]
    assert fa.choose(cell, row, row).next_cell == (2, 1, 0)
    for stamp_ms in range(100, 4501, 100):   # 4.5 s of samples in outage after the first setpoint
        fa.record_link(stamp_ms * 1_000_000, 0.0)
    assert fa.measured_outage.outage_s == pytest.approx(4.5)
    assert fa.measured_run_units() == pytest.approx(6.75) and fa.run_units(cell) == 1
    back = fa.choose(cell, row, row)
    assert back.next_cell == (0, 1, 0) and back.decision.source is Source.OUTAGE_GUARD
    fa.record_link(4_600_000_000, 20.0)      # one sample at or above the threshold ends the run
    assert fa.measured_run_units() == 0 and fa.choose(cell, row, row).next_cell == (2, 1, 0)
    fa.start(GOAL)                           # a new flight forgets the measured run
    assert fa.measured_outage.outage_s == 0.0


def test_the_guard_always_has_a_move_for_a_measured_run_between_the_ladders_rungs() -> None:
    # A measured run is counted up to the next rung here, but after a move its sum may fall on a
    # lower rung than the rounded one plus the move (0.1 + 2.5 = 2.6 -> 3 against 1 + 2.5 = 3.5):
    # the next cell can then be nearer the goal than ``here - 1`` (3 in 90 000 such states of random
    # grids), where the guard looked only for ``here - 1`` and its node died (ValueError: max() arg
    # is an empty sequence).
    from sar_arbiter.decision import Decision
    rng = np.random.default_rng(5)
    units = np.array([1, 1, 1, 1, 2.5, 3], dtype=float)   # the M30T's climb and descent, level moves 1
    checked = 0
    for _ in range(150):
        shape = tuple(int(n) for n in rng.integers(3, 7, size=3))
        occupied, outage = random_grid(rng, shape, 0.15, 0.6)
        free = np.argwhere(~occupied)
        goal = tuple(int(v) for v in free[rng.integers(len(free))])
        guard = OutageRunGuard(occupied, outage, 6, units, float(rng.choice([3, 4.5, 5.5, 7.5])))
        plan = guard.plan(goal, moves_to_goal(occupied, goal))
        for state in np.flatnonzero(outage.ravel()):
            if state == guard.flat(goal):
                continue
            run = float(rng.uniform(0.05, guard.limit))
            here = plan.safe_from(int(state), run)
            if here <= 0:
                continue
            blocked = guard.off_grid[state] | guard.blocked[guard.next_state[state]]
            for action in np.flatnonzero(~blocked):
                leading = plan.leading = bool(rng.integers(2))
                decision = plan.check(int(state), run, Decision(int(action), Source.FALLBACK, "test"),
                                      blocked, np.zeros(6), None, 0)
                after = plan.distance_to_go(int(state), run, blocked)[decision.action]
                # Never a move that makes the failsafe unavoidable; once the guard leads (or takes
                # over now), only moves of a shortest safe plan.
                assert np.isfinite(after)
                if leading or decision.source is Source.OUTAGE_GUARD:
                    assert after <= here - 1
                checked += 1
    assert checked > 100
