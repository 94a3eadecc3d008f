"""The four mission nodes as separate processes in one namespace, and the probe's view of them.

``FlightGraph`` starts ``uav_sim``, ``strategic_agent``, ``coverage_agent`` and ``arbiter``
from the colcon install (as ``ros2 run`` would, with ``use_sim_time`` as in a mission), in
any order, kills any of them with SIGKILL (``kill -9``) and starts it again. The probe
records, with the wall time it received them, every status, decision, setpoint, pose and
proposal of the namespace, so that a test can say what happened before and after a fault.
Every wait has a deadline and fails at once, with the node's log, if a node that should run
has died.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.qos import HistoryPolicy, QoSProfile
from sar_core.params import from_flat
from sar_core.scenario import load_scenario
from sar_core.world import World, WorldConfig, build_world
from sar_ros.encoding import decode_status, encode_pose, ns_to_stamp, stamp_to_ns
from sar_ros.qos import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from helpers.probe import Probe
from helpers.process import STOP_GRACE_S, NodeProcess, start_node

NODE_PACKAGES = {
    "uav_sim": "sar_sim",
    "strategic_agent": "sar_planner",
    "coverage_agent": "sar_coverage",
    "arbiter": "sar_arbiter",
}
SMALL_WORLD = {
    "world.seed": 5, "world.size_x_m": 200.0, "world.size_y_m": 200.0, "world.max_altitude_m": 30.0,
    "world.bs_xy_m": [100.0, 100.0], "world.takeoff_xy_m": [5.0, 5.0], "world.obstacle_density": 0.1,
    "world.obstacle_max_height_m": 40.0, "world.terrain_relief_m": 5.0,
    "world.min_agl_m": 0.0, "world.max_agl_m": 100.0,  # the paper's band: every free cell flyable
}
"""A 20 x 20 x 3-cell world (10 % obstacle columns) whose tables train in a fraction of a
second, so that a node starts (or restarts) in seconds; flights across it take up to 40 moves."""


SMALL_WORLD_ON_SIM_TIME = {**SMALL_WORLD, "use_sim_time": True}
MISSION_NODES = tuple(NODE_PACKAGES)


def flight_parameters(speed_factor: float) -> dict[str, dict[str, Any]]:
    """Per-node parameters of a flight over ``SMALL_WORLD`` on sim time, the sim at ``speed_factor``."""
    return {
        "uav_sim": {**SMALL_WORLD_ON_SIM_TIME, "sim.speed_factor": speed_factor},
        "strategic_agent": SMALL_WORLD_ON_SIM_TIME,
        "coverage_agent": SMALL_WORLD_ON_SIM_TIME,
        # 40 moves at most cross the world: a flight that takes 200 has gone wrong.
        "arbiter": {**SMALL_WORLD_ON_SIM_TIME, "mission.max_steps": 200},
    }


def small_world(scenario: str) -> World:
    """``SMALL_WORLD`` over the scenario's own world section, as the nodes build it."""
    flat = dict(load_scenario(scenario).flat)
    flat.update(SMALL_WORLD)
    return build_world(from_flat(WorldConfig, flat, "world."))


# Every node publishes on the one ``status`` topic, which has no key: the reader's history is
# shared by all of them, and a bounded one lets uav_sim's periodic status (20 Hz of wall time at
# speed factor 10) push out another node's one-off status while the probe lags. KEEP_ALL keeps
# each status until it is taken (as sar_tools.mission_client does).
STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL, reliability=LATCHED_QOS.reliability, durability=LATCHED_QOS.durability,
)


@dataclass(frozen=True)
class Received:
    """A message and the probe's wall (monotonic) time of receipt, s."""

    time_s: float
    msg: Any


class FlightGraph:
    """The mission's node processes in ``namespace`` and what the probe sees of them."""

    def __init__(
        self, probe: Probe, log_dir: Path, namespace: str, scenario: str,
        parameters: Mapping[str, Mapping[str, Any]],
    ) -> None:
        self.probe, self.log_dir, self.namespace, self.scenario = probe, log_dir, namespace, scenario
        self.parameters = parameters
        self.processes: dict[str, NodeProcess] = {}
        self.past: list[NodeProcess] = []          # killed or stopped processes (their logs)
        self.statuses: dict[str, list[Received]] = {name: [] for name in NODE_PACKAGES}
        self.decisions: list[Received] = []
        self.setpoints: list[Received] = []
        self.poses: list[Received] = []
        self.proposals: dict[str, list[Received]] = {"strategic": [], "coverage": []}
        node = probe.node
        node.create_subscription(DiagnosticArray, self.topic("status"), self._on_status, STATUS_QOS)
        node.create_subscription(String, self.topic("decision"), self._keep(self.decisions, json_data=True),
                                 COMMAND_QOS)
        node.create_subscription(PoseStamped, self.topic("setpoint"), self._keep(self.setpoints), COMMAND_QOS)
        node.create_subscription(PoseStamped, self.topic("pose"), self._keep(self.poses), SENSOR_QOS)
        for agent, received in self.proposals.items():
            node.create_subscription(JointState, self.topic(f"{agent}/proposal"), self._keep(received),
                                     COMMAND_QOS)
        self._goal_pub = node.create_publisher(PoseStamped, self.topic("goal"), COMMAND_QOS)

    def topic(self, name: str) -> str:
        return f"{self.namespace}/{name}"

    def _keep(self, into: list[Received], json_data: bool = False) -> Callable[[Any], None]:
        def keep(msg: Any) -> None:
            into.append(Received(time.monotonic(), json.loads(msg.data) if json_data else msg))
        return keep

    def _on_status(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for status in msg.status:
            if status.name in self.statuses:
                self.statuses[status.name].append(Received(now, decode_status(msg, status.name)))

    # --- processes ---------------------------------------------------------------------------

    def start(self, name: str, overrides: Mapping[str, Any] | None = None) -> float:
        """Start ``name`` (its parameters, then ``overrides``); returns the wall time of the start."""
        assert name not in self.processes, f"{name} is running already"
        self.processes[name] = start_node(
            NODE_PACKAGES[name], name, self.log_dir, scenario=self.scenario,
            parameters={**self.parameters.get(name, {}), **(overrides or {})}, namespace=self.namespace,
        )
        return time.monotonic()

    def start_up(self, names: Sequence[str], timeout_s: float) -> None:
        """Start ``names`` at once, then wait until each is up: its first status, and for the
        coverage agent its trained table."""
        def up(name: str, status: dict[str, str]) -> bool:
            return name != "coverage_agent" or status.get("state") not in ("", "training")
        started = {name: self.start(name) for name in names}
        for name, started_s in started.items():
            self.wait_status(name, lambda s, n=name: up(n, s), timeout_s, "up", since_s=started_s)

    def kill(self, name: str) -> float:
        """``kill -9`` the node's process group; returns the wall (monotonic) time of the kill."""
        process = self.processes.pop(name)
        killed_at = time.monotonic()
        os.killpg(process.process.pid, signal.SIGKILL)
        process.process.wait()
        process.stop()                              # closes its log
        self.past.append(process)
        return killed_at

    def stop(self) -> None:
        """Ctrl-C every node at once, then wait for each (SIGKILL after the grace period)."""
        for process in self.processes.values():
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.process.pid, signal.SIGINT)
        for name in list(self.processes):
            process = self.processes.pop(name)
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.process.wait(timeout=STOP_GRACE_S)
            process.stop()
            self.past.append(process)

    def pid(self, name: str) -> int:
        return self.processes[name].process.pid

    def output(self, name: str) -> str:
        """The log of every process of ``name`` so far, oldest first."""
        runs = [p for p in self.past if p.command[0].endswith("/" + name)]
        if name in self.processes:
            runs.append(self.processes[name])
        return "\n".join(p.output() for p in runs)

    def check_alive(self) -> None:
        """Fail with its log if a node that should run has exited."""
        for name, process in self.processes.items():
            code = process.returncode()
            assert code is None, f"{name} exited ({code}):\n{process.output()}"

    # --- waiting -----------------------------------------------------------------------------

    def wait_for(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        def check() -> bool:
            self.check_alive()
            return predicate()
        self.probe.wait_for(check, timeout_s, what)

    def status(self, name: str) -> dict[str, str]:
        received = self.statuses[name]
        return received[-1].msg if received else {}

    def wait_status(
        self, name: str, predicate: Callable[[dict[str, str]], bool], timeout_s: float, what: str,
        since_s: float = 0.0,
    ) -> Received:
        """The first status of ``name`` received after ``since_s`` for which ``predicate`` holds."""
        found: list[Received] = []

        def check() -> bool:
            found[:] = [r for r in self.statuses[name] if r.time_s >= since_s and predicate(r.msg)][:1]
            return bool(found)
        self.wait_for(check, timeout_s, f"{name}: {what}")
        return found[0]

    def answering(self, name: str, timeout_s: float) -> bool:
        """The node's parameter service answers (its executor is alive)."""
        full_name = f"{self.namespace}/{name}"
        return "use_sim_time" in self.probe.get_parameters(full_name, ["use_sim_time"], timeout_s)

    # --- the mission -------------------------------------------------------------------------

    def send_goal(self, position_m: list[float]) -> float:
        """Publish a goal (``map``); returns the wall time it was sent."""
        self.wait_for(lambda: self._goal_pub.get_subscription_count() >= 1, 30.0, "a goal subscriber")
        self._goal_pub.publish(encode_pose(ns_to_stamp(0), position_m))
        return time.monotonic()

    def decisions_since(self, since_s: float) -> list[dict[str, Any]]:
        return [r.msg for r in self.decisions if r.time_s >= since_s]

    def setpoints_since(self, since_s: float) -> list[Received]:
        return [r for r in self.setpoints if r.time_s >= since_s]

    def answered_cells(self, agent: str, before_s: float) -> list[tuple[int, tuple[int, int, int]]]:
        """(stamp ns, cell) of each proposal of ``agent`` received before ``before_s``."""
        return [(stamp_to_ns(r.msg.header.stamp), tuple(int(v) for v in r.msg.velocity[:3]))
                for r in self.proposals[agent] if r.time_s < before_s]
