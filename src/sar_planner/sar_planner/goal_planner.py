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

from sar_planner.strategic_agent import CorridorCutOff, StrategicAgent, StrategicConfig

STORE_KIND = "strategic"
FIRST_SOURCE = "first"          # Plan.source of a first table
# Fields that shape the first table only: the full table, and the stored one, do not depend on them.
FIRST_TABLE_KEYS = tuple(
    StrategicConfig.PREFIX + name for name in ("first_corridor_margin_m", "first_episodes")
)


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
    store_dir: str = "", motion: MotionConfig | None = None, shared: StrategicAgent | None = None,
) -> Plan:
    """Train (or load) the table of ``goal``; with ``anchor``, train it anchored at that cell.

    The store (``store_dir`` non-empty) keeps the take-off-anchored table of each goal cell;
    re-plans are not stored, as they depend on where a flight happened to go. ``motion`` gives
    the move costs of the rewards; a stored table names them when they slow some move.
    ``shared``: an agent over the same world and vehicle (``PlanFlights.agent``) whose
    read-only arrays are reused instead of built again.
    Raises ConfigError for a goal (or anchor) that is not a free cell reachable from take-off.
    """
    agent = _agent(world, config, motion, shared)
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


def first_plan(
    world: World, config: StrategicConfig, goal: Cell, anchor: Cell | None = None,
    motion: MotionConfig | None = None, shared: StrategicAgent | None = None,
) -> Plan | None:
    """The first, quick table of ``goal`` (``strategic.first_corridor_margin_m``), or None.

    It is trained like any table (every update Eq. 1) but in the narrow corridor and with
    ``strategic.first_episodes``, so that a flight can start while the table of
    ``corridor_margin_m`` trains. None when the first table is off, when the narrow corridor
    cuts the anchor off the goal, or when its greedy flight from the anchor does not arrive:
    then the flight waits for the full table, as without a first one. Never stored.
    """
    first = config.first_table()
    if first is None:
        return None
    agent = _agent(world, first, motion, shared)
    start = world.takeoff_cell if anchor is None else anchor
    try:
        result = agent.train(goal, anchor, corridor_only=True)
    except CorridorCutOff:
        return None
    policy = agent.policy(goal)
    record = greedy_rollout(
        policy.__getitem__, agent.next_state, agent.occupied_flat, world.grid.flat_index(start),
        world.grid.flat_index(goal), first.rollout_max_steps, grid=world.grid, motion=motion,
    )
    if not plan_arrives(record):
        return None
    return Plan(goal, anchor, result.q, policy, FIRST_SOURCE, result.train_time_s)


def _agent(
    world: World, config: StrategicConfig, motion: MotionConfig | None, shared: StrategicAgent | None
) -> StrategicAgent:
    """An agent with ``config``: sharing ``shared``'s arrays when it fits the world and vehicle."""
    if (
        shared is not None and shared.shape == world.shape and shared.motion == motion
        and shared.config.connectivity == config.connectivity
    ):
        return shared.sharing(config)
    return StrategicAgent.from_world(world, config, motion)


def store_config(config: StrategicConfig, motion: MotionConfig | None) -> dict[str, object]:
    """The configuration a stored table is trained under: the strategic section (less the first
    table's fields, which do not change it), and the speed limits when they slow some move (so
    the paper's uniform vehicle keeps its stored tables)."""
    flat: dict[str, object] = {
        key: value for key, value in to_flat(config, StrategicConfig.PREFIX).items()
        if key not in FIRST_TABLE_KEYS
    }
    if motion is not None and np.any(slowdowns(config.connectivity, motion) > 0.0):
        flat.update(to_flat(motion, MOTION_PREFIX))
    return flat


class PlanFlights:
    """Greedy flights of a plan's policy over one world (for ``path/planned`` and re-plan checks).

    ``agent`` is its agent (no tables), for ``train_plan(shared=...)``.
    """

    def __init__(self, world: World, config: StrategicConfig, motion: MotionConfig | None = None) -> None:
        agent = StrategicAgent.from_world(world, config, motion)
        self.agent = agent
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
