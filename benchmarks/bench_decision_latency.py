"""Pose-to-setpoint decision latency over DDS, and the wall time of a default mission; prints figures.

Run: scripts/in-workspace python benchmarks/bench_decision_latency.py [--decisions N] [--scenario NAME]
         [--variants processes/single,processes/events,one-process/single,one-process/events]
         [--back-to-back] [--skip-mission]

Variants (all four by default, in one run after the baselines): the nodes as four processes
(``processes``) or as components of one (``one-process``, ``sar-uav mission --one-process``),
each spun by rclpy's ``SingleThreadedExecutor`` (``single``) or ``EventsExecutor``
(``events``; ``SAR_UAV_EXECUTOR``). For each, the CPU time (user + sys, /proc/<pid>/stat) of
every node process over the measurement, per minute of simulated flight.

Latency, in flight (the figure of record): the four nodes of a mission run as their own
processes (from the colcon install, as ``sar-uav mission`` starts them, at the default speed
factor); this script listens to ``pose`` and ``setpoint`` and, on one monotonic clock, times
how long after the pose that a decision answers (the arbiter stamps each setpoint with that
pose's stamp) the setpoint arrives. The agents propose when the UAV enters a cell
(``sar_ros.proposal_gate``), several poses before it reaches the cell's centre, so at the
decision point the arbiter usually holds both proposals already: pose -> arbiter -> setpoint,
one DDS hop after the pose and one node's callback; when a proposal is late, the decision
waits for it and the figure shows that too. It flies goal after goal (far corner, take-off,
...) until N decisions; the first decision of each flight, which waits for the goal's
tables, is left out.

``--back-to-back`` (a stress figure): without uav_sim; this script is the vehicle, jumps to each
setpoint and reports the pose there at once: every pose is in a new cell, so each decision
waits for the round trip pose -> both agents' proposals -> arbiter -> setpoint, and for the
previous one's publications (paths, status) to finish.

Baselines, run first: the same round trips through trivial relay processes whose callbacks
only copy the message, pose -> relay -> setpoint (the in-flight path) and pose -> relay ->
relay -> setpoint (the back-to-back path): the floor that rclpy, Fast DDS and the machine's
load set at the time. Target: p99 < 10 ms.

Mission: ``sar-uav mission --scenario NAME`` at the default speed factor, its wall times as the
mission report gives them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sar_core.radio_map import RadioConfig, compute_radio_map
from sar_core.reachability import reachable_mask
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_ros.encoding import encode_link, encode_pose, ns_to_stamp, position_of, stamp_to_ns
from sar_ros.node_main import EXECUTOR_ENV
from sar_ros.qos import COMMAND_QOS, SENSOR_QOS
from sar_tools.mission import MissionSpec, default_goal_cell
from sar_tools.mission_client import GOAL_SUBSCRIBERS
from sar_tools.mission_runner import NodeGroup, NodeLaunch, ros_arguments
from sar_tools.node_cpu import cpu_seconds, per_flight_minute, share_of_one_core_at_speed_factor_1
from sensor_msgs.msg import JointState

NAMESPACE = f"/bench_latency_{os.getpid()}"
AGENTS = (
    ("sar_planner", "strategic_agent"), ("sar_coverage", "coverage_agent"), ("sar_arbiter", "arbiter"),
)
READY_TIMEOUT_S = 120.0
VARIANTS = ("processes/single", "processes/events", "one-process/single", "one-process/events")
POSES_KEPT = 1000            # recent pose arrival times kept for pairing
RESEND_AFTER_S = 0.5          # no setpoint yet (a table is training): send the pose again
FINAL_STATES = {"arrived", "crashed", "timed_out", "stuck"}
STATUS_QOS = QoSProfile(depth=16, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


# pose -> relay_a -> relay_b -> setpoint: each relay republishes what it gets, nothing else.
RELAY = """
import sys, rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from sar_ros.qos import COMMAND_QOS, SENSOR_QOS
rclpy.init()
node = rclpy.create_node(sys.argv[1], namespace=sys.argv[2])
pub = node.create_publisher(PoseStamped, sys.argv[4], COMMAND_QOS)
qos = SENSOR_QOS if sys.argv[3] == "pose" else COMMAND_QOS
node.create_subscription(PoseStamped, sys.argv[3], pub.publish, qos)
executor = SingleThreadedExecutor()
executor.add_node(node)
try:
    executor.spin()
except KeyboardInterrupt:
    pass
"""


class Listener(Node):
    """Times each setpoint against the pose it answers, and sends the next goal after each flight."""

    def __init__(self, world, goals) -> None:  # noqa: ANN001
        super().__init__("bench_listener", namespace=NAMESPACE)
        self.world, self.goals = world, list(goals)
        self.pose_at: dict[int, float] = {}
        self.last_pose_sim_ns = 0
        self.latencies_s: list[float] = []
        self.first_of_flight = True
        self.flights = 0
        self.states: dict[str, str] = {}
        self.goal_pub = self.create_publisher(PoseStamped, "goal", COMMAND_QOS)
        self.create_subscription(PoseStamped, "pose", self._on_pose, SENSOR_QOS)
        self.create_subscription(PoseStamped, "setpoint", self._on_setpoint, COMMAND_QOS)
        self.create_subscription(DiagnosticArray, "status", self._on_status, STATUS_QOS)

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.states[status.name] = next((kv.value for kv in status.values if kv.key == "state"), "")

    def _on_pose(self, msg: PoseStamped) -> None:
        self.last_pose_sim_ns = stamp_to_ns(msg.header.stamp)
        self.pose_at[self.last_pose_sim_ns] = time.monotonic()
        while len(self.pose_at) > POSES_KEPT:
            self.pose_at.pop(next(iter(self.pose_at)))

    def _on_setpoint(self, msg: PoseStamped) -> None:
        received = time.monotonic()
        pose_at = self.pose_at.get(stamp_to_ns(msg.header.stamp))
        if pose_at is not None and not self.first_of_flight:
            self.latencies_s.append(received - pose_at)
        self.first_of_flight = False

    def send_goal(self) -> None:
        goal = self.goals[self.flights % len(self.goals)]
        position = self.world.grid.cell_center_m(goal)
        self.goal_pub.publish(encode_pose(self.get_clock().now().to_msg(), position))
        self.states["arbiter"] = "flying"
        self.first_of_flight = True
        self.flights += 1


def measure_in_flight(
    scenario_name: str, decisions: int, log_dir: Path, variant: str = VARIANTS[0]
) -> tuple[np.ndarray, dict[str, float], float]:
    """Pose -> setpoint latencies (s) of real missions, goal after goal; the CPU seconds of each
    node process from the first goal to the last decision, and the sim seconds flown meanwhile."""
    layout, executor_name = variant.split("/")
    scenario = load_scenario(scenario_name)
    world = build_world(scenario.world)
    goals = [default_goal_cell(world, reachable_mask(world)), world.takeoff_cell]
    spec = MissionSpec(scenario, (0.0, 0.0, 0.0), NAMESPACE, one_process=layout == "one-process")
    os.environ[EXECUTOR_ENV] = executor_name         # the node processes inherit it
    group = NodeGroup.of_launches(spec.launches(), log_dir)
    group.start()
    rclpy.init()
    listener = Listener(world, goals)
    executor = SingleThreadedExecutor()
    executor.add_node(listener)
    try:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not (listener.goal_pub.get_subscription_count() >= GOAL_SUBSCRIBERS and listener.pose_at
                   and all(listener.states.get(e) == "idle" for _, e in AGENTS)):
            if time.monotonic() > deadline or group.exited():
                raise SystemExit(f"nodes not ready (logs in {log_dir})")
            executor.spin_once(timeout_sec=0.05)
        pids = {p.name: p.process.pid for p in group.processes}
        cpu_before = {name: cpu_seconds(pid) for name, pid in pids.items()}
        sim_before = listener.last_pose_sim_ns
        listener.send_goal()
        while len(listener.latencies_s) < decisions:
            if group.exited():
                raise SystemExit(f"a node died (logs in {log_dir})")
            executor.spin_once(timeout_sec=0.05)
            if listener.states.get("arbiter") in FINAL_STATES:
                if listener.states["arbiter"] != "arrived":
                    raise SystemExit(f"flight {listener.flights} ended {listener.states['arbiter']}")
                listener.send_goal()
        cpu = {name: cpu_seconds(pid) - cpu_before[name] for name, pid in pids.items()}
        sim_s = (listener.last_pose_sim_ns - sim_before) / 1e9 if sim_before else math.nan
    finally:
        executor.shutdown(timeout_sec=0.0)
        listener.destroy_node()
        rclpy.try_shutdown()
        group.stop()
    print(f"  ({listener.flights} flights)")
    return np.asarray(listener.latencies_s), cpu, sim_s


class Vehicle(Node):
    """A vehicle that jumps to each setpoint and reports a pose there at once."""

    def __init__(self, world, radio_map, goals) -> None:  # noqa: ANN001
        super().__init__("bench_vehicle", namespace=NAMESPACE)
        self.world, self.radio_map, self.goals = world, radio_map, list(goals)
        self.position = world.grid.cell_center_m(world.takeoff_cell)
        self.stamp_ns = 0
        self.sent_at: dict[int, float] = {}
        self.latencies_s: list[float] = []
        self.first_of_flight = True
        self.flights = 0
        self.states: dict[str, str] = {}
        self.goal_pub = self.create_publisher(PoseStamped, "goal", COMMAND_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, "pose", SENSOR_QOS)
        self.link_pub = self.create_publisher(JointState, "link", SENSOR_QOS)
        self.create_subscription(PoseStamped, "setpoint", self._on_setpoint, COMMAND_QOS)
        self.create_subscription(DiagnosticArray, "status", self._on_status, STATUS_QOS)
        self.last_pose_at = 0.0

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.states[status.name] = next((kv.value for kv in status.values if kv.key == "state"), "")

    def send_goal(self) -> None:
        goal = self.goals[self.flights % len(self.goals)]
        position = self.world.grid.cell_center_m(goal)
        self.goal_pub.publish(encode_pose(self.get_clock().now().to_msg(), position))
        self.first_of_flight = True
        self.flights += 1

    def send_pose(self) -> None:
        self.stamp_ns += 1_000_000
        stamp = ns_to_stamp(self.stamp_ns)
        cell = self.world.grid.cell_of(self.position)
        self.sent_at[self.stamp_ns] = time.monotonic()
        snr_db, rsrp_dbm = float(self.radio_map.snr_db[cell]), float(self.radio_map.rsrp_dbm[cell])
        self.link_pub.publish(encode_link(stamp, snr_db, rsrp_dbm))
        self.pose_pub.publish(encode_pose(stamp, self.position))
        self.last_pose_at = time.monotonic()

    def _on_setpoint(self, msg: PoseStamped) -> None:
        received = time.monotonic()
        sent = self.sent_at.pop(stamp_to_ns(msg.header.stamp), None)
        if sent is not None and not self.first_of_flight:
            self.latencies_s.append(received - sent)
        self.first_of_flight = False
        self.position = position_of(msg)
        self.send_pose()


def measure_back_to_back(scenario_name: str, decisions: int, log_dir: Path) -> np.ndarray:
    scenario = load_scenario(scenario_name)
    world = build_world(scenario.world)
    radio_map = compute_radio_map(world, scenario.section(RadioConfig, "radio."))
    goals = [default_goal_cell(world, reachable_mask(world)), world.takeoff_cell]
    launches = [NodeLaunch(p, e, ros_arguments(scenario.path, NAMESPACE)) for p, e in AGENTS]
    group = NodeGroup.of_launches(launches, log_dir)
    group.start()
    rclpy.init()
    vehicle = Vehicle(world, radio_map, goals)
    executor = SingleThreadedExecutor()
    executor.add_node(vehicle)
    try:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not (vehicle.goal_pub.get_subscription_count() >= GOAL_SUBSCRIBERS
                   and vehicle.pose_pub.get_subscription_count() >= 3
                   and all(vehicle.states.get(e) == "idle" for _, e in AGENTS)):
            if time.monotonic() > deadline or group.exited():
                raise SystemExit(f"nodes not ready (logs in {log_dir})")
            executor.spin_once(timeout_sec=0.05)
        vehicle.send_goal()
        while len(vehicle.latencies_s) < decisions:
            if group.exited():
                raise SystemExit(f"a node died (logs in {log_dir})")
            executor.spin_once(timeout_sec=0.01)
            flight_over = vehicle.states.get("arbiter") in FINAL_STATES
            if flight_over and vehicle.states.get("strategic_agent") != "training":
                vehicle.states["arbiter"] = "flying"
                vehicle.send_goal()
            if time.monotonic() - vehicle.last_pose_at > RESEND_AFTER_S:
                vehicle.send_pose()
    finally:
        executor.shutdown(timeout_sec=0.0)
        vehicle.destroy_node()
        rclpy.try_shutdown()
        group.stop()
    return np.asarray(vehicle.latencies_s)


def measure_baseline(decisions: int, log_dir: Path, relays: int) -> np.ndarray:
    """Round trips pose -> relay_1 -> ... -> relay_<relays> -> setpoint, in seconds."""
    namespace = f"{NAMESPACE}_relay{relays}"
    topics = ["pose", *(f"relayed_{i}" for i in range(1, relays)), "setpoint"]
    commands = {
        f"relay_{i}": [sys.executable, "-c", RELAY, f"relay_{i}", namespace, topics[i - 1], topics[i]]
        for i in range(1, relays + 1)
    }
    group = NodeGroup(commands, log_dir)
    group.start()
    rclpy.init()
    node = rclpy.create_node("bench_relay_vehicle", namespace=namespace)
    pose_pub = node.create_publisher(PoseStamped, "pose", SENSOR_QOS)
    sent_at: dict[int, float] = {}
    latencies: list[float] = []

    def send(stamp_ns: int) -> None:
        sent_at[stamp_ns] = time.monotonic()
        pose_pub.publish(encode_pose(ns_to_stamp(stamp_ns), [5.0, 5.0, 5.0]))

    def on_setpoint(msg: PoseStamped) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        sent = sent_at.pop(stamp_ns, None)
        if sent is None:            # the answer to a pose given up on and resent
            return
        latencies.append(time.monotonic() - sent)
        send(stamp_ns + 1)

    node.create_subscription(PoseStamped, "setpoint", on_setpoint, COMMAND_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not (pose_pub.get_subscription_count() and node.count_publishers(f"{namespace}/setpoint")):
            if time.monotonic() > deadline or group.exited():
                raise SystemExit(f"relays not ready (logs in {log_dir})")
            executor.spin_once(timeout_sec=0.05)
        executor.spin_once(timeout_sec=0.5)     # let both relays' subscriptions match
        stamp, last_sent = 1, time.monotonic()
        send(stamp)
        while len(latencies) < decisions:
            executor.spin_once(timeout_sec=0.01)
            if not sent_at:
                last_sent = time.monotonic()
            elif time.monotonic() - last_sent > RESEND_AFTER_S:   # a best-effort pose was lost
                sent_at.clear()
                stamp += 1_000_000
                send(stamp)
                last_sent = time.monotonic()
    finally:
        executor.shutdown(timeout_sec=0.0)
        node.destroy_node()
        rclpy.try_shutdown()
        group.stop()
    return np.asarray(latencies[1:])


def print_latency(title: str, latencies_s: np.ndarray) -> float:
    latencies_ms = latencies_s * 1e3
    p50, p90, p99 = np.percentile(latencies_ms, [50, 90, 99])
    print(f"{title} ({latencies_ms.size} round trips):")
    print(f"  p50 {p50:.2f} ms   p90 {p90:.2f} ms   p99 {p99:.2f} ms   max {latencies_ms.max():.2f} ms")
    return float(p99)


def mission_wall_time(scenario_name: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        report_path = Path(tmp) / "report.json"
        start = time.monotonic()
        result = subprocess.run(
            [sys.executable, "-m", "sar_tools.cli", "mission", "--scenario", scenario_name,
             "--json", str(report_path), "--namespace", f"{NAMESPACE}_mission"],
            capture_output=True, text=True, check=False,
        )
        elapsed = time.monotonic() - start
        if not report_path.exists():
            raise SystemExit(f"mission failed:\n{result.stdout}\n{result.stderr}")
        report = json.loads(report_path.read_text())
    return {"command_s": elapsed, **report}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--decisions", type=int, default=1000)
    parser.add_argument("--scenario", default="1800mhz-15pct")
    parser.add_argument("--back-to-back", action="store_true", help="also the stress figure (no uav_sim)")
    parser.add_argument("--skip-mission", action="store_true")
    parser.add_argument("--variants", default=",".join(VARIANTS),
                        help="node layouts and executors to measure, comma-separated (default: all of "
                             + ", ".join(VARIANTS) + ")")
    args = parser.parse_args()
    variants = args.variants.split(",")
    if not variants or any(v not in VARIANTS for v in variants):
        parser.error(f"--variants: got {args.variants!r}; accepted: a comma-separated subset of "
                     + ", ".join(VARIANTS))
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} (1 min)")
    for relays, path in ((1, "pose -> relay -> setpoint"), (2, "pose -> relay -> relay -> setpoint")):
        with tempfile.TemporaryDirectory() as log_dir:
            baseline = measure_baseline(args.decisions, Path(log_dir), relays)
        print_latency(f"baseline: {relays} relay process(es), {path}", baseline)
    summary = []
    for variant in variants:
        with tempfile.TemporaryDirectory() as log_dir:
            latencies, cpu, sim_s = measure_in_flight(args.scenario, args.decisions, Path(log_dir), variant)
        p99 = print_latency(f"decision latency in flight, pose -> setpoint over DDS, {args.scenario}, "
                            f"{variant}", latencies)
        total = sum(cpu.values())
        share = share_of_one_core_at_speed_factor_1(total, sim_s)
        print(f"  target p99 < 5 ms: {'met' if p99 < 5.0 else 'NOT met'}; load average now "
              f"{os.getloadavg()[0]:.1f}; CPU (user + sys) over {sim_s:.0f} s of sim flight: "
              + ", ".join(f"{name} {c:.2f} s" for name, c in cpu.items())
              + f"; stack {total:.2f} s = {share:.1%} of one core at speed factor 1")
        p50, p90 = np.percentile(latencies * 1e3, [50, 90])
        summary.append((variant, p50, p90, p99, per_flight_minute(total, sim_s), share))
    print("variant               p50 ms  p90 ms  p99 ms  stack CPU s / flight min  share of a core at x1")
    for variant, p50, p90, p99, per_min, share in summary:
        print(f"{variant:<20} {p50:7.2f} {p90:7.2f} {p99:7.2f} {per_min:25.2f} {share:22.1%}")
    if args.back_to_back:
        with tempfile.TemporaryDirectory() as log_dir:
            stress = measure_back_to_back(args.scenario, args.decisions, Path(log_dir))
        print_latency("back to back (no uav_sim, the vehicle jumps to each setpoint)", stress)
    if not args.skip_mission:
        m = mission_wall_time(args.scenario)
        wall = m["wall_time_s"]
        print(f"default mission ({args.scenario}, default speed factor): {m['outcome']}, {m['steps']} steps, "
              f"{m['outage_steps']} outage steps ({m['outage_pct']:.1f} %), path x{m['path_ratio']} of A*")
        print(f"  wall: start-up {wall['startup']:.1f} s, flight {wall['flight']:.1f} s "
              f"({m['flight_time_sim_s']:.1f} s sim), whole command {m['command_s']:.1f} s")


if __name__ == "__main__":
    main()
