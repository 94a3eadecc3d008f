"""Repeated flights over DDS with a channel change injected mid-run: adaptive against frozen.

One *sequence* starts the four mission nodes (``sar_tools.mission``: separate processes, as
``ros2 run`` would) once, then flies the same goal from take-off again and again, calling
uav_sim's ``reset`` service between flights:

* ``flights_before`` flights on the model's channel;
* then the flight in which the channel changes: once the arbiter reports ``change_at_step``
  steps, uav_sim's ``sim.*`` channel-change parameters are set through its
  ``set_parameters`` service (as ``ros2 param set`` would), so the link it publishes drops
  from then on;
* then the rest of the ``flights_after`` flights (the one with the change included).

The coverage agent runs with ``online.enabled`` true (it learns from the live link samples)
or false (a frozen agent, the baseline); everything else is the same. The strategic agent,
the arbiter and the simulator's kinematics are deterministic, so a frozen agent flies the
same flight every time.

Per flight the arbiter's final status gives the flown cells, the SNR measured at each step
(uav_sim's ``link``, with fading and noise) and where each move came from; the
``coverage/policy_version`` counter is recorded throughout. Outage steps are the steps whose
measured SNR is below ``radio.snr_threshold_db`` (as the mission report counts them);
``model_outage_cells`` counts the entered cells that are in outage on the noise-free channel
(the radio model after the change), which does not depend on fading.

Used by tests/ros/test_online_retraining.py and benchmarks/bench_online_retraining.py.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.srv import SetParameters
from rclpy.client import Client
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sar_core.errors import ConfigError
from sar_core.grid import Cell, Grid
from sar_core.radio_map import RadioConfig
from sar_core.scenario import Scenario
from sar_core.world import build_world
from sar_ros.encoding import position_of
from sar_ros.qos import LATCHED_QOS, SENSOR_QOS
from sar_ros.service_call import RetryPolicy, ServiceTimeout, call_with_retry
from sar_sim.uav_sim import PREFIX as SIM_PREFIX
from sar_sim.uav_sim import ChannelChange, SimConfig, apply_channel_change
from std_msgs.msg import UInt32
from std_srvs.srv import Trigger

from sar_ros import topics
from sar_tools.mission import ARBITER_NODE, COVERAGE_NODE, SIM_NODE, Mission, MissionSpec
from sar_tools.mission_client import MissionError, spin_until

# Every arbiter status of a flight must reach the watch (one per decision, reliable). The nodes
# share the one keyless status topic, so a bounded reader history would be shared with uav_sim's
# periodic status too: KEEP_ALL (see sar_tools.mission_client.STATUS_QOS).
WATCH_STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
SERVICE_TIMEOUT_S = 10.0
SERVICE_ATTEMPT_S = 2.0     # one request's wait for its answer before it is sent again
FLYING = "flying"


class Phase(Enum):
    """Where a flight lies with respect to the channel change."""

    BEFORE = "before"        # on the model's channel
    CHANGE = "change"        # the channel changed during this flight
    AFTER = "after"          # wholly after the change


@dataclass(frozen=True)
class RetrainingPlan:
    """What one sequence flies: the same goal, ``flights_before`` flights on the model's channel,
    then ``flights_after`` flights, in the first of which ``change`` is injected after
    ``change_at_step`` steps (0: before its goal is sent).

    ``speed_factor`` is uav_sim's ``sim.speed_factor``; ``coverage_parameters`` are extra
    ``-p`` overrides of the coverage agent (``online.enabled`` is set by the sequence).
    """

    scenario: Scenario
    goal_m: tuple[float, float, float]
    change: ChannelChange
    flights_before: int = 0
    flights_after: int = 4
    change_at_step: int = 5
    speed_factor: float = 20.0
    coverage_parameters: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, least in (("flights_before", 0), ("flights_after", 1), ("change_at_step", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ConfigError(name, value, f"a whole number >= {least}")
        if not self.change.active:
            raise ConfigError("change", self.change, "an active channel change (a power drop or a zone)")
        # uav_sim would refuse what SimConfig refuses: check it here, naming the sim.* field.
        SimConfig(**{name.removeprefix(SIM_PREFIX): v for name, v in change_parameters(self.change).items()})
        if len(self.goal_m) != 3 or not all(math.isfinite(v) for v in self.goal_m):
            raise ConfigError("goal_m", self.goal_m, "three finite coordinates (x, y, z) in m")
        if "online.enabled" in self.coverage_parameters:
            raise ConfigError("coverage_parameters", "online.enabled",
                              "other parameters (the sequence sets online.enabled)")

    @property
    def flights(self) -> int:
        return self.flights_before + self.flights_after

    def phase(self, index: int) -> Phase:
        """The phase of flight ``index`` (0-based)."""
        if index < self.flights_before:
            return Phase.BEFORE
        return Phase.CHANGE if index == self.flights_before else Phase.AFTER


def change_parameters(change: ChannelChange) -> dict[str, Any]:
    """uav_sim's ``sim.*`` parameter values of ``change`` (what ``ros2 param set`` would set)."""
    return {
        "sim.bs_power_drop_db": float(change.bs_power_drop_db),
        "sim.interference_xy_m": [float(v) for v in change.interference_xy_m],
        "sim.interference_radius_m": float(change.interference_radius_m),
        "sim.interference_db": float(change.interference_db),
    }


def changed_snr_map(
    snr_db: npt.NDArray[np.floating], grid: Grid, change: ChannelChange
) -> npt.NDArray[np.float64]:
    """The noise-free SNR [nx, ny, nz] (dB) of every cell centre after ``change``."""
    return apply_channel_change(snr_db, snr_db, grid.centers_m(), change)[0]


@dataclass(frozen=True)
class FlownFlight:
    """One flight of a sequence, from the arbiter's final status."""

    index: int                       # 0-based place in the sequence
    phase: Phase
    outcome: str                     # the arbiter's final state (arrived, crashed, ...)
    cells: tuple[Cell, ...]          # flown cells, take-off first
    snr_db: tuple[float, ...]        # SNR measured at each step, dB (NaN: no sample)
    sources: tuple[str, ...]         # where each move came from (strategic, coverage, ...)
    outage_steps: int                # steps with a measured SNR below the threshold
    policy_version_start: int        # coverage/policy_version when the goal was sent
    policy_version_end: int          # ... when the final status arrived

    @classmethod
    def from_status(cls, index: int, phase: Phase, status: dict[str, str], threshold_db: float,
                    versions: tuple[int, int]) -> FlownFlight:
        """Read a final arbiter status (``flown_cells``, ``step_snr_db``, ``step_sources``)."""
        try:
            cells = tuple(tuple(int(v) for v in c) for c in json.loads(status["flown_cells"]))
            snr = tuple(math.nan if v is None else float(v) for v in json.loads(status["step_snr_db"]))
            sources = tuple(str(s) for s in json.loads(status.get("step_sources", "[]")))
        except (KeyError, TypeError, ValueError) as error:
            raise ConfigError("status", status.get("state", ""),
                              f"a final arbiter status ({error})") from error
        outage = sum(1 for s in snr if s < threshold_db)
        return cls(index, phase, status.get("state", ""), cells, snr, sources, outage,  # type: ignore[arg-type]
                   *versions)

    @property
    def steps(self) -> int:
        return max(len(self.cells) - 1, 0)

    @property
    def measured_steps(self) -> int:
        return sum(1 for s in self.snr_db if not math.isnan(s))

    def model_outage_cells(self, snr_map_db: npt.NDArray[np.floating], threshold_db: float,
                           first_step: int = 1) -> int:
        """Cells entered from step ``first_step`` on (1: all but take-off) whose SNR in
        ``snr_map_db`` is below the threshold."""
        return sum(1 for c in self.cells[max(first_step, 1):] if float(snr_map_db[c]) < threshold_db)

    def moves_from(self, source: str) -> int:
        return sum(1 for s in self.sources if s == source)


@dataclass(frozen=True)
class SequenceResult:
    """All flights of one sequence and every ``coverage/policy_version`` received."""

    online: bool
    flights: tuple[FlownFlight, ...]
    versions: tuple[int, ...]
    observations: int                # the coverage agent's link samples taken in (status)
    startup_s: float
    wall_s: float

    def flights_of(self, phase: Phase) -> list[FlownFlight]:
        return [f for f in self.flights if f.phase is phase]

    def outage_steps(self, phase: Phase) -> list[int]:
        """Measured outage steps of each flight of ``phase``, in order."""
        return [f.outage_steps for f in self.flights_of(phase)]


class FlightWatch(Node):
    """The sequence's own node in the UAV's namespace: final statuses, poses, versions, services."""

    def __init__(self, namespace: str, context: Context) -> None:
        super().__init__("retraining_watch", namespace=namespace or None, context=context)
        self.finals: list[dict[str, str]] = []
        self.latest: dict[str, dict[str, str]] = {}
        self.versions: list[int] = []
        self.last_pose_m: npt.NDArray[np.float64] | None = None
        self.poses = 0
        self.create_subscription(DiagnosticArray, topics.STATUS, self._on_status, WATCH_STATUS_QOS)
        self.create_subscription(UInt32, topics.POLICY_VERSION, self._on_version, LATCHED_QOS)
        self.create_subscription(PoseStamped, topics.POSE, self._on_pose, SENSOR_QOS)
        self.reset_client: Client = self.create_client(Trigger, topics.RESET_SERVICE)
        self.parameter_client: Client = self.create_client(SetParameters, f"{SIM_NODE}/set_parameters")

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.latest[status.name] = values
            if status.name == ARBITER_NODE and "flown_cells" in values:
                self.finals.append(values)

    def _on_version(self, msg: UInt32) -> None:
        self.versions.append(int(msg.data))

    def _on_pose(self, msg: PoseStamped) -> None:
        self.last_pose_m = position_of(msg)
        self.poses += 1

    @property
    def version(self) -> int:
        return self.versions[-1] if self.versions else -1

    def services_ready(self) -> bool:
        return self.reset_client.service_is_ready() and self.parameter_client.service_is_ready()


class _Run:
    """The started nodes of one sequence, the watch node and an executor that spins both."""

    def __init__(self, mission: Mission, context: Context) -> None:
        mission.start(context)
        assert mission.client is not None
        self.mission = mission
        self.client = mission.client
        self.watch = FlightWatch(mission.spec.namespace, context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.client)
        self.executor.add_node(self.watch)

    def wait(self, done: Callable[[], bool], timeout_s: float, what: str) -> float:
        """Spin until ``done()`` (MissionError at the deadline or when a node process ends)."""
        return spin_until(self.executor, done, timeout_s, what, [self.mission.group])

    def _spin_once(self, _timeout_s: float) -> None:
        """One round of ``wait``: the executor spun once, the node processes supervised."""
        rounds = iter((False, True))
        self.wait(lambda: next(rounds), SERVICE_TIMEOUT_S, "a service call")

    def call(self, client: Client, request: Any, what: str) -> Any:
        """The answer to an idempotent request (both of this module's are: the channel-change
        parameters set to given values, and a reset to take-off while no goal is out); sent again
        when an answer is lost (``sar_ros.service_call``)."""
        try:
            result = call_with_retry(client, request, self._spin_once,
                                     RetryPolicy(SERVICE_ATTEMPT_S, SERVICE_TIMEOUT_S))
        except ServiceTimeout as error:
            raise MissionError(f"{what}: {error}") from error
        if result is None:
            raise MissionError(f"{what}: no response")
        return result

    def change_channel(self, change: ChannelChange) -> None:
        """Set uav_sim's channel-change parameters; wait until its status shows the change."""
        request = SetParameters.Request(parameters=[
            Parameter(k, value=v).to_parameter_msg() for k, v in change_parameters(change).items()
        ])
        response = self.call(self.watch.parameter_client, request, "uav_sim set_parameters")
        refused = [r.reason for r in response.results if not r.successful]
        if refused:
            raise MissionError(f"uav_sim refused the channel change: {refused}")
        self.wait(lambda: self.watch.latest.get(SIM_NODE, {}).get("channel_change") == "true",
                  SERVICE_TIMEOUT_S, "the channel change in uav_sim's status")

    def reset(self, grid: Grid, takeoff: Cell, settle_s: float) -> None:
        """uav_sim's reset; then a pose at take-off and ``settle_s`` more wall seconds."""
        response = self.call(self.watch.reset_client, Trigger.Request(), "uav_sim reset")
        if not response.success:
            raise MissionError(f"uav_sim reset failed: {response.message}")
        watch = self.watch
        watch.last_pose_m = None
        self.wait(lambda: watch.last_pose_m is not None and grid.cell_of(watch.last_pose_m) == takeoff,
                  SERVICE_TIMEOUT_S, "a pose at take-off after the reset")
        settled = time.monotonic() + settle_s
        self.wait(lambda: time.monotonic() >= settled, settle_s + SERVICE_TIMEOUT_S, "the reset to settle")

    def fly(
        self, goal_m: Sequence[float], timeout_s: float, what: str,
        change: ChannelChange | None = None, change_at_step: int = 0,
    ) -> tuple[dict[str, str], tuple[int, int]]:
        """Send the goal (and inject ``change`` once the flight has ``change_at_step`` steps);
        return the arbiter's final status and the policy version at the goal and at the end."""
        watch = self.watch
        before, version = len(watch.finals), watch.version
        if change is not None and change_at_step == 0:
            self.change_channel(change)
        deadline = time.monotonic() + timeout_s
        self.client.send_goal(goal_m)
        if change is not None and change_at_step > 0:
            def reached() -> bool:
                arbiter = watch.latest.get(ARBITER_NODE, {})
                flying = arbiter.get("state") == FLYING and int(arbiter.get("steps", "0")) >= change_at_step
                return flying or len(watch.finals) > before
            self.wait(reached, timeout_s, f"{what}: step {change_at_step}")
            if len(watch.finals) > before:
                raise MissionError(f"{what} ended before step {change_at_step}, where the channel changes")
            self.change_channel(change)
        self.wait(lambda: len(watch.finals) > before, max(deadline - time.monotonic(), 0.0), what)
        return watch.finals[before], (version, watch.version)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=0.0)
        self.watch.destroy_node()


def fly_sequence(
    plan: RetrainingPlan,
    online: bool,
    namespace: str,
    log_dir: Path,
    context: Context,
    ready_timeout_s: float = 60.0,
    flight_timeout_s: float = 60.0,
    settle_s: float = 0.5,
    on_flight: Callable[[FlownFlight], None] | None = None,
    one_process: bool = False,
) -> SequenceResult:
    """Start the nodes in ``namespace``, fly ``plan`` with the coverage agent online or frozen,
    stop the nodes. ``settle_s`` (wall) is waited after a reset with the UAV seen at take-off,
    so that no pose from before the reset reaches the arbiter after the next goal.
    ``on_flight`` is called with each flight as it ends (progress output). ``one_process``: the
    nodes as components of one process (``sar-uav mission --one-process``), one start-up instead
    of four.

    Raises MissionError (a node died, a deadline passed, a refused parameter, a flight that did
    not start at take-off) and NodeStartError (the workspace is not built).
    """
    world = build_world(plan.scenario.world)
    threshold_db = plan.scenario.section(RadioConfig, "radio.").snr_threshold_db
    coverage = {**plan.coverage_parameters, "online.enabled": online}
    spec = MissionSpec(plan.scenario, plan.goal_m, namespace, parameters={
        SIM_NODE: {"sim.speed_factor": plan.speed_factor}, COVERAGE_NODE: coverage,
    }, one_process=one_process)
    mission = Mission(spec, log_dir)
    t0 = time.monotonic()
    run: _Run | None = None
    try:
        run = _Run(mission, context)
        watch = run.watch
        # The coverage agent is idle once its first table is published, so its latched version comes too.
        startup_s = run.wait(lambda: mission.ready() and watch.services_ready() and bool(watch.versions),
                             ready_timeout_s, "waiting for the nodes")
        flights: list[FlownFlight] = []
        for index in range(plan.flights):
            if index > 0:
                run.reset(world.grid, world.takeoff_cell, settle_s)
            phase = plan.phase(index)
            change = plan.change if phase is Phase.CHANGE else None
            status, versions = run.fly(plan.goal_m, flight_timeout_s, f"flight {index + 1} of {plan.flights}",
                                       change, plan.change_at_step)
            flight = FlownFlight.from_status(index, phase, status, threshold_db, versions)
            if flight.cells[:1] != (world.takeoff_cell,):
                raise MissionError(f"flight {index + 1} did not start at take-off: {flight.cells[:1]}")
            flights.append(flight)
            if on_flight is not None:
                on_flight(flight)
        observations = int(watch.latest.get(COVERAGE_NODE, {}).get("observations", "0"))
        return SequenceResult(online, tuple(flights), tuple(watch.versions), observations, startup_s,
                              time.monotonic() - t0)
    finally:
        if run is not None:
            run.close()
        mission.stop()


def summary_rows(results: Sequence[SequenceResult], snr_after_db: npt.NDArray[np.floating],
                 threshold_db: float, change_at_step: int) -> list[str]:
    """One line per flight and sequence: steps, outage steps, model outage cells (after the
    change), coverage moves, policy version."""
    rows = []
    for result in results:
        label = "adaptive" if result.online else "frozen"
        for f in result.flights:
            model = "-"
            if f.phase is not Phase.BEFORE:
                first = change_at_step + 1 if f.phase is Phase.CHANGE else 1
                model = str(f.model_outage_cells(snr_after_db, threshold_db, first))
            rows.append(
                f"{label:<8} flight {f.index + 1:>2} ({f.phase.value:<6}): {f.outcome:<8} {f.steps:>3} steps,"
                f" "
                f"outage steps {f.outage_steps:>3} of {f.measured_steps:>3} measured, model outage cells "
                f"{model:>3}, coverage moves {f.moves_from('coverage'):>3}, policy version "
                f"{f.policy_version_start} -> {f.policy_version_end}"
            )
    return rows
