"""Bad messages at the conversion functions (issue 7, section 3): each is refused with a reason.

The nodes turn messages into state with ``sar_ros.encoding`` (poses, links, proposals) and
``sar_core.goal_validation`` (goals); a node logs and counts the ConfigError these raise.
Covered: NaN / inf / huge poses, poses outside the region (each face, and exactly on the far
boundary), wrong ``frame_id``, goals inside obstacles / outside / unreachable, NaN and inf
SNR or RSRP in ``link``, non-finite Q-values in proposals; out-of-order and duplicated link
samples at the arbiter's flight record.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from sar_arbiter.mission_tracker import MissionConfig, MissionTracker
from sar_core.errors import ConfigError
from sar_core.goal_validation import goal_cell
from sar_core.reachability import reachable_mask
from sar_core.world import WorldConfig, build_world
from sar_ros.encoding import (
    decode_link,
    decode_proposal,
    encode_link,
    encode_pose,
    encode_proposal,
    ns_to_stamp,
    pose_refusal_reason,
    position_of,
)

NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")
INF, NAN = math.inf, math.nan

# 10 x 10 x 3 cells; seed 5 at 30 % density has free cells that take-off cannot reach.
WORLD = WorldConfig(
    seed=5, size_x_m=100.0, size_y_m=100.0, max_altitude_m=30.0, bs_xy_m=[50.0, 50.0], min_agl_m=0.0,
    obstacle_density=0.3, obstacle_max_height_m=40.0, terrain_relief_m=5.0, takeoff_xy_m=[5.0, 5.0],
)


@pytest.fixture(scope="module")
def world():
    return build_world(WORLD)


@pytest.fixture(scope="module")
def reachable(world):
    return reachable_mask(world)


def _pose(position: list[float], frame_id: str = "map", orientation_w: float = 1.0) -> PoseStamped:
    msg = encode_pose(ns_to_stamp(1), position, frame_id)
    msg.pose.orientation.w = orientation_w
    return msg


BAD_POSES = [
    ([NAN, 5.0, 5.0], "map", 1.0, "pose.position: got [nan, 5.0, 5.0]; accepted: finite x, y, z"),
    ([5.0, INF, 5.0], "map", 1.0, "pose.position: got [5.0, inf, 5.0]; accepted: finite"),
    ([5.0, 5.0, -INF], "map", 1.0, "pose.position: got [5.0, 5.0, -inf]; accepted: finite"),
    ([1e308, 5.0, 5.0], "map", 1.0, "pose.position: got [1e+308, 5.0, 5.0]; accepted: inside the region"),
    ([-1e-9, 5.0, 5.0], "map", 1.0, "accepted: inside the region: x in [0, 100.0)"),
    ([100.0, 5.0, 5.0], "map", 1.0, "accepted: inside the region"),    # the far face is outside
    ([5.0, 100.0, 5.0], "map", 1.0, "accepted: inside the region"),
    ([5.0, 5.0, 30.0], "map", 1.0, "accepted: inside the region"),     # the ceiling
    ([5.0, 5.0, -0.5], "map", 1.0, "accepted: inside the region"),
    ([5.0, 5.0, 5.0], "odom", 1.0, "header.frame_id: got 'odom'; accepted: 'map'"),
    ([5.0, 5.0, 5.0], "", 1.0, "header.frame_id: got ''; accepted: 'map'"),
    ([5.0, 5.0, 5.0], "Map", 1.0, "header.frame_id: got 'Map'"),
    ([5.0, 5.0, 5.0], "map", NAN, "pose.orientation: got [0.0, 0.0, 0.0, nan]; accepted: a finite"),
]


@pytest.mark.parametrize(("position", "frame_id", "w", "reason"), BAD_POSES)
def test_bad_pose_is_refused_with_a_reason(world, position, frame_id, w, reason) -> None:
    refusal = pose_refusal_reason(_pose(position, frame_id, w), world.grid)
    assert refusal is not None and reason in refusal


@pytest.mark.parametrize("position", [[0.0, 0.0, 0.0], [99.999999, 99.999999, 29.999999], [-0.0, 50.0, 0.0]])
def test_pose_on_the_inner_edges_gives_a_cell_inside_the_grid(world, position) -> None:
    msg = _pose(position)
    assert pose_refusal_reason(msg, world.grid) is None
    assert world.grid.contains_cell(world.grid.cell_of(position_of(msg)))


def test_goals_inside_obstacles_outside_or_unreachable_are_refused(world, reachable) -> None:
    solid = tuple(int(v) for v in np.argwhere(world.occupied)[0])
    enclosed = tuple(int(v) for v in np.argwhere(~world.occupied & ~reachable)[0])
    cases = {
        "outside": ([150.0, 5.0, 5.0], "inside the region: x in [0, 100.0)"),
        "below ground": ([5.0, 5.0, -1.0], "inside the region"),
        "nan": ([NAN, 5.0, 5.0], "finite x, y, z in metres (no NaN or inf)"),
        "inf": ([5.0, 5.0, INF], "finite x, y, z in metres (no NaN or inf)"),
        "obstacle": (world.grid.cell_center_m(solid).tolist(),
                     f"a free cell (cell {list(solid)} is inside terrain or an obstacle)"),
        "unreachable": (world.grid.cell_center_m(enclosed).tolist(),
                        f"a cell reachable from take-off (cell {list(enclosed)} is free but enclosed"),
    }
    for what, (position, reason) in cases.items():
        with pytest.raises(ConfigError, match="^goal.position: ") as error:
            goal_cell(world, reachable, position)
        assert reason in str(error.value), what
    takeoff = world.grid.cell_center_m(world.takeoff_cell)
    assert goal_cell(world, reachable, takeoff) == world.takeoff_cell


def _link(snr_db: float, rsrp_dbm: float, frame_id: str = "map"):
    msg = encode_link(ns_to_stamp(5), snr_db, rsrp_dbm)
    msg.header.frame_id = frame_id
    return msg


@pytest.mark.parametrize(
    ("snr_db", "rsrp_dbm", "frame_id", "field"),
    [
        (NAN, -80.0, "map", "link.snr_db"),
        (INF, -80.0, "map", "link.snr_db"),
        (-INF, -80.0, "map", "link.snr_db"),
        (12.0, NAN, "map", "link.rsrp_dbm"),
        (12.0, -INF, "map", "link.rsrp_dbm"),
        (12.0, -80.0, "base_link", "header.frame_id"),
        (12.0, -80.0, "", "header.frame_id"),
    ],
)
def test_bad_link_sample_is_refused_naming_the_field(snr_db, rsrp_dbm, frame_id, field) -> None:
    with pytest.raises(ConfigError, match=f"^{field}: "):
        decode_link(_link(snr_db, rsrp_dbm, frame_id))


def test_link_with_missing_duplicated_or_extra_values_is_refused() -> None:
    msg = _link(12.0, -80.0)
    msg.position = [12.0]
    with pytest.raises(ConfigError, match="^position: "):
        decode_link(msg)
    msg = _link(12.0, -80.0)
    msg.name = ["snr_db", "snr_db"]
    with pytest.raises(ConfigError, match="^name: "):
        decode_link(msg)
    msg = _link(12.0, -80.0)
    msg.name = ["snr", "rsrp_dbm"]
    with pytest.raises(ConfigError, match="^name: "):
        decode_link(msg)


@pytest.mark.parametrize("bad", [INF, -INF, NAN])
def test_proposal_with_a_non_finite_q_value_is_refused(bad: float) -> None:
    # The decision rule refuses non-finite rows with a ConfigError; in a node callback that
    # would be an uncaught exception, so the decoder must refuse them first.
    msg = encode_proposal(ns_to_stamp(3), NAMES, [0.0] * 6, 1, (0, 0, 1), (5, 5, 1))
    msg.position = [0.0, bad, 0.0, 0.0, 0.0, 0.0]
    with pytest.raises(ConfigError, match="^position: .*finite Q-values"):
        decode_proposal(msg, NAMES)


def test_proposal_in_another_frame_is_refused() -> None:
    msg = encode_proposal(ns_to_stamp(3), NAMES, [0.0] * 6, 1, (0, 0, 1), (5, 5, 1))
    msg.header.frame_id = "odom"
    with pytest.raises(ConfigError, match="^header.frame_id: got 'odom'"):
        decode_proposal(msg, NAMES)


def test_out_of_order_and_duplicated_link_samples_attach_once_to_their_step(world) -> None:
    tracker = MissionTracker(world, MissionConfig(pairing_window=4), snr_threshold_db=10.0)
    tracker.start((5, 5, 1))
    for stamp_ns in (100, 200, 300):
        tracker.record_decision(stamp_ns, (0, 0, 1), 0, "strategic")
    # Arrive late, out of order, twice; one is for a pose no step answered.
    for stamp_ns, snr_db in ((300, 5.0), (100, 20.0), (300, 5.0), (250, 1.0), (100, 20.0)):
        tracker.record_link(stamp_ns, snr_db)
    snr_db = [s.snr_db for s in tracker.steps]
    assert snr_db[0] == 20.0 and math.isnan(snr_db[1]) and snr_db[2] == 5.0
    assert tracker.outage_steps == 1
    assert tracker.measured_steps == 2
