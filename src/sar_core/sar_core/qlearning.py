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

Reproducibility: the kernel owns its random stream, a SplitMix64 counter started from
``seed`` on every call (see the kernel section), so the stream depends on the seed alone:
not on NumPy's global state, on earlier calls or on the thread. Every draw is a uniform
double; ``plain_python_run_episodes`` computes the same draws and leaves a bit-identical
Q-table (tests check this).
"""

from __future__ import annotations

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
#
# Random stream: SplitMix64 (Steele, Lea and Flood, OOPSLA 2014) in counter form. Draw i
# (i = 1, 2, ...) of seed k is mix(k + i * GOLDEN), a pure function of (k, i), turned into
# a double in [0, 1) from its top 53 bits. Inline in the kernel it costs about 1 ns, against
# about 8 ns (and a lost register state around every call) for numba's np.random; and
# because draw i needs no earlier draw, NumPy computes the same stream vectorised for the
# plain-Python reference.

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


@numba.njit(cache=True, inline="always")
def _unit(counter: np.uint64) -> float:
    """The uniform double in [0, 1) of SplitMix64 state ``counter``."""
    z = counter
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    z = z ^ (z >> np.uint64(31))
    return np.float64(z >> np.uint64(11)) * _TO_UNIT


def splitmix_uniforms(seed: int, first: int, count: int) -> npt.NDArray[np.float64]:
    """Draws ``first`` .. ``first + count - 1`` (1-based) of the kernel's stream for ``seed``."""
    with np.errstate(over="ignore"):
        z = np.uint64(seed) + np.arange(first, first + count, dtype=np.uint64) * _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * _MIX1
        z = (z ^ (z >> np.uint64(27))) * _MIX2
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) * _TO_UNIT


@numba.njit(cache=True, inline="always")
def _index(u: float, n: int) -> int:
    """Uniform integer in [0, n) from a uniform double ``u`` in [0, 1)."""
    k = int(u * n)
    return k if k < n else n - 1


@numba.njit(cache=True, inline="always")
def _row_max(q: np.ndarray, s: int) -> tuple[float, int, int]:
    """(max, number of actions attaining it, first action attaining it) of row ``s``.

    Written without data-dependent branches (the compiler emits max/select instructions):
    on a random walk the comparisons are unpredictable, and a mispredicted branch costs
    more than the rest of the update. The six-action case is unrolled as a tree.
    """
    n_actions = q.shape[1]
    if n_actions == 6:
        q0, q1, q2, q3, q4, q5 = q[s, 0], q[s, 1], q[s, 2], q[s, 3], q[s, 4], q[s, 5]
        best = max(max(max(q0, q1), max(q2, q3)), max(q4, q5))
        t0, t1, t2, t3, t4, t5 = q0 == best, q1 == best, q2 == best, q3 == best, q4 == best, q5 == best
        count = np.int64(t0) + np.int64(t1) + np.int64(t2) + np.int64(t3) + np.int64(t4) + np.int64(t5)
        first = 0 if t0 else (1 if t1 else (2 if t2 else (3 if t3 else (4 if t4 else 5))))
        return best, count, first
    best = q[s, 0]
    for a in range(1, n_actions):
        best = max(best, q[s, a])
    count = 0
    first = n_actions
    for a in range(n_actions - 1, -1, -1):
        tied = q[s, a] == best
        count += tied
        first = a if tied else first
    return best, count, first


@numba.njit(cache=True, inline="always")
def _nth_tied(q: np.ndarray, s: int, best: float, pick: int) -> int:
    """The ``pick``-th (0-based) action of row ``s`` whose value is ``best``."""
    for a in range(q.shape[1]):
        if q[s, a] == best:
            if pick == 0:
                return a
            pick -= 1
    return q.shape[1] - 1  # unreachable when pick < number of tied actions


# nogil: a training thread must not stop the executor of nodes sharing its process
# (sar-uav mission --one-process).
@numba.njit(cache=True, error_model="numpy", nogil=True)
def _run_kernel(
    q, next_state, reward, terminal, start_states, goal_states, goal_reward,
    alpha, gamma, eps_start, eps_floor, eps_decay, episode_offset, max_steps, seed,
    returns, steps, ends, epsilons,
):
    n_actions = q.shape[1]
    counter = np.uint64(seed)
    total = 0
    for e in range(start_states.shape[0]):
        eps = max(eps_floor, eps_start * eps_decay ** np.float64(episode_offset + e))
        epsilons[e] = eps
        s = start_states[e]
        goal = goal_states[e]
        ret = 0.0
        end = 2
        t = 0
        # The bootstrap of one step scans the row of the next state, which is the row the
        # next greedy choice needs: keep its (max, count, argmax) unless that row changed.
        cached = False
        best = np.float32(0.0)
        count = 0
        first = 0
        while t < max_steps:
            explore = False
            u = 0.0
            if eps > 0.0:
                counter += _GOLDEN
                u = _unit(counter)
                explore = u < eps
            if explore:
                # Given u < eps, u / eps is uniform in [0, 1): one draw picks both.
                a = _index(u / eps, n_actions)
            else:
                if not cached:
                    best, count, first = _row_max(q, s)
                if count == 1:
                    a = first
                else:
                    counter += _GOLDEN
                    a = _nth_tied(q, s, best, _index(_unit(counter), count))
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
                best, count, first = _row_max(q, s2)
                target = r + gamma * best
            q[s, a] = q[s, a] + alpha * (target - q[s, a])
            ret += r
            if done:
                break
            cached = s2 != s  # staying put (off-grid move) just changed that row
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


def _check_inputs(
    q, next_state, reward, terminal, start_states, goal_states, goal_reward, config, episode_offset, seed
) -> int:
    """Validate the engine's arguments; return the seed to use."""
    _check_tables(q, next_state, reward, terminal, start_states, goal_states)
    seed = config.seed if seed is None else seed
    if isinstance(seed, bool) or int(seed) != seed or not 0 <= int(seed) <= SEED_MAX:
        raise ConfigError("seed", seed, f"an integer in [0, {SEED_MAX}]")
    if isinstance(episode_offset, bool) or int(episode_offset) != episode_offset or episode_offset < 0:
        raise ConfigError("episode_offset", episode_offset, "an integer >= 0")
    if not np.isfinite(goal_reward):
        raise ConfigError("goal_reward", goal_reward, "a finite number")
    return int(seed)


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
    seed = _check_inputs(
        q, next_state, reward, terminal, start_states, goal_states, goal_reward, config, episode_offset, seed
    )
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


class _BlockStream:
    """The kernel's random stream for Python code, fetched from ``splitmix_uniforms`` in blocks."""

    def __init__(self, seed: int, block: int = 4096) -> None:
        self._seed, self._block = int(seed), block
        self._values: list[float] = []
        self._next = 0  # position in _values
        self._fetched = 0  # draws fetched so far

    def uniform(self) -> float:
        if self._next == len(self._values):
            self._values = splitmix_uniforms(self._seed, self._fetched + 1, self._block).tolist()
            self._fetched += self._block
            self._next = 0
        self._next += 1
        return self._values[self._next - 1]


def _index_py(u: float, n: int) -> int:
    k = int(u * n)
    return k if k < n else n - 1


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
    """``run_episodes`` written as a plain Python loop over the same NumPy arrays.

    This is the reference the compiled engine is checked against (same inputs, same random
    stream: a bit-identical Q-table) and the interpreted baseline of the speed benchmark.
    Arithmetic is done on Python floats (float64), as in the kernel, and rounded to float32
    when stored.
    """
    seed = _check_inputs(
        q, next_state, reward, terminal, start_states, goal_states, goal_reward, config, episode_offset, seed
    )
    stream = _BlockStream(seed)
    alpha, gamma = float(config.alpha), float(config.gamma)
    n_actions = q.shape[1]
    n = start_states.shape[0]
    returns = np.zeros(n, dtype=np.float64)
    steps = np.zeros(n, dtype=np.int32)
    ends = np.zeros(n, dtype=np.int8)
    epsilons = np.zeros(n, dtype=np.float64)
    for e in range(n):
        eps = epsilon_at(config.epsilon_start, config.epsilon_floor, config.epsilon_decay, episode_offset + e)
        epsilons[e] = eps
        s, goal = int(start_states[e]), int(goal_states[e])
        ret, end, t = 0.0, EpisodeEnd.STEP_CAP, 0
        while t < config.max_steps:
            u = stream.uniform() if eps > 0.0 else 1.0
            if u < eps:
                a = _index_py(u / eps, n_actions)
            else:
                tied = np.flatnonzero(q[s] == q[s].max())
                a = int(tied[0]) if tied.size == 1 else int(tied[_index_py(stream.uniform(), tied.size)])
            s2 = int(next_state[s, a])
            t += 1
            if s2 == goal:
                r, done, end = float(goal_reward), True, EpisodeEnd.GOAL
            else:
                r, done = float(reward[s, a]), bool(terminal[s, a])
                if done:
                    end = EpisodeEnd.TERMINAL
            target = r if done else r + gamma * float(q[s2].max())
            q[s, a] = float(q[s, a]) + alpha * (target - float(q[s, a]))
            ret += r
            if done:
                break
            s = s2
        returns[e], steps[e], ends[e] = ret, t, end
    return EpisodeStats(returns=returns, steps=steps, ends=ends, epsilon=epsilons, updates=int(steps.sum()))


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
