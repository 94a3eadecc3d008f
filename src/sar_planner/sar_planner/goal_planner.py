"""The strategic agent's table for the current goal, re-planned when the UAV leaves its reach.

Pure (no rclpy): the strategic node runs ``train_plan`` on its worker thread, and the offline
mission tests run the same code.

Why re-plan: a goal's table is trained from the take-off cell and from random free cells,
so its greedy policy is reliable along the take-off flight and close to it. The arbiter may
lead the UAV elsewhere (coverage detours); where the episodes rarely passed, the greedy
policy can loop (two cells that point at each other) or run into a dead end. So on entering
a new cell the node checks the greedy flight from there (``plan_arrives``, the same rollout
that ``path/planned`` shows); if it does not arrive, the table is trained again with that
cell as the anchor of the episodes that would start at take-off (``StrategicAgent.train``'s
``start_cell``). A cell is re-planned from at most once per goal, so a goal that no training
can serve costs a bounded number of trainings, and the arbiter's step cap ends the flight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from sar_core.grid import Cell
from sar_core.motion import PREFIX as MOTION_PREFIX
from sar_core.motion import MotionConfig, slowdowns
from sar_core.params import to_flat
from sar_core.qtable_store import QTableStore
from sar_core.rollout import FlightOutcome, FlightRecord, greedy_rollout
from sar_core.world import World, world_hash

from sar_planner.strategic_agent import StrategicAgent, StrategicConfig

STORE_KIND = "strategic"


@dataclass(frozen=True)
class Plan:
    """A goal's table and greedy policy, and how they were obtained."""

    goal: Cell
    anchor: Cell | None                 # cell the training was anchored at (None: take-off)
    q: npt.NDArray[np.float32]          # [S, A]
    policy: npt.NDArray[np.int32]       # [S] greedy action, ties broken once (seeded)
    source: str                         # "trained", or the store's outcome ("loaded", ...)
    train_time_s: float
    store_message: str = ""             # why the store's table was not used, or could not be saved
    saved: bool = False                 # the table is in the store


def train_plan(
    world: World, config: StrategicConfig, goal: Cell, anchor: Cell | None = None,
    store_dir: str = "", motion: MotionConfig | None = None,
) -> Plan:
    """Train (or load) the table of ``goal``; with ``anchor``, train it anchored at that cell.

    The store (``store_dir`` non-empty) keeps the take-off-anchored table of each goal cell;
    re-plans are not stored, as they depend on where a flight happened to go. ``motion`` gives
    the move costs of the rewards; a stored table names them when they slow some move.
    Raises ConfigError for a goal (or anchor) that is not a free cell reachable from take-off.
    """
    agent = StrategicAgent.from_world(world, config, motion)
    if anchor is not None or not store_dir:
        result = agent.train(goal, anchor)
        return Plan(goal, anchor, result.q, agent.policy(goal), "trained", result.train_time_s)
    agent.check_goal(goal)
    loaded = QTableStore(store_dir).get_or_train(
        STORE_KIND, "_".join(str(c) for c in goal), world_hash=world_hash(world),
        config=store_config(config, motion), train=lambda: agent.train(goal).q,
        shape=agent.next_state.shape,
    )
    agent.set_table(goal, loaded.table)
    return Plan(
        goal, None, loaded.table, agent.policy(goal), loaded.outcome.value, 0.0, loaded.message, loaded.saved
    )


def store_config(config: StrategicConfig, motion: MotionConfig | None) -> dict[str, object]:
    """The configuration a stored table is trained under: the strategic section, and the speed
    limits when they slow some move (so the paper's uniform vehicle keeps its stored tables)."""
    flat: dict[str, object] = to_flat(config, StrategicConfig.PREFIX)
    if motion is not None and np.any(slowdowns(config.connectivity, motion) > 0.0):
        flat.update(to_flat(motion, MOTION_PREFIX))
    return flat


class PlanFlights:
    """Greedy flights of a plan's policy over one world (for ``path/planned`` and re-plan checks)."""

    def __init__(self, world: World, config: StrategicConfig, motion: MotionConfig | None = None) -> None:
        agent = StrategicAgent.from_world(world, config, motion)
        self.grid = world.grid
        self.next_state = agent.next_state
        self.occupied_flat = agent.occupied_flat
        self.max_steps = config.rollout_max_steps
        self.motion = agent.motion

    def flight(self, plan: Plan, cell: Cell) -> FlightRecord:
        """The greedy flight of ``plan`` from the free ``cell``."""
        return greedy_rollout(
            plan.policy.__getitem__, self.next_state, self.occupied_flat, self.grid.flat_index(cell),
            self.grid.flat_index(plan.goal), self.max_steps, grid=self.grid, motion=self.motion,
        )


def plan_arrives(record: FlightRecord) -> bool:
    return record.outcome is FlightOutcome.ARRIVED
