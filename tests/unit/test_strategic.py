"""Strategic Planning Agent: rewards, heuristic start, goal validation and a reduced quality check."""

from __future__ import annotations

import numpy as np
import pytest
from sar_core.actions import Action
from sar_core.errors import ConfigError
from sar_core.params import from_flat
from sar_core.reachability import sample_destinations
from sar_core.reference_paths import path_length_m, shortest_path
from sar_core.rollout import FlightOutcome
from sar_core.world import WorldConfig, build_world
from sar_planner.strategic_agent import StrategicAgent, StrategicConfig, train_for_goal

SMALL = {"size_x_m": 300.0, "size_y_m": 300.0, "max_altitude_m": 50.0, "bs_xy_m": [150.0, 150.0],
         "obstacle_max_height_m": 60.0}


@pytest.fixture(scope="module")
def world_30pct():
    """A 30 x 30 x 5 world at 30 % obstacle density (about 35 % of the cells solid)."""
    return build_world(WorldConfig(seed=1, obstacle_density=0.3, **SMALL))


def _open_agent(shape=(5, 4, 3), **config) -> StrategicAgent:
    return StrategicAgent(np.zeros(shape, dtype=bool), (0, 0, 0), StrategicConfig(**config))


def test_rewards_follow_the_distance_to_the_goal_and_the_obstacles() -> None:
    occupied = np.zeros((5, 4, 3), dtype=bool)
    occupied[2, 1, 1] = True
    agent = StrategicAgent(occupied, (0, 0, 0))
    reward = agent.reward_table((4, 1, 1))
    s = agent.grid.flat_index((1, 1, 1))
    # +x enters the obstacle; -x, +-y, +-z move away from (4, 1, 1) or keep the distance.
    assert reward[s].tolist() == [-100.0, -2.0, -2.0, -2.0, -2.0, -2.0]
    corner = agent.grid.flat_index((0, 0, 0))
    assert reward[corner].tolist() == [1.0, -5.0, 1.0, -5.0, 1.0, -5.0]
    assert agent.terminal[s, Action.PLUS_X] and not agent.terminal[corner].any()
    q = agent.heuristic_q((4, 1, 1))
    assert q[s, Action.PLUS_X] == -100.0  # known crash: its exact, terminal value
    # -x: a penalty, then from (0, 1, 1) three closer-rewards and the arrival, discounted by 0.95.
    g = 0.95
    assert q[s, Action.MINUS_X] == np.float32(-2.0 + g * (1.0 + g + g**2 + g**3 * 100.0))


def test_forget_drops_cached_tables() -> None:
    agent = _open_agent(episodes=20)
    first = agent.train((4, 3, 2))
    agent.forget((4, 3, 2))
    assert agent.train((4, 3, 2)) is not first
    agent.forget()
    assert agent.train((4, 3, 2)) is not first


def test_heuristic_q_is_the_exact_value_on_an_open_grid() -> None:
    agent = _open_agent(gamma=1.0)
    goal = (4, 3, 2)
    q = agent.heuristic_q(goal)
    start = agent.grid.flat_index((0, 0, 0))
    # 9 moves closer from the origin: 8 step rewards, then the arrival reward.
    assert q[start, Action.PLUS_X] == 8.0 + 100.0
    assert q[start, Action.MINUS_X] == -5.0 + 8.0 + 100.0  # off-grid: stays put, then the same way
    assert q[start, Action.PLUS_Y] == 8.0 + 100.0
    next_to_goal = agent.grid.flat_index((3, 3, 2))
    assert q[next_to_goal, Action.PLUS_X] == 100.0


def test_training_on_an_open_grid_flies_a_shortest_path() -> None:
    agent = _open_agent(episodes=500)
    record = agent.fly((4, 3, 2))
    assert record.outcome is FlightOutcome.ARRIVED and record.steps == 9 and record.path_length_m == 90.0


def test_the_same_seed_gives_the_same_table(world_30pct) -> None:
    goal = sample_destinations(world_30pct, 1, np.random.default_rng(5))[0]
    config = StrategicConfig(episodes=300, epsilon_start=0.5)
    a = train_for_goal(world_30pct, goal, config)
    b = train_for_goal((world_30pct.occupied, world_30pct.takeoff_cell), goal, config)
    c = train_for_goal(world_30pct, goal, StrategicConfig(episodes=300, epsilon_start=0.5, seed=1))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_greedy_flights_reach_every_destination_by_a_near_shortest_path(world_30pct) -> None:
    agent = StrategicAgent.from_world(world_30pct, StrategicConfig(episodes=5000))
    ratios = []
    for goal in sample_destinations(world_30pct, 8, np.random.default_rng(0)):
        record = agent.fly(goal)
        assert record.outcome is FlightOutcome.ARRIVED, goal
        optimum = path_length_m(shortest_path(world_30pct.occupied, world_30pct.takeoff_cell, goal), 10.0)
        ratios.append(record.path_length_m / optimum)
    assert np.mean(ratios) <= 1.05


def test_training_reports_its_statistics_and_caches_the_table(world_30pct) -> None:
    agent = StrategicAgent.from_world(world_30pct, StrategicConfig(episodes=400))
    goal = sample_destinations(world_30pct, 1, np.random.default_rng(2))[0]
    result = agent.train(goal)
    assert result.stats.updates == result.stats.steps.sum() > 0 and result.stats.returns.shape == (400,)
    assert agent.train(goal) is result
    assert agent.q_row(goal, world_30pct.takeoff_cell).shape == (6,)


@pytest.mark.parametrize(
    "goal", [(30, 0, 0), (0, 0, 5), (-1, 2, 2), (1, 2), (1.5, 2, 2), "goal", None]
)
def test_a_goal_outside_the_region_is_refused(goal) -> None:
    with pytest.raises(ConfigError, match="^goal: got .*accepted: a cell"):
        StrategicAgent(np.zeros((30, 3, 5), dtype=bool), (0, 0, 0)).train(goal)


def test_a_goal_inside_an_obstacle_or_unreachable_is_refused() -> None:
    occupied = np.zeros((6, 3, 2), dtype=bool)
    occupied[3, :, :] = True  # a full wall: x >= 4 cannot be reached from x = 0
    agent = StrategicAgent(occupied, (0, 0, 0))
    with pytest.raises(ConfigError, match="^goal: got .*accepted: a free cell"):
        agent.train((3, 1, 1))
    with pytest.raises(ConfigError, match="^goal: got .*reachable from the take-off cell"):
        agent.train((5, 1, 1))
    with pytest.raises(ConfigError, match="^goal: got .*reachable from the start cell"):
        agent.fly((1, 1, 1), start_cell=(5, 0, 0))


def test_bad_take_off_and_tables_are_refused() -> None:
    occupied = np.zeros((3, 3, 2), dtype=bool)
    occupied[1, 1, 0] = True
    with pytest.raises(ConfigError, match="^takeoff_cell: got"):
        StrategicAgent(occupied, (1, 1, 0))
    with pytest.raises(ConfigError, match="^occupied: got"):
        StrategicAgent(occupied.astype(int), (0, 0, 0))
    agent = StrategicAgent(occupied, (0, 0, 0))
    with pytest.raises(ConfigError, match="^q: got"):
        agent.set_table((2, 2, 1), np.zeros((18, 6)))


def test_a_table_from_elsewhere_is_used_as_given() -> None:
    agent = _open_agent()
    q = np.zeros((60, 6), dtype=np.float32)
    q[:, Action.PLUS_Z] = 1.0  # always climb: loops once it reaches the ceiling
    agent.set_table((4, 3, 2), q)
    assert agent.fly((4, 3, 2)).outcome is FlightOutcome.LOOPING


def test_config_prefix_defaults_and_paper_preset() -> None:
    flat = {"strategic.gamma": 0.9, "strategic.episodes": 10}
    config = from_flat(StrategicConfig, flat, StrategicConfig.PREFIX)
    assert config.gamma == 0.9 and config.episodes == 10 and config.alpha == 1.0
    paper = StrategicConfig.paper()
    assert (paper.alpha, paper.gamma, paper.q_init, paper.takeoff_start_fraction) == (0.8, 0.5, "zeros", 1.0)
    assert StrategicConfig.paper(gamma=0.99).gamma == 0.99
    with pytest.raises(ConfigError, match=r"^strategic\.q_init: got 'ones'"):
        StrategicConfig(q_init="ones")
    with pytest.raises(ConfigError, match=r"^strategic\.connectivity: got 8"):
        StrategicConfig(connectivity=8)
    with pytest.raises(ConfigError, match=r"^strategic\.rollout_max_steps: got 10\.5"):
        StrategicConfig(rollout_max_steps=10.5)
    with pytest.raises(ConfigError, match=r"^strategic\.alpha: got"):
        from_flat(StrategicConfig, {"strategic.alpha": 2.0}, "strategic.")


def test_26_connectivity_trains_and_flies() -> None:
    # Every distance-decreasing move earns the same reward, so with 26 neighbours the
    # flight need not take the fewest moves (docs/learning.md); it must arrive.
    agent = _open_agent(shape=(4, 4, 4), connectivity=26, episodes=300)
    record = agent.fly((3, 3, 3))
    assert record.arrived and 3 <= record.steps <= 9
