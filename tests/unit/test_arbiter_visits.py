"""The arbiter's book of proposals (sar_arbiter.visits): which one answers the state the UAV is in."""

from __future__ import annotations

import pytest
from sar_arbiter.liveness import AGENTS, COVERAGE, STRATEGIC
from sar_arbiter.visits import ProposalBook

A, B = (1, 1, 1), (2, 1, 1)
GOAL, OTHER_GOAL = (9, 9, 1), (0, 9, 1)


def flying_book() -> ProposalBook[str]:
    book: ProposalBook[str] = ProposalBook(AGENTS)
    book.start_flight(GOAL)
    return book


def test_a_proposal_answers_the_visit_of_its_cell_and_goal() -> None:
    book = flying_book()
    book.pose(10, A)
    assert book.answer(STRATEGIC) is None and book.answer(COVERAGE) is None
    assert book.add(STRATEGIC, 10, A, GOAL, "s@10")
    assert book.answer(STRATEGIC) == "s@10" and book.answer(COVERAGE) is None
    book.pose(11, A)                                # later poses of the same visit: still answered
    assert book.answer(STRATEGIC) == "s@10"
    book.pose(12, B)                                # another cell: not answered
    assert book.answer(STRATEGIC) is None


def test_a_proposal_of_an_earlier_visit_of_the_same_cell_does_not_count() -> None:
    book = flying_book()
    book.pose(10, A)
    book.add(STRATEGIC, 10, A, GOAL, "first visit")
    book.pose(11, B)
    book.pose(12, A)                                # back in A: the first visit's answer is old
    assert book.answer(STRATEGIC) is None
    assert book.add(STRATEGIC, 12, A, GOAL, "second visit")
    assert book.answer(STRATEGIC) == "second visit"


def test_a_proposal_that_overtakes_its_pose_answers_once_the_pose_arrives() -> None:
    book = flying_book()
    book.pose(10, A)
    assert not book.add(COVERAGE, 11, B, GOAL, "c@11")   # the pose at 11 (in B) is not here yet
    assert book.answer(COVERAGE) is None
    book.pose(11, B)
    assert book.answer(COVERAGE) == "c@11"


def test_a_proposal_for_another_goal_or_before_any_flight_does_not_count() -> None:
    book: ProposalBook[str] = ProposalBook(AGENTS)
    book.pose(10, A)
    book.add(STRATEGIC, 10, A, GOAL, "no flight yet")
    assert book.answer(STRATEGIC) is None
    book.start_flight(OTHER_GOAL)
    assert book.answer(STRATEGIC) is None
    book.add(STRATEGIC, 11, A, OTHER_GOAL, "for the flight")
    book.pose(11, A)
    assert book.answer(STRATEGIC) == "for the flight"
    book.start_flight(GOAL)                          # a new goal: the old table's answer is out
    assert book.answer(STRATEGIC) is None


def test_an_older_proposal_never_replaces_a_newer_one() -> None:
    book = flying_book()
    book.pose(20, A)
    book.add(STRATEGIC, 20, A, GOAL, "new")
    book.add(STRATEGIC, 15, A, GOAL, "late and old")
    assert book.answer(STRATEGIC) == "new"
    book.add(STRATEGIC, 20, A, GOAL, "same pose, newer table")
    assert book.answer(STRATEGIC) == "same pose, newer table"


def test_restarted_stamps_forget_everything_but_the_goal() -> None:
    book = flying_book()
    book.pose(500, A)
    book.add(STRATEGIC, 500, A, GOAL, "old run")
    book.restart_stamps()
    assert book.cell is None and book.answer(STRATEGIC) is None
    book.pose(1, A)                                  # the new run's stamps start from 0
    assert book.answer(STRATEGIC) is None
    book.add(STRATEGIC, 1, A, GOAL, "new run")
    assert book.answer(STRATEGIC) == "new run"


def test_an_unknown_agent_is_refused() -> None:
    with pytest.raises(ValueError, match="^agent: got 'planner'"):
        flying_book().add("planner", 1, A, GOAL, "x")
