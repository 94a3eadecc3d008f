"""Property-based tests of message-to-state conversion (issue 7, section 6).

* Random ``PoseStamped`` field values (any float64 incl. NaN, inf, huge and subnormal, any
  frame, any orientation) on random valid grids: the pose is either refused with a reason
  that names the field, or it gives a cell inside the grid whose box holds the position.
  Never an exception, never a cell outside the grid.
* Random ``link`` and proposal ``JointState``s: a finite sample / proposal, or ConfigError.
* The arbiter's move for any finite Q-rows the decoder lets through, from any free cell, in
  both decision modes: never off the grid and never into a known obstacle.

Derandomized hypothesis runs with bounded example counts (see ``*_EXAMPLES``).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sar_arbiter.decision import ArbiterConfig
from sar_arbiter.flight_arbiter import FlightArbiter
from sar_arbiter.mission_tracker import MissionConfig
from sar_core.errors import ConfigError
from sar_core.grid import Grid, GridConfig
from sar_core.world import WorldConfig, build_world
from sar_ros.encoding import (
    LINK_NAMES,
    decode_link,
    decode_proposal,
    encode_pose,
    ns_to_stamp,
    pose_refusal_reason,
    position_of,
)
from sensor_msgs.msg import JointState

POSE_EXAMPLES = 300
LINK_EXAMPLES = 200
PROPOSAL_EXAMPLES = 200
GUARD_EXAMPLES = 200
FUZZ = settings(derandomize=True, database=None, deadline=None, suppress_health_check=[HealthCheck.too_slow])
NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")
POSE_FIELDS = ("header.frame_id", "pose.position", "pose.orientation")

any_float = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True)
odd_frames = st.sampled_from(["odom", "", "base_link", "MAP", "map "]) | st.text(max_size=6)
# Mostly the right frame, so that the checks behind the frame check are reached too.
frames = st.sampled_from(["map"] * 4) | odd_frames


@st.composite
def grids(draw: st.DrawFn) -> Grid:
    """A valid grid: 1-40 cells per axis of a cell size from 0.5 m to 50 m."""
    cell = draw(st.sampled_from([0.5, 1.0, 2.5, 10.0, 50.0]))
    nx, ny, nz = (draw(st.integers(1, 40)) for _ in range(3))
    return Grid(GridConfig(
        size_x_m=nx * cell, size_y_m=ny * cell, max_altitude_m=nz * cell, cell_size_m=cell
    ))


@st.composite
def positions(draw: st.DrawFn, grid: Grid) -> list[float]:
    """Mostly near the region (inside, on and just beyond its faces), sometimes any float."""
    hi = (grid.config.size_x_m, grid.config.size_y_m, grid.config.max_altitude_m)
    out = []
    for limit in hi:
        near = st.floats(-0.1 * limit, 1.1 * limit) | st.sampled_from(
            [0.0, -0.0, limit, math.nextafter(limit, 0.0), math.nextafter(0.0, -1.0), limit / 2]
        )
        out.append(draw(st.one_of(near, near, near, any_float)))
    return out


@settings(FUZZ, max_examples=POSE_EXAMPLES)
@given(data=st.data())
def test_any_pose_gives_a_cell_inside_the_grid_or_a_reason(data: st.DataObject) -> None:
    grid = data.draw(grids())
    position = data.draw(positions(grid))
    msg = encode_pose(ns_to_stamp(data.draw(st.integers(0, 2**40))), position, data.draw(frames))
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = data.draw(
        st.sampled_from([(0.0, 0.0, 0.0, 1.0)] * 3) | st.tuples(any_float, any_float, any_float, any_float)
    )
    reason = pose_refusal_reason(msg, grid)
    if reason is not None:
        assert reason.startswith(POSE_FIELDS), reason
        assert ": got " in reason and "; accepted: " in reason
        return
    assert msg.header.frame_id == "map"
    p = position_of(msg)
    assert np.all(np.isfinite(p))
    cell = grid.cell_of(p)
    assert grid.contains_cell(cell)
    c = grid.cell_size_m
    for d in range(3):
        # Floor division puts the position in the cell's box (up to one ulp of rounding).
        assert cell[d] * c <= p[d] + 1e-9 * c and p[d] < (cell[d] + 1) * c + 1e-9 * c


names = st.sampled_from([list(LINK_NAMES)] * 2 + [list(LINK_NAMES)[::-1]]) | st.lists(
    st.sampled_from([*LINK_NAMES, "snr", "x", ""]), max_size=4
)
values = st.lists(st.floats(-200.0, 100.0), min_size=2, max_size=2) | st.lists(any_float, max_size=4)


@settings(FUZZ, max_examples=LINK_EXAMPLES)
@given(name=names, position=values, frame_id=frames, stamp=st.integers(0, 2**40))
def test_any_link_message_gives_a_finite_sample_or_a_reason(name, position, frame_id, stamp) -> None:
    msg = JointState(name=name, position=position)
    msg.header.stamp = ns_to_stamp(stamp)
    msg.header.frame_id = frame_id
    try:
        sample = decode_link(msg)
    except ConfigError as error:
        assert str(error).startswith(f"{error.field}: got ")
        return
    assert math.isfinite(sample.snr_db) and math.isfinite(sample.rsrp_dbm)
    assert sample.stamp_ns == stamp and frame_id == "map"


@settings(FUZZ, max_examples=PROPOSAL_EXAMPLES)
@given(
    name=st.sampled_from([list(NAMES)] * 3) | st.lists(st.sampled_from(NAMES), max_size=7),
    position=st.lists(st.floats(-10.0, 10.0), min_size=6, max_size=6)
    | st.lists(any_float | st.floats(-10.0, 10.0), min_size=5, max_size=7),
    effort=st.integers(0, 5).map(lambda a: [float(i == a) for i in range(6)])
    | st.lists(st.sampled_from([0.0, 1.0, 0.5, math.nan]), min_size=5, max_size=7),
    velocity=st.lists(st.integers(0, 200).map(float), min_size=6, max_size=6)
    | st.lists(any_float | st.integers(-2, 200).map(float), max_size=7),
    frame_id=frames,
)
def test_any_proposal_message_gives_a_usable_proposal_or_a_reason(
    name, position, effort, velocity, frame_id
) -> None:
    msg = JointState(name=name, position=position, effort=effort, velocity=velocity)
    msg.header.frame_id = frame_id
    try:
        proposal = decode_proposal(msg, NAMES)
    except ConfigError as error:
        assert str(error).startswith(f"{error.field}: got ")
        return
    assert proposal.action_names == NAMES
    assert np.all(np.isfinite(proposal.q_values)) and proposal.q_values.shape == (6,)
    assert 0 <= proposal.action < 6
    state = (*proposal.cell, *proposal.goal)
    assert all(isinstance(v, int) and v >= 0 for v in state) and list(map(float, state)) == velocity


# 10 x 10 x 3 cells at 30 % obstacle density: many cells have blocked neighbours.
GUARD_WORLD = build_world(WorldConfig(
    seed=5, size_x_m=100.0, size_y_m=100.0, max_altitude_m=30.0, bs_xy_m=[50.0, 50.0],
    obstacle_density=0.3, obstacle_max_height_m=40.0, terrain_relief_m=5.0, takeoff_xy_m=[5.0, 5.0],
    min_agl_m=0.0,  # the whole 30 m column, as before the flight band's 30 m floor
))
FREE_CELLS = [tuple(int(v) for v in c) for c in np.argwhere(~GUARD_WORLD.occupied)]
finite_q = st.floats(-1e6, 1e6) | st.sampled_from([0.0, -100.0, 100.0, 1e300, -1e300])


@settings(FUZZ, max_examples=GUARD_EXAMPLES)
@given(
    mode=st.sampled_from(["paper", "safe"]),
    cell=st.sampled_from(FREE_CELLS),
    goal=st.sampled_from(FREE_CELLS),
    strategic=st.lists(finite_q, min_size=6, max_size=6),
    coverage=st.lists(finite_q, min_size=6, max_size=6),
    actions=st.tuples(st.integers(0, 5), st.integers(0, 5)),
)
def test_no_proposal_moves_the_uav_off_the_grid_or_into_an_obstacle(
    mode, cell, goal, strategic, coverage, actions
) -> None:
    flight = FlightArbiter(GUARD_WORLD, 6, ArbiterConfig(mode=mode), MissionConfig(), snr_threshold_db=10.0)
    flight.start(goal)
    move = flight.choose(cell, strategic, coverage, *actions)
    _, blocked = flight.blocked(cell)
    if move.next_cell is None:
        assert blocked.all()
        return
    assert GUARD_WORLD.grid.contains_cell(move.next_cell)
    assert not GUARD_WORLD.occupied[move.next_cell]
