"""The outage-run guard: the safe arbiter never flies an outage run longer than the failsafe allows.

Why
    An autopilot triggers its link-loss failsafe on the longest *continuous* outage, not on the
    number of outage cells (``sar_core.link_failsafe``). Both agents' tables are Markov in the
    cell alone: the goal table prices each outage cell the same, so its plan may cross a
    9-cell hole (a 6 s run at 15 m/s) that a 2-move side step into a covered cell would cut in
    two. A table over (cell, run so far) would make that visible to Q-learning, but at 8 times
    the states and training time per goal; instead the arbiter, which knows the run it has
    flown, keeps the flight on the safe side with an exact distance field. Every Q-value
    stays a product of Eq. 1: this rule only masks and replaces moves, as the obstacle guard.

State and distances
    The state is (cell, r), r = the outage run so far in flight time, in *units* of one level
    move's (``world.cell_size_m / sim.max_speed_mps``). Entering an outage cell adds the move's
    duration exactly (``sar_core.motion``: 1 for every move with the paper's uniform 15 m/s,
    2.5 for a climb at 6 m/s, 3 for a descent at 5 m/s), a covered cell resets r to 0. The
    limit L is ``sim.link_loss_timeout_s`` minus ``arbiter.outage_run_margin_s`` in units (7.5
    at the defaults on 10 m cells). The vehicle's failsafe clock samples the link where the
    vehicle is, so it times a run from half-way along the move into its first cell to half-way
    along the move out of its last (``sar_core.link_failsafe.outage_runs_s(flown=True)``): a
    run is bounded at both ends, by the moves into its cells and by the moves out of them, which
    bounds that clock too. With one speed the three counts agree; on ridge-5km's 50 m cells a
    level move into a hole (3.3 s) and a climb out (8.3 s) are 1 unit entered but 5.8 s on the
    clock, over a 5 s timeout. So r is a state of a ``sar_core.longest_outage_path.TwoSidedLadder``
    (the first move of the run and the sum of the moves since, every such pair within L: runs of
    0 .. 7 moves with one speed, 7 moves = 4.67 s, each ending with a level move out; with the
    M30T every sum of 1, 2.5 and 3), so the guard counts seconds as the vehicle's failsafe does,
    not moves or rounded units; a move out of a run into a covered cell is allowed only while
    the run less its first move plus that move is within L. A run between two states (a
    measured one) counts as the least state at least as long at both ends. ``D[cell, r]`` is
    the fewest moves from (cell, r) to the goal on which no run exceeds L (one backward BFS over
    the (cell, state) states, as ``sar_core.longest_outage_path`` searches forwards; a covered
    cell has one state, r = 0, so the field holds one entry per state only for the outage
    cells: ``state_slots``), ``d[cell]`` the fewest moves without that constraint
    (``steps_to_goal``) and ``P = D - d >= 0`` the moves the run limit costs from that state.

The rule (``RunPlan.check``, after ``decide`` and the obstacle guard)
    While the flight has a safe plan, ``decide`` gets ``D`` of every next state as its
    ``distance_to_go``: a coverage detour is charged what it costs under the run limit, and a
    detour into a state without a safe plan is no candidate. Then the decided move:

    * a coverage detour is kept (``decide`` charged it to the detour budget);
    * a move both agents agree on is kept if its cost ``D(next) - (D(now) - 1)`` fits in the
      detour steps left, and charged to them: the coverage agent's plan leads while it is safe
      (its plan may be longer than the shortest safe one and enter fewer outage cells);
    * the strategic agent's own move (the coverage agent disagreed, or is silent) is kept if it
      does not make the run limit costlier: ``P(next) <= P(now)``;
    * any other move is replaced by the first move of a shortest safe plan (``D(next) = D(now)
      - 1``; among several, the coverage favourite, then the strategic one), and from then on
      the flight keeps only such moves (``RunPlan.leading``): the agents' plan has been seen to
      run into the limit, and following it again would spend the detour budget going in and
      out of the same hole.

    Why it works:

    * **safety**: every kept or replaced move has a safe plan after it, so from a start with
      one, no run exceeds L (with the belief right): wherever ``min_longest_outage`` has no
      failsafe, neither has the arbiter;
    * **no new cycles**: ``P + detour steps left`` never grows (a charged move raises P by at
      most its charge; a replacement never raises P, and lowers it unless it makes plain
      progress), so the guard adds no cycle the unguarded rule did not have;
    * **cost**: where the plain shortest paths have no long run, D = d along them and the guard
      never acts; on the flights where it acts the flight is at most the detour budget longer
      than the shortest safe plan.

    When no safe plan exists from the flight's start, the guard stays out of the flight (the
    failsafe cannot be avoided: the rule is left as it was). When the run measured in flight
    is longer than the belief said and the state has no safe plan any more, the guard takes
    the move that leaves outage soonest (fewest moves to a covered cell or the goal), until a
    state with a safe plan is reached again.

Pure numpy + a numba kernel; no rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt
from sar_core.actions import action_deltas, check_connectivity
from sar_core.errors import ConfigError
from sar_core.grid import Cell
from sar_core.link_failsafe import LinkLossConfig
from sar_core.longest_outage_path import RUN_TOLERANCE, two_sided_ladder
from sar_core.motion import MotionConfig, move_costs
from sar_core.transitions import cached_transitions

from sar_arbiter.decision import ArbiterConfig, ArbiterMode, Decision, Source

UNREACHED = -1


def run_limit_units(timeout_s: float, margin_s: float, unit_s: float) -> float:
    """The longest outage run, in units of ``unit_s``, that lasts at most ``timeout_s - margin_s`` (>= 0)."""
    for name, value in (("sim.link_loss_timeout_s", timeout_s), ("arbiter.outage_run_margin_s", margin_s),
                        ("unit_s", unit_s)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
            raise ConfigError(name, value, "a finite number of seconds >= 0")
    if unit_s <= 0.0:
        raise ConfigError("unit_s", unit_s, "a duration > 0 s")
    return max((timeout_s - margin_s) / unit_s, 0.0)


def move_units(connectivity: int, motion: MotionConfig | None) -> npt.NDArray[np.float64]:
    """Flight time of every action [A] in level-move units, exactly (``sar_core.motion``)."""
    return move_costs(connectivity, motion)


def flight_guard(
    occupied: npt.NDArray[np.bool_], outage: npt.NDArray[np.bool_] | None, connectivity: int,
    config: ArbiterConfig, link_loss: LinkLossConfig, cell_size_m: float,
) -> OutageRunGuard | None:
    """The guard that ``config`` asks for (safe mode, ``arbiter.outage_run_guard``), or None.

    One unit is a level move's flight time, ``cell_size_m / sim.max_speed_mps``; None also
    without an outage belief (``outage`` None).
    """
    if outage is None or not config.outage_run_guard or config.arbiter_mode is not ArbiterMode.SAFE:
        return None
    unit_s = cell_size_m / link_loss.max_speed_mps
    limit = run_limit_units(link_loss.link_loss_timeout_s, config.outage_run_margin_s, unit_s)
    return OutageRunGuard(occupied, outage, connectivity, move_units(connectivity, link_loss.motion), limit)


def state_slots(blocked: npt.NDArray[np.bool_], outage: npt.NDArray[np.bool_], rungs: int
                ) -> tuple[npt.NDArray[np.int64], int]:
    """First slot of every cell's (cell, r) states [S] (-1: solid) and the number of slots.

    A covered cell has one state (r = 0: a covered cell ends every run), a cell in outage one
    per rung (``rungs``, r = 0 .. rungs - 1), so the field costs that many entries only where the
    link is out: on a 25 km^2 grid with 15 % outage, 2.1 instead of 8 entries per cell at 8 rungs.
    """
    slots = np.where(blocked, 0, np.where(outage, rungs, 1)).astype(np.int64)
    base = np.cumsum(slots) - slots
    return np.where(blocked, -1, base), int(slots.sum())


# nogil: the arbiter node builds a goal's fields on a worker thread while its executor goes on.
@numba.njit(cache=True, nogil=True)
def _safe_moves(next_state, off_grid, blocked, outage, down, exit_ok, opposite, goal, base, queue):
    """D[base[s] + r]: fewest moves from (s, r) to ``goal`` with every run on the ladder (-1: none).

    Backward BFS: every move is one move, so the first visit of a state is its distance. The
    predecessors of (n, r2) are the states (s, r) with a move s -> n: with n in outage r the
    state one move below r2 (``TwoSidedLadder.down``), with n covered r2 = 0 and any r whose
    move out keeps the run within the limit (``exit_ok``); in a covered s only r = 0.
    """
    n_states, n_actions = next_state.shape
    width = down.shape[0]
    moves = np.full(queue.size, -1, dtype=np.int32)
    head, tail = 0, 0
    for r in range(width if outage[goal] else 1):
        moves[base[goal] + r] = 0
        queue[tail] = goal * width + r
        tail += 1
    while head < tail:
        packed = queue[head]
        head += 1
        n = packed // width
        r2 = packed - n * width
        d = moves[base[n] + r2] + 1
        for b in range(n_actions):
            if off_grid[n, b]:
                continue
            s = next_state[n, b]
            if blocked[s] or s == goal:
                continue
            if outage[n]:
                r = down[r2, opposite[b]]   # the move s -> n is the opposite of n -> s
                if r < 0 or (r > 0 and not outage[s]):
                    continue
                first, last = r, r
            else:
                first, last = 0, (width - 1 if outage[s] else 0)
            for r in range(first, last + 1):
                if not exit_ok[r, opposite[b]]:
                    continue
                if moves[base[s] + r] < 0:
                    moves[base[s] + r] = d
                    queue[tail] = s * width + r
                    tail += 1
    return moves


@numba.njit(cache=True, nogil=True)
def _escape_moves(next_state, off_grid, blocked, outage, goal):
    """Fewest moves from each cell to a covered cell or the goal (0 there; -1: none)."""
    n_states, n_actions = next_state.shape
    moves = np.full(n_states, -1, dtype=np.int32)
    queue = np.empty(n_states, dtype=np.int64)
    tail = 0
    for s in range(n_states):
        if not blocked[s] and (not outage[s] or s == goal):
            moves[s] = 0
            queue[tail] = s
            tail += 1
    head = 0
    while head < tail:
        n = queue[head]
        head += 1
        for b in range(n_actions):
            if off_grid[n, b]:
                continue
            s = next_state[n, b]
            if not blocked[s] and moves[s] < 0:
                moves[s] = moves[n] + 1
                queue[tail] = s
                tail += 1
    return moves


class OutageRunGuard:
    """The guard of one world and outage belief; ``plan(goal)`` gives the rule for one flight.

    Args:
        occupied: bool [nx, ny, nz], True = solid.
        outage: bool [nx, ny, nz], True where the arbiter believes the link is in outage.
        connectivity: 6 or 26, the agents' action set.
        units: float [A], flight time of every action in units (``move_units``), > 0.
        limit_units: the longest allowed run in units (``run_limit_units``), >= 0.
    """

    def __init__(
        self, occupied: npt.NDArray[np.bool_], outage: npt.NDArray[np.bool_], connectivity: int,
        units: npt.ArrayLike, limit_units: float,
    ) -> None:
        if not (isinstance(occupied, np.ndarray) and occupied.dtype == np.bool_ and occupied.ndim == 3):
            raise ConfigError("occupied", getattr(occupied, "shape", type(occupied)),
                              "a bool array [nx, ny, nz]")
        if not (isinstance(outage, np.ndarray) and outage.dtype == np.bool_
                and outage.shape == occupied.shape):
            raise ConfigError("outage", getattr(outage, "shape", type(outage)),
                              f"a bool array of shape {list(occupied.shape)}")
        check_connectivity(connectivity)
        self.units = np.asarray(units, dtype=np.float64)
        if self.units.shape != (connectivity,) or not np.all(np.isfinite(self.units) & (self.units > 0.0)):
            raise ConfigError("units", self.units.tolist(), f"{connectivity} durations > 0 (level moves)")
        number = isinstance(limit_units, (int, float, np.integer, np.floating)) \
            and not isinstance(limit_units, bool)
        if not (number and math.isfinite(limit_units) and limit_units >= 0):
            raise ConfigError("limit_units", limit_units, "a finite run of units >= 0")
        self.shape = tuple(int(n) for n in occupied.shape)
        self.limit = float(limit_units)
        self.ladder = two_sided_ladder(self.units, self.limit)
        self.ladder_down = self.ladder.down
        self.next_state, self.off_grid = cached_transitions(self.shape, connectivity)  # type: ignore[arg-type]
        self.blocked = np.ascontiguousarray(occupied).ravel()
        self.outage = np.ascontiguousarray(outage).ravel() & ~self.blocked
        deltas = action_deltas(connectivity)
        self.opposite = np.array([int(np.flatnonzero(np.all(deltas == -d, axis=1))[0]) for d in deltas])

    def flat(self, cell: Cell) -> int:
        i, j, k = (int(v) for v in cell)
        return (i * self.shape[1] + j) * self.shape[2] + k

    def next_run(self, run_units: float, action: int, next_state: int,
                 entry_units: float | None = None) -> tuple[float, float]:
        """(run, its first move) after ``action`` into flat state ``next_state``: longer in outage
        (the move the first one when the run starts), (0, 0) when covered."""
        if not self.outage[next_state]:
            return 0.0, 0.0
        move = float(self.units[action])
        if run_units <= RUN_TOLERANCE:
            return move, move
        return run_units + move, self.entry_of(run_units, entry_units)

    def entry_of(self, run_units: float, entry_units: float | None) -> float:
        """The first move of a run of ``run_units`` (``entry_units``; None: not known, the shortest
        move, which leaves the most of the run to its last cells and so bounds the move out most)."""
        if entry_units is None:
            return min(float(run_units), float(self.units.min()))
        return float(entry_units)

    def exit_fits(self, run_units: float, entry_units: float | None, action: int) -> bool:
        """Whether ``action`` out of a run into a covered cell keeps the run within the limit, counted
        by the moves out of its cells (the run less its first move, plus this move)."""
        if run_units <= RUN_TOLERANCE:
            return True
        inner = float(run_units) - self.entry_of(run_units, entry_units)
        return inner + float(self.units[action]) <= self.limit + RUN_TOLERANCE

    def plan(self, goal_cell: Cell, plain_moves: npt.NDArray[np.float64]) -> RunPlan:
        """The rule for a flight to ``goal_cell``; ``plain_moves`` = ``steps_to_goal.moves_to_goal`` of it."""
        goal = self.flat(goal_cell)
        rungs = self.ladder.entry.size
        base, n_slots = state_slots(self.blocked, self.outage, rungs)
        # The BFS queue holds s * rungs + r, one entry per slot: int32 while that fits (half the memory).
        packed = self.next_state.shape[0] * rungs
        queue = np.empty(n_slots, dtype=np.int32 if packed < 2**31 else np.int64)
        safe = _safe_moves(self.next_state, self.off_grid, self.blocked, self.outage, self.ladder_down,
                           self.ladder.exit_ok, self.opposite, goal, base, queue)
        escape = _escape_moves(self.next_state, self.off_grid, self.blocked, self.outage, goal)
        plain = np.asarray(plain_moves, dtype=np.float64)
        return RunPlan(self, safe, base, escape, plain)


@dataclass
class RunPlan:
    """The guard's distance fields for one goal, and whether it leads the flight (see the module)."""

    guard: OutageRunGuard
    safe_moves: npt.NDArray[np.int32]     # D by slot (``state_slots``), -1 = no safe plan
    slot_base: npt.NDArray[np.int64]      # [S] first slot of each cell, -1 = solid
    escape_moves: npt.NDArray[np.int32]   # [S] moves to a covered cell or the goal
    plain_moves: npt.NDArray[np.float64]  # d [S], inf = cut off
    leading: bool = False                 # the agents' plan ran into the limit: only safe-plan moves

    def safe_from(self, state: int, run_units: float, entry_units: float | None = None) -> int:
        """D of (state, run): fewest moves to the goal with every run within the limit (-1: none).

        ``entry_units`` is the run's first move (None: not known, ``OutageRunGuard.entry_of``); the
        run counts as the least ladder state at least as long at both ends (``TwoSidedLadder.state``).
        """
        g = self.guard
        base = int(self.slot_base[state])
        if base < 0 or run_units > g.limit + RUN_TOLERANCE:
            return UNREACHED
        # A covered cell ends every run: its one state is r = 0.
        if not g.outage[state] or run_units <= RUN_TOLERANCE:
            return int(self.safe_moves[base])
        r = g.ladder.state(run_units, g.entry_of(run_units, entry_units))
        if r < g.ladder.entry.size:
            return int(self.safe_moves[base + r])
        # A measured run within the limit past every state with its first move: no outage cell can
        # follow (each would lengthen it further), only a move out into a covered cell that fits.
        best = UNREACHED
        for a in range(g.next_state.shape[1]):
            n = int(g.next_state[state, a])
            if g.off_grid[state, a] or g.blocked[n] or g.outage[n]:
                continue
            if not g.exit_fits(run_units, entry_units, a):
                continue
            d = int(self.safe_moves[self.slot_base[n]])
            if d >= 0 and (best < 0 or d + 1 < best):
                best = d + 1
        return best

    def distance_to_go(
        self, state: int, run_units: float, blocked: npt.NDArray[np.bool_], entry_units: float | None = None,
    ) -> npt.NDArray[np.float64]:
        """float [A]: D after each action (inf where blocked or without a safe plan): ``decide``'s
        ``distance_to_go`` under the run limit, so a coverage detour is charged what it costs there.
        A move out of a run into a covered cell must keep the run within the limit counted by the
        moves out of its cells too (``OutageRunGuard.exit_fits``)."""
        g = self.guard
        targets = g.next_state[state]
        out = np.full(targets.size, np.inf)
        for a in np.flatnonzero(~np.asarray(blocked, dtype=bool)):
            n = int(targets[a])
            if g.outage[state] and not g.outage[n] and not g.exit_fits(run_units, entry_units, int(a)):
                continue
            d = self.safe_from(n, *g.next_run(run_units, int(a), n, entry_units))
            if d >= 0:
                out[a] = d
        return out

    def check(
        self, state: int, run_units: float, decision: Decision, blocked: npt.NDArray[np.bool_],
        strategic_q: npt.ArrayLike, coverage_q: npt.ArrayLike | None, extra_steps_left: int,
        entry_units: float | None = None,
    ) -> Decision:
        """``decision`` if the rule of the module docstring keeps it (a coverage-led move charged
        its cost under the run limit), else the guard's move. ``entry_units``: the run's first
        move (``safe_from``)."""
        if decision.action is None:
            return decision
        g = self.guard
        targets = g.next_state[state]
        allowed = ~np.asarray(blocked, dtype=bool)
        here = self.safe_from(state, run_units, entry_units)
        if here < 0:
            if run_units == 0 or not g.outage[state]:
                return decision   # no safe plan from a covered cell: nothing to keep
            escape = np.where(allowed, self.escape_moves[targets], -1).astype(np.float64)
            escape[escape < 0] = np.inf
            if not np.isfinite(escape).any() or escape[decision.action] == escape.min():
                return decision
            best = np.flatnonzero(escape == escape.min())
            action = self._preferred(best, strategic_q, coverage_q)
            why = f"outage-run guard: {run_units:g} units in outage and no safe plan: leaving outage soonest"
            return Decision(action, Source.OUTAGE_GUARD, why)
        a = int(decision.action)
        distance = self.distance_to_go(state, run_units, blocked, entry_units)
        cost = distance[a] - (here - 1)           # inf: no safe plan after this move
        plain_here = self.plain_moves[state]
        if self.leading:
            keep = bool(cost <= 0)
        elif decision.source is Source.COVERAGE:
            keep = bool(np.isfinite(cost))        # decide charged it already (with these distances)
        elif decision.source is Source.AGREE:
            keep = bool(cost <= extra_steps_left)
            if keep and cost > 0:
                decision = Decision(a, decision.source, decision.reason + f", {int(cost)} extra steps",
                                    int(cost))
        else:
            # The strategic agent's own move, not the coverage agent's plan: it may not make the
            # run limit costlier (P = D - d may not grow).
            plain_next = self.plain_moves[targets[a]]
            keep = bool(np.isfinite(cost) and distance[a] - plain_next <= here - plain_here)
        if keep:
            return decision
        # The agents' plan runs into the limit: from now on only moves of a shortest safe plan.
        # The nearest next cell, not one exactly ``here - 1`` away: ``here`` counts a measured run
        # up to its rung, and after a move the run's sum can fall on a lower rung than that rung
        # plus the move (0.1 + 2.5 = 2.6 -> 3 against 1 + 2.5 = 3.5), so the next cell can be nearer.
        self.leading = True
        nearest = distance.min()
        if not np.isfinite(nearest):
            return decision
        action = self._preferred(np.flatnonzero(distance == nearest), strategic_q, coverage_q)
        what = "makes the failsafe unavoidable" if not np.isfinite(cost) else f"costs {int(cost)} extra steps"
        why = (f"outage-run guard: the {decision.source.value} move {what} (run {run_units:g} of "
               f"{g.limit:g} units); first move of the shortest safe plan, {here} moves")
        return Decision(action, Source.OUTAGE_GUARD, why)

    @staticmethod
    def _preferred(actions: npt.NDArray[np.int64], strategic_q: npt.ArrayLike,
                   coverage_q: npt.ArrayLike | None) -> int:
        """Among ``actions``: the coverage favourite, then the strategic one, then the lowest index."""
        s_row = np.asarray(strategic_q, dtype=np.float64)
        c_row = np.zeros_like(s_row) if coverage_q is None else np.asarray(coverage_q, dtype=np.float64)
        return max((int(b) for b in actions), key=lambda b: (c_row[b], s_row[b], -b))
