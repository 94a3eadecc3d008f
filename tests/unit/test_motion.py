"""Climb and descent limits: the move costs, the sim's step time, the references and the rewards."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sar_core.actions import Action, action_deltas
from sar_core.errors import ConfigError
from sar_core.grid import Grid, GridConfig
from sar_core.motion import MotionConfig, motion_from_flat, move_costs, move_durations_s, path_time_s
from sar_core.reference_paths import min_outage_path, path_length_m, shortest_path
from sar_core.rollout import greedy_rollout
from sar_core.world import World, WorldConfig
from sar_coverage.coverage_agent import CoverageAgent, CoverageConfig
from sar_planner.strategic_agent import StrategicAgent, StrategicConfig
from sar_sim.uav_sim import SimConfig, UavSim, UavState

M30T = MotionConfig()  # 15 m/s cruise, 6 m/s climb, 5 m/s descent


@pytest.mark.parametrize("connectivity", [6, 26])
def test_uniform_rates_cost_exactly_the_move_lengths(connectivity: int) -> None:
    lengths = np.linalg.norm(action_deltas(connectivity), axis=1)
    assert np.array_equal(move_costs(connectivity, MotionConfig.uniform()), lengths)
    assert np.array_equal(move_costs(connectivity, None), lengths)


def test_the_m30t_climbs_and_descends_slower_than_it_cruises() -> None:
    assert (M30T.max_speed_mps, M30T.max_climb_mps, M30T.max_descent_mps) == (15.0, 6.0, 5.0)
    assert SimConfig().motion == M30T
    seconds = move_durations_s(10.0, 26, M30T)
    names = {tuple(d): s for d, s in zip(action_deltas(26).tolist(), seconds, strict=True)}
    assert names[(1, 0, 0)] == pytest.approx(10.0 / 15.0)
    assert names[(0, 0, 1)] == pytest.approx(10.0 / 6.0)
    assert names[(0, 0, -1)] == pytest.approx(10.0 / 5.0)
    assert names[(1, 1, 1)] == pytest.approx(10.0 / 6.0)            # the climb, not the 17.3 m, limits it
    assert names[(1, 1, 0)] == pytest.approx(10.0 * math.sqrt(2) / 15.0)
    assert motion_from_flat({"sim.max_climb_mps": 3.0, "sim.speed_factor": 50.0}).max_climb_mps == 3.0
    with pytest.raises(ConfigError, match=r"sim\.max_descent_mps"):
        MotionConfig(max_descent_mps=0.0)


def flat_world(occupied: np.ndarray, cell_size_m: float = 10.0) -> World:
    nx, ny, nz = occupied.shape
    config = WorldConfig(size_x_m=nx * cell_size_m, size_y_m=ny * cell_size_m,
                         max_altitude_m=nz * cell_size_m,
                         cell_size_m=cell_size_m, takeoff_xy_m=[5.0, 5.0], bs_xy_m=[5.0, 5.0], min_agl_m=0.0)
    return World(config=config, grid=Grid(config.grid_config), ground_height_m=np.zeros((nx, ny)),
                 occupied=occupied, takeoff_cell=(0, 0, 0), bs_position_m=np.array([5.0, 5.0, 60.0]))


@pytest.mark.parametrize(("setpoint", "ticks"), [((5.0, 5.0, 15.0), 17), ((5.0, 5.0, -5.0), 20),
                                                 ((15.0, 5.0, 5.0), 7), ((15.0, 5.0, 15.0), 17)])
def test_the_sim_takes_the_move_duration_of_a_climb_a_descent_and_a_level_move(setpoint, ticks) -> None:
    world = flat_world(np.zeros((3, 1, 3), dtype=bool))
    sim = UavSim(world, SimConfig())
    start = np.array([5.0, 5.0, 15.0]) if setpoint[2] < 0 else sim.position_m.copy()
    sim.position_m = start
    target = start + (np.array(setpoint) - [5.0, 5.0, 5.0]) if setpoint[2] >= 0 else start + [0.0, 0.0, -10.0]
    sim.set_setpoint(target)
    for _ in range(ticks - 1):
        assert sim.step().state is UavState.FLYING
    assert sim.step().state is UavState.IDLE
    np.testing.assert_array_equal(sim.position_m, target)
    # 10 Hz ticks: the move's duration rounded up to a whole tick.
    cells = [world.grid.cell_of(start), world.grid.cell_of(target)]
    assert ticks == math.ceil(round(path_time_s(cells, 10.0, M30T) * 10.0, 9))


def wall_world() -> np.ndarray:
    """9 x 5 x 4 cells: a wall 3 cells high at i = 4, open above (k = 3) and at its foot at j = 4.

    From (0, 0, 0) to (8, 0, 0): over it 14 moves (3 up, 8 level, 3 down: 24.5 level-move times
    for the M30T), around it 16 level moves.
    """
    occupied = np.zeros((9, 5, 4), dtype=bool)
    occupied[4, :, :3] = True
    occupied[4, 4, 0] = False
    return occupied


def test_the_references_fly_round_a_wall_when_climbing_over_it_takes_longer() -> None:
    occupied, start, goal = wall_world(), (0, 0, 0), (8, 0, 0)
    uniform = shortest_path(occupied, start, goal)
    slow = shortest_path(occupied, start, goal, motion=M30T)
    assert max(c[2] for c in uniform) == 3 and max(c[2] for c in slow) == 0
    assert path_length_m(uniform, 10.0) < path_length_m(slow, 10.0)
    assert path_time_s(slow, 10.0, M30T) < path_time_s(uniform, 10.0, M30T)
    assert path_time_s(slow, 10.0, M30T) == pytest.approx(16 * 10.0 / 15.0)
    no_outage = np.zeros_like(occupied)
    assert min_outage_path(occupied, no_outage, start, goal, motion=M30T) == slow


def test_the_strategic_rewards_pay_for_a_slow_climb_and_learn_the_fastest_path() -> None:
    occupied = wall_world()
    config = StrategicConfig(episodes=400, seed=3)
    slow = StrategicAgent(occupied, (0, 0, 0), config, motion=M30T)
    plain = StrategicAgent(occupied, (0, 0, 0), config)
    goal = (8, 0, 0)
    r_slow, r_plain = slow.reward_table(goal), plain.reward_table(goal)
    s = slow.grid.flat_index((0, 0, 0))
    # The climb is 1.5 cell moves slower than a level move: it pays 1.5 x (1 - (-2)) / 2 more.
    assert r_plain[s, Action.PLUS_Z] == -2.0
    assert r_slow[s, Action.PLUS_Z] == pytest.approx(-2.0 - 1.5 * 1.5)
    assert r_slow[s, Action.PLUS_X] == r_plain[s, Action.PLUS_X]
    slow.train(goal)
    flight = greedy_rollout(slow.policy(goal).__getitem__, slow.next_state, slow.occupied_flat, s,
                            slow.grid.flat_index(goal), 100, grid=slow.grid, motion=M30T)
    best = shortest_path(occupied, (0, 0, 0), goal, motion=M30T)
    assert flight.arrived
    assert flight.flight_time_s == pytest.approx(path_time_s(best, 10.0, M30T))
    assert Grid(GridConfig()).cell_size_m == 10.0


def test_the_coverage_goal_table_pays_its_step_penalty_per_level_move_time() -> None:
    occupied = wall_world()
    snr = np.full(occupied.shape, 30.0)
    config = CoverageConfig(goal_episodes=50)
    slow = CoverageAgent(occupied, (0, 0, 0), snr, 10.0, config, motion=M30T)
    plain = CoverageAgent(occupied, (0, 0, 0), snr, 10.0, config)
    for agent in (slow, plain):
        agent.set_goal((8, 0, 0))
    s = slow.grid.flat_index((0, 0, 0))
    r_slow, r_plain = slow.reward_table(), plain.reward_table()
    assert r_plain[s, Action.PLUS_Z] == config.step_penalty
    assert r_slow[s, Action.PLUS_Z] == pytest.approx(2.5 * config.step_penalty)   # 10 m at 6 m/s vs 15 m/s
    assert r_slow[s, Action.PLUS_X] == r_plain[s, Action.PLUS_X] == config.step_penalty
