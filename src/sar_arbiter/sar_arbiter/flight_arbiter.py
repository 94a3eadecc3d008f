"""One flight's decisions: the rule of ``sar_arbiter.decision`` plus what only the flight knows.

Pure (no rclpy); the arbiter node feeds it, and so do the offline tests and the benchmark.
For each decision point it assembles the facts ``decide`` takes (blocked moves, the exact
moves-to-goal of every next cell, revisits, the previous action, the detour budget spent),
applies the rule, and then the guard that holds in both modes: a move never leaves the
region or enters a known obstacle. In safe mode, given the arbiter's outage belief, the
outage-run guard (``sar_arbiter.outage_run_guard``) then keeps every continuous outage run
within the link-loss failsafe's timeout wherever a path can; the run so far counts the flown
cells in outage, by the measured link quantity where a sample is attached to the step, else by
the belief, and is at least the continuous outage the link samples measured since the first
setpoint (``record_link``: hovering at a decision point and fading count, as they do for the
vehicle's failsafe). It also keeps the ``MissionTracker`` of the flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from sar_core.actions import action_deltas, action_names
from sar_core.errors import ConfigError
from sar_core.grid import Cell
from sar_core.link_failsafe import FailsafeAction, LinkLossConfig, LinkLossFailsafe
from sar_core.world import World

from sar_arbiter.decision import ArbiterConfig, Decision, Source, decide
from sar_arbiter.mission_tracker import MissionConfig, MissionTracker, Outcome
from sar_arbiter.outage_run_guard import RunPlan, flight_guard
from sar_arbiter.steps_to_goal import moves_to_goal


@dataclass(frozen=True)
class GoalFields:
    """What a flight to ``goal_cell`` needs before its first decision (``FlightArbiter.goal_fields``):
    the exact moves to the goal of every cell, and the outage-run guard's plan (None without one)."""

    goal_cell: Cell
    moves_to_goal: npt.NDArray[np.float64]
    run_plan: RunPlan | None


@dataclass(frozen=True)
class Move:
    """A decided move: the action, the cell it leads to, and why."""

    decision: Decision
    next_cell: Cell | None   # None: no move (the flight ends as stuck)


def prefer_proposed(q_row: npt.ArrayLike, action: int | None) -> npt.NDArray[np.float64]:
    """``q_row`` (float64) with ``action`` made the unique argmax if it is one of tied maxima."""
    row = np.array(q_row, dtype=np.float64)
    if action is not None and 0 <= action < row.size and row[action] == row.max():
        row[action] = np.nextafter(row[action], np.inf)
    return row


class FlightArbiter:
    """Decision state of the current flight over ``world``.

    ``outage`` (bool [nx, ny, nz], the arbiter's belief of the outage cells) and ``link_loss``
    (the speed limits and the failsafe timeout) enable the outage-run guard; without
    ``outage`` there is none.
    """

    def __init__(
        self, world: World, connectivity: int, arbiter: ArbiterConfig, mission: MissionConfig,
        snr_threshold_db: float, outage: npt.NDArray[np.bool_] | None = None,
        link_loss: LinkLossConfig | None = None,
    ) -> None:
        self.world = world
        self.connectivity = connectivity
        self.arbiter = arbiter
        self.deltas = action_deltas(connectivity)
        self.action_names = action_names(connectivity)
        self.tracker = MissionTracker(world, mission, snr_threshold_db)
        self.outage = outage
        self.link_loss = LinkLossConfig() if link_loss is None else link_loss
        self._moves_to_goal: npt.NDArray[np.float64] | None = None
        self._run_plan: RunPlan | None = None
        self._run_plan_checked = False
        self.previous_action: int | None = None
        self.extra_steps_used = 0
        # The continuous outage the link samples measured, timed as the vehicle's failsafe times it.
        self.measured_outage = LinkLossFailsafe(self.link_loss.link_loss_timeout_s, FailsafeAction.NONE)
        self._last_link_ns: int | None = None

    def goal_fields(self, goal_cell: Cell) -> GoalFields:
        """The distance fields of a flight to a validated goal cell (0.5 s of CPU at 25 km^2).

        Reads the world, the belief and the configuration and changes nothing, so the node can
        build them on a worker thread while it goes on hearing its inputs (its kernels release
        the GIL) and then ``start`` the flight with them.
        """
        goal = tuple(int(c) for c in goal_cell)
        moves = moves_to_goal(self.world.occupied, goal, self.connectivity)
        guard = flight_guard(self.world.occupied, self.outage, self.connectivity, self.arbiter,
                             self.link_loss, self.world.grid.cell_size_m)
        return GoalFields(goal, moves, None if guard is None else guard.plan(goal, moves))  # type: ignore[arg-type]

    def start(self, goal_cell: Cell, fields: GoalFields | None = None) -> None:
        """A new flight to a validated goal cell, with its ``goal_fields`` (built here if None)."""
        goal = tuple(int(c) for c in goal_cell)
        if fields is None:
            fields = self.goal_fields(goal)  # type: ignore[arg-type]
        elif tuple(fields.goal_cell) != goal:
            raise ConfigError("fields", list(fields.goal_cell), f"the goal fields of cell {list(goal)}")
        self.tracker.start(goal_cell)
        self._moves_to_goal = fields.moves_to_goal
        self._run_plan = fields.run_plan
        self._run_plan_checked = False
        self.previous_action = None
        self.extra_steps_used = 0
        self.forget_link_samples()

    def record_link(self, stamp_ns: int, quality_db: float) -> None:
        """A ``link`` sample (stamp, the link quantity): from the flight's first setpoint on, as the
        vehicle's failsafe counts (uav_sim from its first setpoint), each sample in outage lengthens
        the measured run by the time since the previous one; one at or above the threshold ends it."""
        last, self._last_link_ns = self._last_link_ns, int(stamp_ns)
        if not self.tracker.steps or last is None or stamp_ns <= last or math.isnan(quality_db):
            return
        self.measured_outage.step((stamp_ns - last) / 1e9, quality_db < self.tracker.snr_threshold_db)

    def forget_link_samples(self) -> None:
        """A new flight, or time went back: no measured run."""
        self.measured_outage.reset()
        self._last_link_ns = None

    def measured_run_units(self) -> float:
        """The measured continuous outage in the guard's units (level moves' flight time); the guard
        counts a run between two of its rungs as the rung above (``RunLadder.rung``)."""
        unit_s = self.world.grid.cell_size_m / self.link_loss.max_speed_mps
        return self.measured_outage.outage_s / unit_s

    def run_units(self, cell: Cell) -> float:
        """The outage run flown into ``cell`` (the current one), in the guard's units (each move's
        flight time, ``OutageRunGuard.units``); 0 without a guard (``run_state``)."""
        return self.run_state(cell)[0]

    def run_state(self, cell: Cell) -> tuple[float, float]:
        """(the outage run flown into ``cell``, its first move), in the guard's units; (0, 0)
        without a guard or out of outage.

        Walks back over the recorded steps: a step's cell is in outage by its measured link
        quantity when a sample is attached, else by the belief; the first cell of the flight
        is not counted (as the references and the bench do not count the take-off cell).
        """
        plan = self._run_plan
        if plan is None:
            return 0.0, 0.0
        guard = plan.guard
        steps = self.tracker.steps
        cells = [s.cell for s in steps] + [cell]
        measured = [s.snr_db for s in steps] + [math.nan]
        run = entry = 0.0
        for i in range(len(cells) - 1, 0, -1):
            state = guard.flat(cells[i])
            snr = measured[i]
            in_outage = bool(guard.outage[state]) if math.isnan(snr) else snr < self.tracker.snr_threshold_db
            action = steps[i - 1].action
            if not in_outage or action is None:
                break
            entry = float(guard.units[action])
            run += entry
        return run, entry

    def blocked(self, cell: Cell) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
        """Next cells [A, 3] of every action from ``cell``, and True where one is off-grid or solid."""
        next_cells = np.asarray(cell, dtype=np.int64) + self.deltas
        shape = np.asarray(self.world.grid.shape)
        inside = np.all((next_cells >= 0) & (next_cells < shape), axis=1)
        clipped = np.clip(next_cells, 0, shape - 1)
        solid = self.world.occupied[clipped[:, 0], clipped[:, 1], clipped[:, 2]]
        return next_cells, ~inside | solid

    def distance_to_go(
        self, next_cells: npt.NDArray[np.int64], blocked: npt.NDArray[np.bool_]
    ) -> npt.NDArray[np.float64]:
        """Moves left to the goal after each action (inf where blocked or cut off)."""
        distance = np.full(len(self.deltas), np.inf)
        if self._moves_to_goal is not None:
            allowed = np.flatnonzero(~blocked)
            flat = [self.world.grid.flat_index(tuple(next_cells[a])) for a in allowed]
            distance[allowed] = self._moves_to_goal[flat]
        return distance

    def choose(
        self, cell: Cell, strategic_q: npt.ArrayLike, coverage_q: npt.ArrayLike | None,
        strategic_action: int | None = None, coverage_action: int | None = None,
    ) -> Move:
        """The move from ``cell`` given the two agents' Q-rows and proposed actions (not recorded).

        ``decide`` takes A1 and A2 as the argmax of each row; where a row has tied maxima the
        agent's own proposed action (its seeded tie-break) is the one it meant, so the row is
        raised by one ulp at that action before ``decide`` sees it.
        """
        next_cells, blocked = self.blocked(cell)
        strategic_q = prefer_proposed(strategic_q, strategic_action)
        if coverage_q is not None:
            coverage_q = prefer_proposed(coverage_q, coverage_action)
        plan = self._run_plan
        state, run, entry = 0, 0.0, None
        if plan is not None:
            # A hover in outage (the agents late on a loaded machine) or fading in a believed
            # covered cell makes the measured run the longer one: the rest of it counted after the
            # first move flown (none flown: not known, OutageRunGuard.entry_of).
            flown, first = self.run_state(cell)
            state, run = plan.guard.flat(cell), max(flown, self.measured_run_units())
            entry = first if flown > 0 else None
            if not self._run_plan_checked:
                # No safe plan from where the flight starts: the failsafe cannot be avoided, so
                # the guard stays out of this flight.
                self._run_plan_checked = True
                if plan.safe_from(state, run, entry) < 0:
                    self._run_plan = plan = None
        guarded = plan is not None and plan.safe_from(state, run, entry) >= 0
        decision = decide(
            strategic_q, coverage_q, self.arbiter,
            blocked=blocked, previous_action=self.previous_action,
            revisits=self.tracker.revisits(next_cells),
            distance_to_go=plan.distance_to_go(state, run, blocked, entry) if guarded  # type: ignore[union-attr]
            else self.distance_to_go(next_cells, blocked),
            extra_steps_used=self.extra_steps_used,
        )
        decision = self._guard(decision, np.asarray(strategic_q, dtype=np.float64), blocked)
        if plan is not None:
            left = max(self.arbiter.detour_budget_steps - self.extra_steps_used, 0)
            decision = plan.check(state, run, decision, blocked, strategic_q, coverage_q, left, entry)
        if decision.action is None:
            return Move(decision, None)
        return Move(decision, tuple(int(v) for v in next_cells[decision.action]))  # type: ignore[arg-type]

    def _guard(
        self, decision: Decision, strategic_q: npt.NDArray[np.float64], blocked: npt.NDArray[np.bool_]
    ) -> Decision:
        """Never fly off the grid or into a known obstacle, whatever the rule chose.

        The safe rule already avoids blocked moves; the paper rule does not look at them.
        """
        if decision.action is None or not blocked[decision.action]:
            return decision
        if blocked.all():
            return Decision(None, Source.HOLD, "hold: every move is off the grid or into an obstacle")
        action = int(np.argmax(np.where(blocked, -np.inf, strategic_q)))
        why = f"guard: {self.action_names[decision.action]} ({decision.source.value}) is blocked"
        return Decision(action, Source.STRATEGIC, why + "; best allowed strategic move")

    def record(self, stamp_ns: int, cell: Cell, move: Move) -> Outcome:
        """Book a chosen move (or the stop, when it has no next cell)."""
        if move.next_cell is None or move.decision.action is None:
            self.tracker.stop(move.decision.reason)
            return self.tracker.outcome
        self.extra_steps_used += move.decision.extra_steps
        self.previous_action = move.decision.action
        return self.tracker.record_decision(stamp_ns, cell, move.decision.action, move.decision.source.value)
