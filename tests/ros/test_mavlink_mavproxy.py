"""``sar-uav mission --mavlink`` with MAVProxy as a headless router between bridge and autopilot.

    emulator --udpout:A--> MAVProxy (--master=udpin:A --out=udpout:B --daemon) --udpout:B--> bridge (udpin:B)

Emulator and bridge share no port, so every message of the mission (heartbeats, commands,
ACKs, setpoints, telemetry) passes through MAVProxy, as on a vehicle whose telemetry a ground
station routes. MAVProxy runs in its own process group with its state (logs, aircraft
directory) under tmp_path and no GUI module; its process group is stopped at teardown. The
mission is run by the helper of test_mavlink_mission_flight.py, as a user runs it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import test_mavlink_mission_flight as mission_flight
from helpers import NodeProcess, wait_for
from sar_sim.autopilot_emulator import EmulatorConfig, EmulatorServer
from sar_sim.mavlink_bridge import MavlinkBridge, MissionGeometry
from sar_sim.mavlink_config import MavlinkConfig
from sar_sim.mavlink_protocol import BridgeState, LogEvent

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"
HEARTBEAT_WAIT_S = 1.0
"""Bridge deadline for the autopilot heartbeat in the misrouted case (default 30 s)."""
ROUTER_START_S = 20.0
"""Deadline for MAVProxy to start and hear the vehicle."""


def free_udp_ports(count: int) -> list[int]:
    """``count`` distinct free UDP ports on 127.0.0.1."""
    ports: list[int] = []
    while len(ports) < count:
        port = mission_flight.free_udp_port()
        if port not in ports:
            ports.append(port)
    return ports


@pytest.fixture
def mavproxy(tmp_path: Path) -> Iterator[Callable[[int, int], NodeProcess]]:
    """``mavproxy(master_port, out_port)``: a headless MAVProxy routing udpin:master -> udpout:out."""
    started: list[NodeProcess] = []

    def _start(master_port: int, out_port: int) -> NodeProcess:
        state_dir = tmp_path / "mavproxy"
        state_dir.mkdir(exist_ok=True)
        command = [
            sys.executable,
            str(MAVPROXY),
            f"--master=udpin:127.0.0.1:{master_port}",
            f"--out=udpout:127.0.0.1:{out_port}",
            f"--state-basedir={state_dir}",
            "--daemon",
        ]
        log_path = tmp_path / f"mavproxy-{time.monotonic_ns()}.log"
        log = log_path.open("w")
        # HOME in tmp_path too: MAVProxy reads ~/.mavinit.scr and writes ~/.mavproxy.
        env = dict(os.environ, HOME=str(state_dir), PYTHONUNBUFFERED="1")
        process = subprocess.Popen(
            command,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            cwd=state_dir,
            env=env,
            start_new_session=True,
        )
        node = NodeProcess(command=command, process=process, log_path=log_path, _log=log)
        started.append(node)
        return node

    yield _start
    for node in started:
        node.stop()


def test_a_mission_flies_through_mavproxy(
    tmp_path: Path, mavproxy: Callable[[int, int], NodeProcess]
) -> None:
    autopilot_port, bridge_port = free_udp_ports(2)
    config = EmulatorConfig(
        autopilot="ardupilot",
        connection=f"udpout:127.0.0.1:{autopilot_port}",
        max_speed_mps=30.0,
        climb_rate_mps=10.0,
        radio_status_rate_hz=2.0,
    )
    with EmulatorServer(config) as server:
        router = mavproxy(autopilot_port, bridge_port)
        result, report = mission_flight.run_mission(bridge_port, tmp_path)
        with server.locked():
            mode, armed = server.emulator.mode, server.emulator.armed
        assert router.returncode() is None, router.output()  # MAVProxy routed to the end
    assert result.returncode == 0, result.stdout + result.stderr + router.output()
    assert "ARRIVED" in result.stdout and "autopilot RADIO_STATUS" in result.stdout
    assert report["arrived"] and report["crashes"] == 0
    vehicle = report["vehicle"]
    assert vehicle["kind"] == "mavlink" and vehicle["autopilot"] == "ardupilot"
    assert vehicle["connection"] == f"udpin:127.0.0.1:{bridge_port}"
    assert vehicle["link_source"] == "autopilot RADIO_STATUS"
    assert mode == "LOITER" and armed  # handed to hold at the end of the mission


def test_a_misrouted_mavproxy_is_not_heard(mavproxy: Callable[[int, int], NodeProcess]) -> None:
    """MAVProxy hears the vehicle but sends to a port nobody listens on: the bridge hears nothing.

    The bridge alone (no ROS, no planner) with a short heartbeat deadline keeps this cheap; how a
    failed bridge ends a mission is tested in tests/unit/test_mavlink_mission.py.
    """
    autopilot_port, bridge_port, wrong_port = free_udp_ports(3)
    config = EmulatorConfig(autopilot="ardupilot", connection=f"udpout:127.0.0.1:{autopilot_port}")
    bridge_config = MavlinkConfig(
        connection=f"udpin:127.0.0.1:{bridge_port}", heartbeat_wait_s=HEARTBEAT_WAIT_S
    )
    errors: list[str] = []

    def on_event(event: object) -> None:
        if isinstance(event, LogEvent):
            errors.append(event.text)

    with EmulatorServer(config):
        router = mavproxy(autopilot_port, wrong_port)
        # The autopilot side of the router works before the bridge starts waiting.
        heard = "Detected vehicle 1:1"
        wait_for(lambda: heard in router.output(), ROUTER_START_S, "MAVProxy to hear the vehicle")
        bridge = MavlinkBridge(bridge_config, MissionGeometry((0.0, 0.0, 0.0), 5.0), on_event).start()
        try:
            failed = BridgeState.FAILED
            wait_for(lambda: bridge.state is failed, 5 * HEARTBEAT_WAIT_S, "the heartbeat deadline")
        finally:
            bridge.stop(timeout_s=1.0)
    assert errors == [f"no autopilot heartbeat within {HEARTBEAT_WAIT_S} s on {bridge_config.connection}"]
