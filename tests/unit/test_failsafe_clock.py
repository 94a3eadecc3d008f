"""What the vehicle's link-loss clock measures on a cell path, against what the planners count.

``uav_sim`` samples the link at the vehicle's position every tick (``uav_sim_node._on_tick``:
``sim.step``, then the link of the new position's cell into ``LinkLossFailsafe.step``), so an
outage run starts half-way along the move into its first cell and ends half-way along the move
out of its last: m0 / 2 + m1 + .. + m(n-1) + mn / 2. Counted by the moves into its cells
(m0 + .. + m(n-1)) it is the same with one speed, but not on ridge-5km's 50 m cells with the
M30T (3.3 s level, 8.3 s climb): a level move into a hole and a climb out are 1.67 + 4.17 =
5.83 s on the vehicle's clock, over the 5 s timeout, and 3.33 s by the entered cell. These
tests fly such paths through ``UavSim`` (no ROS, no hover at the cells: the ideal arbiter) and
check the outage-run guard and ``bench paper``'s count against that clock.
"""

from __future__ import annotations

import numpy as np
import pytest
from outage_grids import shortest_path_table
from sar_arbiter.combined_rollout import combined_rollout
from sar_arbiter.decision import ArbiterConfig
from sar_arbiter.outage_run_guard import flight_guard
from sar_core.grid import Grid
from sar_core.link_failsafe import FailsafeAction, LinkLossConfig, LinkLossFailsafe, outage_runs_s
from sar_core.motion import delta_costs
from sar_core.world import World, WorldConfig
from sar_sim.uav_sim import SimConfig, UavSim, UavState

CELL_M = 50.0                       # ridge-5km's cells
M30T = LinkLossConfig()             # 15 m/s level, 6 m/s climb, 5 m/s descent, 5 s timeout
LEVEL_S = CELL_M / M30T.max_speed_mps


def world_of(shape: tuple[int, int, int], takeoff: tuple[int, int, int] = (0, 0, 0)) -> World:
    nx, ny, nz = shape
    config = WorldConfig(size_x_m=nx * CELL_M, size_y_m=ny * CELL_M, max_altitude_m=nz * CELL_M,
                         cell_size_m=CELL_M, takeoff_xy_m=[25.0, 25.0], bs_xy_m=[25.0, 25.0],
                         obstacle_density=0.0, terrain_relief_m=0.0)
    return World(config=config, grid=Grid(config.grid_config), ground_height_m=np.zeros((nx, ny)),
                 occupied=np.zeros(shape, dtype=bool), takeoff_cell=takeoff,
                 bs_position_m=np.array([25.0, 25.0, 60.0]))


def vehicle_clock(world: World, cells: list[tuple[int, int, int]], outage: np.ndarray) -> LinkLossFailsafe:
    """The simulator's failsafe timer flying ``cells`` at M30T rates, the next setpoint on arrival."""
    config = SimConfig(max_speed_mps=M30T.max_speed_mps, max_climb_mps=M30T.max_climb_mps,
                       max_descent_mps=M30T.max_descent_mps)
    sim = UavSim(world, config)
    clock = LinkLossFailsafe(config.link_loss_timeout_s, FailsafeAction.NONE)
    dt_s = config.step_ns / 1e9
    for cell in cells[1:]:
        sim.set_setpoint(world.grid.cell_center_m(cell))
        while True:
            sim.step()
            clock.step(dt_s, bool(outage[sim.cell]))
            if sim.state is UavState.IDLE:
                break
    return clock


def entered_and_flown(cells: list[tuple[int, int, int]], outage: np.ndarray) -> tuple[float, float]:
    """The longest run in s counted by its entered cells and timed as flown (``outage_runs_s``)."""
    flags = [bool(outage[c]) for c in cells[1:]]
    units = delta_costs(np.diff(np.asarray(cells, dtype=np.float64), axis=0), M30T.motion)
    return (outage_runs_s(flags, LEVEL_S, moves=units).longest_outage_s,
            outage_runs_s(flags, LEVEL_S, moves=units, flown=True).longest_outage_s)


@pytest.mark.parametrize(("shape", "cells", "holes", "flown_s", "entered_s"), [
    # level in, climb out: 1.67 + 4.17 s on the vehicle's clock, 3.33 s by the entered cell
    ((2, 1, 2), [(0, 0, 0), (1, 0, 0), (1, 0, 1)], [(1, 0, 0)], LEVEL_S / 2 + 25 / 6, LEVEL_S),
    # climb in, level out: the same 5.83 s flown, 8.33 s entered
    ((2, 1, 2), [(0, 0, 0), (0, 0, 1), (1, 0, 1)], [(0, 0, 1)], 25 / 6 + LEVEL_S / 2, 25 / 3),
    # level through two holes: one speed, both counts 2 moves
    ((4, 1, 1), [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)], [(1, 0, 0), (2, 0, 0)], 2 * LEVEL_S,
     2 * LEVEL_S),
    # descend into a hole, climb out of it: 5 + 4.17 s flown, 10 s entered
    ((1, 1, 3), [(0, 0, 1), (0, 0, 0), (0, 0, 1)], [(0, 0, 0)], 5.0 + 25 / 6, 10.0),
], ids=["level-in-climb-out", "climb-in-level-out", "one-speed", "descend-in-climb-out"])
def test_the_vehicle_clock_is_half_the_move_in_the_moves_between_and_half_the_move_out(
    shape, cells, holes, flown_s: float, entered_s: float,
) -> None:
    world = world_of(shape, cells[0])
    outage = np.zeros(shape, dtype=bool)
    for c in holes:
        outage[c] = True
    clock = vehicle_clock(world, cells, outage)
    tick_s = SimConfig().step_ns / 1e9
    # Each of the two crossings falls inside a tick: the clock is within two ticks of the flown time.
    assert abs(clock.longest_outage_s - flown_s) <= 2 * tick_s + 1e-9
    assert clock.events == (1 if flown_s > M30T.link_loss_timeout_s else 0)
    entered, flown = entered_and_flown(cells, outage)
    assert entered == pytest.approx(entered_s) and flown == pytest.approx(flown_s)


def test_the_entered_count_misses_the_level_in_climb_out_failsafe_and_the_flown_one_does_not() -> None:
    shape, cells = (2, 1, 2), [(0, 0, 0), (1, 0, 0), (1, 0, 1)]
    outage = np.zeros(shape, dtype=bool)
    outage[1, 0, 0] = True
    assert vehicle_clock(world_of(shape), cells, outage).events == 1
    flags = [bool(outage[c]) for c in cells[1:]]
    assert outage_runs_s(flags, LEVEL_S, 5.0, moves=[1.0, 2.5]).failsafe_events == 0
    assert outage_runs_s(flags, LEVEL_S, 5.0, moves=[1.0, 2.5], flown=True).failsafe_events == 1


def test_one_speed_flown_runs_are_the_entered_ones_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        flags = (rng.random(int(rng.integers(1, 40))) < 0.5).tolist()
        step_s = float(rng.uniform(0.1, 10.0))
        assert outage_runs_s(flags, step_s, flown=True) == outage_runs_s(flags, step_s)


def climb_hole() -> tuple[World, np.ndarray, np.ndarray, tuple[int, int, int], tuple[int, int, int]]:
    """(world, outage, a perfect table, start, goal): from (0, 0, 0) to (1, 0, 1) with the one
    outage cell (1, 0, 0), so that the shortest path's first argmax (+x) enters it and climbs out."""
    shape, start, goal = (2, 1, 2), (0, 0, 0), (1, 0, 1)
    world = world_of(shape)
    outage = np.zeros(shape, dtype=bool)
    outage[1, 0, 0] = True
    return world, outage, shortest_path_table(world.occupied, goal), start, goal


def test_the_guard_keeps_the_vehicle_clock_within_the_timeout_on_a_climb_out_of_a_hole() -> None:
    # From (0, 0, 0) to (1, 0, 1): level into the hole at (1, 0, 0) and up (the shortest path's
    # first argmax, +x), or up and level. Both are 2 moves and 1 entered outage unit (3.3 s, within
    # the 1.5 units of a 5 s timeout), but the first one's climb out is 5.83 s on the clock.
    world, outage, q, start, goal = climb_hole()
    config = ArbiterConfig()
    unguarded = combined_rollout(q, q, world.occupied, start, goal, config, 20).record.cells
    assert unguarded == [start, (1, 0, 0), goal]
    assert vehicle_clock(world, unguarded, outage).events == 1
    guard = flight_guard(world.occupied, outage, 6, config, M30T, CELL_M)
    # The agents agree on +x: the guard keeps it while its cost fits in the detour budget, and
    # leaves the hole level, the way it came (3.33 s on the clock).
    guarded = combined_rollout(q, q, world.occupied, start, goal, config, 20, run_guard=guard).record.cells
    assert guarded == [start, (1, 0, 0), start, (0, 0, 1), goal]
    clock = vehicle_clock(world, guarded, outage)
    assert clock.events == 0 and clock.longest_outage_s == pytest.approx(LEVEL_S, abs=0.2)
    # Without detour steps: the shortest safe plan, up first.
    shortest = ArbiterConfig(detour_budget_steps=0)
    guarded = combined_rollout(q, q, world.occupied, start, goal, shortest, 20, run_guard=guard).record.cells
    assert guarded == [start, (0, 0, 1), goal]
    assert vehicle_clock(world, guarded, outage).longest_outage_s == 0.0


def test_the_node_side_arbiter_climbs_before_the_hole_and_counts_the_runs_first_move() -> None:
    from sar_arbiter.flight_arbiter import FlightArbiter
    from sar_arbiter.mission_tracker import MissionConfig

    world, outage, q, start, goal = climb_hole()
    fa = FlightArbiter(world, 6, ArbiterConfig(detour_budget_steps=0), MissionConfig(), 10.0, outage, M30T)
    fa.start(goal)
    row = q[world.grid.flat_index(start)]
    assert fa.choose(start, row, row).next_cell == (0, 0, 1)
    # In the hole after a level move: the run is 1 unit, its first move 1; the climb out would
    # make it 2.5 counted by the move out, so the guard goes back the way it came.
    fa.tracker.record_decision(0, start, 0, "agree")
    assert fa.run_state((1, 0, 0)) == (1.0, 1.0)
    row = q[world.grid.flat_index((1, 0, 0))]
    assert fa.choose((1, 0, 0), row, row).next_cell == start
