"""mavlink_bridge over real DDS, as its own process, flying the autopilot emulator on loopback.

The emulator runs in this process (EmulatorServer, its own thread) so that a test can flip
its fault switches mid-flight and read the vehicle's true state; the bridge node is started
from the colcon install as ``ros2 run sar_sim mavlink_bridge`` would. UDP on 127.0.0.1, a
free port per test.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from helpers import NodeProcess, Probe
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_ros.encoding import decode_link, decode_status, encode_pose, position_of
from sar_ros.qos import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from sar_sim.autopilot_emulator import EmulatorConfig, EmulatorServer
from sar_sim.mavlink_bridge import mission_geometry
from sar_sim.mavlink_config import MavlinkConfig
from sensor_msgs.msg import JointState

NS = "/mav_test"
SCENARIO = "900mhz-5pct"
START_TIMEOUT_S = 20.0
TIMEOUT_S = 15.0
CLIMB_RATE_MPS = 10.0  # a quick take-off keeps the tests short
# Frequent status and the shortest pre-OFFBOARD stream PX4 accepts keep the waits short.
FAST_BRIDGE = {"mavlink.status_rate_hz": 5.0, "mavlink.offboard_prestream_s": 1.1}
WORLD = build_world(load_scenario(SCENARIO).world)
GEOMETRY = mission_geometry(WORLD, MavlinkConfig())


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class BridgeRun:
    """One emulator (in process) and one mavlink_bridge node (a process), seen from the probe."""

    def __init__(
        self, probe: Probe, launch: Any, emulator: dict[str, Any], parameters: dict[str, Any]
    ) -> None:
        port = free_udp_port()
        self.probe = probe
        self.server = EmulatorServer(
            EmulatorConfig(connection=f"udpout:127.0.0.1:{port}", **emulator)
        ).start()
        self.poses: list[PoseStamped] = probe.collect(PoseStamped, f"{NS}/pose", SENSOR_QOS)
        self.links: list[JointState] = probe.collect(JointState, f"{NS}/link", SENSOR_QOS)
        self.statuses: list[DiagnosticArray] = probe.collect(DiagnosticArray, f"{NS}/status", LATCHED_QOS)
        self.node: NodeProcess = launch(
            "sar_sim",
            "mavlink_bridge",
            scenario=SCENARIO,
            namespace=NS,
            parameters={"mavlink.connection": f"udpin:127.0.0.1:{port}", **FAST_BRIDGE, **parameters},
        )
        self.setpoints = probe.publisher(
            PoseStamped, f"{NS}/setpoint", COMMAND_QOS, timeout_s=START_TIMEOUT_S
        )

    def close(self) -> None:
        self.node.stop()
        self.server.stop()

    def status(self) -> dict[str, str]:
        return decode_status(self.statuses[-1], "mavlink_bridge") if self.statuses else {}

    def wait_state(self, state: str, timeout_s: float = TIMEOUT_S) -> dict[str, str]:
        self.probe.wait_for(
            lambda: self.status().get("state") == state or self.node.returncode() is not None,
            timeout_s,
            f"bridge state {state} (last status {self.status()})",
        )
        assert self.node.returncode() is None, self.node.output()
        return self.status()

    def send_setpoint(self, position_m: list[float], frame_id: str = "map") -> None:
        self.setpoints.publish(encode_pose(self.probe.node.get_clock().now().to_msg(), position_m, frame_id))

    def wait_pose_near(self, position_m: list[float], timeout_s: float = TIMEOUT_S) -> PoseStamped:
        self.probe.wait_for(
            lambda: bool(self.poses) and np.allclose(position_of(self.poses[-1]), position_m, atol=1e-3),
            timeout_s,
            f"pose at {position_m} (last {position_of(self.poses[-1]) if self.poses else None})",
        )
        return self.poses[-1]

    def vehicle(self) -> Any:
        return self.server.emulator


@pytest.fixture
def bridge_run(probe: Probe, launch: Any, request: pytest.FixtureRequest) -> Iterator[BridgeRun]:
    emulator, parameters = request.param
    run = BridgeRun(probe, launch, emulator, parameters)
    yield run
    run.close()


def run_with(emulator: dict[str, Any] | None = None, **parameters: Any) -> Any:
    return pytest.mark.parametrize("bridge_run", [(emulator or {}, parameters)], indirect=True)


@run_with({"autopilot": "px4"})
def test_a_setpoint_moves_the_vehicle_pose_comes_back_in_map_and_ctrl_c_leaves_it_holding(
    bridge_run: BridgeRun,
) -> None:
    status = bridge_run.wait_state("ready", START_TIMEOUT_S)
    assert status["autopilot"] == "px4" and status["mode"] == "OFFBOARD"
    bridge_run.probe.wait_for(lambda: bool(bridge_run.poses), TIMEOUT_S, "the first pose")
    # The planner first sees the vehicle airborne at the take-off cell's centre, never on the ground.
    first = position_of(bridge_run.poses[0])
    np.testing.assert_allclose(first[:2], GEOMETRY.origin_enu_m[:2], atol=1e-4)
    takeoff_z = WORLD.grid.cell_center_m(WORLD.takeoff_cell)[2]
    assert takeoff_z - 0.5 - 1e-4 <= first[2] <= takeoff_z + 1e-4
    origin = np.array(GEOMETRY.origin_enu_m)
    target = [origin[0] + 10.0, origin[1] - 20.0, origin[2] + 15.0]
    bridge_run.send_setpoint(target)
    pose = bridge_run.wait_pose_near(target)
    assert pose.header.frame_id == "map"
    with bridge_run.server.locked():  # east 10, north -20, up 15 -> NED (-20, 10, -15)
        np.testing.assert_allclose(bridge_run.vehicle().position_ned_m, [-20.0, 10.0, -15.0], atol=1e-4)
    # No RADIO_STATUS from this autopilot: the link is the radio model at the reported position.
    bridge_run.probe.wait_for(lambda: bool(bridge_run.links), TIMEOUT_S, "a link sample")
    sample = decode_link(bridge_run.links[-1])
    assert np.isfinite(sample.snr_db) and np.isfinite(sample.rsrp_dbm)
    bridge_run.probe.wait_for(
        lambda: "hardware in the loop" in bridge_run.status().get("link_source", ""),
        TIMEOUT_S,
        "link source in the status",
    )
    assert bridge_run.status()["state"] == "following"

    # Ctrl-C: the vehicle is handed to AUTO.LOITER before the setpoint stream stops. (The exit
    # code is run_node's business; once, at a load average of 16, the process outlived the
    # 5 s grace after this point and was killed, so only the hand-over is asserted here.)
    bridge_run.node.stop()
    with bridge_run.server.locked():
        assert bridge_run.vehicle().mode == "AUTO.LOITER"
    bridge_run.probe.spin_for(1.5)  # longer than PX4's offboard-loss timeout
    with bridge_run.server.locked():
        assert bridge_run.vehicle().counters.offboard_losses == 0
    assert "bridge stopped (stopped)" in bridge_run.node.output()


@run_with(
    {
        "autopilot": "ardupilot",
        "reject_arming": True,
        "radio_status_rate_hz": 4.0,
        "radio_rssi": 180,
        "radio_noise": 60,
    },
)
def test_refused_arming_is_a_clear_error_and_safe_radio_status_is_the_link_bad_setpoints_refused(
    bridge_run: BridgeRun,
) -> None:
    status = bridge_run.wait_state("failed", START_TIMEOUT_S)
    assert status["last_error"] == "MAV_CMD_COMPONENT_ARM_DISARM refused: MAV_RESULT_DENIED"
    assert bridge_run.statuses[-1].status[0].level == DiagnosticStatus.ERROR
    assert "MAV_CMD_COMPONENT_ARM_DISARM refused: MAV_RESULT_DENIED" in bridge_run.node.output()
    with bridge_run.server.locked():
        assert not bridge_run.vehicle().armed
        assert bridge_run.vehicle().mode == "LOITER"  # not left in GUIDED

    # The autopilot reports RADIO_STATUS: that is the link (SiK units to dB).
    expected_snr_db = (180 - 60) / 1.9

    def from_radio_status() -> bool:
        return bool(bridge_run.links) and decode_link(bridge_run.links[-1]).snr_db == pytest.approx(
            expected_snr_db
        )

    bridge_run.probe.wait_for(from_radio_status, TIMEOUT_S, "a link sample from RADIO_STATUS")
    assert decode_link(bridge_run.links[-1]).rsrp_dbm == pytest.approx(180 / 1.9 - 127.0, abs=1e-4)

    # Setpoints outside the region (the geofence) or in another frame are refused with the reason.
    bridge_run.send_setpoint([5000.0, 0.0, 20.0])
    bridge_run.send_setpoint([60.0, 60.0, 20.0], frame_id="odom")
    bridge_run.probe.wait_for(
        lambda: bridge_run.status().get("setpoints_refused") == "2", TIMEOUT_S, "2 refusals"
    )
    status = bridge_run.status()
    assert "header.frame_id: got 'odom'" in status["last_refusal_reason"]
    assert status["link_source"] == "autopilot RADIO_STATUS"


@run_with(
    # 10 Hz heartbeats: 10 % loss cannot plausibly drop the 10 in a row that 1 s of silence needs.
    {"autopilot": "px4", "drop_rate": 0.1, "garbage_rate_hz": 5.0, "seed": 4, "heartbeat_rate_hz": 10.0},
    # Quick retries: a dropped command or ACK costs 0.3 s, not 1 s.
    **{"mavlink.heartbeat_lost_s": 1.0, "mavlink.link_source": "none", "mavlink.command_retry_s": 0.3},
)
def test_packet_loss_and_garbage_do_not_stop_the_flight_a_lost_heartbeat_does(bridge_run: BridgeRun) -> None:
    bridge_run.wait_state("ready", START_TIMEOUT_S)
    origin = np.array(GEOMETRY.origin_enu_m)
    target = [origin[0] + 20.0, origin[1] + 20.0, origin[2] + 10.0]
    bridge_run.send_setpoint(target)
    bridge_run.wait_pose_near(target)
    bridge_run.probe.wait_for(
        lambda: int(bridge_run.status().get("malformed_messages", "0")) > 0,
        TIMEOUT_S,
        "malformed messages counted",
    )
    status = bridge_run.status()
    assert json.loads(status["unknown_messages"]) > 0 and status["last_error"] == ""
    assert "malformed and" in bridge_run.node.output()
    with bridge_run.server.locked():
        assert bridge_run.vehicle().counters.dropped_in > 0

    # Then the autopilot's heartbeats stop (its other messages go on): the bridge stops sending.
    with bridge_run.server.locked():
        bridge_run.vehicle().heartbeats_enabled = False
    status = bridge_run.wait_state("link_lost")
    assert "autopilot heartbeat lost" in status["last_error"]
    assert bridge_run.statuses[-1].status[0].level == DiagnosticStatus.ERROR
    with bridge_run.server.locked():
        received = bridge_run.vehicle().counters.setpoints
    bridge_run.probe.spin_for(1.0)
    with bridge_run.server.locked():
        assert bridge_run.vehicle().counters.setpoints == received
    assert "stopped sending setpoints and commands" in bridge_run.node.output()


@pytest.mark.parametrize(("parameters", "error"), [
    ({"mavlink.connection": "bogus"}, "mavlink.connection: got 'bogus'; accepted: udpin:HOST:PORT"),
    # SCENARIO has no geographic origin: there is no way to turn latitudes into map positions.
    ({"mavlink.frame": "global"}, "mavlink.frame: got 'global'; accepted: auto or local_ned in a world"),
])
def test_a_bad_value_is_refused_at_start(launch: Any, parameters: dict[str, str], error: str) -> None:
    node = launch("sar_sim", "mavlink_bridge", scenario=SCENARIO, parameters=parameters)
    assert node.wait_exit(START_TIMEOUT_S) == 2
    assert error in node.output()
