"""Topic, service and frame names of the node suite (docs/ros-sim.md has the full table).

Every name is relative, so that ``--ros-args -r __ns:=/uav2`` gives a second, independent
UAV; only ``/clock`` is global, because sim time is shared by every node of a run.
"""

from __future__ import annotations

CLOCK = "/clock"
GOAL = "goal"
GOAL_CURRENT = "goal/current"
"""The goal of the arbiter's current flight, latched: a restarted agent learns it from here."""
POSE = "pose"
ODOM = "odom"
LINK = "link"
STRATEGIC_PROPOSAL = "strategic/proposal"
COVERAGE_PROPOSAL = "coverage/proposal"
SETPOINT = "setpoint"
DECISION = "decision"
PATH_PLANNED = "path/planned"
PATH_FLOWN = "path/flown"
STATUS = "status"
MARKERS = "markers"
POLICY_VERSION = "coverage/policy_version"

RESET_SERVICE = "reset"
"""``std_srvs/Trigger`` of uav_sim: put the UAV back at the take-off cell."""

MAP_FRAME = "map"
"""ENU world frame (REP 103/105), metres, origin at the region's south-west ground corner."""
BASE_FRAME = "base_link"
"""Body frame of the UAV (child frame of ``odom``)."""
