"""The arbiter's decision rule (paper Algorithm 3): one action from the two agents' Q-rows.

``decide`` is a pure function of the current state's Q-rows (strategic and coverage, one
value per action, A = 6 or 26 in ``sar_core.actions`` order) and a few facts the caller
knows about the state. It has two modes (``ArbiterMode``):

``paper``
    Exactly the paper's pseudo-code. A1 = argmax of the strategic row, A2 = argmax of the
    coverage row (ties: the lowest action index, so the rule is deterministic). If A1 == A2
    take it. Otherwise Q1 = Q_strategic(S, A2) and Q2 = Q_coverage(S, A1); if Q1 > Q2 take
    A2, else A1. Note that Q1 and Q2 come from two tables with different rewards and hence
    different scales, so the comparison has no unit; the paper states no normalisation and
    none is added here. Obstacle masks, budgets and history are ignored in this mode.

``safe``
    Keeps the paper's stated priorities (obstacles first, then the path, then coverage):

    1. Never move into a known obstacle or off the grid: actions in ``blocked`` are never
       chosen. If every action is blocked the UAV holds.
    2. A1 = the best strategic action among the unblocked ones.
    3. If the coverage agent's best unblocked action is A1, take it (agree). If
       ``outage_next`` is given and A1's next cell is believed covered, take A1.
    4. Otherwise look for a coverage detour among the unblocked actions other than A1 that
       do not undo the previous move (the opposite of ``previous_action``), do not re-enter
       a recently visited cell (``revisits``), have a path to the goal, and (with
       ``outage_next``) do not lead into outage either. The strategic agent itself may
       always go back: after a detour, the way back is often the shortest path.
    5. Each such action costs extra steps. With ``distance_to_go`` (exact moves left to the
       goal after each action, e.g. a BFS distance field): ``d[a] - min(d)``, so a move that
       makes as much progress as the best one costs 0. Without it, an estimate from the
       strategic row: 1 if Q_s(a) is within ``arbiter.progress_tolerance`` (relative) of
       Q_s(A1), else ``arbiter.detour_step_cost`` (on the 6-neighbour grid, a step away and
       a step back); never 0, because the estimate can be wrong.
    6. Among the actions whose cost fits in what is left of ``arbiter.detour_budget_steps``
       (the affordable ones), with ``arbiter.detour_choice``:

       * ``coverage`` (default): the coverage favourite, if its coverage gain
         Q_cov(a) - Q_cov(A1) exceeds ``arbiter.coverage_margin``; else A1. Meant for the
         goal-conditioned coverage table, whose values are minus a cost to go that already
         prices every extra step against the outage cells it avoids: the coverage agent
         leads wherever its plan fits the budget;
       * ``cheapest``: the cheapest cost level first, and within it the coverage favourite
         if its gain exceeds the margin; else the next level; else A1. Meant for the paper's
         goal-agnostic band table, which knows nothing of the goal and whose favourite would
         pull the UAV anywhere coverage is good.

       The margin is hysteresis against near-ties (float noise, or equal-cost moves).

    No oscillation: a coverage move either makes strict progress towards the goal (cost 0,
    only with exact ``distance_to_go``) or spends detour budget, and the budget is finite,
    so the arbiter overrides the strategic agent only finitely often and cannot make a
    flight cycle; afterwards the flight is as good as the strategic policy. The no-undo
    rule also stops an A-B-A flip between two cells on consecutive steps. The caller adds
    ``Decision.extra_steps`` to its ``extra_steps_used``.

Both modes: without a strategic row the UAV holds (``Source.HOLD``, action None); without
a coverage row it follows the strategic agent alone (``Source.FALLBACK``).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from sar_core.actions import CONNECTIVITIES, action_deltas
from sar_core.errors import ConfigError
from sar_core.params import check_fields, spec

DETOUR_CHOICES = ("coverage", "cheapest")


class ArbiterMode(enum.Enum):
    """Which decision rule the arbiter applies."""

    PAPER = "paper"
    SAFE = "safe"


class Source(enum.Enum):
    """Where the chosen action came from."""

    AGREE = "agree"            # both agents proposed the same action
    STRATEGIC = "strategic"    # the agents disagreed and the strategic action won
    COVERAGE = "coverage"      # the agents disagreed and the coverage action won
    FALLBACK = "fallback"      # only the strategic row was available (or usable)
    HOLD = "hold"              # no action: no strategic row, or every move blocked
    OUTAGE_GUARD = "outage_guard"  # the outage-run guard replaced the rule's move (outage_run_guard)


@dataclass(frozen=True)
class ArbiterConfig:
    """Parameters of the decision rule, and the arbiter node's input deadlines (prefix ``arbiter.``)."""

    mode: str = spec(
        "safe", "Decision rule: 'paper' (Algorithm 3 as printed) or 'safe'", choices=("paper", "safe")
    )
    detour_budget_steps: int = spec(
        20, "Safe mode: most extra steps (beyond the shortest path) spent on coverage detours per flight",
        "steps", min_value=0, max_value=100000,
    )
    coverage_margin: float = spec(
        0.1, "Safe mode: coverage Q gain that a detour must exceed (hysteresis against near-ties)",
        "coverage Q units", min_value=0.0, max_value=1e6,
    )
    progress_tolerance: float = spec(
        0.05, "Safe mode, no distance-to-go given: relative strategic-Q gap below which a move "
        "counts as making progress", "", min_value=0.0, max_value=1.0,
    )
    detour_step_cost: int = spec(
        2, "Safe mode, no distance-to-go given: extra steps assumed for a move that makes no progress",
        "steps", min_value=0, max_value=100,
    )
    detour_choice: str = spec(
        "coverage", "Safe mode: which affordable coverage move to take: 'coverage' (the coverage "
        "favourite; for goal-conditioned coverage tables, whose values already price the steps) or "
        "'cheapest' (the cheapest extra-step level first; for the goal-agnostic band table)",
        choices=DETOUR_CHOICES,
    )
    outage_run_guard: bool = spec(
        True, "Safe mode: keep every continuous outage run of a flight within the link-loss failsafe "
        "timeout (sim.link_loss_timeout_s) wherever a path can (sar_arbiter.outage_run_guard)",
    )
    outage_run_margin_s: float = spec(
        0.0, "Safe mode: flight time kept in reserve below sim.link_loss_timeout_s by the outage-run guard "
        "(e.g. for hovering at decision points)", "s", min_value=0.0, max_value=3600.0,
    )
    proposal_timeout_s: float = spec(
        0.5, "Node: wall time a pose may wait for an agent's proposal before that agent counts as "
        "silent (coverage silent: strategic-only decisions; strategic silent: hold)", "s",
        min_value=0.0, min_exclusive=True, max_value=60.0,
    )
    vehicle_timeout_s: float = spec(
        1.0, "Node: wall time without a valid new pose after which the vehicle counts as silent and "
        "no setpoint is sent (longer than the pose period)", "s",
        min_value=0.0, min_exclusive=True, max_value=60.0,
    )
    marker_max_cells: int = spec(
        100_000, "Node: most cubes per kind (obstacles, terrain, coverage holes) in the latched "
        "markers; a kind with more is thinned to every n-th cell (0: every cell)", "cells",
        min_value=0, max_value=100_000_000,
    )

    def __post_init__(self) -> None:
        check_fields(self, "arbiter.")
        for name in ("detour_budget_steps", "detour_step_cost", "marker_max_cells"):
            if not _is_whole(getattr(self, name)):
                raise ConfigError(f"arbiter.{name}", getattr(self, name), "a whole number")

    @property
    def arbiter_mode(self) -> ArbiterMode:
        return ArbiterMode(self.mode)


@dataclass(frozen=True)
class Decision:
    """The arbiter's choice for one step."""

    action: int | None   # action index, or None to hold position
    source: Source
    reason: str          # one line for logs and the status topic
    extra_steps: int = 0  # safe mode: detour steps this decision spends (add to extra_steps_used)

    @property
    def hold(self) -> bool:
        return self.action is None


def _is_whole(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _row(name: str, values: npt.ArrayLike | None) -> npt.NDArray[np.float64] | None:
    if values is None:
        return None
    row = np.asarray(values, dtype=np.float64)
    if row.ndim != 1 or row.size not in CONNECTIVITIES:
        raise ConfigError(name, list(row.shape), "a 1-D row of 6 or 26 action values")
    if not np.all(np.isfinite(row)):
        raise ConfigError(name, row.tolist(), "finite action values")
    return row


def _mask(name: str, values: npt.ArrayLike | None, n: int) -> npt.NDArray[np.bool_]:
    if values is None:
        return np.zeros(n, dtype=bool)
    mask = np.asarray(values)
    if mask.shape != (n,) or mask.dtype != np.bool_:
        raise ConfigError(name, f"{mask.dtype} {list(mask.shape)}", f"a boolean mask of {n} actions")
    return mask


def _argmax(row: npt.NDArray[np.float64], allowed: npt.NDArray[np.bool_] | None = None) -> int | None:
    """Index of the largest value among ``allowed`` (all if None); ties: lowest index."""
    if allowed is None:
        return int(np.argmax(row))
    if not allowed.any():
        return None
    return int(np.argmax(np.where(allowed, row, -np.inf)))


def opposite_action(action: int, n_actions: int) -> int:
    """The action whose move undoes ``action`` (e.g. "-x" for "+x")."""
    deltas = action_deltas(n_actions)
    return int(np.flatnonzero(np.all(deltas == -deltas[action], axis=1))[0])


def decide(
    strategic_q: npt.ArrayLike | None,
    coverage_q: npt.ArrayLike | None,
    config: ArbiterConfig,
    *,
    blocked: npt.ArrayLike | None = None,
    previous_action: int | None = None,
    revisits: npt.ArrayLike | None = None,
    outage_next: npt.ArrayLike | None = None,
    distance_to_go: npt.ArrayLike | None = None,
    extra_steps_used: int = 0,
) -> Decision:
    """Choose one action for the current state (see the module docstring for the rules).

    Args:
        strategic_q: Q_strategic(S, .) for the current goal, or None if no table exists yet.
        coverage_q: Q_coverage(S, .) for the current band, or None.
        config: the rule and its parameters.
        blocked: safe mode: True where the action enters a known obstacle or leaves the grid.
        previous_action: safe mode: the last action flown, or None at the start.
        revisits: safe mode: True where the action re-enters a recently visited cell.
        outage_next: safe mode: True where the action's next cell is predicted in outage.
        distance_to_go: safe mode: steps left to the goal after each action (inf if none).
        extra_steps_used: safe mode: detour steps already spent on this flight (>= 0).
    """
    s_row = _row("strategic_q", strategic_q)
    c_row = _row("coverage_q", coverage_q)
    if s_row is not None and c_row is not None and s_row.size != c_row.size:
        raise ConfigError("coverage_q", c_row.size, f"as many action values as strategic_q ({s_row.size})")
    if s_row is None:
        return Decision(None, Source.HOLD, "hold: no strategic Q-row for this goal yet")
    if config.arbiter_mode is ArbiterMode.PAPER:
        return _decide_paper(s_row, c_row)
    return _decide_safe(
        s_row, c_row, config, blocked, previous_action, revisits, outage_next, distance_to_go,
        extra_steps_used,
    )


def _decide_paper(s_row: npt.NDArray[np.float64], c_row: npt.NDArray[np.float64] | None) -> Decision:
    a1 = _argmax(s_row)
    if c_row is None:
        return Decision(a1, Source.FALLBACK, "no coverage Q-row: strategic action")
    a2 = _argmax(c_row)
    if a1 == a2:
        return Decision(a1, Source.AGREE, "both agents chose this action")
    q1, q2 = s_row[a2], c_row[a1]
    if q1 > q2:
        return Decision(a2, Source.COVERAGE, f"Q_strategic(S,A2)={q1:.4g} > Q_coverage(S,A1)={q2:.4g}")
    return Decision(a1, Source.STRATEGIC, f"Q_strategic(S,A2)={q1:.4g} <= Q_coverage(S,A1)={q2:.4g}")


def _decide_safe(
    s_row: npt.NDArray[np.float64],
    c_row: npt.NDArray[np.float64] | None,
    config: ArbiterConfig,
    blocked_in: npt.ArrayLike | None,
    previous_action: int | None,
    revisits_in: npt.ArrayLike | None,
    outage_in: npt.ArrayLike | None,
    distance_in: npt.ArrayLike | None,
    extra_steps_used: int,
) -> Decision:
    n = s_row.size
    blocked = _mask("blocked", blocked_in, n)
    revisits = _mask("revisits", revisits_in, n)
    outage = None if outage_in is None else _mask("outage_next", outage_in, n)
    if previous_action is not None and not (_is_whole(previous_action) and 0 <= previous_action < n):
        raise ConfigError("previous_action", previous_action, f"None or an action index in [0, {n})")
    if not (_is_whole(extra_steps_used) and extra_steps_used >= 0):
        raise ConfigError("extra_steps_used", extra_steps_used, "a whole number >= 0")
    distance = None
    if distance_in is not None:
        distance = np.asarray(distance_in, dtype=np.float64)
        if distance.shape != (n,) or np.any(np.isnan(distance)) or np.any(distance < 0):
            raise ConfigError("distance_to_go", distance.tolist(), f"{n} values >= 0 (inf for no path)")

    allowed = ~blocked
    a1 = _argmax(s_row, allowed)
    if a1 is None:
        return Decision(None, Source.HOLD, "hold: every move is blocked")
    note = "" if a1 == _argmax(s_row) else " (strategic favourite is blocked)"
    if c_row is None:
        return Decision(a1, Source.FALLBACK, "no coverage Q-row: strategic action" + note)

    if _argmax(c_row, allowed) == a1:
        return Decision(a1, Source.AGREE, "both agents chose this action" + note)
    if outage is not None and not outage[a1]:
        return Decision(a1, Source.STRATEGIC, "strategic move stays covered" + note)
    candidates = allowed & ~revisits
    candidates[a1] = False
    if previous_action is not None:
        candidates[opposite_action(int(previous_action), n)] = False
    if distance is not None:
        candidates &= np.isfinite(distance)
    if outage is not None:
        candidates &= ~outage
    if not candidates.any():
        return Decision(a1, Source.STRATEGIC, "no other coverage move allowed" + note)
    if distance is not None:
        cost = distance - np.min(distance[allowed])
    else:
        tolerance = config.progress_tolerance * max(abs(s_row[a1]), np.finfo(np.float32).tiny)
        cost = np.where(s_row >= s_row[a1] - tolerance, 1.0, float(config.detour_step_cost))
    left = max(int(config.detour_budget_steps) - int(extra_steps_used), 0)
    affordable = candidates & (cost <= left)
    if not affordable.any():
        why = f"every coverage move costs more than the {left} detour steps left"
        return Decision(a1, Source.STRATEGIC, why + note)
    if config.detour_choice == "coverage":
        a2 = _argmax(c_row, affordable)
        gain = c_row[a2] - c_row[a1]
        if gain > config.coverage_margin:
            why = f"coverage detour: gain {gain:.4g}, {int(cost[a2])} extra steps"
            return Decision(a2, Source.COVERAGE, why + note, int(cost[a2]))
        why = f"no affordable coverage move gains more than the margin {config.coverage_margin:g}"
        return Decision(a1, Source.STRATEGIC, why + note)
    # The cheapest detour that is worth it: path length before coverage.
    for level in np.unique(cost[affordable]):
        a2 = _argmax(c_row, affordable & (cost == level))
        gain = c_row[a2] - c_row[a1]
        if gain > config.coverage_margin:
            why = f"coverage detour: gain {gain:.4g}, {int(level)} extra steps"
            return Decision(a2, Source.COVERAGE, why + note, int(level))
    why = f"no affordable coverage move gains more than the margin {config.coverage_margin:g}"
    return Decision(a1, Source.STRATEGIC, why + note)
