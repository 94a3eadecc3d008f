"""When an agent proposes (sar_ros.proposal_gate): per cell entered, per table, and on a repeat period."""

from __future__ import annotations

import math

import pytest
from sar_core.errors import ConfigError
from sar_ros.proposal_gate import ProposalConfig, ProposalGate

A, B = (1, 1, 1), (2, 1, 1)


def answered(gate: ProposalGate, poses: list[tuple[tuple[int, int, int], int, float]]) -> list[bool]:
    return [gate.should_propose(cell, version, now_s) for cell, version, now_s in poses]


def test_one_proposal_per_cell_entered_while_the_table_stays() -> None:
    gate = ProposalGate(ProposalConfig(repeat_period_s=10.0))
    poses = [(A, 1, 0.00), (A, 1, 0.01), (A, 1, 0.02), (B, 1, 0.03), (B, 1, 0.04), (A, 1, 0.05), (A, 1, 0.06)]
    # Back in A after B is a new visit: answered again.
    assert answered(gate, poses) == [True, False, False, True, False, True, False]


def test_a_new_table_is_proposed_at_the_next_pose_in_the_same_cell() -> None:
    gate = ProposalGate(ProposalConfig(repeat_period_s=10.0))
    assert answered(gate, [(A, 1, 0.0), (A, 1, 0.1), (A, 2, 0.2), (A, 2, 0.3), (A, "g2", 0.4)]) == [
        True, False, True, False, True,
    ]


def test_a_hovering_uav_is_answered_once_per_repeat_period() -> None:
    gate = ProposalGate(ProposalConfig(repeat_period_s=0.1))
    now = [i * 0.03 for i in range(12)]             # a pose every 30 ms wall for 0.33 s
    proposed = [t for t in now if gate.should_propose(A, 1, t)]
    assert proposed == pytest.approx([0.0, 0.12, 0.24])


def test_reset_answers_the_next_pose() -> None:
    gate = ProposalGate(ProposalConfig(repeat_period_s=10.0))
    assert answered(gate, [(A, 1, 0.0), (A, 1, 0.1)]) == [True, False]
    gate.reset()
    assert answered(gate, [(A, 1, 0.2), (A, 1, 0.3)]) == [True, False]


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf, 61.0, "0.1"])
def test_bad_repeat_periods_are_refused_naming_the_parameter(value: object) -> None:
    with pytest.raises(ConfigError, match="^proposal.repeat_period_s: got"):
        ProposalConfig(repeat_period_s=value)  # type: ignore[arg-type]
