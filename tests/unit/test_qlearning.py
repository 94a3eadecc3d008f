"""The Q-learning engine: Eq. 1 exactly, terminal handling, epsilon schedule, seeded tie-breaks."""

from __future__ import annotations

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.params import from_flat
from sar_core.qlearning import (
    EpisodeEnd,
    QLearningConfig,
    greedy_action,
    greedy_policy,
    plain_python_run_episodes,
    run_episodes,
    splitmix_uniforms,
)
from sar_core.transitions import build_transitions

GREEDY = {"epsilon_start": 0.0, "epsilon_floor": 0.0}


def _toy(terminal_00: bool = False):
    """Two states, two actions; values are exact in float32 so the expected numbers are too."""
    q = np.array([[0.5, 0.0], [2.0, 1.0]], dtype=np.float32)
    next_state = np.array([[1, 0], [0, 1]], dtype=np.int32)
    reward = np.array([[1.0, -1.0], [3.0, 0.0]], dtype=np.float32)
    terminal = np.array([[terminal_00, False], [False, False]])
    return q, next_state, reward, terminal


def _one(state: int, goal: int = -1) -> tuple[np.ndarray, np.ndarray]:
    return np.array([state], dtype=np.int32), np.array([goal], dtype=np.int32)


def test_eq1_updates_with_the_max_over_the_next_state() -> None:
    q, ns, r, term = _toy()
    config = QLearningConfig(alpha=0.5, gamma=0.5, max_steps=2, **GREEDY)
    stats = run_episodes(q, ns, r, term, *_one(0), 10.0, config)
    # Step 1: s=0, greedy a=0 -> s'=1: 0.5 + 0.5 * (1 + 0.5 * max(2, 1) - 0.5) = 1.25.
    # Step 2: s=1, greedy a=0 -> s'=0: 2 + 0.5 * (3 + 0.5 * max(1.25, 0) - 2) = 2.8125.
    assert q.tolist() == [[1.25, 0.0], [2.8125, 1.0]]
    assert stats.steps.tolist() == [2] and stats.updates == 2
    assert stats.returns.tolist() == [4.0] and stats.ends.tolist() == [EpisodeEnd.STEP_CAP]


def test_a_terminal_transition_does_not_bootstrap_and_ends_the_episode() -> None:
    q, ns, r, term = _toy(terminal_00=True)
    config = QLearningConfig(alpha=0.5, gamma=0.5, max_steps=5, **GREEDY)
    stats = run_episodes(q, ns, r, term, *_one(0), 10.0, config)
    assert q[0, 0] == 0.5 + 0.5 * (1.0 - 0.5)
    assert stats.steps.tolist() == [1] and stats.ends.tolist() == [EpisodeEnd.TERMINAL]


def test_entering_the_goal_pays_the_goal_reward_and_is_terminal() -> None:
    q, ns, r, term = _toy()
    config = QLearningConfig(alpha=0.5, gamma=0.5, max_steps=5, **GREEDY)
    stats = run_episodes(q, ns, r, term, *_one(0, goal=1), 10.0, config)
    assert q[0, 0] == 0.5 + 0.5 * (10.0 - 0.5)
    assert stats.ends.tolist() == [EpisodeEnd.GOAL] and stats.returns.tolist() == [10.0]
    assert stats.goal_fraction == 1.0


def test_the_step_cap_still_bootstraps_the_last_step() -> None:
    q, ns, r, term = _toy()
    run_episodes(q, ns, r, term, *_one(0), 10.0, QLearningConfig(alpha=1.0, gamma=0.5, max_steps=1, **GREEDY))
    assert q[0, 0] == 1.0 + 0.5 * 2.0


def test_epsilon_decays_per_episode_to_the_floor() -> None:
    config = QLearningConfig(epsilon_start=1.0, epsilon_decay=0.5, epsilon_floor=0.1, max_steps=1)
    assert [config.epsilon(e) for e in range(6)] == [1.0, 0.5, 0.25, 0.125, 0.1, 0.1]
    q, ns, r, term = _toy()
    starts = np.zeros(6, dtype=np.int32)
    stats = run_episodes(q, ns, r, term, starts, np.full(6, -1, np.int32), 0.0, config)
    assert stats.epsilon.tolist() == [1.0, 0.5, 0.25, 0.125, 0.1, 0.1]
    no_goal = np.full(2, -1, np.int32)
    shifted = run_episodes(q, ns, r, term, starts[:2], no_goal, 0.0, config, episode_offset=2)
    assert shifted.epsilon.tolist() == [0.25, 0.125]


def _tie_mdp():
    """State 0 has six tied actions (gamma 0 keeps them tied); action a leads to state a + 1,
    whose every move is terminal and pays a + 1, so each episode's return names its first action."""
    q = np.zeros((7, 6), dtype=np.float32)
    next_state = np.zeros((7, 6), dtype=np.int32)
    next_state[0] = np.arange(1, 7)
    next_state[1:] = np.arange(1, 7)[:, None]
    reward = np.zeros((7, 6), dtype=np.float32)
    reward[1:] = np.arange(1, 7)[:, None]
    terminal = np.zeros((7, 6), dtype=bool)
    terminal[1:] = True
    return q, next_state, reward, terminal


def _first_actions(seed: int, n: int = 600) -> np.ndarray:
    q, ns, r, term = _tie_mdp()
    config = QLearningConfig(alpha=0.5, gamma=0.0, max_steps=2, seed=seed, **GREEDY)
    stats = run_episodes(q, ns, r, term, np.zeros(n, np.int32), np.full(n, -1, np.int32), 0.0, config)
    assert np.all(q[0] == 0.0)  # still tied after training
    return stats.returns.astype(int) - 1


def test_greedy_ties_break_at_random_but_reproducibly() -> None:
    a = _first_actions(seed=1)
    counts = np.bincount(a, minlength=6)
    assert counts.sum() == 600 and counts.min() >= 60 and counts.max() <= 140
    assert np.array_equal(a, _first_actions(seed=1))
    assert not np.array_equal(a, _first_actions(seed=2))


def _random_mdp(rng: np.random.Generator):
    next_state, off_grid = build_transitions((4, 3, 2))
    n_states, n_actions = next_state.shape
    step = rng.choice([-1.0, 1.0, 0.5], size=(n_states, n_actions))
    reward = np.where(off_grid, -5.0, step).astype(np.float32)
    terminal = rng.random((n_states, n_actions)) < 0.05
    starts = rng.integers(0, n_states, 40).astype(np.int32)
    goals = np.where(rng.random(40) < 0.5, rng.integers(0, n_states, 40), -1).astype(np.int32)
    return next_state, reward, terminal, starts, goals


def test_compiled_engine_matches_the_plain_python_reference_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    next_state, reward, terminal, starts, goals = _random_mdp(rng)
    config = QLearningConfig(alpha=0.7, gamma=0.9, epsilon_start=0.9, epsilon_floor=0.1, epsilon_decay=0.95,
                             max_steps=60, seed=11)
    q_fast = np.zeros(next_state.shape, dtype=np.float32)  # zeros: plenty of ties
    q_ref = q_fast.copy()
    fast = run_episodes(q_fast, next_state, reward, terminal, starts, goals, 7.0, config)
    ref = plain_python_run_episodes(q_ref, next_state, reward, terminal, starts, goals, 7.0, config)
    assert fast.updates > 500
    assert np.array_equal(q_fast, q_ref) and q_fast.any()
    for name in ("returns", "steps", "ends", "epsilon"):
        assert np.array_equal(getattr(fast, name), getattr(ref, name)), name


def test_same_seed_same_table_other_seed_other_table() -> None:
    rng = np.random.default_rng(4)
    next_state, reward, terminal, starts, goals = _random_mdp(rng)
    config = QLearningConfig(epsilon_start=0.5, epsilon_floor=0.5, max_steps=30, seed=5)
    tables = []
    for seed in (5, 5, 6):
        q = np.zeros(next_state.shape, dtype=np.float32)
        run_episodes(q, next_state, reward, terminal, starts, goals, 1.0, config, seed=seed)
        tables.append(q)
    assert np.array_equal(tables[0], tables[1]) and not np.array_equal(tables[0], tables[2])


def test_the_random_stream_is_uniform_and_indexable() -> None:
    u = splitmix_uniforms(9, 1, 20000)
    assert u.min() >= 0.0 and u.max() < 1.0 and abs(u.mean() - 0.5) < 0.01
    assert np.array_equal(splitmix_uniforms(9, 101, 5), u[100:105])


def test_greedy_action_and_policy_break_ties_with_the_generator() -> None:
    assert greedy_action(np.array([0.0, 3.0, 1.0]), np.random.default_rng(0)) == 1
    picks = {greedy_action(np.array([2.0, 2.0, 0.0, 2.0]), np.random.default_rng(s)) for s in range(40)}
    assert picks == {0, 1, 3}
    q = np.array([[1.0, 1.0], [0.0, 2.0]], dtype=np.float32)
    policies = {tuple(greedy_policy(q, np.random.default_rng(s))) for s in range(40)}
    assert policies == {(0, 1), (1, 1)}
    with pytest.raises(ConfigError, match="^q_row: got"):
        greedy_action(np.zeros(0), np.random.default_rng(0))


def test_q_table_of_the_default_grid_fits_in_2_5_mb() -> None:
    next_state, _ = build_transitions((100, 100, 10))
    assert np.zeros(next_state.shape, dtype=np.float32).nbytes == 2_400_000


def test_config_errors_name_the_prefixed_field() -> None:
    with pytest.raises(ConfigError, match=r"^qlearning\.alpha: got 0\.0"):
        QLearningConfig(alpha=0.0)
    with pytest.raises(ConfigError, match=r"^qlearning\.episodes: got 2\.5"):
        QLearningConfig(episodes=2.5)
    with pytest.raises(ConfigError, match=r"^qlearning\.gamma: got 1\.5"):
        from_flat(QLearningConfig, {"qlearning.gamma": 1.5}, QLearningConfig.PREFIX)
    assert from_flat(QLearningConfig, {"qlearning.gamma": 1}, "qlearning.").gamma == 1.0


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"q": np.zeros((2, 2))}, "q"),  # float64
        ({"next_state": np.zeros((2, 2), dtype=np.int64)}, "next_state"),
        ({"next_state": np.full((2, 2), 2, dtype=np.int32)}, "next_state"),
        ({"reward": np.zeros((2, 3), dtype=np.float32)}, "reward"),
        ({"reward": np.full((2, 2), np.nan, dtype=np.float32)}, "reward"),
        ({"terminal": np.zeros((2, 2), dtype=np.int8)}, "terminal"),
        ({"start_states": np.array([2], dtype=np.int32)}, "start_states"),
        ({"goal_states": np.array([-2], dtype=np.int32)}, "goal_states"),
        ({"goal_states": np.array([0, 1], dtype=np.int32)}, "goal_states"),
        ({"goal_reward": float("inf")}, "goal_reward"),
    ],
)
def test_bad_engine_inputs_are_refused(change: dict, field: str) -> None:
    q, ns, r, term = _toy()
    args = {
        "q": q, "next_state": ns, "reward": r, "terminal": term,
        "start_states": np.array([0], np.int32), "goal_states": np.array([-1], np.int32), "goal_reward": 1.0,
    }
    args.update(change)
    for engine in (run_episodes, plain_python_run_episodes):
        with pytest.raises(ConfigError, match=f"^{field}: got"):
            engine(config=QLearningConfig(), **args)


def test_bad_seed_and_offset_are_refused() -> None:
    q, ns, r, term = _toy()
    with pytest.raises(ConfigError, match="^seed: got"):
        run_episodes(q, ns, r, term, *_one(0), 1.0, QLearningConfig(), seed=-1)
    with pytest.raises(ConfigError, match="^episode_offset: got"):
        run_episodes(q, ns, r, term, *_one(0), 1.0, QLearningConfig(), episode_offset=-3)
