"""Tabular Q-learning engine shared by both agents: the paper's Eq. 1, compiled with numba.

The update is Eq. 1 of the paper with its typo fixed (the max runs over the actions of the
*next* state) and with no bootstrap from a terminal transition::

    Q(s, a) += alpha * (r + gamma * (not terminal) * max_a' Q(s', a') - Q(s, a))

Exploration is epsilon-greedy. Epsilon decays per episode, multiplicatively, to a floor::

    epsilon(e) = max(epsilon_floor, epsilon_start * epsilon_decay ** e)

Greedy ties are broken uniformly at random. An episode ends on a terminal transition
(``terminal[s, a]``, e.g. a crash), on reaching the episode's goal (which is terminal and
pays ``goal_reward`` instead of ``reward[s, a]``), or after ``max_steps`` steps; the step
cap is a time limit, not a terminal state, so the last step still bootstraps.

Reproducibility: the compiled kernel seeds numba's own Mersenne Twister (one per thread,
separate from NumPy's generators) with ``seed`` on entry, so its random stream depends on
the seed alone, not on earlier calls. That generator is MT19937 seeded like NumPy's legacy
``RandomState(seed)`` and builds doubles the same way, and the kernel draws nothing but
uniform doubles in [0, 1), so ``plain_python_run_episodes`` replays the identical stream
from a ``RandomState`` and gives a bit-identical Q-table (tests check this).
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar

import numba
import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError
from sar_core.params import check_fields, spec

SEED_MAX = 2**32 - 1


@dataclass(frozen=True)
class QLearningConfig:
    """Hyperparameters of tabular Q-learning (defaults: the paper's alpha 0.8, gamma 0.5).

    An agent that owns its own parameter prefix subclasses this dataclass, sets ``PREFIX``
    (e.g. ``"strategic."``) and may redefine fields to change their defaults; errors then
    name ``strategic.alpha`` and so on, and the engine accepts the subclass as is.
    """

    PREFIX: ClassVar[str] = "qlearning."

    alpha: float = spec(
        0.8, "Learning rate of Eq. 1 (paper: 0.8)", "", min_value=0.0, min_exclusive=True, max_value=1.0
    )
    gamma: float = spec(0.5, "Discount factor of Eq. 1 (paper: 0.5)", "", min_value=0.0, max_value=1.0)
    epsilon_start: float = spec(1.0, "Exploration rate of episode 0", "", min_value=0.0, max_value=1.0)
    epsilon_floor: float = spec(
        0.05, "Lowest exploration rate, reached after the decay", "", min_value=0.0, max_value=1.0
    )
    epsilon_decay: float = spec(
        0.995, "Per-episode multiplicative decay: epsilon(e) = max(floor, start * decay**e)", "",
        min_value=0.0, max_value=1.0,
    )
    episodes: int = spec(1000, "Training episodes", "", min_value=1, max_value=100_000_000)
    max_steps: int = spec(
        500, "Step cap of one episode (a time limit, not a terminal state)", "steps",
        min_value=1, max_value=10_000_000,
    )
    seed: int = spec(0, "Seed of the training random stream", "", min_value=0, max_value=SEED_MAX)

    def __post_init__(self) -> None:
        check_fields(self, self.PREFIX)
        for name in ("episodes", "max_steps", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ConfigError(self.PREFIX + name, value, "a whole number")

    def epsilon(self, episode: int) -> float:
        """Exploration rate of episode ``episode`` (0-based)."""
        return epsilon_at(self.epsilon_start, self.epsilon_floor, self.epsilon_decay, episode)


class EpisodeEnd(IntEnum):
    """How a training episode ended."""

    GOAL = 0  # reached the episode's goal state
    TERMINAL = 1  # took a terminal transition that is not the goal (e.g. a crash)
    STEP_CAP = 2  # ran out of steps


@dataclass(frozen=True)
class EpisodeStats:
    """Per-episode record of a training run; E = number of episodes run."""

    returns: npt.NDArray[np.float64]  # [E] undiscounted sum of rewards of each episode
    steps: npt.NDArray[np.int32]  # [E] Q-updates (= moves) of each episode
    ends: npt.NDArray[np.int8]  # [E] EpisodeEnd value of each episode
    epsilon: npt.NDArray[np.float64]  # [E] exploration rate used in each episode
    updates: int  # total Q-updates, = steps.sum()

    @property
    def goal_fraction(self) -> float:
        """Share of episodes that reached their goal, in [0, 1]."""
        return float(np.mean(self.ends == EpisodeEnd.GOAL)) if self.ends.size else 0.0


def epsilon_at(start: float, floor: float, decay: float, episode: int) -> float:
    """``max(floor, start * decay ** episode)``: the exploration rate of one episode."""
    return max(floor, start * decay ** float(episode))


# ----------------------------------------------------------------------------- kernel


@numba.njit(cache=True, inline="always")
def _uniform_index(n: int) -> int:
    """A uniform integer in [0, n) from one uniform double (the only draw the kernel makes)."""
    k = int(np.random.random() * n)  # noqa: NPY002 (numba's seeded per-thread generator)
    return k if k < n else n - 1


@numba.njit(cache=True)
def _greedy(q: np.ndarray, s: int) -> int:
    """argmax_a q[s, a], ties broken uniformly at random (one draw only when tied)."""
    n_actions = q.shape[1]
    best = q[s, 0]
    count = 1
    for a in range(1, n_actions):
        v = q[s, a]
        if v > best:
            best = v
            count = 1
        elif v == best:
            count += 1
    if count == 1:
        for a in range(n_actions):
            if q[s, a] == best:
                return a
    pick = _uniform_index(count)
    for a in range(n_actions):
        if q[s, a] == best:
            if pick == 0:
                return a
            pick -= 1
    return n_actions - 1  # unreachable: the loop always returns


@numba.njit(cache=True)
def _run_kernel(
    q, next_state, reward, terminal, start_states, goal_states, goal_reward,
    alpha, gamma, eps_start, eps_floor, eps_decay, episode_offset, max_steps, seed,
    returns, steps, ends, epsilons,
):
    # Inside njit these calls drive numba's own per-thread MT19937, not NumPy's global
    # state; seeding it on entry makes the stream a function of ``seed`` only.
    np.random.seed(seed)  # noqa: NPY002
    n_actions = q.shape[1]
    total = 0
    for e in range(start_states.shape[0]):
        eps = max(eps_floor, eps_start * eps_decay ** np.float64(episode_offset + e))
        epsilons[e] = eps
        s = start_states[e]
        goal = goal_states[e]
        ret = 0.0
        end = 2
        t = 0
        while t < max_steps:
            if eps > 0.0 and np.random.random() < eps:  # noqa: NPY002
                a = _uniform_index(n_actions)
            else:
                a = _greedy(q, s)
            s2 = next_state[s, a]
            t += 1
            if s2 == goal:
                r = goal_reward
                done = True
                end = 0
            else:
                r = np.float64(reward[s, a])
                done = terminal[s, a]
                if done:
                    end = 1
            target = r
            if not done:
                best = q[s2, 0]
                for b in range(1, n_actions):
                    if q[s2, b] > best:
                        best = q[s2, b]
                target = r + gamma * best
            q[s, a] = q[s, a] + alpha * (target - q[s, a])
            ret += r
            if done:
                break
            s = s2
        returns[e] = ret
        steps[e] = t
        ends[e] = end
        total += t
    return total


# ------------------------------------------------------------------------- public API


def _check_tables(q, next_state, reward, terminal, start_states, goal_states) -> None:
    """Refuse arrays the kernel cannot use as they are (it would otherwise copy or crash)."""
    if not (
        isinstance(q, np.ndarray) and q.dtype == np.float32 and q.ndim == 2
        and q.flags.c_contiguous and q.flags.writeable
    ):
        raise ConfigError("q", getattr(q, "dtype", type(q)), "a writeable C-contiguous float32 array [S, A]")
    n_states, n_actions = q.shape
    if n_states < 1 or n_actions < 1:
        raise ConfigError("q", q.shape, "shape [S, A] with S >= 1 and A >= 1")
    tables = (
        ("next_state", next_state, np.int32), ("reward", reward, np.float32), ("terminal", terminal, np.bool_)
    )
    for name, arr, dtype in tables:
        if not (isinstance(arr, np.ndarray) and arr.dtype == dtype and arr.shape == q.shape):
            given = (getattr(arr, "dtype", type(arr)), getattr(arr, "shape", None))
            raise ConfigError(name, given, f"a {np.dtype(dtype).name} array of shape {q.shape}")
    if next_state.min() < 0 or next_state.max() >= n_states:
        span = (int(next_state.min()), int(next_state.max()))
        raise ConfigError("next_state", span, f"state indices in [0, {n_states})")
    if not np.all(np.isfinite(reward)):
        raise ConfigError("reward", "non-finite values", "finite rewards")
    for name, arr, low in (("start_states", start_states, 0), ("goal_states", goal_states, -1)):
        if not (isinstance(arr, np.ndarray) and arr.dtype == np.int32 and arr.ndim == 1):
            raise ConfigError(name, getattr(arr, "dtype", type(arr)), "a 1-D int32 array")
        if arr.size and (arr.min() < low or arr.max() >= n_states):
            raise ConfigError(name, (int(arr.min()), int(arr.max())), f"state indices in [{low}, {n_states})")
    if start_states.shape != goal_states.shape:
        raise ConfigError("goal_states", goal_states.shape, f"the shape of start_states {start_states.shape}")


def run_episodes(
    q: npt.NDArray[np.float32],
    next_state: npt.NDArray[np.int32],
    reward: npt.NDArray[np.float32],
    terminal: npt.NDArray[np.bool_],
    start_states: npt.NDArray[np.int32],
    goal_states: npt.NDArray[np.int32],
    goal_reward: float,
    config: QLearningConfig,
    *,
    episode_offset: int = 0,
    seed: int | None = None,
) -> EpisodeStats:
    """Run ``len(start_states)`` Q-learning episodes, updating ``q`` in place.

    Episode ``e`` starts in ``start_states[e]``; a transition into ``goal_states[e]``
    (``-1`` = no goal) is terminal and pays ``goal_reward``. Other transitions pay
    ``reward[s, a]`` and end the episode where ``terminal[s, a]``. ``episode_offset``
    shifts the epsilon schedule (to continue a run in chunks); ``seed`` overrides
    ``config.seed`` (use a fresh one per chunk). Uses alpha, gamma, the epsilon schedule
    and ``max_steps`` of ``config``; ``config.episodes`` is for the caller to size the
    start/goal arrays and is not read here.
    """
    _check_tables(q, next_state, reward, terminal, start_states, goal_states)
    seed = config.seed if seed is None else seed
    if isinstance(seed, bool) or not 0 <= int(seed) <= SEED_MAX:
        raise ConfigError("seed", seed, f"an integer in [0, {SEED_MAX}]")
    if isinstance(episode_offset, bool) or int(episode_offset) < 0:
        raise ConfigError("episode_offset", episode_offset, "an integer >= 0")
    if not np.isfinite(goal_reward):
        raise ConfigError("goal_reward", goal_reward, "a finite number")
    n = start_states.shape[0]
    returns = np.zeros(n, dtype=np.float64)
    steps = np.zeros(n, dtype=np.int32)
    ends = np.zeros(n, dtype=np.int8)
    epsilons = np.zeros(n, dtype=np.float64)
    total = _run_kernel(
        q, next_state, reward, terminal, start_states, goal_states, float(goal_reward),
        float(config.alpha), float(config.gamma), float(config.epsilon_start), float(config.epsilon_floor),
        float(config.epsilon_decay), int(episode_offset), int(config.max_steps), int(seed),
        returns, steps, ends, epsilons,
    )
    return EpisodeStats(returns=returns, steps=steps, ends=ends, epsilon=epsilons, updates=int(total))


def plain_python_run_episodes(
    q: npt.NDArray[np.float32],
    next_state: npt.NDArray[np.int32],
    reward: npt.NDArray[np.float32],
    terminal: npt.NDArray[np.bool_],
    start_states: npt.NDArray[np.int32],
    goal_states: npt.NDArray[np.int32],
    goal_reward: float,
    config: QLearningConfig,
    *,
    episode_offset: int = 0,
    seed: int | None = None,
) -> EpisodeStats:
    """The same algorithm as ``run_episodes`` in plain Python: the reference and the baseline.

    It works on Python lists and a float32 ``array.array`` (stdlib containers, which are
    faster from Python than NumPy element access) and replays the kernel's random stream
    from ``numpy.random.RandomState(seed)``, drawn in blocks. Given the same inputs it
    leaves the same float32 Q-table as the compiled engine, bit for bit.
    """
    _check_tables(q, next_state, reward, terminal, start_states, goal_states)
    seed = config.seed if seed is None else seed
    stream = np.random.RandomState(int(seed))
    block: list[float] = []
    cursor = [0]

    def uniform() -> float:
        if cursor[0] == len(block):
            block[:] = stream.random_sample(4096).tolist()
            cursor[0] = 0
        cursor[0] += 1
        return block[cursor[0] - 1]

    def uniform_index(n: int) -> int:
        k = int(uniform() * n)
        return k if k < n else n - 1

    n_states, n_actions = q.shape
    qf = array("f", q.ravel().tobytes())
    nxt = next_state.tolist()
    rew = reward.tolist()
    term = terminal.tolist()
    alpha, gamma = float(config.alpha), float(config.gamma)
    n = start_states.shape[0]
    returns, steps, ends, epsilons = [0.0] * n, [0] * n, [0] * n, [0.0] * n
    for e in range(n):
        eps = epsilon_at(config.epsilon_start, config.epsilon_floor, config.epsilon_decay, episode_offset + e)
        epsilons[e] = eps
        s, goal = int(start_states[e]), int(goal_states[e])
        ret, end, t = 0.0, EpisodeEnd.STEP_CAP, 0
        while t < config.max_steps:
            base = s * n_actions
            if eps > 0.0 and uniform() < eps:
                a = uniform_index(n_actions)
            else:
                row = qf[base:base + n_actions]
                best = max(row)
                tied = [b for b in range(n_actions) if row[b] == best]
                a = tied[0] if len(tied) == 1 else tied[uniform_index(len(tied))]
            s2 = nxt[s][a]
            t += 1
            if s2 == goal:
                r, done, end = float(goal_reward), True, EpisodeEnd.GOAL
            else:
                r, done = rew[s][a], term[s][a]
                if done:
                    end = EpisodeEnd.TERMINAL
            target = r
            if not done:
                target = r + gamma * max(qf[s2 * n_actions:(s2 + 1) * n_actions])
            qf[base + a] = qf[base + a] + alpha * (target - qf[base + a])
            ret += r
            if done:
                break
            s = s2
        returns[e], steps[e], ends[e] = ret, t, int(end)
    q[...] = np.frombuffer(qf, dtype=np.float32).reshape(n_states, n_actions)
    return EpisodeStats(
        returns=np.array(returns, dtype=np.float64), steps=np.array(steps, dtype=np.int32),
        ends=np.array(ends, dtype=np.int8), epsilon=np.array(epsilons, dtype=np.float64),
        updates=int(sum(steps)),
    )


def greedy_action(q_row: npt.NDArray[np.floating], rng: np.random.Generator) -> int:
    """argmax of one Q-row, ties broken uniformly at random with ``rng``."""
    row = np.asarray(q_row)
    if row.ndim != 1 or row.size == 0:
        raise ConfigError("q_row", row.shape, "a non-empty 1-D array of action values")
    tied = np.flatnonzero(row == row.max())
    return int(tied[0]) if tied.size == 1 else int(tied[rng.integers(tied.size)])


def greedy_policy(q: npt.NDArray[np.floating], rng: np.random.Generator) -> npt.NDArray[np.int32]:
    """The greedy action of every state, shape [S], ties broken at random once per state.

    Fixing the tie-breaks once makes the policy a deterministic function of the state, so
    a rollout that revisits a state is certainly looping.
    """
    if q.ndim != 2 or q.size == 0:
        raise ConfigError("q", q.shape, "a non-empty [S, A] array")
    tied = q == q.max(axis=1, keepdims=True)
    keys = np.where(tied, rng.random(q.shape), -1.0)
    return np.argmax(keys, axis=1).astype(np.int32)
