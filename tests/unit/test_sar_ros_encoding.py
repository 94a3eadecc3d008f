"""sar_ros.encoding: message <-> value converters (no DDS: messages are plain objects)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sar_core.errors import ConfigError
from sar_core.grid import Grid, GridConfig
from sar_ros.encoding import (
    LINK_NAMES,
    decode_link,
    decode_named_vector,
    decode_proposal,
    decode_status,
    encode_link,
    encode_named_vector,
    encode_odometry,
    encode_pose,
    encode_proposal,
    encode_status,
    ns_to_stamp,
    pose_refusal_reason,
    position_of,
    stamp_to_ns,
)
from sensor_msgs.msg import JointState

NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")
GRID = Grid(GridConfig())


def test_stamp_round_trip() -> None:
    stamp = ns_to_stamp(12_345_678_901)
    assert (stamp.sec, stamp.nanosec) == (12, 345_678_901)
    assert stamp_to_ns(stamp) == 12_345_678_901


def test_named_vector_round_trip_and_errors() -> None:
    msg = encode_named_vector(ns_to_stamp(5), ["a", "b"], [1.5, -2.0])
    assert msg.header.frame_id == "map"
    assert decode_named_vector(msg) == {"a": 1.5, "b": -2.0}
    with pytest.raises(ConfigError, match="^name: "):
        encode_named_vector(ns_to_stamp(0), ["a"], [1.0, 2.0])
    bad = JointState(name=["a", "b"], position=[1.0])
    with pytest.raises(ConfigError, match="^position: "):
        decode_named_vector(bad)
    with pytest.raises(ConfigError, match="distinct names"):
        decode_named_vector(JointState(name=["a", "a"], position=[1.0, 2.0]))


def test_link_round_trip_keeps_the_pose_stamp() -> None:
    msg = encode_link(ns_to_stamp(3_000_000_001), 12.25, -88.5)
    assert list(msg.name) == list(LINK_NAMES)
    sample = decode_link(msg)
    assert (sample.stamp_ns, sample.snr_db, sample.rsrp_dbm) == (3_000_000_001, 12.25, -88.5)


def test_link_refuses_missing_or_nan_values() -> None:
    with pytest.raises(ConfigError, match="^name: "):
        decode_link(JointState(name=["snr_db"], position=[1.0]))
    with pytest.raises(ConfigError, match="^link.snr_db: "):
        decode_link(encode_link(ns_to_stamp(0), math.nan, -80.0))


CELL, GOAL = (1, 2, 3), (4, 5, 6)


def test_proposal_round_trip() -> None:
    q = [0.5, -1.0, 2.0, 0.0, 1.0, -3.0]
    msg = encode_proposal(ns_to_stamp(7), NAMES, q, 2, (3, 4, 5), (90, 91, 9))
    assert list(msg.effort) == [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    assert list(msg.velocity) == [3.0, 4.0, 5.0, 90.0, 91.0, 9.0]
    proposal = decode_proposal(msg, NAMES)
    assert proposal.stamp_ns == 7
    assert proposal.action == 2
    assert (proposal.cell, proposal.goal) == ((3, 4, 5), (90, 91, 9))
    assert proposal.action_names == NAMES
    np.testing.assert_array_equal(proposal.q_values, q)


@pytest.mark.parametrize(
    ("q", "action", "field"),
    [([0.0] * 5, 0, "q_values"), ([0.0] * 6, 6, "action"), ([0.0] * 6, -1, "action")],
)
def test_encode_proposal_refuses_bad_input(q: list[float], action: int, field: str) -> None:
    with pytest.raises(ConfigError, match=f"^{field}: "):
        encode_proposal(ns_to_stamp(0), NAMES, q, action, CELL, GOAL)


@pytest.mark.parametrize(("cell", "goal", "field"), [
    ((1, 2), GOAL, "cell"), ((1, 2, -1), GOAL, "cell"),
    (CELL, (1.5, 2, 3), "goal"), (CELL, (1, 2, 3, 4), "goal"),
])
def test_encode_proposal_refuses_a_bad_state(cell: tuple, goal: tuple, field: str) -> None:
    with pytest.raises(ConfigError, match=f"^{field}: "):
        encode_proposal(ns_to_stamp(0), NAMES, [0.0] * 6, 0, cell, goal)


def test_decode_proposal_refuses_bad_messages() -> None:
    good = encode_proposal(ns_to_stamp(0), NAMES, [0.0] * 6, 1, CELL, GOAL)
    with pytest.raises(ConfigError, match="^name: "):
        decode_proposal(good, NAMES[::-1])
    two_efforts = encode_proposal(ns_to_stamp(0), NAMES, [0.0] * 6, 1, CELL, GOAL)
    two_efforts.effort = [1.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    with pytest.raises(ConfigError, match="^effort: "):
        decode_proposal(two_efforts)
    no_effort = encode_proposal(ns_to_stamp(0), NAMES, [0.0] * 6, 1, CELL, GOAL)
    no_effort.effort = []
    with pytest.raises(ConfigError, match="^effort: "):
        decode_proposal(no_effort)
    nan_q = encode_proposal(ns_to_stamp(0), NAMES, [0.0] * 6, 1, CELL, GOAL)
    nan_q.position = [math.nan] + [0.0] * 5
    with pytest.raises(ConfigError, match="^position: "):
        decode_proposal(nan_q)
    for velocity in ([], [1.0, 2.0, 3.0], [1.0, 2.0, 3.0, 4.0, 5.0, 6.5], [1.0, 2.0, 3.0, 4.0, 5.0, -6.0],
                     [1.0, 2.0, 3.0, 4.0, 5.0, math.nan]):
        bad_state = encode_proposal(ns_to_stamp(0), NAMES, [0.0] * 6, 1, CELL, GOAL)
        bad_state.velocity = velocity
        with pytest.raises(ConfigError, match="^velocity: .*six whole numbers"):
            decode_proposal(bad_state)


def test_pose_round_trip_and_odometry() -> None:
    msg = encode_pose(ns_to_stamp(1), [10.0, 20.0, 35.0])
    np.testing.assert_array_equal(position_of(msg), [10.0, 20.0, 35.0])
    assert msg.pose.orientation.w == 1.0
    odom = encode_odometry(ns_to_stamp(1), [1.0, 2.0, 3.0], [15.0, 0.0, -1.0])
    assert (odom.header.frame_id, odom.child_frame_id) == ("map", "base_link")
    assert odom.pose.pose.position.z == 3.0
    assert (odom.twist.twist.linear.x, odom.twist.twist.linear.z) == (15.0, -1.0)


def test_pose_refusal_reasons() -> None:
    assert pose_refusal_reason(encode_pose(ns_to_stamp(0), [5.0, 5.0, 5.0]), GRID) is None
    wrong_frame = encode_pose(ns_to_stamp(0), [5.0, 5.0, 5.0], frame_id="odom")
    assert pose_refusal_reason(wrong_frame, GRID) == "header.frame_id: got 'odom'; accepted: 'map'"
    nan = encode_pose(ns_to_stamp(0), [5.0, math.nan, 5.0])
    assert pose_refusal_reason(nan, GRID).startswith("pose.position: got [5.0, nan, 5.0]")
    inf = encode_pose(ns_to_stamp(0), [math.inf, 5.0, 5.0])
    assert pose_refusal_reason(inf, GRID).startswith("pose.position: got [inf")
    bad_orientation = encode_pose(ns_to_stamp(0), [5.0, 5.0, 5.0])
    bad_orientation.pose.orientation.x = math.nan
    assert pose_refusal_reason(bad_orientation, GRID).startswith("pose.orientation: ")
    outside = encode_pose(ns_to_stamp(0), [5.0, 5.0, 100.0])
    assert "inside the region" in pose_refusal_reason(outside, GRID)
    below = encode_pose(ns_to_stamp(0), [5.0, 5.0, -0.1])
    assert "inside the region" in pose_refusal_reason(below, GRID)


def test_status_round_trip() -> None:
    msg = encode_status(
        ns_to_stamp(2), "uav_sim",
        {"state": "flying", "crashed": False, "position_m": [1.0, 2.0, 3.0], "refused": 2},
        level=DiagnosticStatus.WARN, message="hello",
    )
    assert msg.status[0].level == DiagnosticStatus.WARN
    assert decode_status(msg, "uav_sim") == {
        "state": "flying", "crashed": "false", "position_m": "[1.0, 2.0, 3.0]", "refused": "2",
    }
    assert decode_status(msg) == decode_status(msg, "uav_sim")
    with pytest.raises(ConfigError, match="^status: "):
        decode_status(msg, "arbiter")
    with pytest.raises(ConfigError, match="^status: "):
        decode_status(DiagnosticArray())
