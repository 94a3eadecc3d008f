"""The ``arbiter`` node: pairs the two agents' proposals for one pose and sends the next setpoint.

Subscribes ``goal``, ``pose``, ``link``, ``strategic/proposal``, ``coverage/proposal``;
publishes ``goal/current``, ``setpoint``, ``decision``, ``path/flown``, ``status`` and
``markers`` (docs/nodes.md has the table with types, QoS and rates).

The arbiter is the one subscriber of ``goal``, so a publisher that sends at its first matched
subscription and exits (``ros2 topic pub --once``) always reaches the node that starts the
flight; the agents take their goal from the latched ``goal/current`` only.

Flow of one flight:

1. A goal arrives; it is refused (logged, counted, ``status`` state ``refused`` when no flight
   is under way, ``last_refusal_reason`` says why) unless it is in the ``map`` frame, finite,
   inside the region, in a free cell and reachable from take-off. An accepted goal starts a
   flight from where the UAV is (also during a flight, also the same goal sent again) and is
   republished on ``goal/current``, latched, for the agents. The flight's distance fields (exact
   moves to the goal, the outage-run guard's plan) are built on a worker thread while the node
   goes on hearing its inputs; the flight starts (``goal accepted`` in the log and ``status``)
   when they are in, and no setpoint is sent meanwhile. A newer goal supersedes one being built.
2. Each pose is checked for a crash (occupied cell) and arrival (goal cell).
3. When the UAV is at its current setpoint (or has none yet), the pose is a decision point:
   the arbiter takes each agent's proposal for the state the UAV is in (the cell of this
   visit and the goal, ``sar_arbiter.visits``; the agents propose when the UAV enters a
   cell, so the proposals are usually there already), waits for them if not, and applies
   ``sar_arbiter.decision.decide`` (``arbiter.mode`` paper or safe).
4. ``FlightArbiter`` adds the facts of the flight (blocked moves, exact moves to the goal,
   revisits, detour budget) and a guard that holds in both modes: a setpoint never leaves the
   region or enters a known obstacle. If the chosen move would, the best allowed strategic
   move is flown instead, and with no allowed move the flight ends as ``stuck``.
5. The flight ends at arrival, crash, ``mission.max_steps`` moves or stuck; no setpoint
   follows. The final status carries the flown cells and the SNR measured at each step (in a
   network, ``radio.sites_file``, the SINR: outage steps count SINR below
   ``radio.sinr_threshold_db``, as the simulator's failsafe does).
6. The flight is interrupted (state ``failsafe``) when the vehicle's ``status`` (``uav_sim``)
   says a link-loss failsafe is engaged (``failsafe`` = ``rtl`` or ``hold``): the vehicle flies
   by itself now, so no setpoint follows either.

Faults (``sar_arbiter.liveness``; deadlines on the steady wall clock, checked by a timer, so
they hold when sim time stops with the simulator):

* a pose that waits more than ``arbiter.proposal_timeout_s`` for the coverage agent's next
  proposal (a live agent proposes at least once per ``proposal.repeat_period_s``) makes the
  arbiter decide on the strategic proposal alone (``fallback``) until the coverage agent
  answers again; for the strategic agent's, it holds: no setpoint at all;
* the coverage agent's ``status`` saying ``training`` (a new goal's table) counts it silent at
  once, so the first setpoint of a flight does not wait ``arbiter.proposal_timeout_s`` for it;
* no valid new pose for ``arbiter.vehicle_timeout_s``: no decision (a late proposal of an
  old pose is not flown); the first fresh pose is decided from where the vehicle is;
* each change is logged and shown in ``status`` (``decision_mode``, ``degraded``);
* ``goal/current`` is latched: an agent that (re)starts after the goal was sent learns it
  from there;
* ROS time going backwards (a restarted simulator: sim time starts at 0 again) starts the
  pose stamp order again.
"""

from __future__ import annotations

import json
import math
import time
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.timer import Timer
from sar_core.errors import ConfigError
from sar_core.goal_validation import goal_cell
from sar_core.grid import Cell
from sar_core.link_failsafe import LinkLossConfig
from sar_core.link_quality import link_quality_map, outage_threshold_db, quality_name
from sar_core.radio_map import RadioConfig
from sar_core.strategic_config import StrategicConfig
from sar_core.world import WorldConfig
from sar_ros.clock_restart import StampOrder, on_clock_restart
from sar_ros.encoding import (
    Proposal,
    decode_link,
    decode_proposal,
    encode_pose,
    encode_status,
    ns_to_stamp,
    pose_refusal_reason,
    position_of,
    stamp_to_ns,
)
from sar_ros.node_main import run_node
from sar_ros.parameters import ConfigParameters, ConfigSection
from sar_ros.qos import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from sar_ros.shared_radio_map import shared_radio_map
from sar_ros.shared_world import shared_reachable, shared_world
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from sar_arbiter.decision import ArbiterConfig
from sar_arbiter.flight_arbiter import FlightArbiter, GoalFields
from sar_arbiter.liveness import AGENTS, COVERAGE, STRATEGIC, DecisionMode, InputsState, InputWatch
from sar_arbiter.markers import world_markers
from sar_arbiter.mission_tracker import MissionConfig, Outcome
from sar_arbiter.visits import ProposalBook
from sar_ros import topics

# The simulated vehicle's status name (sar_sim's uav_sim node): its `failsafe` ends a flight.
VEHICLE_STATUS_NAME = "uav_sim"
# The coverage agent's status name (sar_coverage's coverage_agent node) and its state while it
# trains a goal table (seconds to minutes, no proposals meanwhile): a decision does not wait for it.
COVERAGE_STATUS_NAME = "coverage_agent"
COVERAGE_TRAINING_STATE = "training"
# Every node's status shares the topic: room for a burst of them, and a late (restarted)
# arbiter still gets the vehicle's latched last one. The simulator's status comes at up to
# 20 Hz while the goal callback (the flight's distance fields) can take seconds at 25 km^2: with
# 16 the coverage agent's `training` at a goal was pushed out of the queue even at 1 km^2.
VEHICLE_STATUS_QOS = QoSProfile(
    depth=256, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)

# While a goal's distance fields are built, the executor looks for them this often: the flight
# starts at most this late after they are in.
FIELDS_POLL_S = 0.01

# The input deadlines are checked this many times per (shortest) deadline: a silence is noticed
# at most a fifth of a deadline late.
CHECKS_PER_DEADLINE = 5


class ArbiterNode(Node):
    """Decides each move from the two proposals and tracks the flight."""

    NODE_NAME = "arbiter"

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        self.params = ConfigParameters(self, [
            ConfigSection(WorldConfig, "world.", read_only=True),
            ConfigSection(RadioConfig, "radio.", read_only=True),
            # Only strategic.connectivity is used: the action set of the proposals.
            ConfigSection(StrategicConfig, StrategicConfig.PREFIX, read_only=True),
            ConfigSection(ArbiterConfig, "arbiter."),
            ConfigSection(MissionConfig, "mission."),
            # The speed limits and the failsafe timeout: the outage-run guard's flight time.
            ConfigSection(LinkLossConfig, "sim.", read_only=True),
        ])
        self.params.add_listener(self._on_config)
        connectivity = self.params.get(StrategicConfig).connectivity
        self.world = shared_world(self, self.params.get(WorldConfig))
        self.reachable = shared_reachable(self, self.world, connectivity)
        radio = self.params.get(RadioConfig)
        self.link_quantity = quality_name(radio)
        radio_map = shared_radio_map(self, self.world, radio)
        # The outage-run guard's belief: the link quantity the simulator's failsafe watches.
        quality = link_quality_map(self.world, radio, radio_map)
        with np.errstate(invalid="ignore"):
            outage = ~(quality.value_db >= quality.threshold_db) & ~self.world.occupied
        self.flight = FlightArbiter(
            self.world, connectivity, self.params.get(ArbiterConfig), self.params.get(MissionConfig),
            outage_threshold_db(radio), outage, self.params.get(LinkLossConfig),
        )
        self.tracker = self.flight.tracker
        self.action_names = self.flight.action_names

        self._setpoint_cell: Cell | None = None
        self._flown_poses: list[PoseStamped] = []
        self._book: ProposalBook[Proposal] = ProposalBook(AGENTS)
        # The newest pose at the setpoint not decided yet: (stamp ns, cell).
        self._decision_point: tuple[int, Cell] | None = None
        self.refused_goals = 0
        self.last_refusal = ""
        self.bad_messages = 0
        self._stamps = StampOrder()             # the pose stamps taken: stale ones are refused
        self.state_override = ""
        arbiter = self.params.get(ArbiterConfig)
        self._watch = InputWatch(arbiter.proposal_timeout_s, arbiter.vehicle_timeout_s, time.monotonic())
        self._inputs = InputsState(DecisionMode.COMBINED, "", False, ())
        # A goal's distance fields are built on this worker (seconds of wall time at 25 km^2 under
        # load), so that the executor goes on hearing poses, links and statuses meanwhile; a timer
        # watches for the result on the executor, which starts the flight (a guard condition would
        # wake it at once, but rclpy's EventsExecutor does not support them).
        self._goal_worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="arbiter-goal")
        self._pending_goal: tuple[Cell, Future[GoalFields]] | None = None
        self._fields_timer: Timer | None = None

        self._setpoint_pub = self.create_publisher(PoseStamped, topics.SETPOINT, COMMAND_QOS)
        self._decision_pub = self.create_publisher(String, topics.DECISION, COMMAND_QOS)
        self._flown_pub = self.create_publisher(Path, topics.PATH_FLOWN, LATCHED_QOS)
        self._status_pub = self.create_publisher(DiagnosticArray, topics.STATUS, LATCHED_QOS)
        self._markers_pub = self.create_publisher(MarkerArray, topics.MARKERS, LATCHED_QOS)
        self._goal_pub = self.create_publisher(PoseStamped, topics.GOAL_CURRENT, LATCHED_QOS)
        now = self.get_clock().now().to_msg()
        self._markers_pub.publish(world_markers(
            now, self.world, radio_map.snr_db, radio.snr_threshold_db, arbiter.marker_max_cells
        ))

        self.create_subscription(PoseStamped, topics.GOAL, self._on_goal, COMMAND_QOS)
        self.create_subscription(PoseStamped, topics.POSE, self._on_pose, SENSOR_QOS)
        self.create_subscription(JointState, topics.LINK, self._on_link, SENSOR_QOS)
        self.create_subscription(DiagnosticArray, topics.STATUS, self._on_status, VEHICLE_STATUS_QOS)
        self.create_subscription(
            JointState, topics.STRATEGIC_PROPOSAL, lambda m: self._on_proposal(STRATEGIC, m), COMMAND_QOS
        )
        self.create_subscription(
            JointState, topics.COVERAGE_PROPOSAL, lambda m: self._on_proposal(COVERAGE, m), COMMAND_QOS
        )
        self._inputs_timer = self.create_timer(
            self._check_period_s(arbiter), self._check_inputs, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self._clock_restart = on_clock_restart(self, self._on_clock_restart)
        # Silence counts from when the node can hear: building the world's markers and fields
        # above took seconds at 25 km^2, and no pose could arrive meanwhile.
        self._watch.start_clock(time.monotonic())
        self._publish_status()
        self.get_logger().info(f"ready: mode {self.params.get(ArbiterConfig).mode}, world {self.world.shape}")

    # --- inputs --------------------------------------------------------------------------

    def _on_config(self, config: object) -> None:
        if isinstance(config, MissionConfig):
            self.tracker.config = config
        elif isinstance(config, ArbiterConfig):
            self.flight.arbiter = config
            self._watch.configure(config.proposal_timeout_s, config.vehicle_timeout_s)
            self._inputs_timer.timer_period_ns = round(self._check_period_s(config) * 1e9)
        self._publish_status()

    def _on_goal(self, msg: PoseStamped) -> None:
        reason = pose_refusal_reason(msg, self.world.grid)
        cell: Cell | None = None
        if reason is None:
            try:
                cell = goal_cell(self.world, self.reachable, position_of(msg))
            except ConfigError as error:
                reason = str(error)
        if reason is not None:
            self.refused_goals += 1
            self.last_refusal = reason
            self.state_override = "refused"
            self.get_logger().warning(f"goal refused: {reason}")
            self._publish_status()
            return
        self.state_override = ""
        # The agents start their tables first, and the flight's distance fields (0.5 s of CPU at
        # 25 km^2) are built meanwhile on the worker; until they are in (``_on_goal_fields``) no
        # decision is taken, and the proposals for the new goal are kept from now on.
        self._goal_pub.publish(msg)
        self._book.start_flight(cell)
        if self._pending_goal is not None:
            self._pending_goal[1].cancel()     # superseded: not built if not started yet
        self._pending_goal = (cell, self._goal_worker.submit(self.flight.goal_fields, cell))
        if self._fields_timer is None:
            self._fields_timer = self.create_timer(
                FIELDS_POLL_S, self._on_goal_fields, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )

    def _on_goal_fields(self) -> None:
        """Timer while a goal's fields are built: once they are in, its flight starts."""
        pending = self._pending_goal
        if pending is None or not pending[1].done():
            return
        # This callback is the timer's own, so the timer exists; it lives only while a goal is pending.
        self.destroy_timer(self._fields_timer)  # type: ignore[arg-type]
        self._fields_timer = None
        cell, future = pending
        self._pending_goal = None
        try:
            fields = future.result()
        except ConfigError as error:
            self.refused_goals += 1
            self.last_refusal = f"goal cell {list(cell)}: {error}"
            self.state_override = "refused"
            self.get_logger().error(f"goal refused: {self.last_refusal}")
            self._publish_status()
            return
        self.flight.start(cell, fields)
        self._watch.start_flight()
        # The first move of a flight is decided from wherever the UAV is.
        self._setpoint_cell = None
        self._flown_poses = []
        self._decision_point = None
        self.get_logger().info(f"goal accepted: cell {list(cell)}")
        self._publish_status()

    def _on_pose(self, msg: PoseStamped) -> None:
        reason = pose_refusal_reason(msg, self.world.grid)
        if reason is not None:
            # Garbage (NaN, outside the region, another frame) says nothing about the UAV: it
            # is counted, and the flight goes on.
            self._count_bad("pose", reason)
            return
        stamp_ns = stamp_to_ns(msg.header.stamp)
        back_s = self._stamps.restart_of(stamp_ns)
        if back_s is not None:
            self._on_clock_restart(back_s)
        if not self._stamps.take(stamp_ns):     # stale or repeated
            return
        now_s = time.monotonic()
        if self._watch.vehicle_silent(now_s):
            # What the vehicle did meanwhile is unknown: decide from where it is now.
            silence_s = self._watch.vehicle_silence_s(now_s)
            self.get_logger().info(f"vehicle heard after {silence_s:.1f} s without a pose")
            self._setpoint_cell = None
        position = position_of(msg)
        grid = self.world.grid
        cell = grid.cell_of(position)
        self._book.pose(stamp_ns, cell)
        self._watch.pose(stamp_ns, now_s)
        if self._pending_goal is not None or self.tracker.outcome is not Outcome.FLYING:
            return      # a new goal's fields are being built: no flight is decided meanwhile
        if self.tracker.observe(cell, stamp_ns).final:
            self._end_flight()
            return
        if self._setpoint_cell is not None and self._setpoint_cell != cell:
            return
        target = grid.cell_center_m(cell)
        at_setpoint = self._setpoint_cell is None or (
            float(np.linalg.norm(position - target)) <= self.tracker.config.reach_tolerance_m
        )
        if at_setpoint:
            self._decision_point = (stamp_ns, cell)
            self._decide_if_ready()

    def _on_link(self, msg: JointState) -> None:
        try:
            sample = decode_link(msg)
        except ConfigError as error:
            self._count_bad("link", error)
            return
        self.tracker.record_link(sample.stamp_ns, sample.quality_db(self.link_quantity))
        self.flight.record_link(sample.stamp_ns, sample.quality_db(self.link_quantity))

    def _on_status(self, msg: DiagnosticArray) -> None:
        # Every node publishes on `status`; only the vehicle's failsafe ends a flight, and the
        # coverage agent's state says whether a decision waits for its proposal.
        for status in msg.status:
            if status.name == COVERAGE_STATUS_NAME:
                state = {kv.key: kv.value for kv in status.values}.get("state", "")
                self._watch.announce(COVERAGE, state != COVERAGE_TRAINING_STATE)
                self._decide_if_ready()
                continue
            if status.name != VEHICLE_STATUS_NAME:
                continue
            values = {kv.key: kv.value for kv in status.values}
            action = values.get("failsafe", "")
            if action and self.tracker.interrupt(
                f"the vehicle's link-loss failsafe engaged ({action}) after "
                f"{values.get('link_outage_s', '?')} s of outage"
            ):
                self.get_logger().warning(f"flight interrupted: {self.tracker.end_reason}")
                self._end_flight()

    def _on_proposal(self, source: str, msg: JointState) -> None:
        try:
            proposal = decode_proposal(msg, self.action_names)
        except ConfigError as error:
            self._count_bad(f"{source}/proposal", error)
            return
        grid = self.world.grid
        for field, cell in (("cell", proposal.cell), ("goal", proposal.goal)):
            if not grid.contains_cell(cell):
                error = ConfigError(f"velocity ({field})", list(cell), f"a cell of the grid {grid.shape}")
                self._count_bad(f"{source}/proposal", error)
                return
        # Any proposal is a sign of life; only one for the current visit and goal is flown.
        self._watch.proposal(source, proposal.stamp_ns)
        if self._book.add(source, proposal.stamp_ns, proposal.cell, proposal.goal, proposal):
            self._decide_if_ready()

    def _count_bad(self, topic: str, error: ConfigError | str) -> None:
        self.bad_messages += 1
        self.get_logger().warning(f"ignored a bad {topic} message: {error}", throttle_duration_sec=5.0)
        self._publish_status()

    # --- input deadlines (steady clock) ----------------------------------------------------

    @staticmethod
    def _check_period_s(config: ArbiterConfig) -> float:
        return min(config.proposal_timeout_s, config.vehicle_timeout_s) / CHECKS_PER_DEADLINE

    def _check_inputs(self) -> None:
        """Timer: notice a silent input (or its return), log it, show it, act on it."""
        if self._refresh_inputs():
            self._publish_status()
        if self._inputs.mode is DecisionMode.STRATEGIC_ONLY:
            self._decide_if_ready()

    def _refresh_inputs(self) -> bool:
        """Take the inputs' state now, and log a change; True if it changed.

        Every status goes through here too, so that a change is logged before any status or
        decision shows it.
        """
        state = self._watch.state(time.monotonic())
        previous, self._inputs = self._inputs, state
        if state.vehicle_silent and not previous.vehicle_silent:
            # A pose from before the silence is no decision point: the next fresh pose is.
            self._decision_point = None
        if (state.mode, state.silent_agents, state.vehicle_silent) == (
            previous.mode, previous.silent_agents, previous.vehicle_silent
        ):
            return False
        if state.mode is DecisionMode.COMBINED:
            self.get_logger().info("every input heard again: combined decisions")
        else:
            self.get_logger().warning(state.reason)
        return True

    def _on_clock_restart(self, back_s: float) -> None:
        """ROS time or the pose stamps went backwards: a restarted simulator stamps from 0 again."""
        self.get_logger().info(
            f"time went back {back_s:.3f} s (a restarted clock or pose source): "
            "pose stamps start again"
        )
        self._stamps.reset()
        self._watch.restart_stamps()
        self._book.restart_stamps()
        self.tracker.forget_link_samples()
        self.flight.forget_link_samples()
        self._setpoint_cell = None
        self._decision_point = None

    # --- deciding ------------------------------------------------------------------------

    def _decide_if_ready(self) -> None:
        """Decide the decision point if the proposals for its state are in (or may be done without)."""
        point = self._decision_point
        if point is None or self._pending_goal is not None or self.tracker.outcome is not Outcome.FLYING:
            return
        stamp_ns, cell = point
        if self._refresh_inputs():
            self._publish_status()
        inputs = self._inputs
        if inputs.mode is DecisionMode.HOLDING:
            # Even with the visit's strategic proposal in the book: the status says holding.
            return
        strategic = self._book.answer(STRATEGIC)
        if self._book.cell != cell or strategic is None:
            return
        # Without a coverage proposal (the agent is silent) the rule falls back to the strategic one.
        coverage = self._book.answer(COVERAGE)
        if coverage is None and COVERAGE not in inputs.silent_agents:
            return
        self._decision_point = None
        self._decide(stamp_ns, cell, strategic, coverage)

    def _decide(self, stamp_ns: int, cell: Cell, strategic: Proposal, coverage: Proposal | None) -> None:
        move = self.flight.choose(
            cell, strategic.q_values, None if coverage is None else coverage.q_values,
            strategic.action, None if coverage is None else coverage.action,
        )
        outcome = self.flight.record(stamp_ns, cell, move)
        decision = move.decision
        if move.next_cell is None or decision.action is None:
            self.get_logger().error(f"stopping at {list(cell)}: {decision.reason}")
            self._end_flight()
            return
        grid = self.world.grid
        self._setpoint_cell = move.next_cell
        self._setpoint_pub.publish(encode_pose(ns_to_stamp(stamp_ns), grid.cell_center_m(move.next_cell)))
        self._decision_pub.publish(String(data=json.dumps({
            "stamp": stamp_ns / 1e9,
            "cell": list(cell),
            "action": self.action_names[decision.action],
            "next_cell": list(move.next_cell),
            "source": decision.source.value,
            "reason": decision.reason,
        })))
        if outcome.final:
            self._end_flight()
            return
        self._publish_flown()
        self._publish_status()

    # --- outputs -------------------------------------------------------------------------

    def _end_flight(self) -> None:
        self._watch.end_flight()
        self._decision_point = None
        summary = self.tracker.summary()
        self.get_logger().info(
            f"flight ended: {summary['state']} ({summary['end_reason']}), {summary['steps']} steps, "
            f"{summary['outage_steps']} in outage"
        )
        self._publish_flown()
        self._publish_status(final=True)

    def _publish_flown(self) -> None:
        # One pose per step, built once: the path grows by a step per decision.
        steps, grid = self.tracker.steps, self.world.grid
        for step in steps[len(self._flown_poses):]:
            self._flown_poses.append(encode_pose(ns_to_stamp(step.stamp_ns), grid.cell_center_m(step.cell)))
        path = Path()
        path.header.frame_id = topics.MAP_FRAME
        path.header.stamp = self.get_clock().now().to_msg()
        path.poses = self._flown_poses
        self._flown_pub.publish(path)

    def _publish_status(self, final: bool = False) -> None:
        values: dict[str, object] = dict(self.tracker.summary())
        if self.state_override and self.tracker.outcome is not Outcome.FLYING:
            values["state"] = self.state_override
        values.update({
            "mode": self.params.get(ArbiterConfig).mode,
            "refused_goals": self.refused_goals,
            "last_refusal_reason": self.last_refusal,
            "bad_messages": self.bad_messages,
            "detour_steps_used": self.flight.extra_steps_used,
        })
        self._refresh_inputs()
        inputs = self._inputs
        values["decision_mode"] = inputs.mode.value
        values["degraded"] = inputs.reason
        if final:
            steps = self.tracker.steps
            values["flown_cells"] = [list(s.cell) for s in steps]
            values["step_snr_db"] = [None if math.isnan(s.snr_db) else round(s.snr_db, 3) for s in steps]
            values["step_sources"] = [s.source for s in steps]
        level = DiagnosticStatus.OK
        if self.tracker.outcome in (Outcome.CRASHED, Outcome.STUCK):
            level = DiagnosticStatus.ERROR
        elif self.tracker.outcome in (Outcome.TIMED_OUT, Outcome.FAILSAFE) or self.state_override:
            level = DiagnosticStatus.WARN
        now = self.get_clock().now().to_msg()
        self._status_pub.publish(encode_status(now, self.get_name(), values, level, str(values["state"])))


    def destroy_node(self) -> None:
        # A build under way ends with the process (node_main's os._exit), not waited for.
        self._goal_worker.shutdown(wait=False, cancel_futures=True)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    # Every callback is short and they share the flight state: one thread.
    return run_node(ArbiterNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
