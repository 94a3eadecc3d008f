"""The arbiter's decision rule (paper Algorithm 3 and the safe mode), as tables of cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sar_arbiter.decision import ArbiterConfig, ArbiterMode, Decision, Source, decide, opposite_action
from sar_core.errors import ConfigError

INF = math.inf
PAPER = ArbiterConfig(mode="paper")
# The safe rule as set for the goal-agnostic band table: the cheapest detour level first.
SAFE = ArbiterConfig(mode="safe", coverage_margin=0.5, detour_choice="cheapest")  # budget 20, step cost 2
# The defaults (for goal tables): the coverage favourite among the affordable moves, margin 0.1.
LEAD = ArbiterConfig()
T, F = True, False

# Strategic row: +x (0) best, +y (2) nearly as good (also progress), the rest clearly worse.
S = [10.0, 2.0, 9.8, 2.0, 5.0, 3.0]
# Coverage rows: C prefers +z (4) and has +x (0) worst; C_Z likes only +z; C_Y likes only +y.
C = [-1.0, 0.0, 0.0, 0.0, 3.0, 0.0]
C_Z = [-1.0, -1.0, -1.0, -1.0, 3.0, -1.0]
C_Y = [-1.0, 0.0, 3.0, 0.0, 0.0, 0.0]
# Without distance-to-go the detour costs are estimated: +y (within 5 % of Q_s(+x)) costs 1,
# the others cost detour_step_cost = 2.
D = [4, 6, 4, 6, 6, 6]  # exact moves to go after each action: +x and +y make progress


@pytest.mark.parametrize(
    ("s_row", "c_row", "action", "source"),
    [
        # A1 == A2: take it.
        ([5, 1, 0, 0, 0, 0], [3, 0, 0, 0, 0, 0], 0, Source.AGREE),
        # A1 = 0, A2 = 1: Q1 = Qs(S,1) = 4 > Q2 = Qc(S,0) = 1 -> A2.
        ([5, 4, 0, 0, 0, 0], [1, 3, 0, 0, 0, 0], 1, Source.COVERAGE),
        # Q1 = Qs(S,1) = 0 < Q2 = Qc(S,0) = 2 -> A1.
        ([5, 0, 0, 0, 0, 0], [2, 3, 0, 0, 0, 0], 0, Source.STRATEGIC),
        # Q1 == Q2 = 2: not strictly greater -> A1.
        ([5, 2, 0, 0, 0, 0], [2, 3, 0, 0, 0, 0], 0, Source.STRATEGIC),
        # argmax ties take the lowest index: A1 = 0, A2 = 1; Q1 = 1 > Q2 = 0 -> A2.
        ([1, 1, 0, 0, 0, 0], [0, 2, 2, 0, 0, 0], 1, Source.COVERAGE),
        # Differently scaled tables: a large strategic table makes the paper rule follow coverage.
        ([100, 90, 0, 0, 0, 0], [-5, 1, 0, 0, 0, 0], 1, Source.COVERAGE),
        # ... and a large coverage table makes it follow the strategic agent.
        ([1, 0.9, 0, 0, 0, 0], [50, 60, 0, 0, 0, 0], 0, Source.STRATEGIC),
        # Negative rows.
        ([-1, -2, -3, -4, -5, -6], [-9, -3, -9, -9, -9, -9], 1, Source.COVERAGE),
        ([-1, -9, -3, -4, -5, -6], [-0.5, -3, -9, -9, -9, -0.2], 0, Source.STRATEGIC),
        ([-1, -2, -3, -4, -5, -6], [-1.5, -3, -9, -9, -9, -9], 0, Source.AGREE),
        (S, C, 4, Source.COVERAGE),       # Q1 = Qs(S,+z) = 5 > Q2 = Qc(S,+x) = -1
        (S, None, 0, Source.FALLBACK),
        (None, C, None, Source.HOLD),
        (None, None, None, Source.HOLD),
    ],
)
def test_paper_mode(s_row, c_row, action, source) -> None:
    decision = decide(s_row, c_row, PAPER)
    assert (decision.action, decision.source) == (action, source)
    assert decision.extra_steps == 0


def test_paper_mode_ignores_masks_and_budget() -> None:
    decision = decide(
        S, C, PAPER, blocked=[T, T, T, T, T, T], previous_action=5, extra_steps_used=10**6,
        outage_next=[F] * 6, revisits=[T] * 6, distance_to_go=[INF] * 6,
    )
    assert (decision.action, decision.source) == (4, Source.COVERAGE)


@pytest.mark.parametrize(
    ("s_row", "c_row", "kwargs", "action", "source", "extra"),
    [
        # The cheapest detour worth it: +y costs 1 (estimated progress) and gains 1 > 0.5.
        (S, C, {}, 2, Source.COVERAGE, 1),
        # +y gains nothing for C_Z, so the next cost level: +z (2 steps) gains 4.
        (S, C_Z, {}, 4, Source.COVERAGE, 2),
        (S, C_Z, {"extra_steps_used": 18}, 4, Source.COVERAGE, 2),
        (S, C_Z, {"extra_steps_used": 19}, 0, Source.STRATEGIC, 0),
        (S, C_Z, {"extra_steps_used": 25}, 0, Source.STRATEGIC, 0),
        (S, C_Y, {}, 2, Source.COVERAGE, 1),
        (S, C_Y, {"extra_steps_used": 20}, 0, Source.STRATEGIC, 0),
        # Hysteresis: a gain of exactly the margin keeps the strategic move; just above it detours.
        (S, [0, 0, 0, 0, 0.5, 0], {}, 0, Source.STRATEGIC, 0),
        (S, [0, 0, 0, 0, 0.5001, 0], {}, 4, Source.COVERAGE, 2),
        # Both agree.
        (S, [5, 0, 0, 0, 0, 0], {}, 0, Source.AGREE, 0),
        # Never into a known obstacle: strategic favourite blocked -> next best strategic move.
        (S, None, {"blocked": [T, F, F, F, F, F]}, 2, Source.FALLBACK, 0),
        (S, [0, 0, 5, 0, 0, 0], {"blocked": [T, F, F, F, F, F]}, 2, Source.AGREE, 0),
        (S, C, {"blocked": [T, F, F, F, F, F]}, 4, Source.COVERAGE, 2),
        # Coverage favourite blocked -> its best allowed move, here the strategic one.
        (S, C_Z, {"blocked": [F, F, F, F, T, F]}, 0, Source.AGREE, 0),
        (S, C_Z, {"blocked": [T] * 6}, None, Source.HOLD, 0),
        # No undo of the previous move by coverage: after -z (5), +z (4) is not a coverage option.
        (S, C_Z, {"previous_action": 5}, 0, Source.STRATEGIC, 0),
        (S, C_Z, {"previous_action": 4}, 4, Source.COVERAGE, 2),
        (S, [-1, 0.9, 0, 0, 3, 0], {"previous_action": 5}, 2, Source.COVERAGE, 1),
        # ... but the strategic agent may go back (after a detour up, the way back down).
        ([0, 0, 0, 0, 0, 10], None, {"previous_action": 4}, 5, Source.FALLBACK, 0),
        ([0, 0, 0, 0, 0, 10], [0, 0, 0, 0, 0, 3], {"previous_action": 4}, 5, Source.AGREE, 0),
        # Recently visited cells are no coverage option.
        (S, C_Z, {"revisits": [F, F, F, F, T, F]}, 0, Source.STRATEGIC, 0),
        (S, [-1, 0.9, 0, 0, 3, 0], {"revisits": [F, F, T, F, T, F]}, 1, Source.COVERAGE, 2),
        (S, [-1, 0.9, 0, 0, 3, 0], {"revisits": [F, T, T, T, T, T]}, 0, Source.STRATEGIC, 0),
        # Outage knowledge: no detour when the strategic move stays covered; never into outage.
        (S, C, {"outage_next": [F, F, F, F, F, F]}, 0, Source.STRATEGIC, 0),
        (S, C_Z, {"outage_next": [T, F, F, F, T, F]}, 0, Source.STRATEGIC, 0),
        (S, C_Z, {"outage_next": [T, F, F, F, F, F]}, 4, Source.COVERAGE, 2),
        (S, C, {"outage_next": [T, F, T, F, F, F]}, 4, Source.COVERAGE, 2),
        # Exact distance-to-go: a move as good as the best one is free.
        (S, C_Y, {"distance_to_go": D}, 2, Source.COVERAGE, 0),
        (S, C_Y, {"distance_to_go": D, "extra_steps_used": 25}, 2, Source.COVERAGE, 0),
        (S, C_Z, {"distance_to_go": D}, 4, Source.COVERAGE, 2),
        (S, C_Z, {"distance_to_go": [4, 6, 4, 6, 4, 6]}, 4, Source.COVERAGE, 0),
        (S, C_Z, {"distance_to_go": [4, 6, 4, 6, 10, 6]}, 4, Source.COVERAGE, 6),
        (S, C_Z, {"distance_to_go": [4, 6, 4, 6, 10, 6], "extra_steps_used": 15}, 0, Source.STRATEGIC, 0),
        (S, C_Z, {"distance_to_go": D, "extra_steps_used": 19}, 0, Source.STRATEGIC, 0),
        # A move with no path to the goal is no coverage option.
        (S, C_Z, {"distance_to_go": [4, 6, 4, 6, INF, 6]}, 0, Source.STRATEGIC, 0),
        # Strategic move without a path: costs count from the best move, +y is free.
        (S, C, {"distance_to_go": [INF, 6, 4, 6, 6, 6]}, 2, Source.COVERAGE, 0),
        (S, None, {}, 0, Source.FALLBACK, 0),
        (None, C, {}, None, Source.HOLD, 0),
    ],
)
def test_safe_mode(s_row, c_row, kwargs, action, source, extra) -> None:
    decision = decide(s_row, c_row, SAFE, **kwargs)
    assert (decision.action, decision.source, decision.extra_steps) == (action, source, extra)
    assert decision.reason
    assert decision.hold == (action is None)


@pytest.mark.parametrize(
    ("c_row", "kwargs", "text"),
    [
        (C, {"blocked": [T, F, F, F, F, F]}, "strategic favourite is blocked"),
        (C, {"extra_steps_used": 25}, "every coverage move costs more than the 0 detour steps left"),
        (C_Z, {"extra_steps_used": 19}, "no affordable coverage move gains more than the margin 0.5"),
        (C_Z, {}, "coverage detour: gain 4, 2 extra steps"),
        (C, {"outage_next": [F] * 6}, "strategic move stays covered"),
        (C_Z, {"previous_action": 5, "revisits": [F, T, T, T, F, T]}, "no other coverage move allowed"),
    ],
)
def test_safe_mode_reasons(c_row, kwargs, text) -> None:
    assert text in decide(S, c_row, SAFE, **kwargs).reason


# Goal-table rows: values are minus the cost to go (in steps), so a gain is in steps saved.
G = [-20.0, -30.0, -20.5, -30.0, -18.0, -22.0]


@pytest.mark.parametrize(
    ("c_row", "kwargs", "action", "source", "extra"),
    [
        # The coverage favourite +z (gain 2) wins over the cheaper +y (gain -0.5).
        (G, {}, 4, Source.COVERAGE, 2),
        (G, {"distance_to_go": D}, 4, Source.COVERAGE, 2),
        # Unlike the cheapest-first rule (which would take +y, cost 1, with its own small gain).
        ([-20.0, -30.0, -19.0, -30.0, -17.0, -22.0], {}, 4, Source.COVERAGE, 2),
        ([-20.0, -30.0, -19.0, -30.0, -17.0, -22.0], {"distance_to_go": D}, 4, Source.COVERAGE, 2),
        # When the favourite does not fit the budget, the best affordable one if worth it.
        ([-20.0, -30.0, -19.0, -30.0, -17.0, -22.0], {"distance_to_go": D, "extra_steps_used": 19},
         2, Source.COVERAGE, 0),
        (G, {"distance_to_go": D, "extra_steps_used": 19}, 0, Source.STRATEGIC, 0),
        # Margin 0.1: a gain of 0.05 keeps the strategic move, 0.25 (one outage cell of a
        # 12-step flight at the default scale) does not.
        ([-20.0, -30.0, -19.95, -30.0, -30.0, -30.0], {"distance_to_go": D}, 0, Source.STRATEGIC, 0),
        ([-20.0, -30.0, -19.75, -30.0, -30.0, -30.0], {"distance_to_go": D}, 2, Source.COVERAGE, 0),
        # The common rules still hold: never blocked, no undo, no revisit, within budget.
        (G, {"blocked": [F, F, F, F, T, F]}, 0, Source.AGREE, 0),
        (G, {"previous_action": 5}, 0, Source.STRATEGIC, 0),
        (G, {"revisits": [F, F, F, F, T, F]}, 0, Source.STRATEGIC, 0),
        (G, {"extra_steps_used": 19}, 0, Source.STRATEGIC, 0),
    ],
)
def test_safe_mode_lets_a_goal_table_lead(c_row, kwargs, action, source, extra) -> None:
    decision = decide(S, c_row, LEAD, **kwargs)
    assert (decision.action, decision.source, decision.extra_steps) == (action, source, extra)
    assert decision.reason


def test_equal_cost_ties_do_not_override_the_strategic_move() -> None:
    # Strategic favourite +z (4); the goal table ties +y (2) and +z: no gain, no override.
    s_row = [2.0, 2.0, 9.0, 2.0, 10.0, 3.0]
    decision = decide(s_row, [-30.0, -30.0, -20.0, -30.0, -20.0, -30.0], LEAD,
                      distance_to_go=[6, 6, 4, 6, 4, 6])
    assert (decision.action, decision.source) == (4, Source.STRATEGIC)


def test_safe_budget_zero_allows_only_free_progress() -> None:
    config = ArbiterConfig(mode="safe", detour_budget_steps=0)
    assert decide(S, C_Y, config).action == 0
    assert decide(S, C_Y, config, distance_to_go=D).action == 2


def test_safe_mode_with_26_actions() -> None:
    s_row, c_row = np.zeros(26), np.zeros(26)
    s_row[10], c_row[10] = 1.0, 1.0
    assert decide(s_row, c_row, SAFE) == Decision(10, Source.AGREE, "both agents chose this action")


@pytest.mark.parametrize(
    ("action", "n", "opposite"), [(0, 6, 1), (1, 6, 0), (2, 6, 3), (5, 6, 4), (4, 26, 5)]
)
def test_opposite_action(action, n, opposite) -> None:
    assert opposite_action(action, n) == opposite


def test_opposite_action_is_an_involution_for_26_moves() -> None:
    assert [opposite_action(opposite_action(a, 26), 26) for a in range(26)] == list(range(26))


@pytest.mark.parametrize("choice", ["coverage", "cheapest"])
def test_safe_mode_random_rows_never_blocked_never_undo_by_coverage_within_budget(choice) -> None:
    rng = np.random.default_rng(7)
    config = ArbiterConfig(mode="safe", detour_budget_steps=6, detour_choice=choice)
    for flight in range(50):
        used, previous = 0, None
        for _ in range(40):
            s_row, c_row = rng.normal(size=6), rng.normal(size=6) * 3
            blocked = rng.random(6) < 0.3
            distance = rng.integers(3, 6, size=6).astype(float) if flight % 2 else None
            decision = decide(s_row, c_row, config, blocked=blocked, previous_action=previous,
                              extra_steps_used=used, distance_to_go=distance)
            if blocked.all():
                assert decision.hold
                continue
            assert not blocked[decision.action]
            if decision.source is Source.COVERAGE and previous is not None:
                assert decision.action != opposite_action(previous, 6)
            used += decision.extra_steps
            previous = decision.action
        assert used <= 6


def test_mode_enum() -> None:
    assert PAPER.arbiter_mode is ArbiterMode.PAPER
    assert SAFE.arbiter_mode is ArbiterMode.SAFE
    assert ArbiterConfig().arbiter_mode is ArbiterMode.SAFE


@pytest.mark.parametrize(
    ("args", "kwargs", "field"),
    [
        ((S[:5], None), {}, "strategic_q"),
        (([1, 2, 3, 4, 5, math.nan], None), {}, "strategic_q"),
        (([[1] * 6], None), {}, "strategic_q"),
        ((S, [0, 0, 0, 0, 0, math.inf]), {}, "coverage_q"),
        ((S, [0] * 26), {}, "coverage_q"),
        ((S, C), {"blocked": [1, 0, 0, 0, 0, 0]}, "blocked"),
        ((S, C), {"blocked": [T, F]}, "blocked"),
        ((S, C), {"revisits": [T] * 7}, "revisits"),
        ((S, C), {"outage_next": [0.0] * 6}, "outage_next"),
        ((S, C), {"previous_action": 6}, "previous_action"),
        ((S, C), {"previous_action": -1}, "previous_action"),
        ((S, C), {"previous_action": True}, "previous_action"),
        ((S, C), {"previous_action": 1.0}, "previous_action"),
        ((S, C), {"extra_steps_used": -1}, "extra_steps_used"),
        ((S, C), {"extra_steps_used": 1.5}, "extra_steps_used"),
        ((S, C), {"distance_to_go": [1, 2, 3, 4, 5, -1]}, "distance_to_go"),
        ((S, C), {"distance_to_go": [1, 2, 3, 4, 5, math.nan]}, "distance_to_go"),
        ((S, C), {"distance_to_go": [1, 2, 3]}, "distance_to_go"),
    ],
)
def test_bad_inputs_are_refused(args, kwargs, field) -> None:
    with pytest.raises(ConfigError) as info:
        decide(*args, SAFE, **kwargs)
    assert info.value.field == field


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mode": "greedy"}, "arbiter.mode"),
        ({"detour_budget_steps": -1}, "arbiter.detour_budget_steps"),
        ({"detour_budget_steps": 2.5}, "arbiter.detour_budget_steps"),
        ({"detour_budget_steps": True}, "arbiter.detour_budget_steps"),
        ({"coverage_margin": -0.1}, "arbiter.coverage_margin"),
        ({"coverage_margin": math.nan}, "arbiter.coverage_margin"),
        ({"progress_tolerance": 1.5}, "arbiter.progress_tolerance"),
        ({"detour_step_cost": 101}, "arbiter.detour_step_cost"),
        ({"detour_step_cost": 1.0}, "arbiter.detour_step_cost"),
        ({"detour_choice": "best"}, "arbiter.detour_choice"),
    ],
)
def test_bad_config_is_refused(kwargs, field) -> None:
    with pytest.raises(ConfigError) as info:
        ArbiterConfig(**kwargs)
    assert info.value.field == field
