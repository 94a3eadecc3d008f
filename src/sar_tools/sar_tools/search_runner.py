"""A search over DDS: N UAV stacks in ``/uav1``..``/uavN`` and the ``search_planner``, each a process.

Each UAV is a ``sar_tools.mission.Mission`` (uav_sim, strategic_agent, coverage_agent, arbiter
started as ``ros2 run`` would, in the UAV's namespace); only the first simulator publishes
``/clock``, which every node uses as sim time. ``run_search`` waits until every stack is ready
(the mission runner's checks: discovered, goal subscribed, pose flowing, agents idle), starts the
planner with the ``search.*`` parameters, and waits for the planner's final ``search/status``
(state ``done`` or ``failed``), all with deadlines.

A UAV whose simulator dies is not the end of the search: the planner notices the silence and
shares the UAV's columns among the others; the runner notes the death (``SearchRun.uav_exits``)
and keeps the other stacks supervised as ``sar-uav mission`` does (an agent that dies is
restarted). The planner's death ends the run (``NodeCrashed``).

Across hosts (``SearchSpec.lan``, sar_tools.netns): each UAV's stack starts on its own host with
``ip netns exec``, the planner on ``GROUND_HOST``, each with the environment that discovers beyond
loopback; the caller runs this function on the ground host too (``netns.entered``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import OccupancyGrid
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sar_core.scenario import Scenario
from sar_ros.qos import LATCHED_QOS

from sar_tools.mission import SIM_NODE, Mission, MissionSpec
from sar_tools.mission_client import STATUS_QOS, DeadlineExceeded, NodeCrashed, spin_until
from sar_tools.mission_runner import (
    NO_RESTARTS,
    NodeGroup,
    NodeLaunch,
    node_environment,
    ros_arguments,
    signals_deferred,
)
from sar_tools.netns import DISCOVERY_ENVIRONMENT, HostLan

PLANNER = ("sar_search", "search_planner")
STATUS_TOPIC = "/search/status"
COVERAGE_TOPIC = "/search/coverage"
FINAL_STATES = frozenset({"done", "failed"})
# The host of the planner and of this runner's own node in a multi-host run (sar_tools.netns).
GROUND_HOST = "ground"
SPIN_PERIOD_S = 0.02


def uav_namespaces(count: int) -> list[str]:
    return [f"/uav{n}" for n in range(1, count + 1)]


def uav_host(namespace: str) -> str:
    """The host a UAV's stack runs on in a multi-host run: ``/uav2`` on ``uav2``."""
    return namespace.strip("/")


@dataclass(frozen=True)
class SearchSpec:
    """What to search: a scenario, a team size and the ``search.*`` parameters of the planner."""

    scenario: Scenario
    uavs: int
    search: Mapping[str, Any]
    speed_factor: float | None = None
    # Each UAV's nodes as components of one process (sar_tools.uav_stack).
    one_process: bool = False
    # The hosts (sar_tools.netns): /uavN's nodes on host uavN, the planner on GROUND_HOST; None: all here.
    lan: HostLan | None = None

    def missions(self, log_dir: Path) -> list[Mission]:
        missions = []
        for index, namespace in enumerate(uav_namespaces(self.uavs)):
            sim: dict[str, Any] = {"sim.publish_clock": index == 0}
            if self.speed_factor is not None:
                sim["sim.speed_factor"] = self.speed_factor
            takeoff = (0.0, 0.0, 0.0)   # never sent: the planner sends the goals
            prefix, environment = self._host(uav_host(namespace))
            spec = MissionSpec(self.scenario, takeoff, namespace, parameters={SIM_NODE: sim},
                               one_process=self.one_process, host_prefix=prefix, host_environment=environment)
            missions.append(Mission(spec, log_dir / namespace.strip("/")))
        return missions

    def planner_group(self, log_dir: Path) -> NodeGroup:
        parameters = {"use_sim_time": True, "search.namespaces": ",".join(uav_namespaces(self.uavs)),
                      **{f"search.{k}": v for k, v in self.search.items() if v not in (None, [], ())}}
        launch = NodeLaunch(*PLANNER, ros_arguments(self.scenario.path, "", parameters))
        prefix, environment = self._host(GROUND_HOST)
        return NodeGroup.of_launches([launch], log_dir / "planner", prefix=prefix,
                                     env=node_environment(overrides=environment), restart=NO_RESTARTS)

    def hosts(self) -> list[str]:
        """The hosts of a multi-host run: the ground station, then one per UAV."""
        return [GROUND_HOST, *(uav_host(ns) for ns in uav_namespaces(self.uavs))]

    def _host(self, host: str) -> tuple[tuple[str, ...], Mapping[str, str]]:
        if self.lan is None:
            return (), {}
        return self.lan.exec_prefix(host), DISCOVERY_ENVIRONMENT


class SearchClient(Node):
    """Watches the planner's ``search/status`` and keeps the latched ``search/coverage``."""

    def __init__(self, context: Context) -> None:
        super().__init__("search_client", context=context)
        self.status: dict[str, Any] = {}
        self.coverage: OccupancyGrid | None = None
        self.create_subscription(DiagnosticArray, STATUS_TOPIC, self._on_status, STATUS_QOS)
        self.create_subscription(OccupancyGrid, COVERAGE_TOPIC, self._on_coverage, LATCHED_QOS)

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == PLANNER[1]:
                self.status = {kv.key: _json_or_text(kv.value) for kv in status.values}

    def _on_coverage(self, msg: OccupancyGrid) -> None:
        self.coverage = msg

    @property
    def state(self) -> str:
        return str(self.status.get("state", ""))


def _json_or_text(value: str) -> Any:
    try:
        return json.loads(value)
    except ValueError:
        return value


@dataclass
class SearchRun:
    """What a run saw: the planner's last status, the coverage grid, UAV stacks whose vehicle died."""

    status: dict[str, Any] = field(default_factory=dict)
    coverage: OccupancyGrid | None = None
    uav_exits: dict[str, int] = field(default_factory=dict)
    startup_s: float = 0.0
    search_s: float = 0.0


def run_search(
    spec: SearchSpec, log_dir: Path, context: Context, ready_timeout_s: float, search_timeout_s: float,
    on_status: Callable[[dict[str, Any]], None] | None = None,
) -> SearchRun:
    """Start the stacks and the planner, wait for the search's end, stop every process."""
    missions = spec.missions(log_dir)
    planner = spec.planner_group(log_dir)
    run = SearchRun()
    executor = SingleThreadedExecutor(context=context)
    client: SearchClient | None = None
    try:
        for mission in missions:
            mission.start(context)
            assert mission.client is not None
            executor.add_node(mission.client)
        groups = [m.group for m in missions]
        try:
            run.startup_s = spin_until(executor, lambda: all(m.ready() for m in missions), ready_timeout_s,
                                       "waiting for the UAV stacks", groups)
        except DeadlineExceeded as err:
            lacking = [line for m in missions for line in m.lacking()]
            raise DeadlineExceeded(f"{err}; still lacking: {'; '.join(lacking)}") from err
        # The mission clients' work is done: only the planner talks to the stacks now (and a
        # client left unspun would pile up its UAV's statuses, which it keeps all of).
        for mission in missions:
            assert mission.client is not None
            executor.remove_node(mission.client)
            mission.client.destroy_node()
            mission.client = None
        client = SearchClient(context)
        executor.add_node(client)
        planner.start()
        started = time.monotonic()
        deadline = started + search_timeout_s
        while client.state not in FINAL_STATES:
            _supervise(missions, planner, run)
            if time.monotonic() >= deadline:
                raise DeadlineExceeded(f"waiting for the search: not done after {search_timeout_s:g} s "
                                       f"(state {client.state or 'no status'})")
            with signals_deferred():
                executor.spin_once(timeout_sec=SPIN_PERIOD_S)
            if on_status is not None and client.status:
                on_status(client.status)
        run.search_s = time.monotonic() - started
        # One more round: the latched coverage of the end lands too.
        with signals_deferred():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    finally:
        if client is not None:
            run.status, run.coverage = dict(client.status), client.coverage
            client.destroy_node()
        executor.shutdown(timeout_sec=0.0)
        planner.stop()
        for mission in missions:
            mission.stop()
    return run


def _supervise(missions: Sequence[Mission], planner: NodeGroup, run: SearchRun) -> None:
    """Restart what may restart; a dead vehicle loses its UAV (the planner shares its columns), a
    dead planner ends the run."""
    fatal = planner.supervise()
    if fatal is not None:
        raise NodeCrashed(fatal)
    for mission in missions:
        namespace = mission.spec.namespace
        if namespace in run.uav_exits:
            continue
        fatal = mission.group.supervise()
        if fatal is not None:
            run.uav_exits[namespace] = int(fatal.process.returncode or 0)
            # Its other nodes have nothing left to fly: stop them, so they cost no CPU.
            mission.group.stop()
