"""The goal-conditioned coverage table: exact optima, bounded training, bad goals, online adaptation."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.qlearning import greedy_policy
from sar_core.reference_paths import min_outage_path, outage_count, shortest_path
from sar_core.rollout import FlightOutcome, greedy_rollout
from sar_coverage.coverage_agent import CoverageAgent, CoverageConfig
from sar_coverage.radio_map_estimate import RadioEstimateConfig

from sar_coverage import coverage_agent, sweeping

THRESHOLD_DB = 0.0
COVERED_DB, OUTAGE_DB = 10.0, -10.0
# Belief changes only at the measured cell: the kernel is cut below one cell.
POINT = RadioEstimateConfig(correlation_length_m=1.0, kernel_radius_sigmas=1.0)
SMALL = {"goal_episodes": 200, "goal_max_steps": 60, "outage_penalty_reference_steps": 0.0}


def lane(penalty: float, **overrides: object) -> CoverageAgent:
    """A 5 x 3 x 1 world. Outage: the middle row's cells x = 1..3 and the whole top row (y = 2).

    From (0, 1, 0) to (4, 1, 0) the shortest path runs straight along the middle row (4 moves,
    3 outage cells); the only way round it without outage is the bottom row (6 moves).
    """
    snr = np.full((5, 3, 1), COVERED_DB)
    snr[1:4, 1, 0] = OUTAGE_DB
    snr[:, 2, 0] = OUTAGE_DB
    config = CoverageConfig(outage_penalty=-penalty, **{**SMALL, **overrides})  # type: ignore[arg-type]
    return CoverageAgent(np.zeros((5, 3, 1), dtype=bool), (0, 1, 0), snr, THRESHOLD_DB, config, POINT)


def fly(agent: CoverageAgent, goal: tuple[int, int, int], start: tuple[int, int, int] | None = None) -> list:
    """The published table's greedy flight (seeded tie-breaks)."""
    pi = greedy_policy(agent.q_table, np.random.default_rng(0))
    start = agent.takeoff_cell if start is None else start
    record = greedy_rollout(pi.__getitem__, agent.next_state, agent.occupied_flat,
                            agent.grid.flat_index(start), agent.grid.flat_index(goal), 100, grid=agent.grid)
    assert record.outcome is FlightOutcome.ARRIVED
    return record.cells


def exact_values(agent: CoverageAgent, goal: tuple[int, int, int], outage_cost: float) -> np.ndarray:
    """Plain reference: minus the least cost ``moves + outage_cost * outage cells`` to the goal
    from every state (reverse Dijkstra; inf where the goal cannot be reached)."""
    outage = ~agent.covered.ravel()
    g = agent.grid.flat_index(goal)
    cost = np.full(agent.next_state.shape[0], math.inf)
    cost[g] = 0.0
    heap, done = [(0.0, g)], set()
    while heap:
        c, t = heapq.heappop(heap)
        if t in done:
            continue
        done.add(t)
        step = 1.0 + outage_cost * outage[t]
        for s, a in np.argwhere(agent.next_state == t):
            if not agent.blocked[s, a] and c + step < cost[s]:
                cost[s] = c + step
                heapq.heappush(heap, (c + step, int(s)))
    return -cost


def box(seed: int, **overrides: object) -> CoverageAgent:
    """A 7 x 6 x 3 world with a wall and a random SNR map around the threshold."""
    occupied = np.zeros((7, 6, 3), dtype=bool)
    occupied[3, :5, :2] = True
    snr = np.random.default_rng(seed).normal(0.0, 6.0, size=occupied.shape)
    config = CoverageConfig(**{**SMALL, **overrides})  # type: ignore[arg-type]
    return CoverageAgent(occupied, (0, 0, 0), snr, THRESHOLD_DB, config, POINT)


# ----------------------------------------------------------------------------- optima


@pytest.mark.parametrize(
    ("penalty", "path"),
    [
        (0.0, [(0, 1, 0), (1, 1, 0), (2, 1, 0), (3, 1, 0), (4, 1, 0)]),
        (0.5, [(0, 1, 0), (1, 1, 0), (2, 1, 0), (3, 1, 0), (4, 1, 0)]),  # 4 + 1.5 < 6
        (1.0, [(0, 1, 0), (0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0), (4, 0, 0), (4, 1, 0)]),  # 7 > 6
        (1000.0, [(0, 1, 0), (0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0), (4, 0, 0), (4, 1, 0)]),
    ],
)
def test_goal_table_trades_moves_against_outage_cells(penalty, path) -> None:
    agent = lane(penalty)
    training = agent.set_goal((4, 1, 0))
    assert training is not None and training.goal_cell == (4, 1, 0) and training.pending == 0
    assert agent.goal_cell == (4, 1, 0)
    assert fly(agent, (4, 1, 0)) == path
    # Q is minus the cost to go: moves + penalty * outage cells of the path.
    cost = len(path) - 1 + penalty * sum(not agent.covered[c] for c in path[1:])
    assert agent.q_row((0, 1, 0)).max() == pytest.approx(-cost)


def test_large_penalty_gives_the_min_outage_path_and_zero_the_shortest() -> None:
    rng = np.random.default_rng(3)
    for seed in range(4):
        for penalty in (0.0, 1000.0):
            agent = box(seed, outage_penalty=-penalty)
            outage = ~agent.covered & ~agent.occupied
            free = np.argwhere(~agent.occupied & agent._reachable.reshape(agent.shape))
            goal = tuple(int(v) for v in free[rng.integers(len(free))])
            if goal == agent.takeoff_cell:
                continue
            agent.set_goal(goal)
            path = fly(agent, goal)
            optimum = (min_outage_path(agent.occupied, outage, agent.takeoff_cell, goal) if penalty
                       else shortest_path(agent.occupied, agent.takeoff_cell, goal))
            assert len(path) == len(optimum)
            if penalty:
                assert outage_count(path, outage) == outage_count(optimum, outage)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_goal_table_is_the_exact_optimum_everywhere(seed) -> None:
    agent = box(seed, outage_penalty=-1.5)
    agent.set_goal((6, 0, 0))
    reference = exact_values(agent, (6, 0, 0), 1.5)
    values = agent.q_table.max(axis=1)
    reach = agent._reachable.copy()
    reach[agent.grid.flat_index((6, 0, 0))] = False       # the goal's own row is never used
    assert np.allclose(values[reach], reference[reach], atol=1e-4)


def test_moves_into_the_goal_are_terminal_and_solid_cells_are_walls() -> None:
    agent = box(0)
    agent.set_goal((6, 0, 0))
    terminal = agent.terminal_table()
    into_goal = agent.next_state == agent.grid.flat_index((6, 0, 0))
    assert np.array_equal(terminal, into_goal & ~agent.blocked)
    s = agent.grid.flat_index((2, 0, 0))
    cfg = agent.config
    assert agent.reward_table()[s, 0] == cfg.step_penalty + cfg.blocked_penalty   # +x into the wall
    assert agent.q_table[s, 0] < agent.q_table[s].max()


def test_penalty_scales_with_the_flight_length() -> None:
    agent = lane(1.0, outage_penalty_reference_steps=2.0)
    assert agent.goal_outage_penalty((4, 1, 0)) == -2.0                 # 4 moves / 2
    assert agent.goal_outage_penalty((4, 1, 0), start_cell=(3, 1, 0)) == -0.5
    assert agent.goal_outage_penalty((0, 1, 0)) == -0.5                 # at least one move
    assert lane(1.0).goal_outage_penalty((4, 1, 0)) == -1.0             # reference 0: no scaling
    # A longer flight values an outage cell more: here 4 moves at scale 2 -> 2 steps per cell.
    agent.set_goal((4, 1, 0))
    assert fly(agent, (4, 1, 0))[1] == (0, 0, 0)
    agent.set_goal((4, 1, 0), start_cell=(3, 1, 0))
    assert agent.q_row((3, 1, 0)).max() == pytest.approx(-1.0)


# ---------------------------------------------------------------------------- training


def test_training_is_bounded_and_deterministic() -> None:
    agent, other = box(1), box(1)
    first = agent.set_goal((6, 5, 2))
    second = other.set_goal((6, 5, 2))
    assert np.array_equal(agent.q_table, other.q_table)
    stats = first.stats
    assert stats.returns.shape == (200,) and np.all(stats.steps <= 60)
    component = int(agent._reachable.sum())
    assert 0 < first.polish_backups <= coverage_agent.POLISH_BACKUPS_PER_STATE * component
    assert first.polish_backups == second.polish_backups and first.pending == 0
    assert agent.policy_version == 1 and not agent.q_table.flags.writeable


def test_q_learning_alone_keeps_an_upper_bound_of_the_optimum() -> None:
    agent = box(2, polish="none", goal_episodes=50)
    training = agent.set_goal((6, 0, 0))
    assert training.polish_backups == 0 and training.stats.updates > 0
    reference = exact_values(agent, (6, 0, 0), 1.0)
    reach = agent._reachable.copy()
    reach[agent.grid.flat_index((6, 0, 0))] = False
    assert np.all(agent.q_table.max(axis=1)[reach] >= reference[reach] - 1e-4)


def test_band_mode_checks_the_goal_and_keeps_the_band_table() -> None:
    agent = box(0, goal_conditioned=False)
    agent.train()
    table, version = agent.q_table, agent.policy_version
    assert agent.set_goal((6, 0, 0)) is None
    assert agent.q_table is table and agent.policy_version == version and agent.goal_cell is None
    with pytest.raises(ConfigError) as info:
        agent.set_goal((3, 0, 0))
    assert info.value.field == "goal"


def test_train_and_set_table_return_to_the_band_table() -> None:
    agent = box(0)
    agent.set_goal((6, 0, 0))
    agent.train()
    assert agent.goal_cell is None and not agent.terminal_table().any()
    assert agent.discount == agent.config.gamma
    agent.set_goal((6, 0, 0))
    assert agent.discount == agent.config.goal_gamma == 1.0
    agent.set_table(np.zeros(agent.next_state.shape, dtype=np.float32))
    assert agent.goal_cell is None


# ----------------------------------------------------------------------------- bad input


def split_world() -> CoverageAgent:
    """4 x 3 x 1 with a full wall at x = 2: cells x = 3 cannot be reached from (0, 0, 0)."""
    occupied = np.zeros((4, 3, 1), dtype=bool)
    occupied[2] = True
    return CoverageAgent(occupied, (0, 0, 0), np.zeros((4, 3, 1)), THRESHOLD_DB, CoverageConfig(**SMALL))


@pytest.mark.parametrize(
    ("goal", "start", "field"),
    [
        ((4, 0, 0), None, "goal"),          # outside the grid
        ((0, -1, 0), None, "goal"),
        ((0, 0), None, "goal"),             # not three numbers
        ((0.5, 0, 0), None, "goal"),        # not whole
        (("1", 0, 0), None, "goal"),        # not a number
        ((True, 0, 0), None, "goal"),
        ((math.nan, 0, 0), None, "goal"),
        (7, None, "goal"),
        ((2, 1, 0), None, "goal"),          # solid
        ((3, 1, 0), None, "goal"),          # free but unreachable
        ((1, 1, 0), (2, 0, 0), "start"),    # start solid
        ((1, 1, 0), (9, 0, 0), "start"),
        ((1, 1, 0), (3, 0, 0), "start"),    # start not connected to the goal
    ],
)
def test_bad_goals_are_refused_and_change_nothing(goal, start, field) -> None:
    agent = split_world()
    with pytest.raises(ConfigError) as info:
        agent.set_goal(goal, start)
    assert info.value.field == field
    assert agent.goal_cell is None and agent.policy_version == 0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"step_penalty": 0.0}, "coverage.step_penalty"),
        ({"step_penalty": 1.0}, "coverage.step_penalty"),
        ({"outage_penalty": 0.5}, "coverage.outage_penalty"),
        ({"blocked_penalty": 0.5}, "coverage.blocked_penalty"),
        ({"goal_conditioned": "yes"}, "coverage.goal_conditioned"),
        ({"goal_alpha": 0.0}, "coverage.goal_alpha"),
        ({"goal_gamma": 1.5}, "coverage.goal_gamma"),
        ({"goal_epsilon": -0.1}, "coverage.goal_epsilon"),
        ({"goal_episodes": 0}, "coverage.goal_episodes"),
        ({"goal_episodes": 2.5}, "coverage.goal_episodes"),
        ({"goal_max_steps": 0}, "coverage.goal_max_steps"),
        ({"goal_start_fraction": 1.5}, "coverage.goal_start_fraction"),
        ({"outage_penalty_reference_steps": -1.0}, "coverage.outage_penalty_reference_steps"),
        ({"goal_conditioned": False, "band_table_at_start": False}, "coverage.band_table_at_start"),
    ],
)
def test_bad_goal_config_is_refused(kwargs, field) -> None:
    with pytest.raises(ConfigError) as info:
        CoverageConfig(**kwargs)
    assert info.value.field == field


def test_positive_outage_reward_is_fine_for_the_band_table_only() -> None:
    assert CoverageConfig(goal_conditioned=False, outage_penalty=0.5).outage_penalty == 0.5


# ------------------------------------------------------------------------------- online


def test_a_flip_on_the_path_is_swept_into_the_goal_table() -> None:
    agent = box(4, outage_penalty=-3.0)
    agent.set_goal((6, 0, 0))
    version = agent.policy_version
    path = fly(agent, (6, 0, 0))
    cell = next(c for c in path[1:-1] if agent.covered[c])
    result = agent.observe(cell, OUTAGE_DB * 3)
    assert result.flipped_cells == 1 and result.queued_states > 0
    refreshed = agent.refresh(budget_s=60.0)
    assert refreshed.pending == 0 and agent.policy_version == version + 1
    reference = exact_values(agent, (6, 0, 0), 3.0)
    reach = agent._reachable.copy()
    reach[agent.grid.flat_index((6, 0, 0))] = False
    assert np.allclose(agent.q_table.max(axis=1)[reach], reference[reach], atol=1e-4)


def test_observations_during_training_are_queued_for_the_new_table(monkeypatch) -> None:
    agent = box(5)
    real_sweep = sweeping.sweep

    def observe_then_sweep(*args):
        # A measurement arrives while the goal table is being polished.
        monkeypatch.setattr(sweeping, "sweep", real_sweep)
        agent.observe((5, 5, 2), -30.0 if agent.covered[5, 5, 2] else 30.0)
        return real_sweep(*args)

    monkeypatch.setattr(sweeping, "sweep", observe_then_sweep)
    agent.set_goal((6, 0, 0))
    assert agent.pending > 0                     # the flip is queued against the new table
    while agent.refresh(budget_s=60.0).pending:
        pass
    reference = exact_values(agent, (6, 0, 0), 1.0)
    reach = agent._reachable.copy()
    reach[agent.grid.flat_index((6, 0, 0))] = False
    assert np.allclose(agent.q_table.max(axis=1)[reach], reference[reach], atol=1e-4)


def test_a_refresh_that_overlaps_a_new_goal_is_dropped(monkeypatch) -> None:
    agent = box(6)
    agent.set_goal((6, 0, 0))
    agent.observe((5, 5, 2), -30.0 if agent.covered[5, 5, 2] else 30.0)
    real_sweep = sweeping.sweep

    def new_goal_then_sweep(*args):
        monkeypatch.setattr(sweeping, "sweep", real_sweep)
        agent.set_goal((6, 5, 2))                # published while the refresh sweeps
        return real_sweep(*args)

    monkeypatch.setattr(sweeping, "sweep", new_goal_then_sweep)
    result = agent.refresh(budget_s=60.0)
    assert result.largest_change == 0.0 and agent.goal_cell == (6, 5, 2)
    fresh = box(6)
    fresh.observe((5, 5, 2), -30.0 if fresh.covered[5, 5, 2] else 30.0)
    fresh.set_goal((6, 5, 2))
    assert np.array_equal(agent.q_table, fresh.q_table)


def zone_world() -> tuple[CoverageAgent, np.ndarray]:
    """A 9 x 2 x 1 region, all covered by the model; the truth after a channel change has an
    interference hole in cells x = 3..5 of the row y = 1, the straight way from (0, 1, 0) to
    (8, 1, 0) (8 moves). Going round it along y = 0 takes 10 moves."""
    predicted = np.full((9, 2, 1), COVERED_DB)
    truth = predicted.copy()
    truth[3:6, 1, 0] = OUTAGE_DB
    config = CoverageConfig(goal_episodes=300, goal_max_steps=80, outage_penalty=-3.0,
                            outage_penalty_reference_steps=0.0)
    agent = CoverageAgent(np.zeros((9, 2, 1), dtype=bool), (0, 1, 0), predicted, THRESHOLD_DB, config, POINT)
    return agent, truth


def fly_adaptively(agent: CoverageAgent, truth: np.ndarray, adapt: bool, goal=(8, 1, 0)) -> int:
    """One flight that retrains online: every cell's SNR is observed, then the table refreshed.
    Returns the outage cells entered (by the truth)."""
    agent.set_goal(goal)
    cell, entered = agent.takeoff_cell, 0
    for _ in range(100):                          # bounded: the flights take about 10 moves
        if cell == goal:
            return entered
        cell = agent.grid.cell_of_index(int(agent.next_state[agent.grid.flat_index(cell),
                                                             int(np.argmax(agent.q_row(cell)))]))
        entered += int(truth[cell] < THRESHOLD_DB)
        if adapt:
            agent.observe(cell, float(truth[cell]))
            agent.refresh(budget_s=60.0)
    raise AssertionError("the flight did not arrive")


def test_adaptive_agent_avoids_a_new_hole_that_a_frozen_agent_keeps_entering() -> None:
    frozen, truth = zone_world()
    adaptive, _ = zone_world()
    frozen_outage = [fly_adaptively(frozen, truth, adapt=False) for _ in range(3)]
    adaptive_outage = [fly_adaptively(adaptive, truth, adapt=True) for _ in range(3)]
    assert frozen_outage == [3, 3, 3]             # straight through the hole, every time
    # The first flight meets the hole (and learns it cell by cell); the next ones go round.
    assert adaptive_outage == [3, 0, 0]
    assert adaptive.q_row((0, 1, 0)).max() == -10.0
