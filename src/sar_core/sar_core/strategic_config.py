"""The Strategic Planning Agent's configuration (ROS parameters ``strategic.*``).

In the pure core, not in ``sar_planner``, because the arbiter reads it too (the action set of
``strategic.connectivity``, declared read-only on its node) and a node package never imports
an agent package. ``sar_planner.strategic_agent`` documents the rewards it sets.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from sar_core.actions import check_connectivity
from sar_core.errors import ConfigError
from sar_core.params import spec
from sar_core.qlearning import QLearningConfig

Q_INITS = ("heuristic", "zeros")


@dataclass(frozen=True)
class StrategicConfig(QLearningConfig):
    """Rewards and training schedule of the Strategic Planning Agent (ROS parameters ``strategic.*``)."""

    PREFIX: ClassVar[str] = "strategic."

    alpha: float = spec(
        1.0, "Learning rate of Eq. 1 (1 is exact for these deterministic moves; paper: 0.8)", "",
        min_value=0.0, min_exclusive=True, max_value=1.0,
    )
    gamma: float = spec(0.95, "Discount factor of Eq. 1 (paper: 0.5)", "", min_value=0.0, max_value=1.0)
    epsilon_start: float = spec(0.1, "Exploration rate of episode 0", "", min_value=0.0, max_value=1.0)
    epsilon_floor: float = spec(0.0, "Lowest exploration rate", "", min_value=0.0, max_value=1.0)
    epsilon_decay: float = spec(
        0.999, "Per-episode multiplicative decay: epsilon(e) = max(floor, start * decay**e)", "",
        min_value=0.0, max_value=1.0,
    )
    episodes: int = spec(100_000, "Training episodes per destination", "", min_value=1, max_value=100_000_000)
    max_steps: int = spec(
        1000, "Step cap of one training episode (a time limit, not a terminal state)", "steps",
        min_value=1, max_value=10_000_000,
    )
    reward_closer: float = spec(
        1.0, "Reward of a move that decreases the Euclidean distance to the goal", "",
        min_value=-1e6, max_value=1e6,
    )
    penalty_farther: float = spec(
        -2.0, "Reward (negative) of a move that does not decrease the distance to the goal", "",
        min_value=-1e6, max_value=1e6,
    )
    off_grid_penalty: float = spec(
        -5.0, "Reward (negative) of a move out of the region; the UAV stays where it is", "",
        min_value=-1e6, max_value=1e6,
    )
    crash_penalty: float = spec(
        -100.0, "Reward (negative) of entering an occupied cell; ends the episode", "",
        min_value=-1e6, max_value=1e6,
    )
    arrival_reward: float = spec(
        100.0, "Reward of entering the goal cell; ends the episode", "", min_value=-1e6, max_value=1e6
    )
    takeoff_start_fraction: float = spec(
        0.25, "Share of training episodes that start at the take-off cell (the rest: random free cells)", "",
        min_value=0.0, max_value=1.0,
    )
    q_init: str = spec(
        "heuristic",
        "Initial Q: 'heuristic' (crash moves at the crash penalty, others at their obstacle-free value) "
        "or 'zeros' (paper)",
        choices=Q_INITS,
    )
    connectivity: int = spec(
        6, "Moves per state: 6 (axis) or 26 (axis and diagonal)", "", min_value=6, max_value=26
    )
    rollout_max_steps: int = spec(
        2000, "Step cap of a greedy flight", "steps", min_value=1, max_value=10_000_000
    )
    corridor_margin_m: float = spec(
        0.0, "Train a goal's table in the corridor of the cells within this horizontal distance of the "
        "line from the anchor (take-off or re-plan cell) to the goal; a move out of it counts as a "
        "crash (a wall); 0: the whole region. Large regions only (docs/learning.md 'Scale')", "m",
        min_value=0.0, max_value=1e6,
    )
    first_corridor_margin_m: float = spec(
        0.0, "A first, quick table per goal (and re-plan) in the narrower corridor within this horizontal "
        "distance of the anchor-goal line, flown until the table of corridor_margin_m is ready: the "
        "first setpoint waits for it only (used only if its greedy flight from the anchor arrives); "
        "0: none. Large regions only (docs/learning.md 'Scale')", "m",
        min_value=0.0, max_value=1e6,
    )
    first_episodes: int = spec(
        2000, "Training episodes of the first table (first_corridor_margin_m)", "",
        min_value=1, max_value=100_000_000,
    )

    def first_table(self) -> StrategicConfig | None:
        """The configuration of the first table (``first_corridor_margin_m``), None when it is off."""
        if self.first_corridor_margin_m <= 0.0:
            return None
        return replace(
            self, corridor_margin_m=self.first_corridor_margin_m, episodes=self.first_episodes,
            first_corridor_margin_m=0.0,
        )

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("connectivity", "rollout_max_steps", "first_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ConfigError(self.PREFIX + name, value, "a whole number")
        check_connectivity(self.connectivity, self.PREFIX + "connectivity")

    @classmethod
    def paper(cls, **overrides: object) -> StrategicConfig:
        """The paper's set-up: alpha 0.8, gamma 0.5, Q = 0, every episode from the take-off cell.

        The paper gives no epsilon schedule, episode count or step cap; these use 1 -> 0.05
        with decay 0.999 and the tuned defaults' episode budget, and the same step cap.
        """
        values: dict[str, object] = {
            "alpha": 0.8, "gamma": 0.5, "epsilon_start": 1.0, "epsilon_floor": 0.05, "epsilon_decay": 0.999,
            "q_init": "zeros", "takeoff_start_fraction": 1.0,
        }
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]
