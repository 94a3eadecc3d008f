"""MavlinkBridge over real loopback sockets against the emulator server, both in this process.

Real time here (a few seconds per test): the I/O thread, the connection strings and the
ENU <-> NED origin are what is under test. Every address is 127.0.0.1 on a free port.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.world import WorldConfig, build_world
from sar_sim.autopilot_emulator import EmulatorConfig, EmulatorServer
from sar_sim.mavlink_bridge import MavlinkBridge, MissionGeometry, PoseEvent, mission_geometry
from sar_sim.mavlink_config import MavlinkConfig
from sar_sim.mavlink_protocol import BridgeState, LogEvent

DEADLINE_S = 20.0


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Events:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.items: list[Any] = []

    def __call__(self, event: Any) -> None:
        with self._lock:
            self.items.append(event)

    def poses(self) -> list[PoseEvent]:
        with self._lock:
            return [e for e in self.items if isinstance(e, PoseEvent)]


def wait_for(condition: Callable[[], bool], what: str, timeout_s: float = DEADLINE_S) -> None:
    deadline_s = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline_s, f"{what}: not within {timeout_s} s"
        time.sleep(0.02)


@pytest.mark.parametrize(("autopilot", "transport"), [("px4", "udp"), ("ardupilot", "tcp")])
def test_bridge_flies_the_emulator_and_reports_pose_in_map(autopilot: str, transport: str) -> None:
    if transport == "udp":
        port = free_port()
        vehicle_side, bridge_side = f"udpout:127.0.0.1:{port}", f"udpin:127.0.0.1:{port}"
    else:
        port = free_port(socket.SOCK_STREAM)
        vehicle_side, bridge_side = f"tcpin:127.0.0.1:{port}", f"tcp:127.0.0.1:{port}"
    geometry = MissionGeometry(origin_enu_m=(100.0, 200.0, 10.0), takeoff_altitude_m=5.0)
    events = Events()
    emulator = EmulatorConfig(
        autopilot=autopilot, connection=vehicle_side, climb_rate_mps=20.0, max_speed_mps=30.0
    )
    config = MavlinkConfig(connection=bridge_side, offboard_prestream_s=1.1)
    with EmulatorServer(emulator) as server:
        bridge = MavlinkBridge(config, geometry, events).start()
        try:
            wait_for(lambda: bridge.state is BridgeState.READY, "take-off")
            ready = events.poses()[-1]
            np.testing.assert_allclose(ready.position_enu_m[:2], [100.0, 200.0])
            # READY within altitude_tolerance_m (0.5 m) of the take-off altitude (float32 on the wire)
            assert 15.0 - 0.5 - 1e-5 <= ready.position_enu_m[2] <= 15.0 + 1e-5
            bridge.submit_setpoint([110.0, 230.0, 25.0])
            wait_for(lambda: np.allclose(events.poses()[-1].position_enu_m, [110.0, 230.0, 25.0]), "setpoint")
            with server.locked():
                np.testing.assert_allclose(server.emulator.position_ned_m, [30.0, 10.0, -15.0])
            assert bridge.state is BridgeState.FOLLOWING
            status = bridge.status_values()
            assert status["connection"] == bridge_side and status["origin_enu_m"] == [100.0, 200.0, 10.0]
        finally:
            assert bridge.stop(timeout_s=5.0)
        assert bridge.state is BridgeState.STOPPED
        with server.locked():
            assert server.emulator.mode == ("AUTO.LOITER" if autopilot == "px4" else "LOITER")
            assert server.emulator.counters.offboard_losses == 0


def test_no_autopilot_on_the_port_fails_at_the_deadline() -> None:
    events = Events()
    config = MavlinkConfig(connection=f"udpin:127.0.0.1:{free_port()}", heartbeat_wait_s=0.5)
    bridge = MavlinkBridge(config, MissionGeometry((0.0, 0.0, 0.0), 5.0), events).start()
    try:
        wait_for(lambda: bridge.state is BridgeState.FAILED, "heartbeat deadline", 5.0)
    finally:
        bridge.stop(timeout_s=1.0)
    errors = [e.text for e in events.items if isinstance(e, LogEvent)]
    assert errors == [f"no autopilot heartbeat within 0.5 s on {config.connection}"]


@pytest.mark.parametrize("vehicle_signs", [True, False])
def test_signed_link_over_udp(tmp_path: Path, vehicle_signs: bool) -> None:
    key_file = tmp_path / "key.hex"
    key_file.write_text("5a" * 32 + "\n")
    port = free_port()
    # The bridge's deadline spans many heartbeats: it was 1 s at the emulator's default 1 Hz, so a
    # first heartbeat sent before the bridge had bound its port (UDP: lost) failed the signed case
    # under load. 20 heartbeats in the window; the unsigned case must ignore every one of them.
    vehicle = EmulatorConfig(
        connection=f"udpout:127.0.0.1:{port}",
        climb_rate_mps=20.0,
        heartbeat_rate_hz=10.0,
        signing_key_file=str(key_file) if vehicle_signs else "",
    )
    config = MavlinkConfig(
        connection=f"udpin:127.0.0.1:{port}", signing_key_file=str(key_file), heartbeat_wait_s=2.0
    )
    with EmulatorServer(vehicle) as server:
        bridge = MavlinkBridge(config, MissionGeometry((0.0, 0.0, 0.0), 5.0), Events()).start()
        try:
            wanted = BridgeState.READY if vehicle_signs else BridgeState.FAILED
            wait_for(lambda: bridge.state is wanted, f"state {wanted}")
        finally:
            bridge.stop(timeout_s=5.0)
        with server.locked():
            assert server.emulator.counters.bad_input == 0 if vehicle_signs else not server.emulator.armed
    if not vehicle_signs:  # an unsigned autopilot is not heard at all
        assert bridge.status_values()["last_error"].startswith("no autopilot heartbeat within 2.0 s")


def test_a_failing_connection_is_reported_and_ends_the_bridge() -> None:
    events = Events()
    config = MavlinkConfig(connection=f"udpin:127.0.0.1:{free_port()}")
    bridge = MavlinkBridge(config, MissionGeometry((0.0, 0.0, 0.0), 5.0), events)

    def unplugged(**_: Any) -> None:
        raise OSError(5, "Input/output error")

    bridge._connection.recv_match = unplugged  # a serial port pulled out
    bridge.start()
    try:
        wait_for(lambda: bridge.state is BridgeState.FAILED, "connection failure", 5.0)
    finally:
        bridge.stop(timeout_s=1.0)
    expected = f"MAVLink connection {config.connection} failed: [Errno 5] Input/output error"
    assert bridge.status_values()["last_error"] == expected == bridge.status_values()["io_error"]
    assert [e.text for e in events.items if isinstance(e, LogEvent)] == [expected]


# --- mission geometry ----------------------------------------------------------------------


def small_world(**overrides: Any) -> Any:
    config = dict(size_x_m=100.0, size_y_m=100.0, max_altitude_m=50.0, bs_xy_m=[80.0, 80.0], min_agl_m=0.0,
                  **overrides)
    return build_world(WorldConfig(**config))


def test_origin_at_the_take_off_cell_on_the_ground() -> None:
    world = small_world(terrain_relief_m=0.0, takeoff_xy_m=[20.0, 30.0])
    geometry = mission_geometry(world, MavlinkConfig())
    i, j, k = world.takeoff_cell
    assert geometry.origin_enu_m == (25.0, 35.0, float(world.ground_height_m[i, j]))
    assert geometry.takeoff_altitude_m == pytest.approx((k + 0.5) * 10.0 - world.ground_height_m[i, j])


def test_explicit_origin_and_altitude() -> None:
    world = small_world(terrain_relief_m=0.0)
    config = MavlinkConfig(origin_at_takeoff=False, origin_enu_m=[1.0, 2.0, 0.0], takeoff_altitude_m=12.0)
    assert mission_geometry(world, config) == MissionGeometry((1.0, 2.0, 0.0), 12.0)


def test_a_take_off_altitude_too_close_to_the_origin_is_refused() -> None:
    world = small_world(terrain_relief_m=0.0)
    config = MavlinkConfig(origin_at_takeoff=False, origin_enu_m=[0.0, 0.0, 4.8])
    with pytest.raises(
        ConfigError, match="mavlink.takeoff_altitude_m: got 0.0; accepted: an altitude of at least"
    ):
        mission_geometry(world, config)
