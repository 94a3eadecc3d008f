"""Real-time Adaptive Agent (paper Algorithm 2): a Q-table per band that steers towards coverage.

Action Space
    The moves of ``sar_core.actions`` (6 axis moves by default, 26 optionally).

Observation Space
    The UAV's cell, as the flat index of the [nx, ny, nz] grid. The table is not
    goal-conditioned: as in the paper, coverage does not depend on the destination.

Reward (``CoverageConfig``)
    * ``covered_reward`` for entering a cell whose believed SNR is at or above the
      threshold (``radio.snr_threshold_db``), ``outage_penalty`` for any other free cell;
    * ``blocked_penalty`` for a move off the grid or into a solid cell: the UAV stays where
      it is. The coverage agent does not crash: obstacles are the strategic agent's and the
      arbiter's business, and a crash that ended the episode would pay less than a long
      stay in outage, which would teach the agent to seek obstacles.

Episode End (training)
    As in Algorithm 2, each episode flies towards a random reachable destination (drawn per
    episode) and ends on arrival (paying ``destination_reward``) or after ``max_steps``.
    Episodes start at the take-off cell (the paper) or, with ``start: random``, at a random
    reachable cell, which spreads the experience over the whole region.

Offline training runs the Q-learning engine (``sar_core.qlearning.run_episodes``, Eq. 1).
With ``polish: sweep`` it is followed by prioritized sweeping to convergence, which makes
the table the exact optimum of the coverage MDP for the predicted map.

Online adaptation
    ``observe(cell, snr_db)`` feeds a measurement to the radio-map estimate
    (``radio_map_estimate``). Where the belief of a cell flips between covered and outage,
    the rewards of the moves into it change and their source states are queued.
    ``refresh(budget_s)`` then runs prioritized sweeping (``sweeping``) on those states and
    whatever their changes reach, for at most ``budget_s`` seconds (or ``max_backups``),
    and resumes next time where it stopped.

Thread safety
    ``observe``, ``refresh``, ``q_row`` and ``greedy_action`` may be called from different
    threads. The published table is never written: ``refresh`` copies it (copy-on-write),
    works on the copy without holding the lock, and swaps the reference in under the lock,
    so readers never wait for a sweep and never see a half-updated row. Only one refresh
    runs at a time; a second concurrent call returns at once with ``busy``.
    ``policy_version`` counts the published tables whose values changed.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
from sar_core.actions import check_connectivity
from sar_core.errors import ConfigError
from sar_core.grid import Cell, Grid, GridConfig
from sar_core.params import spec, to_flat
from sar_core.qlearning import EpisodeStats, QLearningConfig, greedy_action, run_episodes
from sar_core.reference_paths import free_component
from sar_core.transitions import cached_transitions

from sar_coverage import sweeping
from sar_coverage.radio_map_estimate import RadioEstimateConfig, RadioMapEstimate

START_CHOICES = ("takeoff", "random")
POLISH_CHOICES = ("none", "sweep")
# Episodes per engine call: fixed, so that results do not depend on how progress is reported.
CHUNK_EPISODES = 500
# Backups per sweep-kernel call between two clock checks of ``refresh``.
CHUNK_BACKUPS = 2000


@dataclass(frozen=True)
class CoverageConfig(QLearningConfig):
    """Rewards, training and online-update parameters of the coverage agent (``coverage.*``)."""

    PREFIX: ClassVar[str] = "coverage."

    alpha: float = spec(
        0.8, "Learning rate of Eq. 1 (paper: 0.8)", "", min_value=0.0, min_exclusive=True, max_value=1.0
    )
    gamma: float = spec(
        0.9, "Discount factor; < 1 because the coverage MDP has no terminal states (paper: 0.5)", "",
        min_value=0.0, max_value=0.999,
    )
    epsilon_start: float = spec(1.0, "Exploration rate of episode 0", "", min_value=0.0, max_value=1.0)
    epsilon_floor: float = spec(0.05, "Lowest exploration rate", "", min_value=0.0, max_value=1.0)
    epsilon_decay: float = spec(
        0.999, "Per-episode multiplicative decay: epsilon(e) = max(floor, start * decay**e)", "",
        min_value=0.0, max_value=1.0,
    )
    episodes: int = spec(5000, "Training episodes (one random destination each)", "", min_value=1,
                         max_value=100_000_000)
    max_steps: int = spec(
        400, "Step cap of one training episode (a time limit, not a terminal state)", "steps",
        min_value=1, max_value=10_000_000,
    )
    covered_reward: float = spec(
        1.0, "Reward of entering a cell whose SNR is at or above the threshold", "",
        min_value=-1e6, max_value=1e6,
    )
    outage_penalty: float = spec(
        -1.0, "Reward (negative) of entering a free cell whose SNR is below the threshold", "",
        min_value=-1e6, max_value=1e6,
    )
    blocked_penalty: float = spec(
        -1.0, "Reward (negative) of a move off the grid or into a solid cell; the UAV stays put", "",
        min_value=-1e6, max_value=1e6,
    )
    destination_reward: float = spec(
        0.0, "Reward of reaching the episode's destination, which ends the episode", "",
        min_value=-1e6, max_value=1e6,
    )
    start: str = spec(
        "random", "Where training episodes start: 'takeoff' (paper) or 'random' reachable cells",
        choices=START_CHOICES,
    )
    polish: str = spec(
        "sweep", "After Q-learning: 'sweep' = prioritized sweeping to convergence, 'none' (paper)",
        choices=POLISH_CHOICES,
    )
    connectivity: int = spec(
        6, "Moves per state: 6 (axis) or 26 (axis and diagonal)", "", min_value=6, max_value=26
    )
    online_budget_s: float = spec(
        0.02, "Default time budget of one online refresh", "s",
        min_value=0.0, min_exclusive=True, max_value=60.0,
    )
    online_tolerance: float = spec(
        1e-3, "Q change below which a backup is not propagated to predecessors", "",
        min_value=0.0, min_exclusive=True, max_value=1e6,
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.connectivity, bool) or not isinstance(self.connectivity, (int, np.integer)):
            raise ConfigError(self.PREFIX + "connectivity", self.connectivity, "6 or 26")
        check_connectivity(self.connectivity, self.PREFIX + "connectivity")

    @classmethod
    def paper(cls, **overrides: object) -> CoverageConfig:
        """The paper's set-up: alpha 0.8, gamma 0.5, episodes from the take-off cell, no polish."""
        values: dict[str, object] = {"alpha": 0.8, "gamma": 0.5, "start": "takeoff", "polish": "none"}
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]


@dataclass(frozen=True)
class CoverageTraining:
    """How a table was trained."""

    stats: EpisodeStats
    q_learning_s: float       # wall time of the Q-learning episodes, s
    polish_s: float           # wall time of the sweeping polish, s (0 without)
    polish_backups: int


@dataclass(frozen=True)
class ObserveResult:
    """What one measurement changed."""

    residual_db: float        # measured - predicted SNR in the measured cell, dB
    flipped_cells: int        # cells whose belief crossed the threshold
    queued_states: int        # states now waiting for a refresh


@dataclass(frozen=True)
class RefreshResult:
    """What one ``refresh`` did."""

    backups: int
    pending: int              # states still queued (0 = converged)
    largest_change: float     # largest change of a Q-value in this refresh
    policy_version: int
    busy: bool = False        # another refresh was running; nothing was done


class CoverageAgent:
    """The coverage agent of one band over one world.

    Args:
        occupied: bool [nx, ny, nz], True = solid.
        takeoff_cell: the free cell flights start from.
        predicted_snr_db: the model's SNR [nx, ny, nz] in dB (NaN allowed in solid cells).
        snr_threshold_db: cells below it are outage.
        config: rewards and hyperparameters.
        estimate_config: how measurements correct the predicted map.
        cell_size_m: grid cell edge, metres.
    """

    def __init__(
        self,
        occupied: npt.NDArray[np.bool_],
        takeoff_cell: Cell,
        predicted_snr_db: npt.NDArray[np.floating],
        snr_threshold_db: float,
        config: CoverageConfig | None = None,
        estimate_config: RadioEstimateConfig | None = None,
        cell_size_m: float = 10.0,
    ) -> None:
        if not (isinstance(occupied, np.ndarray) and occupied.dtype == np.bool_ and occupied.ndim == 3):
            raise ConfigError(
                "occupied", getattr(occupied, "shape", type(occupied)), "a bool array [nx, ny, nz]"
            )
        self.config = CoverageConfig() if config is None else config
        if not np.isfinite(snr_threshold_db):
            raise ConfigError("snr_threshold_db", snr_threshold_db, "a finite number (dB)")
        self.snr_threshold_db = float(snr_threshold_db)
        self.shape: tuple[int, int, int] = tuple(int(n) for n in occupied.shape)  # type: ignore[assignment]
        nx, ny, nz = self.shape
        self.grid = Grid(GridConfig(nx * cell_size_m, ny * cell_size_m, nz * cell_size_m, cell_size_m))
        self.occupied = np.ascontiguousarray(occupied)
        self.occupied_flat = self.occupied.ravel()
        predicted = np.asarray(predicted_snr_db, dtype=np.float64)
        if predicted.shape != self.shape:
            raise ConfigError(
                "predicted_snr_db", list(predicted.shape), f"an array of shape {list(self.shape)}"
            )
        if np.any(np.isnan(predicted) & ~self.occupied):
            raise ConfigError("predicted_snr_db", "NaN in free cells", "a finite SNR in every free cell")
        self.estimate = RadioMapEstimate(
            np.where(self.occupied, np.nan, predicted), cell_size_m, estimate_config
        )
        if not (self.grid.contains_cell(takeoff_cell) and not self.occupied[tuple(takeoff_cell)]):
            raise ConfigError("takeoff_cell", takeoff_cell, f"a free cell inside the grid {self.shape}")
        self.takeoff_cell: Cell = tuple(int(c) for c in takeoff_cell)  # type: ignore[assignment]

        base_next, off_grid = cached_transitions(self.shape, self.config.connectivity)
        self.blocked = off_grid | self.occupied_flat[base_next]     # [S, A]: stays in place
        own = np.arange(base_next.shape[0], dtype=np.int32)[:, None]
        self.next_state = np.ascontiguousarray(np.where(self.blocked, own, base_next).astype(np.int32))
        self._terminal = np.zeros(self.next_state.shape, dtype=np.bool_)
        self._pred_ptr, self._pred_pair = sweeping.predecessor_index(self.next_state, ~self.occupied_flat)
        self._reachable = free_component(self.occupied, self.takeoff_cell, self.config.connectivity).ravel()

        self._lock = threading.Lock()          # guards the fields below
        self._refresh_lock = threading.Lock()  # one refresh at a time
        self._covered = self._covered_now(slice(None))
        self._reward = self._reward_table()
        self._queued = np.zeros(self.next_state.shape[0], dtype=np.bool_)
        self._q = np.zeros(self.next_state.shape, dtype=np.float32)
        self._q.setflags(write=False)
        self._version = 0
        self._rng = np.random.default_rng(np.random.SeedSequence([self.config.seed, 1]))

    @classmethod
    def from_world(
        cls,
        world: Any,
        radio_map: Any,
        config: CoverageConfig | None = None,
        estimate_config: RadioEstimateConfig | None = None,
    ) -> CoverageAgent:
        """The agent for a ``World`` and its ``RadioMap`` (band and threshold from ``radio_map.config``)."""
        return cls(
            world.occupied, world.takeoff_cell, radio_map.snr_db, radio_map.config.snr_threshold_db,
            config, estimate_config, world.grid.cell_size_m,
        )

    # ------------------------------------------------------------------- the MDP

    def _covered_now(self, index: Any) -> npt.NDArray[np.bool_]:
        with np.errstate(invalid="ignore"):
            return np.asarray(self.estimate.snr_db.ravel()[index] >= self.snr_threshold_db)

    def _reward_table(self) -> npt.NDArray[np.float32]:
        cfg = self.config
        entering = np.where(self._covered[self.next_state], cfg.covered_reward, cfg.outage_penalty)
        return np.ascontiguousarray(np.where(self.blocked, cfg.blocked_penalty, entering), dtype=np.float32)

    @property
    def covered(self) -> npt.NDArray[np.bool_]:
        """bool [nx, ny, nz]: the cells currently believed covered (a copy)."""
        with self._lock:
            return self._covered.reshape(self.shape).copy()

    def reward_table(self) -> npt.NDArray[np.float32]:
        """reward[s, a] of the current belief (a copy)."""
        with self._lock:
            return self._reward.copy()

    # ------------------------------------------------------------------ training

    def train(self, progress: Any = None) -> CoverageTraining:
        """Train the table offline on the current belief and publish it.

        ``progress(episodes_done)`` is called after each chunk of episodes (e.g. to advance a
        progress bar). Deterministic for a given config and belief.
        """
        cfg = self.config
        seq = np.random.SeedSequence([cfg.seed, 0])
        draw_seed, kernel_seed = seq.spawn(2)
        rng = np.random.default_rng(draw_seed)
        candidates = np.flatnonzero(self._reachable).astype(np.int32)
        takeoff = self.grid.flat_index(self.takeoff_cell)
        destinations = candidates[candidates != takeoff]
        if destinations.size == 0:
            raise ConfigError(
                "takeoff_cell", self.takeoff_cell, "a cell from which another free cell is reachable"
            )
        goals = rng.choice(destinations, cfg.episodes).astype(np.int32)
        if cfg.start == "takeoff":
            starts = np.full(cfg.episodes, takeoff, dtype=np.int32)
        else:
            starts = rng.choice(candidates, cfg.episodes).astype(np.int32)
            # A start on its own destination would end at once: move the destination.
            same = starts == goals
            goals[same] = np.where(starts[same] == takeoff, destinations[0], takeoff)
        with self._lock:
            reward = self._reward.copy()
        q = np.zeros(self.next_state.shape, dtype=np.float32)
        t0 = time.perf_counter()
        chunk_seeds = kernel_seed.generate_state(-(-cfg.episodes // CHUNK_EPISODES))
        parts = []
        for n, begin in enumerate(range(0, cfg.episodes, CHUNK_EPISODES)):
            end = min(begin + CHUNK_EPISODES, cfg.episodes)
            parts.append(run_episodes(
                q, self.next_state, reward, self._terminal, starts[begin:end], goals[begin:end],
                cfg.destination_reward, cfg, episode_offset=begin, seed=int(chunk_seeds[n]),
            ))
            if progress is not None:
                progress(end)
        t1 = time.perf_counter()
        stats = _concat(parts)
        backups = 0
        if cfg.polish == "sweep":
            queued = self._reachable.copy()
            backups, _ = sweeping.sweep(
                q, self.next_state, reward, cfg.gamma, cfg.online_tolerance,
                self._pred_ptr, self._pred_pair, queued, np.int64(2**62),
            )
        polish_s = time.perf_counter() - t1 if cfg.polish == "sweep" else 0.0
        self.set_table(q)
        return CoverageTraining(
            stats=stats, q_learning_s=t1 - t0, polish_s=polish_s, polish_backups=int(backups)
        )

    def set_table(self, q: npt.NDArray[np.float32]) -> None:
        """Publish a table (trained here, or loaded from the Q-table store)."""
        if not (isinstance(q, np.ndarray) and q.dtype == np.float32 and q.shape == self.next_state.shape):
            raise ConfigError(
                "q", getattr(q, "shape", type(q)), f"a float32 array of shape {self.next_state.shape}"
            )
        if not np.all(np.isfinite(q)):
            raise ConfigError("q", "non-finite values", "finite Q-values")
        table = np.array(q, dtype=np.float32, order="C")
        table.setflags(write=False)
        with self._lock:
            self._q = table
            self._version += 1

    def store_config(self, radio_flat: dict[str, Any]) -> dict[str, Any]:
        """What the table depends on, for the Q-table store: this config plus the radio's."""
        return {**to_flat(self.config, self.config.PREFIX), **radio_flat,
                "coverage.snr_threshold_db": self.snr_threshold_db}

    # -------------------------------------------------------------------- reading

    @property
    def q_table(self) -> npt.NDArray[np.float32]:
        """The published table [S, A] (read-only; replaced, never modified, by refresh)."""
        return self._q

    @property
    def policy_version(self) -> int:
        """Incremented each time a table with changed values is published."""
        return self._version

    @property
    def pending(self) -> int:
        """States waiting for a refresh."""
        with self._lock:
            return int(self._queued.sum())

    def _state(self, cell: Cell) -> int:
        return self.grid.flat_index(self.estimate.check_cell(cell))

    def q_row(self, cell: Cell) -> npt.NDArray[np.float32]:
        """Q-values of the actions in ``cell`` (a copy), [A]."""
        return self._q[self._state(cell)].copy()

    def greedy_action(self, cell: Cell) -> int:
        """The best coverage action in ``cell``; ties broken with the agent's seeded generator."""
        row = self.q_row(cell)
        with self._lock:
            return greedy_action(row, self._rng)

    def blocked_actions(self, cell: Cell) -> npt.NDArray[np.bool_]:
        """bool [A]: the moves from ``cell`` that leave the grid or enter a solid cell."""
        return self.blocked[self._state(cell)].copy()

    def outage_next(self, cell: Cell) -> npt.NDArray[np.bool_]:
        """bool [A]: the moves from ``cell`` whose next cell is believed in outage (blocked: stays)."""
        s = self._state(cell)
        with self._lock:
            return ~self._covered[self.next_state[s]]

    # --------------------------------------------------------------------- online

    def observe(self, cell: Cell, snr_db: float) -> ObserveResult:
        """Take in one SNR measurement (dB) made in ``cell``; queue the states it affects.

        Raises ConfigError ('cell' or 'snr_db') for a cell outside the grid or solid, or a
        non-finite SNR; nothing changes then.
        """
        with self._lock:
            update = self.estimate.observe(cell, snr_db)
            box_cells = np.zeros(self.shape, dtype=bool)
            box_cells[update.box] = True
            index = np.flatnonzero(box_cells.ravel() & ~self.occupied_flat)
            now = self._covered_now(index)
            changed = now != self._covered[index]
            flipped = index[changed]
            if flipped.size:
                self._covered[flipped] = now[changed]
                cfg = self.config
                pairs = np.concatenate(
                    [self._pred_pair[self._pred_ptr[t]:self._pred_ptr[t + 1]] for t in flipped]
                )
                s, a = np.divmod(pairs, self.next_state.shape[1])
                moving = ~self.blocked[s, a]
                s, a = s[moving], a[moving]
                target = self.next_state[s, a]
                self._reward[s, a] = np.where(self._covered[target], cfg.covered_reward, cfg.outage_penalty)
                self._queued[s] = True
            return ObserveResult(update.residual_db, int(flipped.size), int(self._queued.sum()))

    def refresh(self, budget_s: float | None = None, max_backups: int | None = None) -> RefreshResult:
        """Propagate queued reward changes into Q for at most ``budget_s`` seconds (default
        ``coverage.online_budget_s``) and ``max_backups`` backups, then publish the table.

        Never blocks on another refresh (returns ``busy``). The time check runs every
        ``CHUNK_BACKUPS`` backups, so the budget can be exceeded by one chunk.
        """
        budget = self.config.online_budget_s if budget_s is None else budget_s
        if not (isinstance(budget, (int, float)) and not isinstance(budget, bool) and np.isfinite(budget)
                and budget > 0):
            raise ConfigError("budget_s", budget_s, "a finite number of seconds > 0")
        if max_backups is not None and (isinstance(max_backups, bool) or not isinstance(max_backups, int)
                                        or max_backups < 1):
            raise ConfigError("max_backups", max_backups, "None or a whole number >= 1")
        if not self._refresh_lock.acquire(blocking=False):
            return RefreshResult(0, self.pending, 0.0, self._version, busy=True)
        try:
            deadline = time.perf_counter() + budget
            with self._lock:
                if not self._queued.any():
                    return RefreshResult(0, 0, 0.0, self._version)
                queued = self._queued.copy()
                self._queued[:] = False
                reward = self._reward.copy()
                q = self._q.copy()
            backups, largest = 0, 0.0
            limit = 2**62 if max_backups is None else max_backups
            while queued.any() and backups < limit and time.perf_counter() < deadline:
                done, change = sweeping.sweep(
                    q, self.next_state, reward, self.config.gamma, self.config.online_tolerance,
                    self._pred_ptr, self._pred_pair, queued, np.int64(min(CHUNK_BACKUPS, limit - backups)),
                )
                backups += int(done)
                largest = max(largest, float(change))
            q.setflags(write=False)
            with self._lock:
                self._queued |= queued
                if largest > 0.0:
                    self._q = q
                    self._version += 1
                return RefreshResult(backups, int(self._queued.sum()), largest, self._version)
        finally:
            self._refresh_lock.release()


def _concat(parts: list[EpisodeStats]) -> EpisodeStats:
    return EpisodeStats(
        returns=np.concatenate([p.returns for p in parts]),
        steps=np.concatenate([p.steps for p in parts]),
        ends=np.concatenate([p.ends for p in parts]),
        epsilon=np.concatenate([p.epsilon for p in parts]),
        updates=int(sum(p.updates for p in parts)),
    )
