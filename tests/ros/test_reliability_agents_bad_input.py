"""Bad input at the agent and arbiter nodes (issue 7, sections 2 and 3), over real DDS.

Poses in another frame, NaN or outside poses, stale and repeated stamps, duplicated link
samples, bad links and store problems: each is refused or ignored with a reason and a count in
status, and none ends a flight. Same processes and probe as test_reliability_agents.py.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from sar_coverage.stamp_pairing import StampPairer
from sar_ros.encoding import encode_link, encode_pose, ns_to_stamp
from test_reliability_agents import (
    BAD_POSITIONS,
    GOAL,
    QUIET_S,
    TIMEOUT_S,
    WORLD,
    Graph,
    center,
    run_graph,
)

FREE = WORLD.takeoff_cell


@pytest.fixture(scope="module")
def graph(ros_context: None, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Graph]:
    yield from run_graph(tmp_path_factory)


def _no_proposal_for(graph: Graph, received: list, stamp_ns: int) -> bool:
    graph.probe.spin_for(QUIET_S)
    return not graph.proposals_for(received, stamp_ns)


def _answered(graph: Graph, received: list, stamp_ns: int) -> None:
    graph.probe.wait_for(lambda: bool(graph.proposals_for(received, stamp_ns)), TIMEOUT_S,
                         "a proposal for the good pose")


# --- poses: wrong frame, counted refusals, out of order, duplicates ---------------------------

@pytest.mark.parametrize("who", ["strategic", "coverage"])
def test_pose_in_another_frame_gets_no_proposal(graph: Graph, who: str) -> None:
    graph.strategic_ready_for(GOAL)
    received = graph.strategic_proposals if who == "strategic" else graph.coverage_proposals
    stamp_ns = graph.next_stamp()
    graph.agent_pose.publish(encode_pose(ns_to_stamp(stamp_ns), center(FREE), frame_id="odom"))
    assert _no_proposal_for(graph, received, stamp_ns)


@pytest.mark.parametrize("who", ["strategic", "coverage"])
def test_bad_poses_are_counted_in_status_with_a_reason(graph: Graph, who: str) -> None:
    graph.strategic_ready_for(GOAL)
    view = graph.strategic if who == "strategic" else graph.coverage
    for position in BAD_POSITIONS.values():
        graph.agent_pose.publish(encode_pose(ns_to_stamp(graph.next_stamp()), position))
        graph.probe.spin_for(0.05)
    status = view.wait_status(lambda s: "refused_poses" in s or "bad_messages" in s, "a status")
    counted = int(status.get("refused_poses", status.get("bad_messages", "0")))
    assert counted >= len(BAD_POSITIONS), status
    assert status.get("last_refusal_reason", ""), status


@pytest.mark.parametrize("who", ["strategic", "coverage"])
def test_pose_older_than_the_last_one_gets_no_proposal(graph: Graph, who: str) -> None:
    graph.strategic_ready_for(GOAL)
    received = graph.strategic_proposals if who == "strategic" else graph.coverage_proposals
    older = graph.next_stamp()
    newer = graph.next_stamp()
    graph.agent_pose.publish(encode_pose(ns_to_stamp(newer), center(FREE)))
    _answered(graph, received, newer)
    graph.agent_pose.publish(encode_pose(ns_to_stamp(older), center(FREE)))
    assert _no_proposal_for(graph, received, older)


@pytest.mark.parametrize("who", ["strategic", "coverage"])
def test_duplicated_pose_is_answered_once(graph: Graph, who: str) -> None:
    graph.strategic_ready_for(GOAL)
    received = graph.strategic_proposals if who == "strategic" else graph.coverage_proposals
    stamp_ns = graph.next_stamp()
    msg = encode_pose(ns_to_stamp(stamp_ns), center(FREE))
    graph.agent_pose.publish(msg)
    _answered(graph, received, stamp_ns)
    graph.agent_pose.publish(msg)
    graph.probe.spin_for(QUIET_S)
    assert len(graph.proposals_for(received, stamp_ns)) == 1


def test_a_repeated_pose_and_link_pair_is_not_paired_twice() -> None:
    """The coverage agent pairs pose and link by stamp (StampPairer): a pose and its link
    sample delivered twice must make one observation, not two."""
    pairer: StampPairer[tuple[int, int, int], float] = StampPairer(64)
    assert pairer.add_a(100, FREE) is None
    assert pairer.add_b(100, 3.0) == (FREE, 3.0)
    assert pairer.add_a(100, FREE) is None
    assert pairer.add_b(100, 3.0) is None


def test_coverage_bad_link_count_reaches_status(graph: Graph) -> None:
    before = graph.coverage.count("bad_messages")
    graph.agent_link.publish(encode_link(ns_to_stamp(graph.next_stamp()), float("nan"), -80.0))
    graph.coverage.wait_status(lambda s: int(s["bad_messages"]) == before + 1, "the bad link counted")


def test_arbiter_bad_message_count_reaches_status_without_another_event(graph: Graph) -> None:
    before = graph.arbiter.count("bad_messages")
    graph.arbiter_link.publish(encode_link(ns_to_stamp(graph.next_stamp()), float("nan"), -80.0))
    graph.arbiter.wait_status(lambda s: int(s["bad_messages"]) == before + 1, "the bad link counted")


# --- the arbiter: one garbage pose must not end a flight --------------------------------------

@pytest.mark.parametrize("kind", ["nan", "inf", "huge", "other_frame"])
def test_a_garbage_pose_does_not_end_the_flight(graph: Graph, kind: str) -> None:
    graph.arbiter_goal.publish(encode_pose(ns_to_stamp(0), center(GOAL)))
    graph.arbiter.wait_status(lambda s: s["state"] == "flying" and s["steps"] == "0", "a new flight")
    if kind == "other_frame":
        msg = encode_pose(ns_to_stamp(graph.next_stamp()), center(FREE), frame_id="odom")
    else:
        msg = encode_pose(ns_to_stamp(graph.next_stamp()), BAD_POSITIONS[kind])
    before = int(graph.arbiter.status()["bad_messages"])
    graph.arbiter_pose.publish(msg)
    graph.probe.spin_for(QUIET_S)
    status = graph.arbiter.status()
    assert status["state"] == "flying", status
    assert int(status["bad_messages"]) == before + 1, status


# --- the store: a corrupt or unwritable table is WARNED about ---------------------------------

def _warnings(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("[WARN]")]


def _table_with_store(graph: Graph, goal: tuple[int, int, int], directory: Path) -> None:
    """The strategic agent's table for ``goal`` with its store at ``directory``; then no store again."""
    name = graph.strategic.full_name
    assert graph.probe.set_parameters(name, {"store.directory": str(directory)})[0].successful
    try:
        graph.strategic_ready_for(goal)
    finally:
        graph.probe.set_parameters(name, {"store.directory": ""})


def test_corrupt_stored_table_is_warned_about(graph: Graph, tmp_path: Path) -> None:
    goal = (8, 9, 1)
    (tmp_path / f"strategic-{'_'.join(map(str, goal))}.qtab").write_bytes(b"not a table")
    _table_with_store(graph, goal, tmp_path)
    assert any("corrupt" in line for line in _warnings(graph.strategic.process.output()))


def test_unwritable_store_is_warned_about_and_flagged_in_status(graph: Graph, read_only_dir: Path) -> None:
    goal = (8, 8, 1)
    _table_with_store(graph, goal, read_only_dir)
    assert any("read-only file system" in line for line in _warnings(graph.strategic.process.output()))
    status = graph.strategic.status()
    assert json.loads(status.get("table_saved", "true")) is False, status


